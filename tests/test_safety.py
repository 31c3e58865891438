"""The safety guard: non-finite samples, stale sensor, tare and drift, limits, bumpless."""

import struct
from dataclasses import replace

import numpy as np
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.safety import GuardSettings, SafetyFault, SafetyGuard
from sim.loop.runner import run_guarded
from sim.physics.finger import Q_INITIAL, finger_model
from sim.studies.safety_scenarios import bias_creep, build, creep_mm, tracking_error, windup_push
from sim.world.forces import ConstantForce
from sim.world.sensor_faults import FaultySensor

SNAN = struct.unpack("<d", struct.pack("<Q", 0x7FF0000000000001))[0]  # signalling NaN bits
BAD_VALUES = {"qnan": float("nan"), "snan": SNAN, "+inf": np.inf, "-inf": -np.inf}
Z2 = np.zeros(2)


def make_guard(**changes) -> SafetyGuard:
    ctrl = PlasticDeformationController(
        finger_model(), MaxwellModel(0.5, 100.0, 2.0), dt=1e-3, G_p=1e4, G_v=1e3
    )
    return SafetyGuard(ctrl, replace(GuardSettings(), **changes))


def active_guard(**changes) -> SafetyGuard:
    """A guard past its tare, the controller running, after a few pushed steps."""
    g = make_guard(tare_time=0.005, **changes)
    q, dq = Q_INITIAL.copy(), np.array([0.3, -0.2])
    for _ in range(5):
        g.step(q, dq, Z2)
    assert g.mode == "active"
    for _ in range(20):
        g.step(q, dq, np.array([0.2, 0.1]))
    return g


def ref_tuple(g: SafetyGuard):
    r = g.controller.reference
    return tuple(a.tobytes() for a in (r.x, r.dx, r.internal, r.impulse))


def test_signalling_nan_constant_has_the_signalling_bit_pattern():
    bits = struct.unpack("<Q", struct.pack("<d", SNAN))[0]
    assert np.isnan(SNAN) and not bits & (1 << 51)  # quiet bit clear


@pytest.mark.parametrize("which", ["q", "dq", "force"])
@pytest.mark.parametrize("bad", list(BAD_VALUES))
def test_non_finite_sample_is_rejected_and_state_kept(which, bad):
    for element in range(2):
        g = active_guard()
        before = ref_tuple(g)
        q, dq, f = Q_INITIAL.copy(), np.array([0.3, -0.2]), np.array([0.2, 0.1])
        {"q": q, "dq": dq, "force": f}[which][element] = BAD_VALUES[bad]
        tau = g.step(q, dq, f)
        assert np.all(np.isfinite(tau))
        assert ref_tuple(g) == before  # r_c, dr_c, internal, ∫F untouched
        st = g.status
        assert st.bad_samples == 1 and st.mode == "active" and st.fault is None
        # the documented safe torque: gravity (none in the finger's plane) minus damping on
        # the last finite dq, element by element
        dq_good = np.array([0.3, -0.2])
        assert np.allclose(tau, -g.settings.safe_damping * dq_good, atol=1e-12)


def test_fault_after_n_consecutive_bad_samples_and_not_before():
    g = active_guard()
    nan2 = np.full(2, np.nan)
    n = g.settings.max_bad_samples
    assert n == 10  # the documented default
    for _ in range(n - 1):
        g.step(Q_INITIAL, Z2, nan2)
    assert g.mode == "active"
    g.step(Q_INITIAL, Z2, np.zeros(2))  # a good sample resets the count
    for _ in range(n - 1):
        g.step(Q_INITIAL, Z2, nan2)
    assert g.mode == "active" and g.status.bad_samples == n - 1
    tau = g.step(Q_INITIAL, Z2, nan2)
    assert g.mode == "fault" and "non-finite" in g.status.fault
    assert np.all(np.isfinite(tau))
    # latched: good samples keep the safe torque until clear_fault
    for _ in range(5):
        tau = g.step(Q_INITIAL, np.array([0.1, 0.1]), np.zeros(2))
    assert g.mode == "fault"
    assert np.allclose(tau, -g.settings.safe_damping * np.array([0.1, 0.1]))
    g.clear_fault()
    g.step(Q_INITIAL, Z2, np.zeros(2))
    assert g.mode == "active"


def test_raise_on_fault():
    g = active_guard(raise_on_fault=True, max_bad_samples=3)
    g.step(Q_INITIAL, Z2, [np.nan, 0.0])
    g.step(Q_INITIAL, Z2, [np.nan, 0.0])
    with pytest.raises(SafetyFault, match="non-finite"):
        g.step(Q_INITIAL, Z2, [np.nan, 0.0])


def test_resume_after_bad_samples_has_no_torque_jump():
    """Five bad samples during a push: the first resumed output equals the last emitted
    (safe) torque, then it blends to the controller's with the documented per-step bound
    |tau_ctrl,k-1 - tau_hold| / N + a_k |tau_ctrl,k - tau_ctrl,k-1|."""
    push = ConstantForce([0.2, 0.2], 0.0, 0.5)
    bad = {k: np.nan for k in range(200, 205)}
    ctrl_tau = {}

    def record(k):
        def fn(guard):
            ctrl_tau[k - 1] = guard.controller.tau.copy()

        return fn

    events = {k: record(k) for k in range(206, 232)}
    guard, plant = build(replace(GuardSettings(), tare_time=None))
    run = run_guarded(guard, plant, push, 0.4, Q_INITIAL, FaultySensor(2, corrupt=bad), 1, events)
    n = round(guard.settings.ramp_time / guard.dt)
    ramp_bound_holds(run, ctrl_tau, 205, n)
    ramped = np.abs(np.diff(run.tau, axis=0))[204 : 205 + n].max()
    # without the blend the resume is a jump > 10x larger (0.13 N m on this machine)
    g2, p2 = build(replace(GuardSettings(), tare_time=None, ramp_time=None))
    run2 = run_guarded(g2, p2, push, 0.4, Q_INITIAL, FaultySensor(2, corrupt=bad))
    abrupt = np.abs(np.diff(run2.tau, axis=0))[204:210].max()
    assert abrupt > 10 * ramped
    # the 5 rejected samples are all the controller missed: ∫F lacks 5 periods of force
    clean_guard, clean_plant = build(replace(GuardSettings(), tare_time=None))
    run_guarded(clean_guard, clean_plant, push, 0.4, Q_INITIAL)
    missing = clean_guard.controller.reference.impulse - guard.controller.reference.impulse
    f_used = clean_guard.controller.reference.impulse / 400
    assert np.allclose(missing, 5 * f_used, rtol=1e-9)


def test_no_start_before_the_first_sample():
    g = make_guard(tare_time=None)
    for _ in range(50):
        tau = g.step(Q_INITIAL, np.array([0.2, 0.0]), None)
    assert g.mode == "waiting" and g.controller.placement_0 is None
    assert np.allclose(tau, [-g.settings.safe_damping * 0.2, 0.0])
    g.step(Q_INITIAL, Z2, Z2)
    assert g.mode == "active" and (g.controller.placement_0 is not None)


def test_stale_sensor_stops_integration_then_faults():
    g = make_guard(tare_time=None, deadband=None, bias_tracking_time=None)
    f = np.array([0.3, -0.1])
    for k in range(50):
        g.step(Q_INITIAL, Z2, f, force_seq=k)
    imp0 = g.controller.reference.impulse
    # the same sequence number again = no new sample; the held sample counts for 10 ms
    n_timeout = round(g.settings.stale_timeout / g.dt)
    for _ in range(n_timeout):
        g.step(Q_INITIAL, Z2, f, force_seq=49)
    assert not g.status.stale
    imp_held = g.controller.reference.impulse
    assert np.allclose(imp_held - imp0, n_timeout * g.dt * f)
    rest_held = g.controller.predicted_rest_world()
    n_fault = round(g.settings.stale_fault_timeout / g.dt)
    for _ in range(n_fault - n_timeout):
        g.step(Q_INITIAL, Z2, None)
        assert g.status.stale and g.mode == "active"
        assert np.array_equal(g.controller.reference.impulse, imp_held)  # ∫F stopped
        assert np.array_equal(g.controller.predicted_rest_world(), rest_held)  # holds
    g.step(Q_INITIAL, Z2, None)
    assert g.mode == "fault" and "stale" in g.status.fault
    # a fresh sample does not leave the latched fault by itself
    g.step(Q_INITIAL, Z2, f, force_seq=1000)
    assert g.mode == "fault"


def test_stale_sensor_during_a_push_holds_the_plastic_rest_point():
    guard, plant = build(replace(GuardSettings(), tare_time=None))
    push = ConstantForce([0.2, 0.2], 0.0, 0.5)
    sensor = FaultySensor(2, dropouts=[(0.2, 0.27)])  # 70 ms: stale, not yet a fault
    run_guarded(guard, plant, push, 0.3, Q_INITIAL, sensor, record_every=1)
    impulse_at_dropout = guard.controller.reference.impulse
    guard2, plant2 = build(replace(GuardSettings(), tare_time=None))
    run_guarded(guard2, plant2, push, 0.3, Q_INITIAL, record_every=1)
    # 0.2 s of push minus the deadband, +10 ms held, then nothing from 0.21 to 0.27 s
    expect = guard2.controller.reference.impulse * (0.21 + 0.03) / 0.3
    assert guard.mode == "active"
    assert np.allclose(impulse_at_dropout, expect, rtol=1e-9)


def test_tare_removes_the_bias_and_restarts_when_touched():
    g = make_guard(tare_time=0.05)
    bias = np.array([0.03, -0.02])
    for k in range(30):
        g.step(Q_INITIAL, Z2, bias + (0.2 if k == 10 else 0.0))  # touched once: restart
    assert g.mode == "taring" and g.status.tare_restarts == 1
    for _ in range(50):
        g.step(Q_INITIAL, Z2, bias)
    assert g.mode == "active"
    assert np.allclose(g.status.bias_world, bias)


def test_bias_and_drift_creep_is_below_1_mm_with_protections_and_large_without():
    on = bias_creep(GuardSettings(), duration=60.0)
    off = bias_creep(GuardSettings.off(), duration=60.0)
    assert on.all_finite and off.all_finite
    assert creep_mm(on) <= 1.0
    assert creep_mm(off) > 20.0


def test_deadband_cost_in_plasticity_is_as_documented():
    """Soft deadband d: a push F for T moves the rest by C^-1 (|F| - d) T along F."""
    s = replace(GuardSettings(), tare_time=None)
    guard, plant = build(s)
    push = ConstantForce([0.2, 0.2], 0.0, 0.5)
    run_guarded(guard, plant, push, 0.6, Q_INITIAL, record_every=50)
    fnorm = 0.2 * np.sqrt(2)
    expect = (fnorm - s.deadband) * 0.5 / 2.0 / np.sqrt(2)
    assert np.allclose(guard.controller.predicted_rest_world(), [expect, expect], rtol=1e-9)


def test_rate_limit_bounds_every_torque_step():
    push = ConstantForce([0.2, 0.2], 0.05, 0.3)
    free_guard, p1 = build(replace(GuardSettings(), tare_time=None, max_torque_rate=None))
    free = run_guarded(free_guard, p1, push, 0.4, Q_INITIAL)
    rate = 10.0  # N m/s
    g, p2 = build(replace(GuardSettings(), tare_time=None, max_torque_rate=rate))
    limited = run_guarded(g, p2, push, 0.4, Q_INITIAL)
    assert free.max_dtau > 2 * rate * 1e-3  # the limit is active in this run
    assert limited.max_dtau <= rate * 1e-3 * (1 + 1e-12)
    assert limited.all_finite


def test_activation_starts_from_the_measured_pose_without_jump():
    g = make_guard(tare_time=None)
    q, dq = Q_INITIAL + np.array([0.1, -0.2]), np.array([0.5, -0.4])
    for _ in range(5):
        tau_wait = g.step(q, dq, None)
    tau_first = g.step(q, dq, Z2)
    assert g.mode == "active"
    assert np.allclose(g.controller.r_0_world, g.robot.tip_position_world(q))
    g.robot.update(q, dq)
    r = g.controller.reference
    assert np.allclose(r.x, g.dt * g.robot.dr_task_world, rtol=1e-2)  # moving with the robot
    assert np.allclose(
        tau_first, tau_wait, rtol=0, atol=1e-15
    )  # the ramp starts at the emitted torque


def ramp_bound_holds(run, ctrl_tau, k0, n):
    """The documented per-step bound of a blend that starts at step k0 (module doc, 7.)."""
    hold = run.tau[k0 - 1]
    assert np.allclose(run.tau[k0], hold, rtol=0, atol=1e-15)
    for k in range(k0 + 1, k0 + n):
        a_k = (k - k0) / n
        bound = np.abs(ctrl_tau[k - 1] - hold) / n + a_k * np.abs(ctrl_tau[k] - ctrl_tau[k - 1])
        assert np.all(np.abs(run.tau[k] - run.tau[k - 1]) <= bound + 1e-12), k


@pytest.mark.parametrize(
    "change",
    [
        {"deformation": MaxwellModel(2.0, 1000.0, 4.0)},
        {"G_p": 4000.0, "G_v": 520.0},
    ],
    ids=["model", "gains"],
)
def test_online_change_is_bumpless_within_the_documented_bound(change):
    push = ConstantForce([0.2, 0.2], 0.0, 0.5)
    k0 = 250
    ctrl_tau = {}

    def record(k):
        def fn(guard):
            if k == k0:
                guard.set_parameters(**change)
            ctrl_tau[k - 1] = guard.controller.tau.copy()

        return fn

    def run(ramp):
        guard, plant = build(replace(GuardSettings(), tare_time=None, ramp_time=ramp))
        events = {k: record(k) for k in range(k0, k0 + 25)}
        return guard, run_guarded(guard, plant, push, 0.4, Q_INITIAL, events=events)

    g, ramped = run(0.02)
    n = round(g.settings.ramp_time / g.dt)
    ramp_bound_holds(ramped, ctrl_tau, k0, n)
    _, abrupt = run(None)
    jump_abrupt = np.abs(abrupt.tau[k0] - abrupt.tau[k0 - 1]).max()
    d_ramped = np.abs(np.diff(ramped.tau, axis=0))[k0 - 1 : k0 + n].max()
    assert jump_abrupt > 3 * d_ramped
    if "deformation" in change:
        assert np.allclose(np.diag(g.controller.deformation.C_d), 4.0)
    else:
        assert np.allclose(np.diag(g.controller.G_p), 4000.0)


def test_set_parameters_keeps_the_plastic_deformation():
    g = active_guard(deadband=None, bias_tracking_time=None)
    for _ in range(200):
        g.step(Q_INITIAL, Z2, np.array([0.2, 0.0]))
    old = g.controller
    r = old.reference
    r_0 = old.r_0_world.copy()
    p_old = old.deformation.C_d_inv @ (r.internal - old.deformation.M_d @ r.dx)
    g.set_parameters(MaxwellModel(1.0, 300.0, 5.0))
    new = g.controller
    r2 = new.reference
    assert np.array_equal(r2.x, r.x) and np.array_equal(r2.dx, r.dx)
    assert np.array_equal(new.r_0_world, r_0)
    assert np.allclose(np.diag(new.deformation.C_d), 5.0)
    p_new = new.deformation.C_d_inv @ (r2.internal - new.deformation.M_d @ r2.dx)
    assert np.allclose(p_new, p_old, atol=1e-15)
    with pytest.raises(ParameterError, match="deformation"):
        from maxwell_control import VoigtModel

        g.set_parameters(VoigtModel(1.0, 300.0, 5.0))


def test_saturation_does_not_wind_up():
    run, k_release = windup_push(5e-4)
    err = tracking_error(run)
    lim = np.array([0.9, 0.21])
    sat = np.any(np.abs(run.tau) >= lim - 1e-12, axis=1)
    assert sat[:k_release].sum() >= 5  # the hit saturates the joints
    assert not sat[k_release + 2 :].any()  # none from 2 ms after the release on
    assert err[k_release:].max() < 1e-3  # reference and robot agree within 1 mm
    assert err[-1] < 1e-5
    # without the anti-windup leash the reference runs away from the robot
    run_off, _ = windup_push(None)
    assert tracking_error(run_off)[k_release:].max() > 2e-3


def test_leak_returns_the_rest_point_towards_zero():
    g = active_guard(leak_time=0.5, deadband=None, bias_tracking_time=None)
    for _ in range(300):
        g.step(Q_INITIAL, Z2, np.array([0.2, 0.0]))
    rest0 = g.controller.predicted_rest_world()
    for _ in range(500):
        g.step(Q_INITIAL, Z2, Z2)
    rest1 = g.controller.predicted_rest_world()
    assert np.allclose(rest1, rest0 * np.exp(-0.5 / 0.5), rtol=1e-9)
    with pytest.raises(ParameterError, match="leak_time"):
        from maxwell_control import VoigtModel

        ctrl = PlasticDeformationController(finger_model(), VoigtModel(0.5, 100.0, 2.0))
        SafetyGuard(ctrl, replace(GuardSettings(), leak_time=1.0, contact_stiffness=None))


def test_every_output_is_finite_and_within_limits_under_random_garbage(rng):
    g = make_guard(tare_time=0.01)
    lim = g.robot.effort_limit
    choices = [np.nan, np.inf, -np.inf, 1e300, -1e300, 0.0, 0.2]
    for _ in range(2000):
        q = Q_INITIAL + rng.normal(0, 0.05, 2)
        dq = rng.normal(0, 1.0, 2)
        f = rng.normal(0, 0.2, 2)
        for arr in (q, dq, f):
            if rng.random() < 0.05:
                arr[rng.integers(2)] = choices[rng.integers(len(choices))]
        tau = g.step(q, dq, None if rng.random() < 0.02 else f)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= lim)


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"max_bad_samples": 0}, "max_bad_samples"),
        ({"stale_timeout": -1.0}, "stale_timeout"),
        ({"stale_fault_timeout": 0.005}, "stale_fault_timeout"),
        ({"deadband": float("nan")}, "deadband"),
        ({"max_torque_rate": 0.0}, "max_torque_rate"),
        ({"safe_damping": -0.1}, "safe_damping"),
        ({"deadband": None}, "bias_tracking_time"),
        ({"saturate": 1}, "saturate"),
        ({"tare_fault_time": 0.2}, "tare_fault_time"),
        ({"tare_fault_time": -1.0}, "tare_fault_time"),
        ({"tare_max_spread_torque": 0.0}, "tare_max_spread_torque"),
        ({"deadband_torque": float("nan")}, "deadband_torque"),
        ({"force_range_torque": -1.0}, "force_range_torque"),
        ({"max_force_step_torque": "5"}, "max_force_step_torque"),
    ],
)
def test_bad_settings_raise_parameter_error_naming_them(changes, name):
    with pytest.raises(ParameterError) as info:
        replace(GuardSettings(), **changes)
    assert info.value.name == name


def test_without_a_tare_a_short_tare_fault_time_is_no_conflict():
    s = replace(GuardSettings(), tare_time=None, tare_fault_time=0.1)  # raises with a tare
    assert s.tare_fault_time == 0.1


def test_settings_file_is_parsed_safely(tmp_path):
    good = tmp_path / "guard.json"
    good.write_text('{"deadband": 0.05, "max_torque_rate": 100.0}')
    s = GuardSettings.from_json_file(good)
    assert s.deadband == 0.05 and s.max_torque_rate == 100.0 and s.max_bad_samples == 10
    for text, name in [
        ('{"deadbnad": 0.05}', "deadbnad"),
        ('{"deadband": NaN}', "path"),
        ("{'deadband': 0.05}", "path"),
        ('{"deadband": "__import__(\\"os\\")"}', "deadband"),
        ("[1, 2]", "settings"),
    ]:
        bad = tmp_path / "bad.json"
        bad.write_text(text)
        with pytest.raises(ParameterError) as info:
            GuardSettings.from_json_file(bad)
        assert info.value.name == name
    with pytest.raises(ParameterError, match="cannot read"):
        GuardSettings.from_json_file(tmp_path / "missing.json")


def test_wrong_sizes_are_programming_errors():
    g = make_guard()
    with pytest.raises(ParameterError, match="force_world"):
        g.step(Q_INITIAL, Z2, np.zeros(3))
    with pytest.raises(ParameterError, match="dq"):
        g.step(Q_INITIAL, np.zeros(3), Z2)
    with pytest.raises(ParameterError, match="controller"):
        SafetyGuard("not a controller")


def test_absurd_finite_sample_is_rejected_like_a_non_finite_one():
    g = active_guard()
    before = ref_tuple(g)
    tau = g.step(Q_INITIAL, np.array([1e300, 0.0]), np.array([0.2, 0.1]))
    assert np.all(np.isfinite(tau)) and ref_tuple(g) == before
    assert g.status.bad_samples == 1
    assert np.allclose(tau, -g.settings.safe_damping * np.array([0.3, 0.0]))  # by element
