"""A six-axis sensor's reading moved to the controller's wrench (maxwell_control.sensor_frame),
against Pinocchio's spatial algebra and against the virtual power of the two frames."""

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import ParameterError, WrenchSensor, load_robot
from maxwell_control.robots import robot_names


@pytest.fixture(scope="module")
def ur5():
    return load_robot("ur5", task_rows="pose")


def _samples(robot, rng, n=20):
    for _ in range(n):
        q = rng.uniform(-np.pi, np.pi, robot.nq)
        yield q, rng.normal(size=6) * np.array([10, 10, 10, 1, 1, 1]), rng.normal(size=6)


@pytest.mark.parametrize("sensor_frame", [None, "wrist_3_link", "ee_link"])
def test_the_wrench_is_pinocchios_force_moved_to_the_tool_point(ur5, sensor_frame, rng):
    """``oMs.act(Force(f_s, tau_s))`` is the wrench about the world origin in world axes;
    ``SE3(I, p_ee).actInv`` of it is the one about the tool point, in world axes."""
    sensor = WrenchSensor(ur5, sensor_frame)
    model, data = ur5.model, ur5.model.createData()
    sid = ur5.frame_id if sensor_frame is None else model.getFrameId(sensor_frame)
    for q, w_s, _ in _samples(ur5, rng):
        pin.framesForwardKinematics(model, data, q)
        world = data.oMf[sid].act(pin.Force(w_s[:3], w_s[3:]))
        at_tool = pin.SE3(np.eye(3), data.oMf[ur5.frame_id].translation).actInv(world)
        expected = np.concatenate((at_tool.linear, at_tool.angular))
        got = sensor.wrench_world(q, w_s)
        assert np.allclose(got, expected, rtol=0, atol=1e-12 * np.abs(w_s).max())


def test_the_wrench_does_the_same_virtual_work_at_both_frames(ur5, rng):
    """For any joint velocity, the reading's power on the sensor frame's twist (its own
    axes) equals the result's power on the tool frame's ``LOCAL_WORLD_ALIGNED`` twist: the
    controller's ``J_w^T F`` gives the joints the torque the sensor's wrench does."""
    sensor = WrenchSensor(ur5, "wrist_3_link")
    model, data = ur5.model, ur5.model.createData()
    sid = model.getFrameId("wrist_3_link")
    offset = 0.0
    for q, w_s, dq in _samples(ur5, rng):
        J_s = pin.computeFrameJacobian(model, data, q, sid, pin.LOCAL)
        J_ee = pin.computeFrameJacobian(model, data, q, ur5.frame_id, pin.LOCAL_WORLD_ALIGNED)
        w = sensor.wrench_world(q, w_s)
        assert w @ (J_ee @ dq) == pytest.approx(w_s @ (J_s @ dq), rel=1e-12, abs=1e-12)
        assert np.allclose(J_ee.T @ w, J_s.T @ w_s, rtol=0, atol=1e-11)
        offset = max(offset, np.linalg.norm(w[3:] - data.oMf[sid].rotation @ w_s[3:]))
    assert offset > 0.1  # the sensor is off the tool point: the torque really moved


def test_a_sensor_on_another_link_is_refused_by_name(ur5):
    with pytest.raises(ParameterError, match="one rigid body") as info:
        WrenchSensor(ur5, "forearm_link")
    assert info.value.name == "sensor_frame"
    q = np.zeros(6)
    with pytest.raises(ParameterError) as info:
        WrenchSensor(ur5).wrench_world(q, np.zeros(3))
    assert info.value.name == "wrench_sensor"


def _offset_frame(robot):
    """A frame on the end-effector frame's joint, away from it (None: the robot has none)."""
    m, ee = robot.model, robot.model.frames[robot.frame_id]
    for f in m.frames:
        moved = np.linalg.norm(f.placement.translation - ee.placement.translation) > 1e-3
        if f.parentJoint == ee.parentJoint and f.name != ee.name and moved:
            return f.name
    return None


@pytest.mark.parametrize("name", robot_names())
def test_every_robot_the_package_ships_moves_the_wrench_as_pinocchio_does(name, rng):
    """Over every robot: Pinocchio's ``Force`` action as the reference, and the same joint
    torques from both frames' Jacobians (``J_ee^T w = J_s^T w_s``, the virtual power for
    every joint velocity), at seeded random configurations."""
    robot = load_robot(name)
    frame = _offset_frame(robot)
    sensor = WrenchSensor(robot, frame)
    model, data = robot.model, robot.model.createData()
    sid = robot.frame_id if frame is None else model.getFrameId(frame)
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    for _ in range(5):
        q = pin.normalize(model, rng.uniform(lo, hi))  # continuous joints: a unit (cos, sin)
        w_s = rng.normal(size=6) * np.array([10, 10, 10, 1, 1, 1])
        pin.framesForwardKinematics(model, data, q)
        world = data.oMf[sid].act(pin.Force(w_s[:3], w_s[3:]))
        at_tool = pin.SE3(np.eye(3), data.oMf[robot.frame_id].translation).actInv(world)
        w = sensor.wrench_world(q, w_s)
        scale = np.abs(w_s).max()
        assert np.allclose(w, np.concatenate((at_tool.linear, at_tool.angular)), atol=1e-12 * scale)
        J_s = pin.computeFrameJacobian(model, data, q, sid, pin.LOCAL)
        J_ee = pin.computeFrameJacobian(model, data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        assert np.allclose(J_ee.T @ w, J_s.T @ w_s, rtol=0, atol=1e-10 * scale)
