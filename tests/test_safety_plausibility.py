"""The guard's plausibility checks: force spikes and sensor drift are faults, not motion."""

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
from maxwell_control.robots import robot_names
from maxwell_control.safety import GuardSettings, SafetyGuard, default_force_range
from sim.loop.runner import run_guarded
from sim.physics.finger import Q_INITIAL
from sim.physics.plant import Plant
from sim.studies.safety_scenarios import bias_creep, build, creep_mm
from sim.world.forces import ConstantForce
from sim.world.sensor_faults import FaultySensor


def _no_force(t):
    return np.zeros(3)


def _spike(dim, peak, k=300):
    """A sensor that reads ``peak`` N in every element at step k only (a glitch)."""
    return FaultySensor(dim, corrupt={k: peak})


@pytest.mark.parametrize("peak", [1e3, 1e4, 1e6, 15.0, 9.0])
def test_a_one_sample_force_spike_moves_the_finger_less_than_0_1_mm(peak):
    settings = replace(GuardSettings(), tare_time=None)
    clean_guard, clean_plant = build(settings)
    clean = run_guarded(clean_guard, clean_plant, _no_force, 0.8, Q_INITIAL)
    guard, plant = build(settings)
    run = run_guarded(guard, plant, _no_force, 0.8, Q_INITIAL, _spike(2, peak))
    moved = np.abs(run.tip_world - clean.tip_world).max()
    assert moved < 1e-4
    assert guard.status.implausible_forces == 1 and guard.mode == "active"
    # without the checks the same spike moves the finger: 0.29 mm for 9-1e3 N (the torque
    # saturates and the anti-windup leash keeps most of the impulse off the reference),
    # 14 mm for 1e6 N; at least twice the bound above
    guard, plant = build(replace(settings, force_range=None, max_force_step=None))
    run = run_guarded(guard, plant, _no_force, 0.8, Q_INITIAL, _spike(2, peak))
    assert np.abs(run.tip_world - clean.tip_world).max() > 2e-4


def test_a_real_force_step_is_accepted_after_one_sample():
    """An 8 N push (its onset and release jump by more than a quarter of the range) that
    lasts is real force: the onset and the release each arrive one sample late."""
    guard, plant = build(replace(GuardSettings(), tare_time=None))
    run_guarded(guard, plant, ConstantForce([8.0, 8.0], 0.1, 0.115), 0.3, Q_INITIAL)
    assert guard.status.implausible_forces == 2
    assert guard.mode == "active"
    impulse = guard.controller.reference.impulse
    assert np.all(impulse > 0.0)  # the push acted (less one sample and the deadband)
    # all of it: 8 N for 15 ms, within one sample (8 N x 1 ms) and the deadband's share
    assert np.allclose(impulse, 8.0 * 0.015, rtol=0, atol=8.0 * 1e-3 + 0.02 * 0.015)


def test_a_spike_on_the_ur5_is_rejected():
    robot = load_robot("ur5")
    model = MaxwellModel([2.0] * 3, [2000.0] * 3, [50.0] * 3)
    q0 = np.array(robot_spec("ur5").q0)
    runs = {}
    on = replace(GuardSettings(), tare_time=None)
    off = replace(on, force_range=None, max_force_step=None)
    for name, settings, peak in (("clean", on, 0.0), ("on", on, 1e3), ("off", off, 1e3)):
        guard = SafetyGuard(PlasticDeformationController(robot, model), settings)
        plant = Plant(load_robot("ur5"))
        sensor = _spike(3, peak) if peak else None
        runs[name] = (run_guarded(guard, plant, _no_force, 0.6, q0, sensor), guard)
    clean = runs["clean"][0].tip_world
    run, guard = runs["on"]
    assert guard.status.implausible_forces == 1
    assert np.abs(run.tip_world - clean).max() < 1e-4
    assert np.abs(runs["off"][0].tip_world - clean).max() > 5e-3


def test_a_drift_past_the_trackers_rate_is_a_fault_not_creep():
    """0.02 N/s on both axes (the tracker follows 0.01 N/s): a drift fault within 3 s,
    and the tip crept less than 2 mm; without the check it creeps over 50 mm."""
    run = bias_creep(GuardSettings(), duration=10.0, bias=0.0, drift=0.02)
    assert creep_mm(run) < 2.0
    off = bias_creep(
        replace(GuardSettings(), drift_fault_time=None), duration=10.0, bias=0.0, drift=0.02
    )
    assert creep_mm(off) > 50.0


def test_the_drift_fault_latches_with_its_reason():
    guard, plant = build(GuardSettings())
    sensor = FaultySensor(2, drift=0.02)
    run_guarded(guard, plant, lambda t: np.zeros(3), 3.0, Q_INITIAL, sensor)
    assert guard.mode == "fault" and guard.status.fault.startswith("sensor drift")


def test_a_slow_drift_the_tracker_follows_raises_no_fault():
    run = bias_creep(GuardSettings(), duration=30.0, bias=0.01, drift=0.005)
    assert creep_mm(run) < 1.0


@pytest.mark.parametrize("name", robot_names())
def test_the_default_force_range_is_twice_what_the_effort_limits_hold(name):
    """Per row group (force rows x, y, z in N; torque rows rx, ry, rz in N m, on the
    robot's pose task): at F = F_max along the group's axis that holds most, one joint is
    exactly at its limit (found by bisection); a robot with no finite effort limit has no
    default (a ParameterError)."""
    robot = load_robot(name)
    if robot.nv >= 6:
        robot = load_robot(name, task_rows="pose")
    q = np.array(robot_spec(name).q0)
    if not np.isfinite(robot.effort_limit).any():
        with pytest.raises(ParameterError) as e:
            default_force_range(robot, q)
        assert e.value.name == "force_range"
        return
    J6 = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    groups = [("force", [int(r) for r in robot.task_rows if r < 3])]
    if robot.nv >= 6:
        groups.append(("torque", [3, 4, 5]))
    for group, rows in groups:
        rng = default_force_range(robot, q, group)
        caps = []
        for i in rows:  # bisection on the force (torque) along axis i
            lo, hi = 0.0, 1e6
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                ok = np.all(np.abs(J6[i] * mid) <= robot.effort_limit)
                lo, hi = (mid, hi) if ok else (lo, mid)
            caps.append(lo)
        assert rng == pytest.approx(2.0 * max(caps), rel=1e-9), group
    if robot.nv < 6:  # a task without torque rows has no torque range
        with pytest.raises(ParameterError) as e:
            default_force_range(robot, q, "torque")
        assert e.value.name == "group"
    with pytest.raises(ParameterError) as e:
        default_force_range(robot, q, "wrench")
    assert e.value.name == "group"


def test_torque_rows_have_their_own_range_and_step():
    """On a 6-D task a torque reading is checked against the torque rows' range (N m),
    X
    about any axis at its start pose, is out of range although it is below the 273 N
    force range; a torque jump beyond ``max_force_step_torque`` is held back one sample."""
    from maxwell_control import MaxwellModel, PlasticDeformationController

    robot = load_robot("panda", task_rows="pose")
    q0 = np.array(robot_spec("panda").q0)
    c = PlasticDeformationController(robot, MaxwellModel([0.5] * 6, [100.0] * 6, [2.0] * 6))
    guard = SafetyGuard(c, replace(GuardSettings(), tare_time=None))
    guard.reset(q0)
    status = guard.status
    f_rng, t_rng = status.force_range, status.force_range_torque
    assert f_rng == pytest.approx(default_force_range(robot, q0, "force"), rel=1e-12)
    assert t_rng == pytest.approx(default_force_range(robot, q0, "torque"), rel=1e-12)
    assert t_rng < 100.0 < f_rng  # the example's premise
    dq = np.zeros(7)
    guard.step(q0, dq, np.zeros(6), force_seq=0)
    guard.step(q0, dq, [0.0, 0.0, 0.0, 100.0, 0.0, 0.0], force_seq=1)
    assert guard.status.implausible_forces == 1 and guard.status.bad_samples == 1
    guard.step(q0, dq, [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], force_seq=2)  # N: a jump, held
    assert guard.status.implausible_forces == 2 and guard.status.bad_samples == 0
    tight = replace(GuardSettings(), tare_time=None, max_force_step_torque=0.5)
    g2 = SafetyGuard(c, tight)
    g2.reset(q0)
    g2.step(q0, dq, np.zeros(6), force_seq=0)
    g2.step(q0, dq, [0.0, 0.0, 0.0, 0.0, 0.4, 0.0], force_seq=1)  # within the step
    g2.step(q0, dq, [0.0, 0.0, 0.0, 0.0, 1.4, 0.0], force_seq=2)  # 1 N m: a jump
    assert g2.status.implausible_forces == 1
    g2.step(q0, dq, [0.0, 0.0, 0.0, 0.0, 1.4, 0.0], force_seq=3)  # it stays: believed
    assert g2.status.implausible_forces == 1


class _Alternating(FaultySensor):
    """Reads ``base`` N, then from step ``k0`` on +-``swing`` N on both axes, alternating."""

    def __init__(self, base, swing, k0):
        super().__init__(2)
        self.base, self.swing, self.k0 = base, swing, k0

    def read(self, k, t, force_task):
        if k < self.k0:
            return np.full(2, self.base), k
        return np.full(2, self.swing if k % 2 else -self.swing), k


def test_a_sensor_that_keeps_jumping_latches_an_implausible_force_fault():
    guard, plant = build(replace(GuardSettings(), tare_time=None))
    run_guarded(guard, plant, _no_force, 0.5, Q_INITIAL, _Alternating(3.0, 15.0, 50))
    status = guard.status
    assert guard.mode == "fault" and status.fault.startswith("implausible force")
    assert f"{guard.settings.max_bad_samples} consecutive force readings" in status.fault


def test_numeric_settings_are_stored_as_numbers():
    s = GuardSettings(force_range=5, max_force_step=2, drift_fault_time=np.float32(0.25))
    assert (s.force_range, s.max_force_step, s.drift_fault_time) == (5.0, 2.0, 0.25)
    assert all(type(v) is float for v in (s.force_range, s.max_force_step, s.drift_fault_time))
    with pytest.raises(ParameterError, match="not text") as info:  # numpy would parse it
        GuardSettings(force_range="5")
    assert info.value.name == "force_range"


def test_a_gentle_push_in_the_drift_band_latches_the_drift_fault():
    """The drift fault's documented cost: a 0.05 N push (between the 0.02 N deadband and
    three times it) held for 1 s is taken for a drift and latches the fault; with
    ``drift_fault_time=None`` the same push moves the finger and no fault latches."""
    push = ConstantForce([0.05, 0.0], 0.3, 1.3)
    guard, plant = build(GuardSettings())
    run_guarded(guard, plant, push, 1.5, Q_INITIAL)
    assert guard.mode == "fault" and guard.status.fault.startswith("sensor drift")
    guard, plant = build(replace(GuardSettings(), drift_fault_time=None))
    run = run_guarded(guard, plant, push, 1.5, Q_INITIAL)
    assert guard.mode == "active"
    assert np.abs(run.tip_world[-1] - run.tip_world[0]).max() > 1e-3  # it yielded
