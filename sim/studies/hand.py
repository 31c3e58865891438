"""Several fingertips pushed at once: the closed loop of a hand and the two-tip study.

The loop: per control step k (t_k = k dt) the controller
(:class:`maxwell_control.hand.MultiFingertipController`) sees the true state and each
fingertip's force sample at t_k (an ideal sensor: the force's task rows); its torque is
clipped at the effort limits; the plant (:class:`sim.physics.plant.Plant`, built with
``saturate=False`` because the clip happens here) integrates one period under

    tau_plant = sat(tau_cmd) + sum_i J_i(q_k)^T F_i(t_k)      (J_i: rows x, y, z of
                                                               fingertip i's true frame
                                                               Jacobian, world axes)

with no force of its own. ``Plant`` takes a force on one frame only; the fingertip forces
enter as joint torques instead. With the Section 4 plant (one 1 ms trapezoidal sub-step
per period) this is exactly what ``Plant`` does with its own frame, which also evaluates
``J^T F`` at the sub-step's start; with several sub-steps per period ``J_i`` is held over
the period (the plant's own force would re-evaluate it each sub-step).

The study (:func:`two_tip_push`): on the paper's hand (:mod:`sim.physics.hand`) finger 1
is pushed with 0.2 N along x over [0, 0.5) s and finger 2 with 0.2 N along y over
[0.3, 0.8) s; finger 3 is pushed by nobody. Each fingertip has the paper's Maxwell model
(M_d = 0.5 kg, K_d = 100 N/m, C_d = 2 N s/m per axis), so a pushed tip should rest at
C_d^-1 ∫F dt = 0.05 m along its push. The controller's hand carries one Section 4 error
(:mod:`sim.paper.section4`: friction -0.01 N m s/rad, or +20% on mass, COM position,
link length or link radius of every link), applied to the finger's parameters as for the
single finger (:func:`sim.physics.errors.apply_errors`) and so to every finger of the
hand alike; the fingers' placements on the palm are not part of the error.

The same pushes on the hand with a wrist (``wrist=True``: the palm turns on a revolute
joint 30 mm behind the finger bases, :class:`sim.physics.hand.WristParameters`) probe a
joint every fingertip shares: 7 joints for 6 task rows, so the law's generalised inverse
and null-space posture loop act, and the fingertips are coupled through the wrist. There
the mass and friction errors are applied to the Pinocchio model (every body, the palm
too; every joint, the wrist too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from maxwell_control import MaxwellModel, ParameterError
from maxwell_control.hand import FingertipTask, MultiFingertipController
from maxwell_control.robot_model import find_frame
from maxwell_control.validation import as_positive_scalar
from sim.paper.section4 import F_PAPER, FRICTION_ERROR
from sim.physics.errors import InjectedError, apply_model_errors
from sim.physics.hand import (
    HandParameters,
    WristParameters,
    hand_robot_model,
    load_hand,
    with_finger_errors,
)
from sim.physics.plant import Plant
from sim.view.markdown import markdown_table
from sim.world.forces import ConstantForce, ForceProfile

_LWA = pin.LOCAL_WORLD_ALIGNED
#: The Section 4 error cases (each alone, as Fig. 10 has them).
ERROR_CASES: dict[str, tuple[InjectedError, ...]] = {
    "friction": (FRICTION_ERROR,),
    **{kind: (InjectedError(kind, 0.2),) for kind in ("mass", "com", "length", "radius")},
    # not a Section 4 case: every error that is not kinematic, at once
    "combined": (
        FRICTION_ERROR,
        *(InjectedError(kind, 0.2) for kind in ("mass", "com", "radius")),
    ),
}
#: The error cases of the wrist hand, applied to its Pinocchio model (every body, every
#: joint): the mass and friction errors of Section 4.
WRIST_ERROR_CASES: dict[str, tuple[InjectedError, ...]] = {
    "friction": (FRICTION_ERROR,),
    "mass": (InjectedError("mass", 0.2),),
}
#: The IPL gains of the study, 1/s^2 and 1/s (see docs/hand.md for why).
G_P_HAND = 10000.0
G_V_HAND = 1000.0
#: The end criterion of the study, mm.
SETTLED_MM = 0.5
PAPER_MODEL = dict(M_d=(0.5, 0.5), K_d=(100.0, 100.0), C_d=(2.0, 2.0))


@dataclass
class HandRunResult:
    """Log of one closed-loop run of a hand; one row per control step (t_k, before it).

    Attributes:
        t: (N,) s. q: (N, nq) rad. dq: (N, nv) rad/s. tau: (N, nv) commanded N m.
        tau_applied: (N, nv) after the clip, N m. saturated: (N,) a joint was clipped.
        frames: The fingertip frames, in the controller's order.
        r_tip_true_world: Per frame, the true fingertip position (N, 3), m.
        force_world: Per frame, the force on it (N, 3), N, world axes.
        r_c_world: Per frame, the controller's reference displacement (N, m_i), m.
        r_e_model_world: Per frame, the fingertip's displacement as the controller
            measures it with its model kinematics (N, m_i), m.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    saturated: np.ndarray
    frames: tuple[str, ...]
    r_tip_true_world: dict[str, np.ndarray]
    force_world: dict[str, np.ndarray]
    r_c_world: dict[str, np.ndarray]
    r_e_model_world: dict[str, np.ndarray]
    dt: float

    def displacement_world(self, frame: str) -> np.ndarray:
        """True displacement of fingertip ``frame`` from its start, m (N, 3)."""
        r = self.r_tip_true_world[frame]
        return r - r[0]

    def impulse_world(self, frame: str) -> np.ndarray:
        """∫F dt on fingertip ``frame`` over the run (the held samples times dt), N s (3,)."""
        return self.force_world[frame].sum(axis=0) * self.dt


def hand_plant(params: HandParameters | None = None, dt_sub: float = 1e-3) -> Plant:
    """The true hand as the Section 4 plant (trapezoidal, one 1 ms sub-step per period),
    built with ``saturate=False``: :func:`simulate_hand` clips the command itself."""
    return Plant(hand_robot_model(params), dt_sub=dt_sub, saturate=False, integrator="trapezoidal")


def simulate_hand(
    controller: MultiFingertipController,
    plant: Plant,
    pushes: Mapping[str, ForceProfile],
    duration: float,
    q0,
) -> HandRunResult:
    """Run the hand's closed loop for ``duration`` s (see the module docstring).

    Args:
        controller: The hand's controller (its model may differ from the plant's).
        plant: The true hand, built with ``saturate=False`` (:func:`hand_plant`).
        pushes: Force profile per fingertip frame (N, world axes), applied at the frame's
            origin (a fingertip task's rotation rows read its moment there, zero); others
            get none.
        duration: Simulated time, s.
        q0: Initial joint positions, rad; every fingertip's equilibrium point.

    Raises:
        ParameterError: a push on a frame the controller does not control, a plant that
            saturates by itself, a bad duration.
    """
    duration = as_positive_scalar("duration", duration)
    if plant.saturate:
        raise ParameterError(
            "plant", plant, "must be built with saturate=False (simulate_hand clips the command)"
        )
    unknown = [f for f in pushes if f not in controller.frames]
    if unknown:
        raise ParameterError("pushes", unknown, f"not fingertips: {list(controller.frames)}")
    for f, prof in pushes.items():
        if not isinstance(prof, ForceProfile):
            raise ParameterError(f"pushes[{f!r}]", prof, "must be a ForceProfile")
    dt = controller.dt
    n = int(round(duration / dt))
    plant.reset(q0)
    controller.reset(plant.q)
    model = plant.model
    data = model.createData()
    fids = {f: find_frame(model, f, "the plant's model") for f in controller.frames}
    rows = {t.frame: t.rows for t in controller.tasks}
    nv = model.nv
    lim = plant.effort_limit
    log_r = {f: np.empty((n, 3)) for f in controller.frames}
    log_f = {f: np.zeros((n, 3)) for f in controller.frames}
    log_rc = {t.frame: np.empty((n, t.dim)) for t in controller.tasks}
    log_re = {t.frame: np.empty((n, t.dim)) for t in controller.tasks}
    out = {k: np.empty((n, nv)) for k in ("dq", "tau", "tau_applied")}
    qs = np.empty((n, model.nq))
    saturated = np.zeros(n, dtype=bool)
    zero3 = np.zeros(3)
    for k in range(n):
        t = k * dt
        q, dq = plant.q, plant.dq
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        tau_ext = np.zeros(nv)
        measured = {}
        for f, fid in fids.items():
            log_r[f][k] = data.oMf[fid].translation
            log_rc[f][k] = controller.reference(f).x
            if f in pushes:
                F = pushes[f](t)
                log_f[f][k] = F
                # a force at the frame's origin: its moment about it (rotation rows) is 0
                measured[f] = np.concatenate((F, zero3))[rows[f]]
                if np.any(F != 0.0):
                    J = pin.getFrameJacobian(model, data, fid, _LWA)[:3]
                    tau_ext += J.T @ F
        tau = controller.step(q, dq, measured)
        for f in fids:
            log_re[f][k] = controller.r_e_world(f)
        tau_sat = np.clip(tau, -lim, lim)
        saturated[k] = bool(np.any(tau_sat != tau))
        qs[k], out["dq"][k], out["tau"][k], out["tau_applied"][k] = q, dq, tau, tau_sat
        plant.step(tau_sat + tau_ext, zero3, dt)
    return HandRunResult(
        t=np.arange(n) * dt,
        q=qs,
        dq=out["dq"],
        tau=out["tau"],
        tau_applied=out["tau_applied"],
        saturated=saturated,
        frames=controller.frames,
        r_tip_true_world=log_r,
        force_world=log_f,
        r_c_world=log_rc,
        r_e_model_world=log_re,
        dt=dt,
    )


def hand_controller(
    errors: Sequence[InjectedError] = (FRICTION_ERROR,),
    ipl: bool = True,
    G_p: float = G_P_HAND,
    G_v: float = G_V_HAND,
    params: HandParameters | None = None,
) -> MultiFingertipController:
    """The hand's controller: one fingertip task (x, y) per finger with the paper's
    Maxwell model and the gains, on the hand with ``errors``: applied to the finger's
    parameters on the fixed-palm hand, to the Pinocchio model (every body and joint, the
    palm and wrist too: :func:`sim.physics.errors.apply_model_errors`) on a wrist hand."""
    p = params or HandParameters()
    if p.wrist is None:
        wrong = with_finger_errors(p, errors)
        model, tips = load_hand(wrong)
    else:
        model, tips = load_hand(p)
        model = apply_model_errors(model, errors)
    tasks = [FingertipTask(f, MaxwellModel(**PAPER_MODEL), ("x", "y"), G_p, G_v) for f in tips]
    return MultiFingertipController(model, tasks, ipl=ipl)


def two_tip_pushes(tips: Sequence[str]) -> dict[str, ForceProfile]:
    """Finger 1: 0.2 N along -x over [0, 0.5) s; finger 2: 0.2 N along y over [0.3, 0.8) s."""
    return {
        tips[0]: ConstantForce([-F_PAPER, 0.0], 0.0, 0.5),
        tips[1]: ConstantForce([0.0, F_PAPER], 0.3, 0.8),
    }


def two_tip_push(
    case: str = "mass",
    controller: str = "ipl",
    duration: float = 3.0,
    G_p: float = G_P_HAND,
    G_v: float = G_V_HAND,
    wrist: bool = False,
) -> dict:
    """:func:`two_tip_push_logged`'s numbers (see there)."""
    return two_tip_push_logged(case, controller, duration, G_p, G_v, wrist)[0]


def two_tip_push_logged(
    case: str = "mass",
    controller: str = "ipl",
    duration: float = 3.0,
    G_p: float = G_P_HAND,
    G_v: float = G_V_HAND,
    wrist: bool = False,
) -> tuple[dict, HandRunResult]:
    """The two-tip study for one error case and controller: its numbers (mm, s) and the
    run's logs.

    ``wrist=True`` runs it on the hand with a wrist (:class:`sim.physics.hand.WristParameters`,
    cases :data:`WRIST_ERROR_CASES` only), where every fingertip shares the wrist joint.

    Returns a dict: per pushed tip ``end_mm`` (true end displacement, x y),
    ``target_mm`` (C_d^-1 ∫F dt), ``end_error_mm`` (their distance), ``end_error_model_mm``
    (the same with the displacement the controller measures through its model kinematics,
    the paper's measure), ``settle_s`` (from when on the true error stays <= 0.5 mm) and
    ``max_dev_mm`` (largest |r_e - r_c| over the run, model kinematics: the IPL's
    tracking);
    per unpushed tip ``max_motion_mm`` (largest |true displacement| over the run);
    finger 2's largest motion before its push starts; the saturated fraction and the
    largest |commanded torque| over the effort limit.
    """
    cases = WRIST_ERROR_CASES if wrist else ERROR_CASES
    if case not in cases:
        raise ParameterError("case", case, f"must be one of {list(cases)}")
    if controller not in ("nominal", "ipl"):
        raise ParameterError("controller", controller, "must be 'nominal' or 'ipl'")
    params = HandParameters(wrist=WristParameters() if wrist else None)
    ctrl = hand_controller(cases[case], controller == "ipl", G_p, G_v, params)
    plant = hand_plant(params)
    tips = list(ctrl.frames)
    pushes = two_tip_pushes(tips)
    res = simulate_hand(ctrl, plant, pushes, duration, params.q_initial())
    C_d = np.array(PAPER_MODEL["C_d"])
    row: dict = {"hand": "wrist" if wrist else "fixed palm", "case": case}
    row.update({"controller": controller, "G_p": G_p, "G_v": G_v})
    row["duration_s"] = duration
    for f in tips:
        d = res.displacement_world(f)
        if f in pushes:
            target = res.impulse_world(f)[:2] / C_d
            err = np.linalg.norm(d[:, :2] - target, axis=1)
            over = np.flatnonzero(err > SETTLED_MM * 1e-3)
            row[f] = {
                "end_mm": (1e3 * d[-1, :2]).tolist(),
                "target_mm": (1e3 * target).tolist(),
                "end_error_mm": float(1e3 * err[-1]),
                "end_error_model_mm": float(
                    1e3 * np.linalg.norm(res.r_e_model_world[f][-1] - target)
                ),
                "settle_s": float(res.t[over[-1]] + res.dt) if over.size else 0.0,
                "max_dev_mm": float(
                    1e3 * np.linalg.norm(res.r_e_model_world[f] - res.r_c_world[f], axis=1).max()
                ),
            }
        else:
            row[f] = {"max_motion_mm": float(1e3 * np.linalg.norm(d, axis=1).max())}
    before = res.t < 0.3
    row["finger2_before_push_mm"] = float(
        1e3 * np.linalg.norm(res.displacement_world(tips[1])[before], axis=1).max()
    )
    row["saturated_fraction"] = float(res.saturated.mean())
    row["peak_torque_share"] = float(np.max(np.abs(res.tau) / plant.effort_limit))
    return row, res


#: The study's runs (case, controller, G_p 1/s^2, wrist): on the fixed palm every error
#: case with IPL and nominal control at the study's gains, and the mass case with IPL at
#: G_p = 2.5e4 (the issue's feasibility study's gain); on the wrist hand the friction and
#: mass cases, IPL at both gains and nominal.
STUDY_RUNS: tuple[tuple[str, str, float, bool], ...] = (
    *((case, c, G_P_HAND, False) for case in ERROR_CASES for c in ("ipl", "nominal")),
    ("mass", "ipl", 25000.0, False),
    *(
        (case, c, gp, True)
        for case in WRIST_ERROR_CASES
        for c, gp in (("ipl", G_P_HAND), ("ipl", 25000.0), ("nominal", G_P_HAND))
    ),
)
#: Columns of the study's table: (header, row key, fingertip or None, format).
_COLUMNS = (
    ("hand", "hand", None, "{}"),
    ("error", "case", None, "{}"),
    ("control", "controller", None, "{}"),
    ("G_p 1/s^2", "G_p", None, "{:.3g}"),
    ("tip 1 end error mm", "end_error_mm", 0, "{:.4f}"),
    ("tip 1 error, model kin. mm", "end_error_model_mm", 0, "{:.4f}"),
    ("tip 1 settle s", "settle_s", 0, "{:.3f}"),
    ("tip 1 max dev mm", "max_dev_mm", 0, "{:.3f}"),
    ("tip 2 end error mm", "end_error_mm", 1, "{:.4f}"),
    ("tip 2 error, model kin. mm", "end_error_model_mm", 1, "{:.4f}"),
    ("tip 2 settle s", "settle_s", 1, "{:.3f}"),
    ("tip 2 max dev mm", "max_dev_mm", 1, "{:.3f}"),
    ("tip 3 max motion mm", "max_motion_mm", 2, "{:.3g}"),
    ("tip 2 before its push mm", "finger2_before_push_mm", None, "{:.3g}"),
    ("saturated", "saturated_fraction", None, "{:.3f}"),
)


def study_rows(duration: float = 3.0) -> list[dict]:
    """Every run of :data:`STUDY_RUNS` (:func:`two_tip_push`), in order."""
    return [two_tip_push(case, c, duration, G_p=gp, wrist=w) for case, c, gp, w in STUDY_RUNS]


def study_table(rows: Sequence[dict]) -> str:
    """The study's rows as a Markdown table (the one in docs/hand.md)."""
    tips = HandParameters().tip_frames()
    cells = (
        [
            fmt.format(row[key] if tip is None else row[tips[tip]][key])
            for _, key, tip, fmt in _COLUMNS
        ]
        for row in rows
    )
    return markdown_table([c[0] for c in _COLUMNS], cells)


def main() -> None:
    """Print the study's table (``python -m sim.studies.hand``)."""
    print(study_table(study_rows()), end="")


if __name__ == "__main__":
    main()


__all__ = [
    "STUDY_RUNS",
    "WRIST_ERROR_CASES",
    "study_rows",
    "study_table",
    "ERROR_CASES",
    "G_P_HAND",
    "G_V_HAND",
    "HandRunResult",
    "hand_controller",
    "hand_plant",
    "simulate_hand",
    "two_tip_push",
    "two_tip_push_logged",
    "two_tip_pushes",
]
