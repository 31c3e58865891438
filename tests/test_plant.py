"""The true plant: sub-step accuracy, force application, saturation, friction."""

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import ParameterError
from sim.finger import FingerParameters, finger_model
from sim.plant import Plant
from sim.scenarios import get_scenario


def test_halving_the_substep_moves_the_fig5_path_by_less_than_0p05_mm():
    scenario = get_scenario("fig5/friction")
    for controller in ("nominal", "ipl"):
        a = scenario.run(controller).r_e_true_world
        b = scenario.run(controller, dt_sub=scenario.dt_sub / 2).r_e_true_world
        diff_mm = 1e3 * np.abs(a - b).max()
        assert diff_mm < 0.05, (controller, diff_mm)
        assert 1e3 * np.abs(a).max() > 40  # the path is the real, long one


def test_external_force_acts_through_the_true_jacobian(q_initial):
    """Holding tau = -J^T F balances the force: the finger stays put."""
    robot = finger_model()
    plant = Plant(robot)
    plant.reset(q_initial)
    data = robot.model.createData()
    J = pin.computeFrameJacobian(
        robot.model, data, q_initial, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    F = np.array([0.3, -0.2, 0.0])
    for _ in range(200):
        plant.step(-J[:3].T @ F, F, 1e-3)
    assert np.abs(plant.q - q_initial).max() < 1e-3  # drifts only with the changing J
    plant.reset(q_initial)
    for _ in range(200):
        plant.step(np.zeros(2), F, 1e-3)
    assert np.abs(plant.q - q_initial).max() > 0.02  # unbalanced, it moves


def test_saturation_clips_and_reports(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial)
    assert plant.step(np.array([2.0, -1.0]), np.zeros(3), 1e-3)
    assert np.allclose(plant.tau_applied, [0.9, -0.21])
    assert not plant.step(np.array([0.1, 0.1]), np.zeros(3), 1e-3)


def test_viscous_friction_decays_a_free_spin(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial, [0.0, 5.0])
    for _ in range(50):
        plant.step(np.zeros(2), np.zeros(3), 1e-3)
    assert np.linalg.norm(plant.dq) < 0.05 * 5.0
    nofric = finger_model(
        FingerParameters().with_link(0, viscous_friction=0.0).with_link(1, viscous_friction=0.0)
    )
    plant = Plant(nofric)
    plant.reset(q_initial, [0.0, 5.0])
    for _ in range(50):
        plant.step(np.zeros(2), np.zeros(3), 1e-3)
    assert np.linalg.norm(plant.dq) > 0.5 * 5.0


def test_plant_rejects_bad_input(q_initial):
    plant = Plant(finger_model())
    plant.reset(q_initial)
    with pytest.raises(ParameterError, match="tau_cmd"):
        plant.step(np.array([np.nan, 0.0]), np.zeros(3), 1e-3)
    with pytest.raises(ParameterError, match="dt"):
        plant.step(np.zeros(2), np.zeros(3), 1.3e-3)
    with pytest.raises(ParameterError, match="dt_sub"):
        Plant(finger_model(), dt_sub=-1.0)
