"""A controller's walls are fixed at construction: reset checks the wall's sampled
stability, so a wall swapped or edited after the reset would run unchecked."""

from __future__ import annotations

import numpy as np
import pytest

from maxwell_control import MaxwellModel, ParameterError
from maxwell_control.reference_limits import (
    LimitedJointSpaceController,
    LimitedPlasticController,
    ReferenceWall,
    WorkspaceWall,
    wall_loop_radius,
)
from sim.physics.finger import Q_INITIAL, finger_model

#: the finger's reference model; the default wall is stable with it at 1 kHz, k = 2e4 N m/rad is not
MODEL = MaxwellModel([0.5] * 2, [100.0] * 2, [2.0] * 2)
LOWER, UPPER = [-np.inf, 0.2], [np.inf, np.inf]  # the elbow's stretch


def _walls():
    robot = finger_model()
    q0 = np.array(Q_INITIAL)
    soft = ReferenceWall(LOWER, UPPER, stiffness=20.0, damping=0.2)
    stiff = ReferenceWall(LOWER, UPPER, stiffness=2e4, damping=0.0)
    # the premise, from the linearised radius: one wall stable at 1 kHz, the other not
    assert wall_loop_radius(robot, MODEL, soft, q0) < 1.0
    assert wall_loop_radius(robot, MODEL, stiff, q0) > 1.0
    return robot, q0, soft, stiff


@pytest.mark.parametrize("cls", [LimitedPlasticController, LimitedJointSpaceController])
def test_a_wall_cannot_be_swapped_after_reset(cls):
    """Assigning another wall (or workspace wall) after reset raises; the controller keeps
    the wall its reset checked, and steps with it."""
    robot, q0, soft, stiff = _walls()
    ctrl = cls(robot, MODEL, soft)
    ctrl.reset(q0)
    with pytest.raises(AttributeError):
        ctrl.wall = stiff
    with pytest.raises(AttributeError):
        ctrl.workspace = WorkspaceWall([0.0, 0.0], 0.125)
    assert ctrl.wall is soft and ctrl.workspace is None
    tau = ctrl.step(q0, np.zeros(robot.nv), np.array([0.5, 0.0]))
    assert np.all(np.isfinite(tau))


def test_a_wall_cannot_be_edited_after_reset():
    """The wall is a value: its stiffness and its limits are read-only, so the checked
    wall cannot be made stiffer in place."""
    robot, q0, soft, _ = _walls()
    ctrl = LimitedPlasticController(robot, MODEL, soft)
    ctrl.reset(q0)
    with pytest.raises(AttributeError, match="read-only"):
        ctrl.wall.stiffness = 2e4
    with pytest.raises(ValueError):
        ctrl.wall.lower[1] = 1.0
    assert ctrl.wall.stiffness == 20.0 and ctrl.wall.lower[1] == 0.2
    ws = WorkspaceWall([0.0, 0.0], 0.125)
    with pytest.raises(AttributeError, match="read-only"):
        ws.stiffness = 1e6
    with pytest.raises(ValueError):
        ws.center[0] = 1.0


def test_another_wall_comes_in_a_new_controller_whose_reset_checks_it():
    """The way to change the wall: a new controller. The unstable wall is refused at its
    reset (named ``wall``), the stable one runs."""
    robot, q0, soft, stiff = _walls()
    with pytest.raises(ParameterError, match="unstable") as info:
        LimitedPlasticController(robot, MODEL, stiff).reset(q0)
    assert info.value.name == "wall"
    ok = LimitedPlasticController(robot, MODEL, soft)
    ok.reset(q0)
    assert np.all(np.isfinite(ok.step(q0, np.zeros(robot.nv), np.array([0.5, 0.0]))))


@pytest.mark.parametrize("cls", [LimitedPlasticController, LimitedJointSpaceController])
def test_a_model_the_wall_cannot_hold_is_refused_after_reset_and_the_old_kept(cls):
    """The wall's radius depends on the deformation model: a lighter M_d (0.05 kg, radius
    1.63 at the reset pose by the linearisation, which reset refuses) set after the reset
    is refused, named ``deformation``, and the controller keeps the checked model; a model
    the wall holds is taken. The period is read-only on every controller."""
    robot, q0, soft, _ = _walls()
    light = MaxwellModel([0.05] * 2, [100.0] * 2, [2.0] * 2)
    assert wall_loop_radius(robot, light, soft, q0) > 1.0  # the premise
    heavier = MaxwellModel([0.8] * 2, [100.0] * 2, [2.0] * 2)
    assert wall_loop_radius(robot, heavier, soft, q0) < 1.0
    ctrl = cls(robot, MODEL, soft)
    ctrl.deformation = light  # before a reset: the reset checks it (and refuses)
    with pytest.raises(ParameterError, match="wall"):
        ctrl.reset(q0)
    ctrl.deformation = MODEL
    ctrl.reset(q0)
    with pytest.raises(ParameterError, match="deformation") as err:
        ctrl.deformation = light
    assert "spectral radius 1.6" in str(err.value)
    assert ctrl.deformation is MODEL
    ctrl.deformation = heavier
    assert ctrl.deformation is heavier
    assert np.all(np.isfinite(ctrl.step(q0, np.zeros(2), np.array([0.2, 0.0]))))
    with pytest.raises(AttributeError):
        ctrl.dt = 0.01
