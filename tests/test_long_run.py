"""Long run (10 minutes simulated, 600,000 control steps), determinism, pure queries."""

import numpy as np

from sim.studies.safety_scenarios import noisy_rest


def fingerprint(guard) -> bytes:
    """Every number the guard and its controller hold (not Pinocchio's scratch data)."""
    parts = []
    for obj in (guard, guard.controller):
        for name, value in sorted(vars(obj).items()):
            if isinstance(value, np.ndarray):
                parts.append(name.encode() + value.tobytes())
            elif isinstance(value, bool | int | float | str) or value is None:
                parts.append(f"{name}={value!r}".encode())
    return b"|".join(parts)


def test_ten_minutes_with_sensor_noise_stays_finite_flat_and_at_rest():
    run, guard = noisy_rest(600.0, seed=7)
    assert len(run.t) == 600 and run.t[-1] == 599.0
    assert run.all_finite and np.all(np.isfinite(run.tip_world)) and np.all(np.isfinite(run.tau))
    assert guard.mode == "active" and guard.status.bad_samples_total == 0
    # drift at rest within the 1 mm bound (bias 0.01 N, drift 0.001 N/s, noise 5 mN)
    creep = np.linalg.norm(run.tip_world - run.tip_world[0], axis=1).max()
    assert creep < 1e-3
    # the drift was real: by the end the sensor read 0.61 N, which the tracker followed
    assert np.allclose(guard.status.bias_world, 0.01 + 0.001 * 600, atol=0.02)
    # memory flat: the resident set grows by less than 4 MiB from 1 minute in to the end
    rss = [kib for _, kib in run.rss_kib]
    if rss[1] > 0:  # /proc is there (Linux)
        assert rss[-1] - rss[1] < 4096, run.rss_kib


def test_same_seed_is_bit_identical_other_seed_is_not():
    a, ga = noisy_rest(3.0, seed=11, record_every=1)
    b, gb = noisy_rest(3.0, seed=11, record_every=1)
    _, gc = noisy_rest(3.0, seed=12, record_every=1)
    for name in ("tip_world", "r_c_world", "tau", "force_task"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert fingerprint(ga) == fingerprint(gb)
    # another seed: other noise, which the drift tracker has seen (the torque may agree:
    # almost every noisy sample is inside the deadband)
    assert not np.array_equal(gc.status.bias_world, ga.status.bias_world)


def test_queries_change_no_state():
    def ask(guard):
        ctrl = guard.controller
        return (
            guard.status,
            guard.mode,
            guard.tau,
            guard.safe_torque(),
            ctrl.reference,
            ctrl.r_c_world,
            ctrl.dr_c_world,
            ctrl.predicted_rest_world(),
            guard.robot.tip_position_world(guard._q_good),
        )

    def query_twice(guard):
        before = fingerprint(guard)
        first, second = ask(guard), ask(guard)
        assert fingerprint(guard) == before
        assert repr(first) == repr(second)

    quiet, _ = noisy_rest(1.0, seed=3, record_every=1)
    events = {k: query_twice for k in range(0, 1000, 7)}
    asked, _ = noisy_rest(1.0, seed=3, record_every=1, events=events)
    assert asked.tau.tobytes() == quiet.tau.tobytes()
    assert asked.tip_world.tobytes() == quiet.tip_world.tobytes()
