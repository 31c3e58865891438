"""The Section 5 setup every experiment shares: the plant with stiction and joint 2's
stop, the controller's model and gains, the human push, the closed loop and the metric
helpers (reversals, deviations, records)."""

from __future__ import annotations

from typing import Any

import numpy as np

from maxwell_control import (
    MaxwellModel,
    ParameterError,
    PlasticDeformationController,
    VoigtModel,
    ZenerModel,
)
from maxwell_control.fast_planar import PlanarTwoJointController
from maxwell_control.joint_space import JointSpacePlasticController, stiction_deadband_gains
from sim.loop.runner import SimulationResult, simulate
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model
from sim.physics.friction import (
    FINGER_MAX_TORQUE,
    FINGER_STATIC,
    JointLimit,
    finger_friction,
)
from sim.physics.plant import Plant
from sim.world.contact import HumanFinger

M_D, K_D, C_D = (0.5, 0.5), (100.0, 100.0), (2.0, 2.0)
G_P, G_V = 4000.0, 520.0  # the paper's experimental gains, 1/s^2 and 1/s
CONTROLLER_VISCOUS = 0.02  # N m s/rad, the paper's experimental model value
LIMIT_X_TRAVEL = 0.025  # m: joint 2's stop is where the tip has moved this far along +x
#: Finger pad (series of pad and finger): stiffness N/m and damping N s/m (docs/section5.md).
PAD_STIFFNESS, PAD_DAMPING = 500.0, 2.0
PUSH = dict(gap=0.002, travel=0.035, t_start=0.1, t_push=1.0, t_hold=0.5, t_withdraw=0.5)
#: The human who follows the finger on to full stretch (``nominal_paper_follow``): the pad
#: travels 65 mm (past the 62.6 mm at which the tip is stretched) in 1.8 s, the same
#: peak speed as PUSH (68 vs 66 mm/s).
PUSH_FOLLOW = dict(PUSH, travel=0.065, t_push=1.8)
ZENER_K_E = (20.0, 20.0)  # N/m: the Zener baseline's equilibrium spring
V_REVERSAL = 1e-3  # m/s: hysteresis of the velocity-reversal counter
SIGMA_STRETCHED = 1e-3  # m/rad: sigma_min(J) below this counts as the stretched singularity
TIP_DEADBAND = 1e-3  # m: the joint-space IPL's stiction deadband at the tip (deadband_gains)
LIMITS_NM = np.array(FINGER_MAX_TORQUE)  # the joints' effort limits, N m (Table 2)
#: The nominal finger's tip at the start posture ``Q_INITIAL``, world frame, m (3,), read-only:
#: where the stop, the human's pad, the grip and the impacting body are placed from.
TIP_START_WORLD = finger_model().tip_position_world(Q_INITIAL)
TIP_START_WORLD.setflags(write=False)


# -- building blocks ----------------------------------------------------------------------
def controller_model():
    """The controller's finger model: nominal, viscous friction 0.02 (error -0.03)."""
    true_b = FingerParameters().links[0].viscous_friction
    err = InjectedError("friction", CONTROLLER_VISCOUS - true_b)
    return finger_model(apply_errors(FingerParameters(), [err]))


def joint2_limit_angle(x_travel: float = LIMIT_X_TRAVEL) -> float:
    """Joint 2 angle (rad) at which the tip, moved x_travel (m) along +x from the start, is."""
    p = FingerParameters()
    L1, L2 = p.links[0].length, p.links[1].length
    x, y = TIP_START_WORLD[0] + x_travel, TIP_START_WORLD[1]
    c2 = (x * x + y * y - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)
    return float(np.arccos(np.clip(c2, -1.0, 1.0)))  # the elbow branch of Q_INITIAL (q2 > 0)


def section5_plant(
    joint_limit: bool = True, dry_friction: bool = True, static_fraction: float = 0.10
) -> Plant:
    """The true finger with stiction and (optionally) joint 2's mechanical stop.

    ``static_fraction``: static friction as a fraction of each joint's maximum torque
    (:func:`sim.physics.friction.finger_friction`), used when ``dry_friction``.
    """
    limits = JointLimit([-np.inf, joint2_limit_angle()], [np.inf, np.inf]) if joint_limit else None
    friction = finger_friction(static_fraction) if dry_friction else None
    return Plant(finger_model(), friction=friction, limits=limits)


def deformation(kind: str = "maxwell"):
    if kind == "maxwell":
        return MaxwellModel(M_D, K_D, C_D)
    if kind == "voigt":
        return VoigtModel(M_D, K_D, C_D)
    if kind == "zener":
        return ZenerModel(M_D, K_D, C_D, ZENER_K_E)
    raise ParameterError("kind", kind, "must be maxwell, voigt or zener")


def deadband_gains(static_friction=FINGER_STATIC) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint IPL gains for a 1 mm stiction deadband at the tip (rad-space, 1/s^2, 1/s).

    :func:`~maxwell_control.joint_space.stiction_deadband_gains` at the start posture with
    the joints' breakaway torques (the plant's static friction, as an identification
    would give them): (22839, 16499) 1/s^2 and (1000, 1000) 1/s.
    """
    return stiction_deadband_gains(controller_model(), Q_INITIAL, static_friction, TIP_DEADBAND)


def stiff_task_gains() -> tuple[float, float]:
    """Task-space gains of the same level as :func:`deadband_gains` (geometric means)."""
    G_p, G_v = deadband_gains()
    return float(np.sqrt(np.prod(G_p))), float(np.sqrt(np.prod(G_v)))


CONTROLLER_KINDS = ("nominal", "ipl", "ipl_stiff", "joint", "joint_paper_gains")


def make_controller(kind: str, model: str = "maxwell", **kw) -> PlasticDeformationController:
    """A controller of the Section 5 set, on the controller's model.

    ``nominal`` (eq. 9), ``ipl`` (task-space IPL, eq. 12, the paper's gains 4000, 520),
    ``ipl_stiff`` (task-space IPL at :func:`stiff_task_gains`), ``joint`` (joint-space
    IPL with the per-joint :func:`deadband_gains`: the paper's proposal), and
    ``joint_paper_gains`` (joint-space IPL with (4000, 520) on both joints).
    """
    robot = controller_model()
    if kind == "joint":
        G_p, G_v = deadband_gains()
        return JointSpacePlasticController(robot, deformation(model), G_p_joint=G_p, G_v_joint=G_v)
    if kind == "joint_paper_gains":
        return JointSpacePlasticController(robot, deformation(model), G_p_joint=G_P, G_v_joint=G_V)
    if kind in ("nominal", "ipl", "ipl_stiff"):
        G_p, G_v = stiff_task_gains() if kind == "ipl_stiff" else (G_P, G_V)
        return PlanarTwoJointController(
            robot, deformation(model), ipl=kind != "nominal", G_p=G_p, G_v=G_v, **kw
        )
    raise ParameterError("kind", kind, f"must be one of {CONTROLLER_KINDS}")


def human_push(**changes: float) -> HumanFinger:
    """The human fingertip of experiment 2: its pad starts ``gap`` m before the tip.

    ``changes`` override entries of ``PUSH`` (m, s) and the pad's ``stiffness`` (N/m) and
    ``damping`` (N s/m).
    """
    p = {**PUSH, "stiffness": PAD_STIFFNESS, "damping": PAD_DAMPING}
    unknown = set(changes) - set(p)
    if unknown:
        raise ParameterError("changes", sorted(unknown), f"must be among {sorted(p)}")
    p.update(changes)
    return HumanFinger(
        TIP_START_WORLD - np.array([p["gap"], 0.0, 0.0]), (1.0, 0.0, 0.0), p["travel"],
        p["t_start"], p["t_push"], p["t_hold"], p["t_withdraw"], p["stiffness"], p["damping"],
    )  # fmt: skip


def run_loop(ctrl, plant, env, duration, sensor=None, **meta) -> SimulationResult:
    return simulate(ctrl, plant, env, duration, Q_INITIAL.copy(), meta=meta, sensor=sensor)


# -- metrics --------------------------------------------------------------------------------
def velocity_reversals(v: np.ndarray, threshold: float = V_REVERSAL) -> int:
    """Sign changes of v with hysteresis: v must cross from > +thr to < -thr or back."""
    state, count = 0, 0
    for x in v:
        s = 1 if x > threshold else (-1 if x < -threshold else 0)
        if s != 0:
            if state != 0 and s != state:
                count += 1
            state = s
    return count


def tip_velocity_world(r: SimulationResult) -> np.ndarray:
    """True tip velocity (m/s), central differences of the logged true position."""
    return np.gradient(r.r_tip_true_world, r.t, axis=0)


def deviation_mm(r: SimulationResult) -> np.ndarray:
    """|r_e (model kinematics) - r_c| per step, mm (the paper's measure)."""
    return 1e3 * np.linalg.norm(r.r_e_model_world - r.r_c_world, axis=1)


def path_deviation_mm(r: SimulationResult, stride: int = 5) -> float:
    """Largest distance of the endpoint path from the desired path (not time-synchronous), mm."""
    P, X = r.r_c_world, r.r_e_model_world[::stride]
    A, AB = P[:-1], np.diff(P, axis=0)
    L2 = np.maximum((AB**2).sum(1), 1e-30)
    worst = 0.0
    for x in X:
        s = np.clip(((x - A) * AB).sum(1) / L2, 0.0, 1.0)
        worst = max(worst, float(np.sqrt(((A + s[:, None] * AB - x) ** 2).sum(1)).min()))
    return 1e3 * worst


def make_record(scenario: str, case: str, controller: str, **values: Any) -> dict[str, Any]:
    out = {"scenario": scenario, "case": case, "controller": controller}
    for k, v in values.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.floating | np.integer | np.bool_):
            v = v.item()
        out[k] = v
    return out


def limit_contact_time(r: SimulationResult) -> float | None:
    """First time joint 2's stop pushes (s), None if never."""
    hit = r.tau_limit_peak[:, 1] > 0.0
    return float(r.t[np.argmax(hit)]) if hit.any() else None
