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


@pytest.mark.parametrize(
    "text", ["1e4", ["1e4", "1e4", "1e4"], np.array(["1", "2", "3"]), b"1", [1.0, "2", 3.0]]
)
def test_text_is_not_a_number(text):
    """A gain or an input given as text is rejected by name (numpy would parse "1e4")."""
    with pytest.raises(ParameterError, match="numeric, not text") as info:
        PlasticDeformationController(load_robot("ur5"), MaxwellModel(*LIN, dim=3), G_p=text)
    assert info.value.name == "G_p"
    c = ur5_controller()
    c.reset(np.array(robot_spec("ur5").q0))
    with pytest.raises(ParameterError, match="numeric, not text") as info:
        c.step(c.robot.neutral(), np.zeros(6), text)
    assert info.value.name == "force_world"


def test_set_reference_names_a_state_that_is_not_one():
    c = finger_controller()
    c.reset(np.array(robot_spec("finger").q0))
    before = c.reference
    with pytest.raises(ParameterError, match="ReferenceState") as info:
        c.set_reference([0.0, 0.0])
    assert info.value.name == "state"
    after = c.reference
    assert all(np.array_equal(getattr(before, k), getattr(after, k)) for k in ("x", "dx"))


def test_a_whole_wrench_for_a_position_task_names_the_task_rows():
    c = ur5_controller()
    q0 = np.array(robot_spec("ur5").q0)
    c.reset(q0)
    with pytest.raises(ParameterError, match=r"task rows \['x', 'y', 'z'\]") as info:
        c.step(q0, np.zeros(6), np.zeros(6))
    assert info.value.name == "force_world"


def test_reset_warns_by_joint_outside_the_position_limits():
    """Each joint outside the robot file's limits is named with its value; inside the
    limits (and on a continuous joint, whose (cos, sin) has none) nothing is said."""
    import warnings

    from maxwell_control import ModelWarning

    c = ur5_controller()
    q0 = np.array(robot_spec("ur5").q0)
    lower, upper = c.robot.model.lowerPositionLimit, c.robot.model.upperPositionLimit
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c.reset(q0)
        c.reset(np.clip(q0, lower, upper))
    q = q0.copy()
    q[2] = upper[2] + 0.5  # the elbow, limited to ±pi
    q[4] = lower[4] - 0.25
    with pytest.warns(ModelWarning) as rec:
        c.reset(q)
    text = str(rec[0].message)
    names = c.robot.model.names
    assert f"{names[3]} = {q[2]:.6g}" in text and f"{names[5]} = {q[4]:.6g}" in text
    assert names[1] not in text and names[2] not in text  # the joints inside their limits


def test_a_continuous_joint_has_no_position_limit_to_warn_about():
    import warnings

    import pinocchio as pin
    from small_urdfs import chain_urdf

    from maxwell_control.controller import warn_outside_position_limits

    model = pin.buildModelFromXML(chain_urdf(types=("revolute", "continuous", "revolute")))
    q = pin.neutral(model)
    q[1:3] = np.cos(3.0), np.sin(3.0)  # the continuous joint at 3 rad
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_outside_position_limits(model, q, "q")
    q[0] = 3.5  # past the revolute joint's 2.9 rad
    with pytest.warns(UserWarning, match="outside the position limits: joint") as rec:
        warn_outside_position_limits(model, q, "q")
    assert str(rec[0].message).count("=") == 1


def test_a_pinocchio_model_for_a_robot_model_is_named_by_its_type():
    """The error names the type, not a dump of the whole model."""
    robot = load_robot("ur5")
    with pytest.raises(ParameterError, match="must be a RobotModel") as info:
        PlasticDeformationController(robot.model, MaxwellModel(*LIN, dim=3))
    assert info.value.name == "robot" and info.value.value == "Model"
    assert len(str(info.value)) < 100


@pytest.mark.parametrize(
    "value",
    [
        bytearray(b"12"),
        memoryview(b"12"),
        [[1.0, 2.0], [3.0]],
        [1.0, bytearray(b"1")],
        [np.complex64(1 + 2j), 1.0],  # numpy's complex scalars are not Python complex
        [np.array("1e4"), 1.0],  # a 0-d text array in a list
    ],
)
def test_bytes_like_and_ragged_input_are_named(value):
    from maxwell_control.validation import as_matrix, as_real_array

    with pytest.raises(ParameterError) as info:
        as_matrix("K_d", value, 2, spd=True)
    assert info.value.name == "K_d"
    with pytest.raises(ParameterError) as info:
        as_real_array("force_world", value)
    assert info.value.name == "force_world"


@pytest.mark.parametrize(
    "value",
    [
        True,
        np.bool_(False),
        [1.0, True],
        [[1.0, 0.0], [np.True_, 1.0]],
        np.array([True, False]),
        np.array([True, 2.0], dtype=object),
    ],
    ids=["bool", "numpy-bool", "in-a-list", "nested", "bool-array", "object-array"],
)
def test_a_bool_is_not_taken_as_0_or_1(value):
    """numpy reads True as 1.0: a bool where a number goes is refused, naming the
    parameter, in a scalar, a vector and a matrix argument."""
    from maxwell_control.validation import as_matrix, as_positive_scalar, as_real_array

    for check in (
        lambda: as_real_array("force_world", value),
        lambda: as_matrix("K_d", value, 2, spd=True),
        lambda: as_positive_scalar("dt", value),
    ):
        with pytest.raises(ParameterError, match="not True or False") as info:
            check()
        assert info.value.name in ("force_world", "K_d", "dt")
    c = finger_controller()
    c.reset(np.array(robot_spec("finger").q0))
    with pytest.raises(ParameterError, match="not True or False") as info:
        c.step(np.array(robot_spec("finger").q0), [0.0, True], [0.0, 0.0])
    assert info.value.name == "dq"


def test_none_as_an_entry_is_named_not_read_as_nan():
    """``np.array([None, 1.0], dtype=float)`` is ``[nan, 1.0]``: the error says None, not
    'not finite'."""
    from maxwell_control.validation import as_finite_vector

    for value in ([None, 1.0], (1.0, None), np.array([None, 1.0], dtype=object)):
        with pytest.raises(ParameterError, match="is None") as info:
            as_finite_vector("force_world", value, 2)
        assert info.value.name == "force_world"


def test_the_guard_refuses_text_as_the_controller_does():
    from maxwell_control.safety import GuardSettings, SafetyGuard

    c = finger_controller()
    q0 = np.array(robot_spec("finger").q0)
    guard = SafetyGuard(c, GuardSettings(tare_time=None))
    guard.reset(q0)
    with pytest.raises(ParameterError, match="not text") as info:
        guard.step(q0, np.zeros(2), ["0.5", "0"])
    assert info.value.name == "force_world"


def test_a_robot_state_is_read_only_and_so_are_its_task_rows():
    """The task rows of a position task are views of the state's frame quantities; both
    are read-only, so no caller can change the state through them."""
    c = ur5_controller()
    robot = c.robot
    q0 = np.array(robot_spec("ur5").q0)
    state = robot.update(q0, np.full(6, 0.1))
    task = robot.task_coordinates(state, robot.frame_placement_world(q0))
    for a in (state.J6_world, state.dJdq6_world, state.position_world, state.rotation_world):
        assert not a.flags.writeable
    for a in (task.J, task.dJdq, task.J_wrench):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0


def test_numeric_buffers_and_scalars_are_still_numbers():
    from maxwell_control.validation import as_real_array

    for value, expected in [
        (memoryview(np.array([1.0, 2.0])), [1.0, 2.0]),  # a float buffer is not text
        ([np.float32(1.5), np.int64(2)], [1.5, 2.0]),
        ((np.zeros(2), np.ones(2)), [[0.0, 0.0], [1.0, 1.0]]),
        (np.array([1, 2], dtype=np.float32), [1.0, 2.0]),
    ]:
        out = as_real_array("x", value)
        assert out.dtype == np.float64 and np.array_equal(out, expected)


def test_every_robots_start_pose_is_inside_its_position_limits():
    """No robot the package ships warns at its own start pose (``robot_spec(name).q0``)."""
    import warnings

    from maxwell_control.controller import warn_outside_position_limits
    from maxwell_control.robots import robot_names

    for name in robot_names():
        robot = load_robot(name)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warn_outside_position_limits(robot.model, np.array(robot_spec(name).q0), name)
