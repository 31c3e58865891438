"""The control step's inputs: what it accepts (lists, other dtypes), what it rejects and
that a rejected sample leaves the controller as it was; the damped step's terms."""

import numpy as np
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController
from maxwell_control.robots import load_robot, robot_spec

LIN = (2.0, 2000.0, 50.0)


def finger_controller():
    return PlasticDeformationController(
        load_robot("finger"), MaxwellModel([0.5, 0.5], [100, 100], [2, 2])
    )


def ur5_controller(singular_threshold=0.01):
    model = MaxwellModel(*[[v] * 3 for v in LIN], dim=3)
    return PlasticDeformationController(
        load_robot("ur5"), model, singular_threshold=singular_threshold
    )


def state(c, rng):
    q0 = np.array(robot_spec(c.robot.model.name if c.robot.nv > 2 else "finger").q0)
    q = q0 + rng.normal(scale=0.05, size=c.robot.nv)
    return q, rng.normal(size=c.robot.nv), rng.normal(scale=0.2, size=c.robot.task_dim)


@pytest.mark.parametrize("make", [finger_controller, ur5_controller], ids=["finger", "ur5"])
def test_unreadable_inputs_are_named_and_leave_the_state(make, rng):
    c = make()
    q, dq, F = state(c, rng)
    c.reset(q)
    c.step(q, dq, F)
    before = c.reference
    nq, nv, m = c.robot.nq, c.robot.nv, c.robot.task_dim
    bad = [
        ("q", (np.zeros(nq + 1), dq, F)),
        ("dq", (q, np.zeros(nv - 1), F)),
        ("force_world", (q, dq, np.zeros(m + 1))),
        ("q", (q.reshape(nq, 1), dq, F)),  # Pinocchio alone would read it as a column
        ("dq", (q, dq.reshape(nv, 1), F)),
        ("force_world", (q, dq, F.reshape(1, m))),
        ("force_world", (q, dq, "1 2")),
        ("dq", (q, None, F)),
        ("q", (np.float64(0.1), dq, F)),
        ("dq", (q, np.where(np.arange(nv) == 1, np.nan, dq), F)),
    ]
    for name, args in bad:
        with pytest.raises(ParameterError) as info:
            c.step(*args)
        assert info.value.name == name, (name, args)
        after = c.reference
        for k in ("x", "dx", "internal", "impulse"):
            assert np.array_equal(getattr(after, k), getattr(before, k)), (name, k)
    assert np.all(np.isfinite(c.step(q, dq, F)))


@pytest.mark.parametrize("make", [finger_controller, ur5_controller], ids=["finger", "ur5"])
def test_lists_and_other_dtypes_give_the_float64_torque(make, rng):
    q, dq, F = state(make(), rng)
    cases = [
        (q.tolist(), dq.tolist(), F.tolist()),
        (q.astype(np.float32), dq.astype(np.float32), F.astype(np.float32)),
        (q, np.round(dq).astype(int), np.round(10 * F).astype(np.int32)),
    ]
    for args in cases:
        a, b = make(), make()
        a.reset(q)
        b.reset(q)
        as_float = [np.asarray(x, dtype=float) for x in args]
        for _ in range(3):
            ta, tb = a.step(*args), b.step(*as_float)
            assert ta.dtype == np.float64 and np.array_equal(ta, tb)
        assert np.array_equal(a.reference.x, b.reference.x)


def test_damped_general_step_matches_its_terms():
    """Near a singularity the damped inverse changes the torque; the terms still sum to it."""
    c = ur5_controller(singular_threshold=0.05)
    q = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0]) + 0.01  # near straight up
    c.reset(q)
    dq, F = np.full(6, 0.1), np.array([1.0, -0.5, 0.2])
    for _ in range(3):
        tau = c.step(q, dq, F)
    assert c.sigma_min < 0.05  # damped
    t = c.terms
    assert np.allclose(tau, t.nc + t.ve + t.in_ + t.pl + t.ns, rtol=1e-10, atol=1e-12)
    undamped = ur5_controller(singular_threshold=0.0)
    undamped.reset(q)
    for _ in range(3):
        tau_0 = undamped.step(q, dq, F)
    assert not np.allclose(tau, tau_0, rtol=1e-3)  # the damping changes the torque


def test_all_finite_agrees_with_numpy_on_a_seeded_population():
    """``all_finite`` (a sum of the entries, then entry by entry when the sum is not
    finite) against numpy's entry-wise ``isfinite``: random vectors and matrices with a
    NaN, an Inf or a -Inf at a random place, and finite entries whose sum overflows."""
    from maxwell_control.validation import all_finite

    rng = np.random.default_rng(12)
    checked = {True: 0, False: 0}
    for _ in range(2000):
        shape = (int(rng.integers(1, 90)),) if rng.random() < 0.5 else tuple(rng.integers(1, 12, 2))
        a = rng.standard_normal(shape) * 10.0 ** rng.integers(-300, 300)
        kind = rng.integers(0, 5)
        flat = a.reshape(-1)
        if kind == 1:
            flat[rng.integers(flat.size)] = np.nan
        elif kind == 2:
            flat[rng.integers(flat.size)] = np.inf
        elif kind == 3:
            flat[rng.integers(flat.size)] = -np.inf
        elif kind == 4:
            flat[:] = np.sign(rng.standard_normal(flat.size)) * 1.7e308  # the sum overflows
        expected = bool(np.isfinite(a).all())
        assert all_finite(a) is expected, a
        checked[expected] += 1
    assert min(checked.values()) > 500  # both outcomes sampled often
