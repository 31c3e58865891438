"""Stability map against a stiff wall: nothing the validation accepts diverges."""

import numpy as np
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.model_checks import check_contact_stability, check_velocity_loop
from maxwell_control.safety import GuardSettings, SafetyGuard
from sim.studies.stability import wall_run

K_WALL = 1e4  # N/m, the guard's default contact_stiffness


@pytest.mark.parametrize(
    ("M_d", "K_d"),
    [(0.5, 100.0), (2.0, 1000.0), (0.01, 1000.0), (0.1, 100.0), (10.0, 1.0), (0.5, 2000.0)],
)
def test_accepted_models_do_not_diverge_against_the_wall(M_d, K_d):
    r = wall_run(M_d, K_d, 2.0, K_WALL, duration=2.0)
    if K_d == 2000.0:  # dt (K/C + G_v) = 2: the velocity-loop limit, rejected
        assert r.outcome == "rejected"
        return
    assert r.accepted and r.outcome in ("settled", "moving"), r
    assert r.max_penetration < 2e-3  # the wall holds the tip


@pytest.mark.parametrize(("M_d", "K_d"), [(0.001, 100.0), (0.01, 1.0)])
def test_lightly_damped_models_diverge_and_the_guard_rejects_them(M_d, K_d):
    r = wall_run(M_d, K_d, 2.0, K_WALL, duration=2.0)
    assert r.outcome == "diverged" and not r.accepted
    ctrl = PlasticDeformationController(
        _finger(), MaxwellModel(M_d, K_d, 2.0), dt=1e-3, G_p=1e4, G_v=1e3
    )
    with pytest.raises(ParameterError, match="too lightly damped"):
        SafetyGuard(ctrl, GuardSettings(contact_stiffness=K_WALL))


def _finger():
    from sim.physics.finger import finger_model

    return finger_model()


def test_fast_models_are_rejected_by_the_controller():
    finger = _finger()
    for K_d in (5000.0, 1e4, 1e5):
        with pytest.raises(ParameterError) as info:
            PlasticDeformationController(finger, MaxwellModel(0.5, K_d, 2.0), G_v=1e3)
        assert info.value.name == "deformation"
    # nominal control has no IPL velocity loop: K_d / C_d = 1500 1/s alone is accepted
    PlasticDeformationController(finger, MaxwellModel(0.5, 3000.0, 2.0), ipl=False)
    with pytest.raises(ParameterError, match="velocity feedback"):
        PlasticDeformationController(finger, MaxwellModel(0.5, 3000.0, 2.0), G_v=1e3)


def test_contact_rule_numbers():
    # Maxwell: B_eff = K_d C_d^-1 M_d; needs >= k dt / 2 = 5 N s/m at 1e4 N/m, 1 kHz
    check_contact_stability(MaxwellModel(0.5, 100.0, 2.0), 1e-3, 1e4)  # 25 N s/m
    check_contact_stability(MaxwellModel(0.1, 100.0, 2.0), 1e-3, 1e4)  # 5 N s/m: edge
    with pytest.raises(ParameterError, match="4.95"):
        check_contact_stability(MaxwellModel(0.099, 100.0, 2.0), 1e-3, 1e4)
    with pytest.raises(ParameterError, match="velocity feedback"):
        check_velocity_loop(MaxwellModel(0.5, 2000.0, 2.0), np.diag([1e3, 1e3]), 1e-3)
    check_velocity_loop(MaxwellModel(0.5, 1998.0, 2.0), np.diag([1e3, 1e3]), 1e-3)


def test_controller_setters_check_the_loops_before_changing_anything():
    ctrl = PlasticDeformationController(_finger(), MaxwellModel(0.5, 100.0, 2.0), G_v=1e3)
    with pytest.raises(ParameterError, match="velocity feedback"):
        ctrl.G_v = 2000.0  # dt (K/C + G_v) = 2.05
    assert np.allclose(np.diag(ctrl.G_v), 1e3)
    with pytest.raises(ParameterError, match="diverges"):
        ctrl.deformation = MaxwellModel(0.5, 1e5, 2.0)
    assert np.allclose(np.diag(ctrl.deformation.K_d), 100.0)
    ctrl.ipl = False
    ctrl.deformation = MaxwellModel(0.5, 3000.0, 2.0)  # fine without the IPL loop
    with pytest.raises(ParameterError, match="velocity feedback"):
        ctrl.ipl = True
    assert ctrl.ipl is False


def test_guard_set_parameters_rejects_without_changing_anything():
    ctrl = PlasticDeformationController(_finger(), MaxwellModel(0.5, 100.0, 2.0), G_v=1e3)
    guard = SafetyGuard(ctrl)
    for bad in (
        {"deformation": MaxwellModel(0.01, 100.0, 2.0)},  # contact rule
        {"deformation": MaxwellModel(0.5, 3000.0, 2.0)},  # velocity loop
        {"G_v": 1500.0, "deformation": MaxwellModel(0.5, 1100.0, 2.0)},
    ):
        with pytest.raises(ParameterError):
            guard.set_parameters(**bad)
        assert np.allclose(np.diag(ctrl.deformation.K_d), 100.0)
        assert np.allclose(np.diag(ctrl.G_v), 1e3)
    # raising K_d while lowering G_v: passes in one order of the setters only
    guard.set_parameters(MaxwellModel(0.5, 2400.0, 2.0), G_v=500.0)
    assert np.allclose(np.diag(ctrl.G_v), 500.0)


def test_guard_set_parameters_on_a_limited_controller_refused_by_its_wall_changes_nothing():
    """A limited controller checks a new model against its wall at the reset pose; when it
    refuses one the guard's own checks pass (M_d 0.03 kg, C_d 0.5 N s/m with G_v 500:
    the wall's radius 1.9), ``set_parameters`` raises and leaves the model and both gains
    as they were (the new G_v stayed, with no blend to it)."""
    from maxwell_control.reference_limits import LimitedPlasticController, wall_for_arm
    from sim.physics.finger import Q_INITIAL

    robot = _finger()
    model = MaxwellModel(0.5, 100.0, 2.0)
    wall = wall_for_arm(robot, model, Q_INITIAL)
    ctrl = LimitedPlasticController(robot, model, wall, G_p=1e4, G_v=1e3)
    guard = SafetyGuard(ctrl, GuardSettings(tare_time=0.002))
    guard.reset(Q_INITIAL)
    for _ in range(5):
        guard.step(Q_INITIAL, np.zeros(2), np.zeros(2))
    assert guard.mode == "active"
    with pytest.raises(ParameterError, match="wall"):
        guard.set_parameters(MaxwellModel(0.03, 100.0, 0.5), G_v=500.0)
    assert ctrl.deformation is model
    assert np.allclose(np.diag(ctrl.G_v), 1e3) and np.allclose(np.diag(ctrl.G_p), 1e4)
    guard.set_parameters(MaxwellModel(0.6, 120.0, 3.0))  # one the wall holds: taken
    assert np.allclose(np.diag(ctrl.deformation.K_d), 120.0)


def test_a_model_the_wall_refuses_set_before_activation_latches_a_fault_not_an_error():
    """Before activation a limited controller is not reset, so its wall check of a new
    model waits for the activation's reset. A refusal there latches a fault (the hold
    torque, finite, the reason named) instead of an error raised at every step."""
    from maxwell_control.reference_limits import LimitedPlasticController, wall_for_arm
    from sim.physics.finger import Q_INITIAL

    robot = _finger()
    model = MaxwellModel(0.5, 100.0, 2.0)
    ctrl = LimitedPlasticController(robot, model, wall_for_arm(robot, model, Q_INITIAL))
    guard = SafetyGuard(ctrl, GuardSettings(tare_time=0.002))
    guard.reset(Q_INITIAL)
    guard.set_parameters(MaxwellModel(0.03, 100.0, 0.5), G_v=500.0)  # taken: not reset yet
    taus = [guard.step(Q_INITIAL, np.zeros(2), np.zeros(2)) for _ in range(20)]
    fault = guard.status.fault
    assert guard.mode == "fault" and "activation refused" in fault and "wall" in fault
    assert all(np.all(np.isfinite(t)) for t in taus)


def test_a_refused_change_names_the_new_model_s_own_problem():
    """When neither order of the setters passes, the error is the new model's (here the
    wall's), not the in-between state's (the old model with the new G_v)."""
    from maxwell_control.reference_limits import LimitedPlasticController, wall_for_arm
    from sim.physics.finger import Q_INITIAL

    robot = _finger()
    model = MaxwellModel(0.5, 1000.0, 1.0)
    ctrl = LimitedPlasticController(robot, model, wall_for_arm(robot, model, Q_INITIAL), G_v=300.0)
    guard = SafetyGuard(ctrl, GuardSettings(tare_time=0.002))
    guard.reset(Q_INITIAL)
    for _ in range(5):
        guard.step(Q_INITIAL, np.zeros(2), np.zeros(2))
    assert guard.mode == "active"
    with pytest.raises(ParameterError, match="wall") as err:
        guard.set_parameters(MaxwellModel(0.012, 500.0, 1.0), G_v=1000.0)
    assert "velocity feedback" not in str(err.value)
    assert ctrl.deformation is model and np.allclose(np.diag(ctrl.G_v), 300.0)
