"""The robot model's and the inverse's pieces against independent references: M_q^-1
from Pinocchio's Cholesky factorisation against a dense inverse, several frames from one
evaluation against one evaluation each, the inverse from W against the inverse from
W^-1, the finite check of huge inputs, and the per-frame force mapping's errors."""

import warnings
from dataclasses import fields

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import MaxwellModel, ParameterError, PlasticDeformationController, load_robot
from maxwell_control.inverse import DampedInverse
from maxwell_control.robots import robot_names, robot_spec
from maxwell_control.validation import as_finite_vector, as_force_map
from sim.physics.hands import HAND_NAMES, load_hand_by_name


@pytest.mark.parametrize("name", robot_names())
def test_the_inverse_inertia_is_the_dense_inverse_with_armature(name, rng):
    robot = load_robot(name)
    robot.model.armature = rng.uniform(0.0, 0.05, robot.nv)  # with and beside the URDF's
    for _ in range(3):
        q = pin.integrate(robot.model, robot.neutral(), rng.normal(size=robot.nv))  # seeded
        s = robot.update(q, rng.normal(size=robot.nv))
        ref = np.linalg.inv(s.M_q)
        assert np.allclose(s.M_q_inv, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
        assert np.allclose(s.M_q_inv @ s.M_q, np.eye(robot.nv), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", HAND_NAMES)
def test_several_frames_at_once_are_each_frame_alone(name, rng):
    hand = load_hand_by_name(name)
    robot = hand.robot
    ids = [robot.model.getFrameId(t) for t in hand.tips]
    q = pin.integrate(robot.model, hand.q0, rng.normal(scale=0.2, size=robot.nv))
    dq = rng.normal(size=robot.nv)
    states = robot.update_frames(q, dq, ids)
    data = robot.model.createData()
    pin.computeAllTerms(robot.model, data, q, dq)
    for fid, s in zip(ids, states, strict=True):
        J = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        acc = pin.getFrameClassicalAcceleration(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.array_equal(s.J6_world, J)
        assert np.array_equal(s.dJdq6_world, acc.vector)
        assert np.array_equal(s.position_world, data.oMf[fid].translation)
        assert np.allclose(s.M_q, np.triu(data.M) + np.triu(data.M, 1).T, rtol=0, atol=0)
    assert all(s.M_q is states[0].M_q for s in states)  # shared, and read-only
    with pytest.raises(ValueError):
        states[0].M_q[0, 0] = 1.0


@pytest.mark.parametrize("sigma_q2", [0.5, 0.004])  # outside and inside the damping zone
def test_the_inverse_from_the_weight_is_the_inverse_from_its_inverse(sigma_q2, rng):
    robot = load_robot("finger")
    s = robot.update(np.array([0.3, sigma_q2]), np.zeros(2))
    J = s.J6_world[robot.task_rows]
    inv = DampedInverse(singular_threshold=0.01, damping_max=0.01)
    a, b = inv.solve(J, s.M_q), inv.solve(J, W_inv=np.linalg.inv(s.M_q))
    assert (a.lambda2 > 0.0) == (sigma_q2 < 0.1)
    for x, y in ((a.J_pinv, b.J_pinv), (a.Lambda, b.Lambda)):
        assert np.allclose(x, y, rtol=0, atol=1e-12 * np.abs(x).max())
    assert a.scale == pytest.approx(b.scale, rel=1e-12)
    with pytest.raises(ParameterError) as e:
        inv.solve(J, W_inv=np.full((2, 2), np.nan))
    assert e.value.name == "W_inv"
    with pytest.raises(ParameterError) as e:
        inv.solve(J, W_inv=np.eye(3))
    assert e.value.name == "W_inv"
    with pytest.raises(ParameterError):
        inv.solve(J, W=s.M_q, W_inv=s.M_q_inv)


def test_a_huge_finite_vector_is_accepted_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = as_finite_vector("q", np.array([1e200, -1e200, 1.0]), 3)
    assert v[0] == 1e200
    for bad in (np.array([1e200, np.nan]), np.array([np.inf, 1.0])):
        with pytest.raises(ParameterError, match="finite"):
            as_finite_vector("q", bad, 2)


def test_the_force_mapping_names_what_is_wrong():
    frames, dims = ("a", "b"), (2, 3)
    got = as_force_map("forces_world", {"b": [1.0, 2.0, 3.0]}, frames, dims)
    assert np.array_equal(got[0], np.zeros(2)) and np.array_equal(got[1], [1.0, 2.0, 3.0])
    with pytest.raises(ParameterError) as e:
        as_force_map("forces_world", [1.0, 2.0], frames, dims)
    assert e.value.name == "forces_world"
    with pytest.raises(ParameterError) as e:
        as_force_map("forces_world", {"c": [0.0, 0.0]}, frames, dims)
    assert e.value.name == "forces_world" and e.value.value == "c"
    with pytest.raises(ParameterError) as e:
        as_force_map("forces_world", {"a": [0.0, np.nan]}, frames, dims)
    assert e.value.name == "forces_world['a']"


def _arrays(obj, seen=None):
    """Every numpy array reachable through the dataclass fields, tuples and dicts of obj."""
    if isinstance(obj, np.ndarray):
        yield obj
    elif isinstance(obj, tuple | list):
        for x in obj:
            yield from _arrays(x)
    elif isinstance(obj, dict):
        for x in obj.values():
            yield from _arrays(x)
    elif hasattr(obj, "__dataclass_fields__"):
        for f in fields(obj):
            yield from _arrays(getattr(obj, f.name))


def test_every_array_of_a_step_record_is_read_only(rng):
    """The single controller and the hand keep their step's record as their state: every
    array in it (found through the dataclass fields, not a list) is read-only."""
    robot = load_robot("panda")
    c = PlasticDeformationController(
        robot, MaxwellModel([0.5] * 6, [100.0] * 6, [2.0] * 6), ipl=True
    )
    q = np.array(robot_spec("panda").q0) + 0.1  # inside the joint limits
    c.reset(q)
    c.step(q, rng.normal(size=7), rng.normal(size=6))
    hand = load_hand_by_name("paper")
    h = hand.controller(ipl=True)
    h.reset(hand.q0)
    h.step(hand.q0, np.zeros(hand.model.nv), {hand.tips[0]: [0.1, 0.0]})
    for record in (c.last_step, h.last_step):
        arrays = list(_arrays(record))
        assert len(arrays) >= 13
        assert all(not a.flags.writeable for a in arrays)


def test_a_flag_is_true_or_false_never_a_truthy_object():
    robot = load_robot("finger")
    c = PlasticDeformationController(robot, MaxwellModel([0.5] * 2, [100.0] * 2, [2.0] * 2))
    for bad in ("no", 1, None, [True]):
        with pytest.raises(ParameterError) as e:
            c.ipl = bad
        assert e.value.name == "ipl"
        with pytest.raises(ParameterError) as e:
            PlasticDeformationController(robot, c.deformation, ipl=bad)
        assert e.value.name == "ipl"
    c.ipl = np.bool_(False)
    assert c.ipl is False
