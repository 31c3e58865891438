"""Guard defaults on arms: the tare fault, force and torque row groups, walls sized for arms."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import (
    MaxwellModel,
    ParameterError,
    PlasticDeformationController,
    load_robot,
    robot_spec,
)
from maxwell_control.joint_space import JointReferenceMixin
from maxwell_control.reference_limits import (
    DEFAULT_MARGIN,
    LimitedJointSpaceController,
    LimitedPlasticController,
    ReferenceWall,
    wall_for_arm,
    wall_loop_radius,
)
from maxwell_control.safety import GuardSettings, SafetyFault, SafetyGuard
from sim.physics.finger import Q_INITIAL, finger_model

DT = 1e-3
#: the newcomer's sensor: std 0.05 N on force rows, 0.002 N m on torque rows
NOISE_FORCE, NOISE_TORQUE = 0.05, 0.002


@pytest.fixture(scope="module")
def xarm7():
    robot = load_robot("xarm7")
    assert list(robot.task_rows) == [0, 1, 2, 3, 4, 5]  # a pose task
    return robot, np.array(robot_spec("xarm7").q0)


def pose_model(m: int = 6) -> MaxwellModel:
    return MaxwellModel(np.full(m, 2.0), np.full(m, 100.0), np.full(m, 20.0))


def arm_guard(robot, q0, **changes) -> SafetyGuard:
    ctrl = PlasticDeformationController(robot, pose_model(robot.task_dim), dt=DT)
    guard = SafetyGuard(ctrl, replace(GuardSettings(), **changes))
    guard.reset(q0)
    return guard


def noise(robot, n: int, seed: int = 0) -> np.ndarray:
    sigma = np.where(robot.task_rows < 3, NOISE_FORCE, NOISE_TORQUE)
    return np.random.default_rng(seed).normal(0.0, 1.0, (n, robot.task_dim)) * sigma


# -- 1. the tare does not go on for ever --------------------------------------------------
def test_a_noisy_sensor_latches_a_tare_fault_after_tare_fault_time_naming_the_spread(xarm7):
    robot, q0 = xarm7
    guard = arm_guard(robot, q0)
    samples = noise(robot, 1100)
    dq = np.zeros(robot.nv)
    assert GuardSettings().tare_fault_time == "auto" and guard.tare_fault_time == 1.0
    limit = int(round(5 * GuardSettings().tare_time / DT))  # "auto": 5 tare_time, 1000 periods
    for k in range(limit):  # 1 s of taring, from the first sample on
        tau = guard.step(q0, dq, samples[k], force_seq=k)
        assert guard.mode == "taring", k
    assert np.array_equal(tau, guard.safe_torque(q0, dq))  # (rate-limited up to it)
    assert guard.status.tare_restarts > 0
    guard.step(q0, dq, samples[limit], force_seq=limit)  # the first period past 1 s
    status = guard.status
    assert status.mode == "fault"
    assert status.fault.startswith("tare failed")
    # the spread of the last 0.2 s of samples, per row group, computed here
    window = samples[limit + 1 - 200 : limit + 1]
    spread = window.max(axis=0) - window.min(axis=0)
    force_spread = spread[:3].max()
    torque_spread = spread[3:].max()
    assert force_spread > 0.05 and torque_spread > 0.0025
    assert f"{force_spread:.3g} N on the force rows" in status.fault
    assert f"{torque_spread:.3g} N m on the torque rows" in status.fault
    assert "tare_max_spread = 0.05 N" in status.fault
    assert "tare_max_spread_torque = 0.0025 N m" in status.fault
    assert "peak-to-peak noise" in status.fault
    assert np.array_equal(guard.step(q0, dq, samples[0], force_seq=-1), guard.safe_torque())


def test_the_suggested_spread_limits_let_the_same_sensor_finish_its_tare(xarm7):
    robot, q0 = xarm7
    guard = arm_guard(robot, q0)
    samples = noise(robot, 1300, seed=1)
    dq = np.zeros(robot.nv)
    for k in range(1100):
        guard.step(q0, dq, samples[k], force_seq=k)
    assert guard.mode == "fault"
    # "e.g. X": 1.5 times the window's spread, per group
    suggested = [float(s.split(")")[0]) for s in guard.status.fault.split("e.g. ")[1:]]
    assert len(suggested) == 2
    fresh = arm_guard(robot, q0, tare_max_spread=suggested[0], tare_max_spread_torque=suggested[1])
    later = samples[1100:1300]  # the same sensor, 0.2 s later
    for k in range(200):
        fresh.step(q0, dq, later[k], force_seq=k)
    assert fresh.mode == "active"
    assert fresh.status.tare_restarts == 0
    assert np.allclose(fresh.status.bias_world, later.mean(axis=0), rtol=0, atol=1e-15)


def test_a_short_touch_restarts_the_tare_without_a_fault_and_the_check_can_be_off():
    ctrl = PlasticDeformationController(finger_model(), MaxwellModel(0.5, 100.0, 2.0), dt=DT)
    guard = SafetyGuard(ctrl, GuardSettings())
    for k in range(1200):  # touched from 0.1 s to 0.7 s, then 0.2 s of quiet samples
        touch = 0.5 * np.sin(0.02 * k) if 100 <= k < 700 else 0.0
        guard.step(Q_INITIAL, np.zeros(2), np.array([touch, 0.0]), force_seq=k)
        if guard.mode == "active":
            break
    assert guard.mode == "active" and guard.status.tare_restarts > 1
    assert 899 <= k <= 905  # 0.2 s after the touch ended
    never = SafetyGuard(ctrl, replace(GuardSettings(), tare_fault_time=None))
    for k in range(3000):
        never.step(Q_INITIAL, np.zeros(2), np.array([0.1 * (k % 2), 0.0]), force_seq=k)
    assert never.mode == "taring"
    touched = SafetyGuard(ctrl, replace(GuardSettings(), tare_fault_time=0.5))
    for k in range(502):
        touched.step(Q_INITIAL, np.zeros(2), np.array([0.1 * (k % 2), 0.0]), force_seq=k)
    assert touched.mode == "fault"
    assert "0.1 N on the force rows, more than tare_max_spread = 0.05 N" in touched.status.fault
    assert "torque rows" not in touched.status.fault  # the finger has none


def test_the_tare_fault_raises_and_clear_fault_tares_again(xarm7):
    robot, q0 = xarm7
    guard = arm_guard(robot, q0, raise_on_fault=True, tare_fault_time=0.3)
    samples = noise(robot, 400, seed=2)
    dq = np.zeros(robot.nv)
    with pytest.raises(SafetyFault, match="tare failed"):
        for k in range(400):
            guard.step(q0, dq, samples[k], force_seq=k)
    assert k == 300  # the 301st period: past 0.3 s
    first = guard.status.tare_restarts
    guard.clear_fault()
    with pytest.raises(SafetyFault, match="tare failed") as info:
        for k in range(400):
            guard.step(q0, dq, samples[k], force_seq=500 + k)
    discarded = guard.status.tare_restarts - first  # this tare's windows only
    assert 0 < discarded < first + 10
    assert f" {discarded} tare windows discarded" in str(info.value)
    guard.clear_fault()
    quiet = np.full(robot.task_dim, 0.01)
    for k in range(200):
        guard.step(q0, dq, quiet, force_seq=1000 + k)
    assert guard.mode == "active"
    assert np.allclose(guard.status.bias_world, quiet, rtol=0, atol=1e-15)


def test_a_sensor_that_stops_while_taring_latches_a_stale_fault():
    ctrl = PlasticDeformationController(finger_model(), MaxwellModel(0.5, 100.0, 2.0), dt=DT)
    guard = SafetyGuard(ctrl, replace(GuardSettings(), tare_fault_time=None))
    for k in range(50):
        guard.step(Q_INITIAL, np.zeros(2), np.zeros(2), force_seq=k)
    for _ in range(100):  # stale_fault_timeout = 100 periods
        guard.step(Q_INITIAL, np.zeros(2), None)
        assert guard.mode == "taring"
    guard.step(Q_INITIAL, np.zeros(2), None)
    assert guard.mode == "fault" and guard.status.fault.startswith("stale force sensor")


def test_the_tare_spread_limit_is_in_n_on_force_rows_and_n_m_on_torque_rows(xarm7):
    robot, q0 = xarm7
    dq = np.zeros(robot.nv)
    wobble = 0.004  # spread on one row: 0.004 N m on a torque row, 0.004 N on a force row
    results = {}
    for name, row in (("torque", 3), ("force", 0)):
        guard = arm_guard(robot, q0)
        for k in range(1100):
            f = np.zeros(6)
            f[row] = wobble * (k % 2)
            guard.step(q0, dq, f, force_seq=k)
            if guard.mode != "taring":
                break
        results[name] = (guard.mode, k)
    assert results["torque"] == ("fault", 1000)  # 0.004 > 0.0025 N m: past tare_fault_time
    assert results["force"] == ("active", 199)  # 0.004 < 0.05 N: the first window


# -- 2. force rows in N, torque rows in N m -----------------------------------------------
def active_arm_guard(robot, q0, **changes) -> SafetyGuard:
    guard = arm_guard(robot, q0, tare_time=None, bias_tracking_time=None, **changes)
    return guard


def impulse_after(guard, q0, f, n: int) -> np.ndarray:
    dq = np.zeros(guard.robot.nv)
    start = guard.controller.reference.impulse.copy()
    for k in range(n):
        guard.step(q0, dq, f, force_seq=k)
    return guard.controller.reference.impulse - start


def test_force_and_torque_rows_each_get_their_own_deadband_in_their_unit(xarm7):
    robot, q0 = xarm7
    guard = active_arm_guard(robot, q0, deadband=0.02, deadband_torque=0.004)
    dq = np.zeros(robot.nv)
    guard.step(q0, dq, np.zeros(6), force_seq=-1)  # activation
    f = np.array([0.3, -0.4, 0.0, 0.03, 0.0, -0.04])  # |force| = 0.5 N, |torque| = 0.05 N m
    got = impulse_after(guard, q0, f, 50)
    expect = np.r_[f[:3] * (1 - 0.02 / 0.5), f[3:] * (1 - 0.004 / 0.05)] * 50 * DT
    assert np.allclose(got, expect, rtol=1e-12, atol=0)
    # a torque inside its deadband is dropped, whatever the force
    g2 = active_arm_guard(robot, q0, deadband=0.02, deadband_torque=0.004)
    g2.step(q0, dq, np.zeros(6), force_seq=-1)
    f2 = np.array([0.3, -0.4, 0.0, 0.003, 0.0, 0.0])
    got2 = impulse_after(g2, q0, f2, 50)
    assert np.allclose(got2, np.r_[f2[:3] * (1 - 0.02 / 0.5), 0, 0, 0] * 50 * DT, rtol=1e-12)
    assert np.all(got2[3:] == 0.0)


def test_a_torque_only_drift_on_a_pose_task_latches_the_drift_fault_in_n_m(xarm7):
    robot, q0 = xarm7
    guard = arm_guard(robot, q0, tare_time=None, deadband_torque=0.004)
    dq = np.zeros(robot.nv)
    f = np.zeros(6)
    f[4] = 0.006  # between deadband_torque and 3 deadband_torque; force rows quiet
    for k in range(600):
        guard.step(q0, dq, f, force_seq=k)
        if guard.mode == "fault":
            break
    assert guard.mode == "fault"
    assert "[0.02, 0.06] N and [0.004, 0.012] N m" in guard.status.fault
    assert 490 <= k <= 510  # drift_fault_time = 0.5 s
    # a push beyond three deadbands on the force rows is not a drift
    push = arm_guard(robot, q0, tare_time=None, deadband_torque=0.004)
    f[:3] = [0.1, 0.0, 0.0]
    for k in range(600):
        push.step(q0, dq, f, force_seq=k)
    assert push.mode == "active"


# -- 3. the wall and the controllers' arguments -------------------------------------------
def test_limited_controllers_pass_every_argument_through(xarm7):
    robot, q0 = xarm7
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    wall = ReferenceWall(lo, hi)
    ctrl = LimitedPlasticController(
        robot,
        pose_model(),
        wall,
        nullspace_frequency=3.0,
        nullspace_damping_ratio=0.5,
        stability_margin=1e-3,
    )
    assert np.allclose(ctrl.nullspace_stiffness, 9.0)  # omega^2, 1/s^2
    assert np.allclose(ctrl.nullspace_damping, 3.0)  # 2 zeta omega, 1/s
    assert ctrl.stability_margin == 1e-3
    with pytest.raises(ParameterError) as info:
        LimitedPlasticController(robot, pose_model(), wall, nullspace_frequency=-1.0)
    assert info.value.name == "nullspace_frequency"
    joint = LimitedJointSpaceController(
        robot,
        pose_model(),
        wall,
        ik_iterations=4,
        nullspace_frequency=2.0,
        nullspace_damping_ratio=0.25,
        stability_margin=1e-2,
    )
    assert joint.joint_reference.iterations == 4
    assert np.allclose(joint.nullspace_stiffness, 4.0)  # omega^2, 1/s^2
    assert np.allclose(joint.nullspace_damping, 1.0)  # 2 zeta omega, 1/s
    assert joint.stability_margin == 1e-2


def push_overshoot(robot, wall, q0, F, seconds: float = 1.5) -> float:
    """Largest distance q_ref goes past a URDF limit (rad; < 0: inside) under a push F,
    the robot following its reference exactly (q = q_ref, dq = dq_ref)."""
    ctrl = LimitedPlasticController(robot, pose_model(), wall)
    ctrl.reset(q0)
    q, dq = q0.copy(), np.zeros(robot.nv)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    worst = -np.inf
    for _ in range(int(seconds / DT)):
        ctrl.step(q, dq, F)
        jr = ctrl.joint_reference
        q, dq = jr.q_ref.copy(), jr.dq_ref.copy()
        worst = max(worst, float(np.max(np.maximum(q - hi, lo - q))))
    return worst


@pytest.mark.parametrize("axis", range(6))
def test_a_wall_sized_for_the_arm_keeps_a_20_n_push_inside_the_joint_limits(axis):
    robot = load_robot("z1")
    q0 = np.array(robot_spec("z1").q0)
    F = np.zeros(6)
    F[axis % 3] = 20.0 if axis < 3 else -20.0  # N, along +-x, +-y, +-z
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    default = push_overshoot(robot, ReferenceWall(lo, hi), q0, F)
    assert default > 0.1  # the finger's wall: a tenth of a radian and more past the limit
    sized = wall_for_arm(robot, pose_model(), q0)
    assert sized.stiffness == pytest.approx(robot.effort_limit.max() / DEFAULT_MARGIN)
    assert push_overshoot(robot, sized, q0, F) <= 0.0


def test_wall_for_arm_checks_its_arguments(xarm7):
    robot, q0 = xarm7
    with pytest.raises(ParameterError, match="margin"):
        wall_for_arm(robot, pose_model(), q0, margin=0.0)
    with pytest.raises(ParameterError, match="deformation"):
        wall_for_arm(robot, pose_model(3), q0)
    with pytest.raises(ParameterError, match="damping_ratio"):
        wall_for_arm(robot, pose_model(), q0, damping_ratio=-1.0)


@pytest.mark.parametrize("every", [1, 5, 6, 8, 10])
def test_a_sensor_slower_than_the_loop_tares_without_a_false_fault(every):
    """The window and the fault time are both counted in samples: a quiet sensor with a
    sample every ``every`` periods (inside stale_timeout = 10 ms) tares after 200 samples,
    about ``200 every`` periods, and never latches "tare failed"."""
    ctrl = PlasticDeformationController(finger_model(), pose_model(2), dt=DT)
    guard = SafetyGuard(ctrl, GuardSettings())
    guard.reset(Q_INITIAL)
    dq, zero = np.zeros(2), np.zeros(2)
    seq = 0
    for k in range(200 * every + every):
        if k % every == 0:
            seq += 1
        guard.step(Q_INITIAL, dq, zero, force_seq=seq)
        if guard.mode != "taring":
            break
    assert guard.mode == "active", guard.status.fault
    assert 199 * every <= k <= 200 * every


def test_auto_tare_fault_time_follows_a_long_tare():
    """``"auto"`` is 5 tare_time, so a tare longer than 1 s keeps a valid fault time."""
    s = GuardSettings(tare_time=1.5)
    assert s.tare_fault_time == "auto"
    ctrl = PlasticDeformationController(finger_model(), pose_model(2), dt=DT)
    assert SafetyGuard(ctrl, s).tare_fault_time == pytest.approx(7.5)
    assert SafetyGuard(ctrl, GuardSettings(tare_time=None)).tare_fault_time is None
    with pytest.raises(ParameterError) as info:
        GuardSettings(tare_time=1.5, tare_fault_time=1.0)
    assert info.value.name == "tare_fault_time"


def test_a_wall_for_an_arm_with_continuous_joints_names_them():
    robot = load_robot("kinova")
    assert robot.nq != robot.nv  # continuous joints
    q0 = np.array(robot_spec("kinova").q0)
    with pytest.raises(ParameterError, match="continuous joints") as info:
        wall_for_arm(robot, pose_model(robot.task_dim), q0)
    assert info.value.name == "robot"


def test_the_guards_tare_fault_time_is_read_only():
    """Set in GuardSettings; writing the guard's resolved value would change nothing."""
    ctrl = PlasticDeformationController(finger_model(), pose_model(2), dt=DT)
    guard = SafetyGuard(ctrl, GuardSettings())
    with pytest.raises(AttributeError):
        guard.tare_fault_time = 5.0


class _UncheckedWall(LimitedPlasticController):
    """The controller with its reset's wall check skipped (the reset of the classes
    below the wall's), to run a wall that the check refuses. Test only."""

    def reset(self, q) -> None:
        JointReferenceMixin.reset(self, q)


def _settle(robot, wall, model, q0, F, push_steps=2000, steps=3000) -> float:
    """Largest |dq_ref| (rad/s) over the last 0.5 s of a push F held for push_steps
    periods, the robot following its reference exactly (as push_overshoot). The wall's
    check at reset is skipped (:class:`_UncheckedWall`), so that it does not refuse it."""
    ctrl = _UncheckedWall(robot, model, wall)
    ctrl.reset(q0)
    q, dq = q0.copy(), np.zeros(robot.nv)
    late = 0.0
    for k in range(steps):
        ctrl.step(q, dq, F if k < push_steps else np.zeros(robot.task_dim))
        q, dq = ctrl.joint_reference.q_ref.copy(), ctrl.joint_reference.dq_ref.copy()
        if k >= steps - 500:
            late = max(late, float(np.abs(dq).max()))
    return late


def test_the_walls_sampled_radius_predicts_the_closed_loop():
    """The linearised radius (wall_loop_radius) against the controller itself: on the z1
    pushed 20 N along z into a joint wall for 2 s, the motor-sized wall (radius < 1)
    settles after the release; the same wall 300 times stiffer (radius > 1) makes the
    reference oscillate, growing (|dq_ref| above 100 rad/s)."""
    robot = load_robot("z1")
    q0 = np.array(robot_spec("z1").q0)
    model = pose_model()
    F = np.array([0.0, 0.0, 20.0, 0.0, 0.0, 0.0])
    sized = wall_for_arm(robot, model, q0)
    stiff = ReferenceWall(
        sized.lower, sized.upper, sized.margin, 300.0 * sized.stiffness,
        np.sqrt(300.0) * sized.damping,
    )  # fmt: skip
    assert wall_loop_radius(robot, model, sized, q0) < 1.0
    assert _settle(robot, sized, model, q0, F) < 1.0
    assert wall_loop_radius(robot, model, stiff, q0) > 1.5
    assert _settle(robot, stiff, model, q0, F) > 100.0
    with pytest.raises(ParameterError, match="unstable") as info:  # what reset says of it
        LimitedPlasticController(robot, model, stiff).reset(q0)
    assert info.value.name == "wall"


def test_a_wall_the_sampled_reference_cannot_hold_is_refused_naming_a_margin_that_can():
    """A light reference model (M_d = 0.01 kg, C_d = 2 N s/m) and a 0.01 rad margin on the
    z1: the motor-sized wall is unstable at 1 kHz, so wall_for_arm raises, named
    ``margin``, and the margin it names gives a stable wall (and a slightly smaller one
    does not)."""
    import re

    robot = load_robot("z1")
    q0 = np.array(robot_spec("z1").q0)
    light = MaxwellModel([0.01] * 6, [100.0] * 6, [2.0] * 6)
    with pytest.raises(ParameterError, match="unstable") as info:
        wall_for_arm(robot, light, q0, margin=0.01)
    assert info.value.name == "margin"
    suggested = float(re.search(r"margin >= ([0-9.e+-]+) rad", str(info.value)).group(1))
    assert suggested > 0.01
    ok = wall_for_arm(robot, light, q0, margin=1.001 * suggested)
    assert wall_loop_radius(robot, light, ok, q0) < 1.0
    with pytest.raises(ParameterError):
        wall_for_arm(robot, light, q0, margin=0.99 * suggested)
    controller = LimitedPlasticController(robot, light, ok, dt=2e-3, G_p=1e3, G_v=100.0)
    with pytest.raises(ParameterError, match="unstable") as info:  # sized for 1 ms, run at 2
        controller.reset(q0)
    assert info.value.name == "wall"
    with pytest.raises(ParameterError, match="reset"):
        controller.step(q0, np.zeros(robot.nv), np.zeros(6))  # left not reset
    LimitedPlasticController(robot, light, ok, G_p=1e3, G_v=100.0).reset(q0)  # at 1 ms: fine
    with pytest.raises(ParameterError) as info:  # a shorter period holds the stiffer wall
        wall_for_arm(robot, light, q0, margin=0.01, dt=0.0)
    assert info.value.name == "dt"
    assert (
        wall_loop_radius(robot, light, wall_for_arm(robot, light, q0, 0.01, dt=1e-4), q0, 1e-4)
        < 1.0
    )


def test_the_motor_sized_wall_is_stable_on_every_robot_with_position_limits():
    """The default wall_for_arm (3 degree margin) with the pose model at each robot's
    start pose, over every robot the package ships that has finite effort and position
    limits: it returns (the sampled reference holds it), radius below 1."""
    from maxwell_control.robots import list_robots

    shipped = [r["name"] for r in list_robots() if r["origin"] != "registered"]
    checked = 0
    for name in shipped:  # not the ones other tests register
        robot = load_robot(name)
        if robot.nv >= 6:
            robot = load_robot(name, task_rows="pose")
        model = robot.model
        continuous = any(j.nq != j.nv for j in model.joints[1:])
        if continuous or not np.all(np.isfinite(robot.effort_limit) & (robot.effort_limit > 0)):
            continue
        q0 = np.array(robot_spec(name).q0)
        wall = wall_for_arm(robot, pose_model(robot.task_dim), q0)
        assert wall_loop_radius(robot, pose_model(robot.task_dim), wall, q0) < 1.0, name
        # not a softened wall: the one sized for the motors (k = max tau_max / margin)
        assert wall.stiffness == pytest.approx(robot.effort_limit.max() / DEFAULT_MARGIN)
        checked += 1
    assert checked >= 15


def test_a_guarded_arm_is_held_from_reset_and_a_step_push_ends_where_the_model_says():
    """Every shipped arm with a pose task (nv >= 6), the guard's defaults, the true model
    = the controller's (rk4 plant): from reset until the push the tip stays within 0.01 mm
    (the rate limit starts from the gravity hold, not from zero: the Panda sagged 41 mm);
    a 2 N step along z for 0.5 s ends at C_d^-1 (|F| - deadband) T = 19.8 mm along z,
    within 0.5 mm, and the arm comes to rest (the rate limit and the windup leash locked
    into a loop on the Panda and the UR5 that never settled)."""
    from maxwell_control.robots import list_robots
    from sim.physics.plant import Plant

    model = MaxwellModel(
        M_d=[2.0] * 3 + [0.05] * 3, K_d=[2000.0] * 3 + [250.0] * 3, C_d=[50.0] * 3 + [2.5] * 3
    )
    checked = []
    for row in list_robots():
        name = row["name"]
        if row["origin"] == "registered" or row["dof"] < 6:
            continue
        robot = load_robot(name, task_rows="pose")
        if not np.all(np.isfinite(robot.effort_limit)):
            continue
        q0 = np.array(robot_spec(name).q0)
        ctrl = PlasticDeformationController(robot, model, ipl=True)
        guard = SafetyGuard(ctrl, GuardSettings())
        plant = Plant(load_robot(name, task_rows="pose"), dt_sub=1e-3, integrator="rk4")
        plant.reset(q0)
        guard.reset(q0)
        p0 = plant.tip_position_world()
        for k in range(1300):
            F = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]) if 300 <= k < 800 else np.zeros(6)
            tau = guard.step(plant.q, plant.dq, F, force_seq=k)
            plant.step(tau, F, DT)
            if k == 299:
                assert np.abs(plant.tip_position_world() - p0).max() < 1e-5, name
        moved = plant.tip_position_world() - p0
        expected = (2.0 - GuardSettings().deadband) * 0.5 / 50.0
        assert np.abs(moved - [0.0, 0.0, expected]).max() < 0.5e-3, (name, moved)
        assert np.abs(plant.dq).max() < 1e-3, (name, plant.dq)
        checked.append(name)
    assert {"panda", "ur5", "xarm7"} <= set(checked) and len(checked) >= 12


def test_a_bias_tracker_faster_than_the_period_is_refused():
    """``bias_tracking_time`` = 0.1 ms at dt = 1 ms is a tracker gain of 10 per period:
    with 5 mN of noise the bias jumped to 0.1 N and the robot yielded to a force nobody
    applied. Refused, named; one period longer than dt is accepted."""
    ctrl = PlasticDeformationController(finger_model(), pose_model(2), dt=DT)
    for bad in (1e-4, DT):
        with pytest.raises(ParameterError) as info:
            SafetyGuard(ctrl, GuardSettings(bias_tracking_time=bad))
        assert info.value.name == "bias_tracking_time"
    SafetyGuard(ctrl, GuardSettings(bias_tracking_time=2 * DT))


def test_reset_takes_the_torque_applied_now():
    """``tau_applied`` is where the rate limit starts: from zero (a robot on its brakes)
    the first periods rise by max_torque_rate dt each; a bad one is refused by name and
    changes nothing."""
    robot = load_robot("panda", task_rows="pose")
    q0 = np.array(robot_spec("panda").q0)
    ctrl = PlasticDeformationController(robot, MaxwellModel([2.0] * 6, [2000.0] * 6, [50.0] * 6))
    guard = SafetyGuard(ctrl, GuardSettings())
    guard.reset(q0)
    held = guard.step(q0, np.zeros(7), np.zeros(6), force_seq=0)
    assert np.allclose(held, guard.safe_torque(q0, np.zeros(7)), rtol=0, atol=1e-12)
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    assert np.abs(gravity).max() > 10.0  # the premise: the limit ramps 1 N m per period
    assert np.allclose(held, gravity, rtol=0, atol=1e-9)  # the hold, by Pinocchio itself
    guard.reset(q0, tau_applied=np.zeros(7))
    first = guard.step(q0, np.zeros(7), np.zeros(6), force_seq=1)
    assert np.abs(first).max() == pytest.approx(GuardSettings().max_torque_rate * DT)
    with pytest.raises(ParameterError) as info:
        guard.reset(q0, tau_applied=np.zeros(3))
    assert info.value.name == "tau_applied"
