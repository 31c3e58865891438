"""Turn a force-sensor reading into world axes with the controller's model kinematics.

A wrist or fingertip sensor measures in its own frame, which turns with the link that
carries it. With the model's forward kinematics ``R = oMf[frame].rotation`` (world <-
sensor) at the measured joint positions q, the world force is ``F_world = R f_sensor``.
Runs on a real robot (pinocchio and numpy only).
"""

from __future__ import annotations

import numpy as np

from .robot_model import RobotModel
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
