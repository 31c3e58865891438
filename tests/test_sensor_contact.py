"""Force sensor (its own turning frame, noise, bias, range, virtual mode), environments,
joint-space reference and the reference wall, and the runner's new log fields."""

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.joint_space import JointSpacePlasticController, stiction_deadband_gains
from maxwell_control.reference_limits import ReferenceWall, WorkspaceWall
from maxwell_control.sensor_frame import sensor_force_to_world
from sim.loop.runner import SimulationResult, simulate
from sim.physics.finger import Q_INITIAL, finger_model
from sim.physics.plant import Plant
from sim.world.contact import FreeBody, HumanFinger, HumanGrip, minimum_jerk
from sim.world.forces import ConstantForce
from sim.world.sensor import ForceSensor

PAPER = dict(M_d=[0.5, 0.5], K_d=[100.0, 100.0], C_d=[2.0, 2.0])


def test_sensor_measures_in_the_turning_distal_frame_and_the_model_turns_it_back():
    robot = finger_model()
    F = np.array([0.3, -0.1, 0.0])
    s = ForceSensor()
    for q in (Q_INITIAL, np.array([-1.0, 0.4])):
        plant = Plant(robot)
        plant.reset(q)
        _, _, R = plant.tip_state_world()
        reading = s.measure(F, R)
        angle = q.sum()  # the distal link's angle in the plane
        expected = np.array(
            [np.cos(angle) * F[0] + np.sin(angle) * F[1],
             -np.sin(angle) * F[0] + np.cos(angle) * F[1], 0.0]
        )  # fmt: skip
        assert np.allclose(reading, expected)
        assert np.allclose(sensor_force_to_world(robot, q, reading), F)


def test_sensor_noise_is_seeded_bias_adds_and_range_clips():
    R = np.eye(3)
    a = ForceSensor(noise_std=0.01, rng=np.random.default_rng(1))
    b = ForceSensor(noise_std=0.01, rng=np.random.default_rng(1))
    ra = [a.measure(np.zeros(3), R) for _ in range(200)]
    rb = [b.measure(np.zeros(3), R) for _ in range(200)]
    assert np.array_equal(ra, rb)
    assert 0.007 < np.std(ra) < 0.013
    biased = ForceSensor(bias=[0.1, 0.0, -0.05])
    assert np.allclose(biased.measure(np.zeros(3), R), [0.1, 0.0, -0.05])
    s = ForceSensor()
    assert np.allclose(s.measure(np.array([25.0, -12.0, 3.0]), R), [20.0, -10.0, 3.0])
    assert s.clipped
    with pytest.raises(ParameterError, match="rng"):
        ForceSensor(noise_std=0.01)
    with pytest.raises(ParameterError, match="axial_range"):
        ForceSensor(axial_range=0.0)


def test_the_run_reports_how_often_the_sensor_clipped():
    ctrl = PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), G_p=4000, G_v=520)
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    narrow = ForceSensor(axial_range=0.5, radial_range=0.5)  # a push of a few N clips it
    env = HumanGrip(tip0, travel=0.01, t_start=0.0, t_move=0.1, t_hold=0.1, stiffness=2000.0)
    r = simulate(ctrl, Plant(finger_model()), env, 0.2, Q_INITIAL, sensor=narrow)
    clipped = int(np.count_nonzero(np.any(np.abs(r.force_sensor_local) >= 0.5 - 1e-12, axis=1)))
    assert r.meta["sensor_clipped_steps"] > 0
    assert r.meta["sensor_clipped_steps"] == clipped
    wide = simulate(ctrl, Plant(finger_model()), env, 0.2, Q_INITIAL, sensor=ForceSensor())
    assert wide.meta["sensor_clipped_steps"] == 0


def test_virtual_force_overwrites_the_reading_and_nothing_pushes_the_plant():
    ctrl = PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), G_p=4000, G_v=520)
    virtual = ConstantForce([0.2, 0.2], 0.0, 0.5)
    env = HumanFinger(np.array([0.0, -0.065, 0.0]), travel=0.001)  # far from the tip
    r = simulate(
        ctrl, Plant(finger_model()), env, 0.6, Q_INITIAL, sensor=ForceSensor(virtual=virtual)
    )
    assert np.allclose(r.force_world[:500], 0.2) and np.allclose(r.force_world[500:], 0.0)
    assert np.allclose(r.force_true_world, 0.0)
    assert r.meta["sensor"]["virtual"] is True


def test_human_finger_is_one_sided_smooth_and_returns():
    assert minimum_jerk(0.5) == (0.5, 1.875, 0.0) and minimum_jerk(-1.0) == (0.0, 0.0, 0.0)
    assert minimum_jerk(1.5) == (1.0, 0.0, 0.0)
    for tau in (0.1, 0.37, 0.8):  # the derivatives against central differences
        h = 1e-6
        (sm, dm, _), (s, ds, dds), (sp, dp, _) = (minimum_jerk(tau + k * h) for k in (-1, 0, 1))
        assert ds == pytest.approx((sp - sm) / (2 * h), rel=1e-8)
        assert dds == pytest.approx((dp - dm) / (2 * h), rel=1e-6)
    f = HumanFinger([0.0, 0.0], travel=0.03, t_start=0.1, t_push=1.0, t_hold=0.5, t_withdraw=0.5)
    assert np.allclose(f.surface(1.3)[0], [0.03, 0, 0]) and np.allclose(f.surface(2.5)[0], 0.0)
    tip = np.array([0.01, 0.0, 0.0])
    assert np.allclose(f.force_world(0.0, tip, np.zeros(3)), 0.0)  # not touching
    F = f.force_world(1.3, tip, np.zeros(3))
    assert np.allclose(F, [800.0 * 0.02, 0.0, 0.0])
    assert np.allclose(f.force_world(1.3, tip, np.array([100.0, 0, 0])), 0.0)  # never pulls
    with pytest.raises(ParameterError, match="t_push"):
        HumanFinger([0.0, 0.0], t_push=0.0)


def test_human_grip_is_two_sided_holds_still_and_lets_go():
    g = HumanGrip([0.0, 0.0], (2.0, 0.0), travel=0.02, t_start=0.1, t_move=0.5, t_hold=1.0,
                  stiffness=500.0, damping=2.0)  # fmt: skip
    assert np.allclose(g.grip(0.35)[1], [0.02 * 1.875 / 0.5, 0.0, 0.0])  # peak speed
    assert np.allclose(g.grip(1.0)[0], [0.02, 0.0, 0.0]) and np.allclose(g.grip(1.0)[1], 0.0)
    ahead, behind = np.array([0.03, 0.001, 0.0]), np.array([0.01, 0.0, 0.0])
    assert np.allclose(g.force_world(1.0, ahead, np.zeros(3)), [-5.0, -0.5, 0.0])  # it pulls
    assert np.allclose(g.force_world(1.0, behind, [0.1, 0.0, 0.0]), [5.0 - 0.2, 0.0, 0.0])
    assert g.t_hold_start == pytest.approx(0.6) and g.t_release == pytest.approx(1.6)
    assert np.allclose(g.force_world(1.6, ahead, np.zeros(3)), 0.0)  # let go
    with pytest.raises(ParameterError, match="t_move"):
        HumanGrip([0.0, 0.0], t_move=-1.0)
    with pytest.raises(ParameterError, match="direction"):
        HumanGrip([0.0, 0.0], direction=(0.0, 0.0))
    for bad in ("soft", -1.0, np.nan):
        with pytest.raises(ParameterError, match="damping"):
            HumanGrip([0.0, 0.0], damping=bad)
    with pytest.raises(ParameterError, match="t_start"):
        HumanFinger([0.0, 0.0], t_start="now")


def test_free_body_conserves_momentum_through_a_contact():
    body = FreeBody(0.05, [0.0, -0.01], [0.0, 0.3], [0.0, 1.0], stiffness=2000.0, damping=0.0)
    tip = np.zeros(3)
    h, t, touched = 1e-5, 0.0, False
    for _ in range(100_000):
        F = body.force_world(t, tip, np.zeros(3))
        touched = touched or bool(np.any(F))
        if touched and not np.any(F):
            break
        body.advance(t, h, F)
        t += h
    assert -0.31 < body.v[1] < -0.29  # elastic contact, no damping: it comes back at 0.3 m/s


def test_runner_logs_environment_sensor_and_round_trips(tmp_path):
    ctrl = JointSpacePlasticController(finger_model(), MaxwellModel(**PAPER))
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    env = HumanFinger(tip0 - [0.001, 0, 0], travel=0.01, t_start=0.0, t_push=0.2, t_hold=0.05,
                      t_withdraw=0.05)  # fmt: skip
    r = simulate(ctrl, Plant(finger_model()), env, 0.3, Q_INITIAL, sensor=ForceSensor())
    assert r.force_true_world.shape == (300, 3) and r.force_true_world[:, 0].max() > 0.05
    assert np.allclose(r.force_world, r.force_true_world[:, :2], atol=1e-12)
    assert r.env_state.shape == (300, 3) and r.q_ref.shape == (300, 2)
    assert np.all(r.sigma_min > 0.0)
    loaded = SimulationResult.load(r.save(tmp_path / "env.npz"))
    for name in ("force_true_world", "force_sensor_local", "env_state", "sigma_min", "q_ref"):
        assert np.array_equal(getattr(loaded, name), getattr(r, name))
    assert loaded.meta == r.meta


def test_joint_reference_solves_the_inverse_kinematics():
    robot = finger_model()
    ctrl = JointSpacePlasticController(robot, MaxwellModel(**PAPER))
    ctrl.reset(Q_INITIAL)
    jr = ctrl.joint_reference
    target = np.array([0.01, 0.02])
    for _ in range(5):
        jr.update(target, np.array([0.1, 0.0]))
    assert np.allclose(
        robot.tip_position_world(jr.q_ref)[:2], ctrl.r_0_world[:2] + target, atol=1e-9
    )
    assert np.allclose(jr.J_ref @ jr.dq_ref, [0.1, 0.0], atol=1e-9)
    with pytest.raises(ParameterError, match="G_p_joint"):
        JointSpacePlasticController(robot, MaxwellModel(**PAPER), G_p_joint=[1.0, -1.0])


def test_stiction_deadband_gains_put_each_joints_breakaway_error_at_the_tip_deadband():
    robot = finger_model()
    f_s, delta = np.array([0.09, 0.021]), 1e-3
    G_p, G_v = stiction_deadband_gains(robot, Q_INITIAL, f_s, tip_deadband=delta, dt=1e-3)
    M = pin.crba(robot.model, robot.model.createData(), Q_INITIAL)
    tip0 = robot.tip_position_world(Q_INITIAL)
    for i in range(2):
        e_i = f_s[i] / (M[i, i] * G_p[i])  # the joint error at which M_ii G_p,i e_i = F_s,i
        q = Q_INITIAL.copy()
        q[i] += e_i
        moved = np.linalg.norm(robot.tip_position_world(q) - tip0)
        assert abs(moved - delta) < 0.02 * delta, (i, moved)  # chord vs arc: < 2%
    assert np.all(G_v <= 1000.0) and np.all(G_v > 0.0)
    soft_p, soft_v = stiction_deadband_gains(robot, Q_INITIAL, f_s, tip_deadband=0.1)
    assert np.allclose(soft_p, G_p / 100.0)
    assert np.allclose(soft_v, 2.0 * (520.0 / (2.0 * np.sqrt(4000.0))) * np.sqrt(soft_p))
    with pytest.raises(ParameterError, match="static_friction"):
        stiction_deadband_gains(robot, Q_INITIAL, [0.09, -0.01])
    with pytest.raises(ParameterError, match="tip_deadband"):
        stiction_deadband_gains(robot, Q_INITIAL, f_s, tip_deadband=0.0)
    with pytest.raises(ParameterError, match="q"):
        stiction_deadband_gains(robot, [0.0, np.nan], f_s)


def test_reference_wall_pushes_only_inside_its_margin():
    wall = ReferenceWall([-np.inf, 1.0], [np.inf, np.inf], margin=0.05, stiffness=20.0, damping=0.0)
    assert np.allclose(wall.torque(np.array([0.0, 1.2]), np.zeros(2)), 0.0)
    assert np.allclose(wall.torque(np.array([0.0, 1.04]), np.zeros(2)), [0.0, 0.2])
    with pytest.raises(ParameterError, match="lower"):
        ReferenceWall([1.0, 1.0], [0.0, 2.0])


def test_the_walled_controller_is_the_plain_ipl_away_from_its_walls():
    from maxwell_control import PlasticDeformationController
    from maxwell_control.reference_limits import LimitedPlasticController

    far = ReferenceWall([-10.0, -10.0], [10.0, 10.0])  # never reached
    walled = LimitedPlasticController(finger_model(), MaxwellModel(**PAPER), far, G_p=4000, G_v=520)
    plain = PlasticDeformationController(finger_model(), MaxwellModel(**PAPER), G_p=4000, G_v=520)
    rng = np.random.default_rng(3)
    q = Q_INITIAL.copy()
    walled.reset(q)
    plain.reset(q)
    for _ in range(200):
        dq, F = rng.normal(0.0, 0.5, 2), rng.normal(0.0, 0.3, 2)
        q = q + 1e-3 * dq
        assert np.allclose(walled.step(q, dq, F), plain.step(q, dq, F), rtol=1e-12, atol=1e-12)
    assert np.allclose(walled.r_c_world, plain.r_c_world, rtol=0, atol=1e-15)


def test_workspace_wall_pushes_the_reference_back_inside_the_reach():
    ws = WorkspaceWall([0.0, 0.0], 0.125, margin=0.002, stiffness=2000.0, damping=0.0)
    assert np.allclose(ws.force(np.array([0.1, 0.0]), np.zeros(2)), 0.0)
    assert np.allclose(ws.force(np.array([0.0, 0.124]), np.zeros(2)), [0.0, -2.0])
    damped = WorkspaceWall([0.0, 0.0], 0.125, margin=0.002, stiffness=2000.0, damping=40.0)
    assert np.allclose(damped.force(np.array([0.0, 0.124]), np.array([0.0, -1.0])), 0.0)  # no pull
    with pytest.raises(ParameterError, match="margin"):
        WorkspaceWall([0.0, 0.0], 0.125, margin=0.2)
