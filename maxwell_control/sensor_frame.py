"""Turn a force-sensor reading into world axes with the controller's model kinematics.

A wrist or fingertip sensor measures in its own frame, which turns with the link that
carries it. With the model's forward kinematics ``R = oMf[frame].rotation`` (world <-
sensor) at the measured joint positions q, the world force is ``F_world = R f_sensor``.

A six-axis sensor also measures a torque, about its own origin ``p_s``. The controller's
rotation rows take the torque about the end-effector frame's origin ``p_ee`` in world
axes (the point of Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame Jacobian), so the reading is
rotated and moved there:

    f_world   = R f_s                                         (N)
    tau_world = R tau_s + (p_s - p_ee) x f_world               (N m, about p_ee)

Runs on a real robot (pinocchio and numpy only).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .exceptions import ParameterError
from .robot_model import RobotModel, find_frame
from .validation import as_finite_vector


def sensor_force_to_world(robot: RobotModel, q, force_sensor) -> np.ndarray:
    """World-axes force, N (3,), from a reading in the end-effector frame's axes, N (3,).

    Args:
        robot: The controller's model; its end-effector frame is the sensor frame.
        q: Measured joint positions, rad (nq,).
        force_sensor: Force reading in sensor axes, N (3,).
    """
    q, _ = robot.check_configuration("q", q)
    f = as_finite_vector("force_sensor", force_sensor, 3)
    return robot.frame_placement_world(q).rotation @ f


class WrenchSensor:
    """A six-axis force/torque sensor on the robot, read into the controller's wrench.

    Args:
        robot: The controller's model.
        sensor_frame: Name of the sensor's frame in the model (``"NAME"`` or
            ``"NAME:TYPE"``, as :class:`RobotModel` takes frames); the end-effector frame
            when None. It must move with the end-effector frame's link (the wrench is
            moved between two points of one rigid body).

    Raises:
        FrameNotFoundError: no such frame.
        ParameterError: the sensor frame is on another link than the end-effector frame.
    """

    def __init__(self, robot: RobotModel, sensor_frame: str | None = None) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", type(robot).__name__, "must be a RobotModel")
        self.robot = robot
        model = robot.model
        self.sensor_frame_id = (
            robot.frame_id
            if sensor_frame is None
            else find_frame(model, sensor_frame, robot.source)
        )
        if (
            model.frames[self.sensor_frame_id].parentJoint
            != model.frames[robot.frame_id].parentJoint
        ):
            raise ParameterError(
                "sensor_frame",
                sensor_frame,
                f"is on joint {model.names[model.frames[self.sensor_frame_id].parentJoint]!r}, "
                f"the end-effector frame {robot.ee_frame!r} on joint "
                f"{model.names[model.frames[robot.frame_id].parentJoint]!r}: the wrench "
                "can only be moved within one rigid body",
            )
        self._data = model.createData()

    def __getstate__(self) -> dict:
        """Pickling leaves out the Pinocchio workspaces (``pin.Data``: an unpickled one of
        Pinocchio 4.1 lacks its Cholesky structure and crashes the process); unpickling
        makes them anew from the model."""
        return {**self.__dict__, "_data": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._data = self.robot.model.createData()

    def wrench_world(self, q, wrench_sensor) -> np.ndarray:
        """``[f_world (N); tau_world (N m, about the end-effector frame's origin)]`` (6,).

        Args:
            q: Measured joint positions, rad (nq,).
            wrench_sensor: The reading ``[f_s (N); tau_s (N m, about the sensor's
                origin)]`` in the sensor frame's axes, (6,).

        The controller takes the task rows of the result: ``w[robot.task_rows]``.
        """
        q, _ = self.robot.check_configuration("q", q)
        w = as_finite_vector("wrench_sensor", wrench_sensor, 6)
        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, q)
        sensor, ee = data.oMf[self.sensor_frame_id], data.oMf[self.robot.frame_id]
        R = sensor.rotation
        f_world = R @ w[:3]
        tau_world = R @ w[3:] + np.cross(sensor.translation - ee.translation, f_world)
        return np.concatenate((f_world, tau_world))


__all__ = ["WrenchSensor", "sensor_force_to_world"]
