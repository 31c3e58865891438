"""Every robot file in urdf/ loads, simulates 1 s and stays finite (warnings fail)."""

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import RobotModel
from sim.physics.plant import Plant

URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"
FILES = sorted(URDF_DIR.glob("*.urdf"))


def test_the_folder_is_not_empty():
    assert FILES, f"no URDF in {URDF_DIR}"


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_robot_file_loads_and_simulates(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = pin.buildModelFromUrdf(str(path))
        tip = [f.name for f in model.frames if f.type == pin.FrameType.BODY][-1]
        robot = RobotModel.from_urdf(path, tip, ("x", "y"))
        plant = Plant(robot)
        q0 = pin.neutral(robot.model) + 0.3
        plant.reset(q0, np.ones(robot.nv))
        for _ in range(1000):
            plant.step(0.01 * np.ones(robot.nv), np.array([0.1, 0.0, 0.0]), 1e-3)
            assert np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.dq))
    assert np.abs(plant.dq).max() < 1e3
