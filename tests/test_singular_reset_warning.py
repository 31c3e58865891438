"""The single controller and the hand word the "q at reset is inside the singularity
damping zone" warning the same way; the hand adds which fingertips and what of the loop
was checked."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control import MaxwellModel, ModelWarning, PlasticDeformationController
from maxwell_control.hand import FingertipTask, MultiFingertipController
from sim.physics.finger import finger_model
from sim.physics.hand import HandParameters, load_hand

MODEL = MaxwellModel([0.5] * 2, [100.0] * 2, [2.0] * 2)
THRESHOLD = 0.01  # m/rad, both controllers' default singular_threshold
#: the one wording, its parts named
WORDING = re.compile(
    r"q at reset is inside the singularity damping zone: sigma_min of (?P<where>.+?) is "
    r"(?P<sigma>\S+) m/rad < singular_threshold (?P<thr>\S+); the task is damped there "
    r"and (?P<loop>.+)"
)


def _sigma_xy(model: pin.Model, frame: str, q: np.ndarray) -> float:
    """sigma_min of the frame's x, y Jacobian rows (world axes), m/rad, from Pinocchio."""
    J = pin.computeFrameJacobian(
        model, model.createData(), q, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED
    )
    return float(np.linalg.svd(J[:2], compute_uv=False)[-1])


def _message(reset, q) -> str:
    with pytest.warns(ModelWarning, match="damping zone") as rec:
        reset(q)
    (warning,) = [w for w in rec if "damping zone" in str(w.message)]
    return str(warning.message)


def test_the_single_controller_and_the_hand_word_the_warning_alike():
    """A finger almost straight (elbow at 0.05 rad) at reset: the single controller and
    the hand (that finger and bent ones) give the same sentence, with sigma_min from
    Pinocchio's Jacobian; the hand's names the straight fingertip and says the bent ones'
    loop was checked alone."""
    robot = finger_model()
    q = np.array([-1.2, 0.05])
    single = WORDING.fullmatch(_message(PlasticDeformationController(robot, MODEL).reset, q))
    assert single, "the single controller's warning is not the shared wording"
    sigma = _sigma_xy(robot.model, robot.model.frames[robot.frame_id].name, q)
    assert sigma < THRESHOLD  # the premise: inside the zone
    assert single["where"] == "the task Jacobian"
    assert float(single["sigma"]) == pytest.approx(sigma, rel=5e-3)
    assert float(single["thr"]) == THRESHOLD
    assert single["loop"].startswith("the sampled loop is not checked")

    model, tips = load_hand()
    q_hand = HandParameters().q_initial()
    q_hand[1] = 0.05  # finger 1's elbow almost straight, the others bent
    hand = MultiFingertipController(model, [FingertipTask(t, MODEL) for t in tips])
    tip = WORDING.fullmatch(_message(hand.reset, q_hand))
    assert tip, "the hand's warning is not the shared wording"
    sigma_1 = _sigma_xy(model, tips[0], q_hand)
    assert sigma_1 < THRESHOLD <= min(_sigma_xy(model, t, q_hand) for t in tips[1:])
    assert tip["where"] == f"the Jacobian of fingertips {tips[:1]}"
    assert float(tip["sigma"]) == pytest.approx(sigma_1, rel=5e-3)
    assert float(tip["thr"]) == THRESHOLD
    assert tip["loop"].startswith(f"the sampled loop was checked on {tips[1:]} alone")
