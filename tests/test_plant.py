"""The true plant: sub-step accuracy, force application, saturation, friction."""

import dataclasses
import re

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import ParameterError
from sim.paper.section4 import get_scenario, section4_scenarios
from sim.physics.finger import FingerParameters, finger_model
from sim.physics.friction import JointFriction, JointLimit
from sim.physics.plant import Plant


def test_halving_the_substep_moves_the_fig5_path_by_less_than_0p05_mm():
    scenario = get_scenario("fig5/friction")
    assert scenario.dt_sub == 1e-3 and scenario.integrator == "trapezoidal"
    for controller in ("nominal", "ipl"):
        a = scenario.run(controller).r_e_true_world
        b = scenario.run(controller, dt_sub=scenario.dt_sub / 2).r_e_true_world
        diff_mm = 1e3 * np.abs(a - b).max()
        assert diff_mm < 0.05, (controller, diff_mm)
        assert 1e3 * np.abs(a).max() > 40  # the path is the real, long one


def test_one_1ms_trapezoidal_substep_follows_a_fine_explicit_reference_in_every_case():
    """Section 4's plant (one 1 ms trapezoidal sub-step) against semi-implicit Euler at
    1/16 ms, every Section 4 case, nominal and IPL: the true endpoint paths stay within
    0.05 mm (the core issue's bar). Semi-implicit Euler at the same 1 ms does not.

    The first 2 s of each run: every force ends by 1 s, and over the full 8 s runs the
    largest difference falls before 1.1 s (measured: 0.013 mm at most, Fig. 10 radius).
    """
    worst_new, worst_euler = 0.0, 0.0
    for s in section4_scenarios():
        short = dataclasses.replace(s, duration=2.0)
        for controller in ("nominal", "ipl"):
            ref = short.run(controller, dt_sub=1e-3 / 16, integrator="euler").r_e_true_world
            new = short.run(controller).r_e_true_world
            euler = short.run(controller, integrator="euler").r_e_true_world
            d_new = 1e3 * np.abs(new - ref).max()
            assert d_new < 0.05, (s.key, controller, d_new)
            worst_new = max(worst_new, d_new)
            worst_euler = max(worst_euler, 1e3 * np.abs(euler - ref).max())
    assert worst_euler > 0.1 > 0.05 > worst_new  # the bar tells the two schemes apart


def test_trapezoidal_aba_solves_with_m_plus_half_h_b(q_initial):
    """The raised-armature copy's ABA is (M + h B / 2)^-1 (tau - h(q, dq)) of the true model."""
    robot = finger_model()
    plant = Plant(robot, dt_sub=1e-3, integrator="trapezoidal")
    model, data = robot.model, robot.model.createData()
    q, dq, tau = q_initial + [0.3, -0.4], np.array([2.0, -3.0]), np.array([0.02, -0.01])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, q, dq)
    expect = np.linalg.solve(M + 0.5e-3 * np.diag(plant.damping), tau - nle)
    got = pin.aba(plant._aba_model, plant._aba_data, q, dq, tau)
    assert np.allclose(got, expect, rtol=1e-12, atol=1e-12)
    assert not np.allclose(got, pin.aba(model, data, q, dq, tau), rtol=1e-3)


def test_trapezoidal_free_spin_decays_as_the_exact_friction_decay(q_initial):
    """No torque, no force: dq(t) = exp(-M^-1 B t) dq(0) up to the small Coriolis terms;
    one trapezoidal 1 ms sub-step per period is within 2% of it after 20 ms, explicit
    Euler at 1 ms is not."""
    robot = finger_model()
    dq0 = np.array([0.0, 0.5])
    M = pin.crba(robot.model, robot.model.createData(), q_initial)
    M = np.triu(M) + np.triu(M, 1).T
    w, V = np.linalg.eig(-np.linalg.solve(M, np.diag(robot.model.damping)))
    exact = (V @ np.diag(np.exp(w * 0.02)) @ np.linalg.solve(V, dq0)).real
    err = {}
    for integrator in ("trapezoidal", "euler"):
        plant = Plant(robot, dt_sub=1e-3, integrator=integrator)
        plant.reset(q_initial, dq0)
        for _ in range(20):
            plant.step(np.zeros(2), np.zeros(3), 1e-3)
        err[integrator] = np.abs(plant.dq - exact).max() / np.abs(exact).max()
    assert err["trapezoidal"] < 0.02 < err["euler"], err


def test_trapezoidal_plant_rejects_what_it_does_not_cover(q_initial):
    with pytest.raises(ParameterError, match="integrator"):
        Plant(finger_model(), integrator="rk45")  # not a scheme of the plant
    dry = JointFriction([0.05, 0.05], [0.01, 0.01], [0.02, 0.02], [0.1, 0.1])
    with pytest.raises(ParameterError, match="integrator"):
        Plant(finger_model(), integrator="trapezoidal", friction=dry)
    stop = JointLimit([-np.inf, 1.2], [np.inf, np.inf])
    with pytest.raises(ParameterError, match="integrator"):
        Plant(finger_model(), integrator="trapezoidal", limits=stop)
    viscous = JointFriction.viscous_only([0.05, 0.05])
    plant = Plant(finger_model(), integrator="trapezoidal", friction=viscous)
    plant.reset(q_initial)

    class Env:  # stands in for a contact model: never reached
        pass

    with pytest.raises(ParameterError, match="environment"):
        plant.step(np.zeros(2), None, 1e-3, environment=Env())


def test_external_force_acts_through_the_true_jacobian(q_initial):
    """Holding tau = -J^T F balances the force: the finger stays put."""
    robot = finger_model()
    plant = Plant(robot)
    plant.reset(q_initial)
    data = robot.model.createData()
    J = pin.computeFrameJacobian(
        robot.model, data, q_initial, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    F = np.array([0.3, -0.2, 0.0])
    for _ in range(200):
        plant.step(-J[:3].T @ F, F, 1e-3)
    assert np.abs(plant.q - q_initial).max() < 1e-3  # drifts only with the changing J
    plant.reset(q_initial)
    for _ in range(200):
        plant.step(np.zeros(2), F, 1e-3)
    assert np.abs(plant.q - q_initial).max() > 0.02  # unbalanced, it moves


def test_saturation_clips_and_reports(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial)
    assert plant.step(np.array([2.0, -1.0]), np.zeros(3), 1e-3)
    assert np.allclose(plant.tau_applied, [0.9, -0.21])
    assert not plant.step(np.array([0.1, 0.1]), np.zeros(3), 1e-3)


def test_viscous_friction_decays_a_free_spin(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial, [0.0, 5.0])
    for _ in range(50):
        plant.step(np.zeros(2), np.zeros(3), 1e-3)
    assert np.linalg.norm(plant.dq) < 0.05 * 5.0
    nofric = finger_model(
        FingerParameters().with_link(0, viscous_friction=0.0).with_link(1, viscous_friction=0.0)
    )
    plant = Plant(nofric)
    plant.reset(q_initial, [0.0, 5.0])
    for _ in range(50):
        plant.step(np.zeros(2), np.zeros(3), 1e-3)
    assert np.linalg.norm(plant.dq) > 0.5 * 5.0


def test_plant_rejects_bad_input(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial)
    with pytest.raises(ParameterError, match="tau_cmd"):
        plant.step(np.array([np.nan, 0.0]), np.zeros(3), 1e-3)
    with pytest.raises(ParameterError, match="dt"):
        plant.step(np.zeros(2), np.zeros(3), 1.3e-3)
    with pytest.raises(ParameterError, match="dt_sub"):
        Plant(finger_model(), dt_sub=-1.0)


def test_the_euler_plant_refuses_friction_it_cannot_integrate():
    """A robot file with friction and no armature (xarm7: dt_sub lambda = 7.2 at 0.5 ms)
    diverged within 0.06 s; reset now names the integrator, the rate and a stable dt_sub,
    and the plant the message suggests runs."""
    from maxwell_control import load_robot, robot_spec
    from sim.physics.plant import friction_rate

    robot = load_robot("xarm7", task_rows="position")
    q0 = np.array(robot_spec("xarm7").q0)
    M = pin.crba(robot.model, robot.model.createData(), q0)
    M = np.triu(M) + np.triu(M, 1).T
    # the fastest friction decay, lambda_max(M^-1 B), from a dense eigenvalue computation
    rate = float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(robot.model.damping))).real))
    assert rate == pytest.approx(friction_rate(robot.model, q0, robot.model.damping), rel=1e-9)
    with pytest.raises(ParameterError, match="integrator='rk4'") as info:
        Plant(robot).reset(q0)
    assert info.value.name == "integrator"
    h = float(re.search(r"dt_sub < ([\d.e+-]+) s", info.value.reason).group(1))
    assert h == pytest.approx(1.0 / rate, rel=1e-2)  # half the limit: a margin of 2
    slow = Plant(robot, dt_sub=h)
    slow.reset(q0)  # the suggested sub-step: accepted, and it runs
    slow.dq[:] = 0.1
    for _ in range(200):
        slow.step(np.zeros(robot.nv), np.zeros(3), slow.dt_sub)
    assert np.all(np.isfinite(slow.dq))
    Plant(robot, integrator="rk4").reset(q0)


def test_a_force_of_the_task_rows_size_is_named():
    """The plant takes the force (3,) or the wrench (6,) on the tip frame; a 2-vector (the
    finger's task rows) was numpy's matmul error."""
    plant = Plant(finger_model())
    plant.reset(np.zeros(2) + 0.5)
    for bad in (np.array([8.0, 8.0]), [1.0, 2.0, 3.0, 4.0], None):
        with pytest.raises(ParameterError) as info:
            plant.step(np.zeros(2), bad, 1e-3)
        assert info.value.name == "force_world"
    plant.step(np.zeros(2), [0.0, 0.0, 0.0], 1e-3)  # a list of three is a force
    plant.step(np.zeros(2), np.zeros(6), 1e-3)
