"""Every hand by name in the plant: one fingertip pushed, the others left alone.

For each hand of :data:`sim.physics.hands.HAND_NAMES`, with the exact model and with +20%
on every body's mass in the controller's model (:func:`sim.physics.errors.
apply_model_errors`): the first fingertip is pushed with :data:`PUSH_N` = 0.1 N for
:data:`PUSH_S` = 0.2 s along its most mobile direction at the initial posture (the first
left singular vector of its task Jacobian's position rows, in world axes), IPL with the
hand's default gains, :data:`DURATION_S` = 0.8 s in the plant (:meth:`NamedHand.plant`,
:func:`sim.studies.hand.simulate_hand`). Its Maxwell model (0.5 kg, 100 N/m, 2 N s/m)
rests at C_d^-1 ∫F dt = 10 mm along the push; at 0.8 s the model itself is at 9.514 mm.

Columns: the sampled loop's spectral radius at reset (IPL); the pushed tip's displacement
along the push at the end and the model's (its reference, stepped here by the model's own
transition, :meth:`~maxwell_control.deformation.DeformationModel.transition`); the largest
|true - model| along the push and the largest motion off the push line over the run; the
other fingertips' largest motion; the largest |torque| over its effort limit.
``python -m sim.studies.hands`` prints the table of ``docs/hand.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError
from sim.physics.errors import InjectedError, apply_model_errors
from sim.physics.hands import HAND_NAMES, NamedHand, load_hand_by_name
from sim.studies.hand import HandRunResult, simulate_hand
from sim.view.markdown import markdown_table
from sim.world.forces import ConstantForce

PUSH_N = 0.1
PUSH_S = 0.2
DURATION_S = 0.8
ERRORS = (None, "mass")


def push_direction(hand: NamedHand) -> np.ndarray:
    """The first fingertip's most mobile direction at q0 (unit, world axes, (3,))."""
    m = hand.model
    fid = m.getFrameId(hand.tips[0])
    J = pin.computeFrameJacobian(m, m.createData(), hand.q0, fid, pin.LOCAL_WORLD_ALIGNED)
    rows = ["xyz".index(r) for r in hand.task_rows]
    d = np.zeros(3)
    d[rows] = np.linalg.svd(J[:3][rows])[0][:, 0]
    return d


def push_run(name: str, error: str | None = None) -> tuple[dict, HandRunResult]:
    """One run (see the module): its row of numbers (mm, s) and its logs."""
    if error not in ERRORS:
        raise ParameterError("error", error, f"must be one of {list(ERRORS)}")
    hand = load_hand_by_name(name)
    model = (
        hand.model if error is None else apply_model_errors(hand.model, [InjectedError(error, 0.2)])
    )
    ctrl = hand.controller(model=model)
    plant = hand.plant()
    d = push_direction(hand)
    res = simulate_hand(
        ctrl, plant, {hand.tips[0]: ConstantForce(PUSH_N * d, 0.0, PUSH_S)}, DURATION_S, hand.q0
    )
    along_model = _model_response(hand, res.t)
    disp = res.displacement_world(hand.tips[0])
    along = disp @ d
    others = [np.linalg.norm(res.displacement_world(t), axis=1).max() for t in hand.tips[1:]]
    row = {
        "hand": name,
        "error": "none" if error is None else "mass +20%",
        "rho_ipl": ctrl.loop_spectral_radius,
        "end_mm": 1e3 * float(along[-1]),
        "model_end_mm": 1e3 * float(along_model[-1]),
        "rest_mm": 1e3
        * float(np.linalg.norm(res.impulse_world(hand.tips[0])) / hand.maxwell_per_axis[2]),
        "max_dev_mm": 1e3 * float(np.abs(along - along_model).max()),
        "off_line_mm": 1e3 * float(np.linalg.norm(disp - np.outer(along, d), axis=1).max()),
        "others_mm": 1e3 * float(max(others)) if others else float("nan"),
        "peak_torque_share": float(np.max(np.abs(res.tau) / plant.effort_limit)),
    }
    return row, res


def _model_response(hand: NamedHand, t: np.ndarray) -> np.ndarray:
    """One axis of the fingertip's Maxwell model under the push, at the samples t (m)."""
    model = hand.deformation()
    dt = float(t[1] - t[0])
    phi, gamma = model.transition(dt)
    n = model.dim
    s = np.zeros(phi.shape[0])
    F = np.zeros(n)
    out = np.empty(len(t))
    for k, tk in enumerate(t):
        out[k] = s[0]
        F[0] = PUSH_N if tk < PUSH_S else 0.0
        s = phi @ s + gamma @ F
    return out


def study(names: Sequence[str] = HAND_NAMES) -> list[tuple[dict, HandRunResult]]:
    """Every hand, exact model then mass error: (row, logs) each."""
    return [push_run(n, e) for n in names for e in ERRORS]


_COLUMNS = (
    ("hand", "hand", "{}"),
    ("controller's model", "error", "{}"),
    ("loop radius (IPL)", "rho_ipl", "{:.5f}"),
    ("tip end mm", "end_mm", "{:.4f}"),
    ("model end mm", "model_end_mm", "{:.4f}"),
    ("rest C_d^-1 ∫F dt mm", "rest_mm", "{:.4f}"),
    ("max abs(tip - model) mm", "max_dev_mm", "{:.3g}"),
    ("max off the push line mm", "off_line_mm", "{:.3g}"),
    ("other tips max motion mm", "others_mm", "{:.3g}"),
    ("peak abs(torque) / effort limit", "peak_torque_share", "{:.3f}"),
)


def study_table(rows: Sequence[dict]) -> str:
    """The rows as the Markdown table of docs/hand.md (``nan``: no other fingertip)."""
    cells = (
        ["-" if isinstance(row[k], float) and np.isnan(row[k]) else f.format(row[k])
         for _, k, f in _COLUMNS]
        for row in rows
    )  # fmt: skip
    return markdown_table([c[0] for c in _COLUMNS], cells)


def main() -> None:
    """Print the table (``python -m sim.studies.hands``)."""
    print(study_table([row for row, _ in study()]), end="")


if __name__ == "__main__":
    main()


__all__ = ["DURATION_S", "PUSH_N", "PUSH_S", "push_direction", "push_run", "study", "study_table"]
