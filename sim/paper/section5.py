"""The paper's Section 5 experiments in simulation, and its future work, as named scenarios.

Every scenario runs in the same closed loop (:func:`sim.loop.runner.simulate`): environment ->
sensor -> controller -> plant. The Section 5 plant is the nominal finger with the
assumed harmonic-drive friction (:func:`sim.physics.friction.finger_friction`: viscous 0.05,
static 10% of each joint's maximum torque, Coulomb 0.7 of that, Stribeck velocity 0.05
rad/s) and, where the paper's hardware has it, joint 2's mechanical stop placed so the tip
stops after 0.025 m of x travel (:func:`joint2_limit_angle`). The controller's model is
the nominal finger with the paper's experimental viscous friction (0.02, 0.02) and the
gains G_p = 4000 1/s^2, G_v = 520 1/s; M_d, K_d, C_d as Fig. 5. Assumed values and their
reasons: ``docs/section5.md``.

Scenarios (each returns its runs and its metric records):

- ``fig12``: virtual F_x = F_y = 0.2 N for 0.5 s written over the sensor reading;
  nominal, task-space IPL (the paper's gains and ``ipl_stiff`` at the deadband rule's
  gain level), joint-space IPL (per-joint deadband gains, and the paper's gains); the
  IPLs again without joint 2's stop (``*_no_stop``), and the task IPL (no stop either)
  without dry friction (``ipl_no_dry_friction``) and without the static peak
  (``ipl_no_static_peak``: F_s = F_c).
- ``fig14`` (with ``fig15``, ``fig16``, ``fig14_nominal`` drawn from the same runs): a
  human fingertip pushes the tip along +x; nominal and IPL, and nominal without joint 2's
  stop with the damped (``nominal_nostop``) and the plain (``nominal_paper``) inverse of
  J, and the latter under a human who follows the finger on to full stretch
  (``nominal_paper_follow``, :data:`PUSH_FOLLOW`); the force is the pad contact force
  through the sensor model.
- ``singularity``: a push to full stretch and back, damped vs plain pseudo-inverse, the
  damped one with a workspace wall, and behind the safety guard (``damped_guarded``).
- ``joint_limit``: the push of fig14 with a virtual wall in the reference (the paper's
  gains, without stiction, and ``ipl_wall_stiff`` at the deadband rule's gain level).
- ``voigt_vs_maxwell``: a person grips the tip, moves it, holds it (a held obstacle)
  and lets go; Voigt, Maxwell, Zener.
- ``impact``: a free body hits the fingertip; Voigt, Maxwell nominal, Maxwell IPL.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from maxwell_control import (
    MaxwellModel,
    ParameterError,
    PlasticDeformationController,
    VoigtModel,
    ZenerModel,
)
from maxwell_control.joint_space import JointSpacePlasticController, stiction_deadband_gains
from maxwell_control.reference_limits import (
    LimitedPlasticController,
    ReferenceWall,
    WorkspaceWall,
)
from maxwell_control.safety import GuardSettings, SafetyGuard
from sim.loop.guarded_loop import GuardedRun, run_guarded
from sim.loop.runner import SimulationResult, simulate
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import Q_INITIAL, FingerParameters, finger_model
from sim.physics.friction import (
    FINGER_COULOMB,
    FINGER_MAX_TORQUE,
    FINGER_STATIC,
    FINGER_STRIBECK,
    FINGER_VISCOUS,
    JointFriction,
    JointLimit,
    finger_friction,
)
from sim.physics.plant import Plant
from sim.world.contact import FreeBody, HumanFinger, HumanGrip, ProfileEnvironment
from sim.world.forces import ConstantForce, ForceSequence
from sim.world.sensor import ForceSensor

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
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    x, y = tip0[0] + x_travel, tip0[1]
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
        return PlasticDeformationController(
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
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    return HumanFinger(
        tip0 - np.array([p["gap"], 0.0, 0.0]), (1.0, 0.0, 0.0), p["travel"], p["t_start"],
        p["t_push"], p["t_hold"], p["t_withdraw"], p["stiffness"], p["damping"],
    )  # fmt: skip


def _run(ctrl, plant, env, duration, sensor=None, **meta) -> SimulationResult:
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


def _rec(scenario: str, case: str, controller: str, **values: Any) -> dict[str, Any]:
    out = {"scenario": scenario, "case": case, "controller": controller}
    for k, v in values.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.floating | np.integer | np.bool_):
            v = v.item()
        out[k] = v
    return out


# -- experiment 1: virtual constant force (Figs. 11, 12) -------------------------------------
def run_virtual_force(ctrl, plant: Plant | None = None, **meta) -> SimulationResult:
    """Experiment 1's run (2 s): virtual F = (0.2, 0.2) N for 0.5 s over the sensor reading.

    ``plant``: the true finger, :func:`section5_plant` by default.
    """
    virtual = ConstantForce([0.2, 0.2], 0.0, 0.5)
    env = ProfileEnvironment(ConstantForce([0.0, 0.0], 0.0, 0.5))  # nothing touches it
    plant = section5_plant() if plant is None else plant
    return _run(ctrl, plant, env, 2.0, ForceSensor(virtual=virtual), **meta)


#: fig12's IPL controllers run again without joint 2's stop (key suffix ``_no_stop``)
NO_STOP_KINDS = ("ipl", "ipl_stiff", "joint", "joint_paper_gains")


def run_fig12() -> dict[str, SimulationResult]:
    """Experiment 1 on the finger with joint 2's stop, and its IPL runs without the stop.

    The issue's experiment 1 names no stop, but the desired end (X = Y = 0.05 m) needs
    q2 = 54.7 deg, beyond the stop of experiment 2 (62.3 deg): with the stop no controller
    gets closer than :func:`stop_floor_mm`. The ``*_no_stop`` runs measure the IPLs over the
    whole run (nominal does not move, so the stop changes nothing for it).
    """
    runs = {
        kind: run_virtual_force(make_controller(kind), scenario="fig12", controller=kind)
        for kind in CONTROLLER_KINDS
    }
    for kind in NO_STOP_KINDS:
        key = f"{kind}_no_stop"
        runs[key] = run_virtual_force(
            make_controller(kind), section5_plant(joint_limit=False), scenario="fig12",
            controller=key,
        )  # fmt: skip
    # the cause, without the stop: no dry friction at all (viscous only), and Coulomb
    # friction without its static peak (F_s = F_c)
    runs["ipl_no_dry_friction"] = run_virtual_force(
        make_controller("ipl"), section5_plant(joint_limit=False, dry_friction=False),
        scenario="fig12", controller="ipl_no_dry_friction",
    )  # fmt: skip
    coulomb = JointFriction(FINGER_VISCOUS, FINGER_COULOMB, FINGER_COULOMB, FINGER_STRIBECK)
    runs["ipl_no_static_peak"] = run_virtual_force(
        make_controller("ipl"), Plant(finger_model(), friction=coulomb), scenario="fig12",
        controller="ipl_no_static_peak",
    )  # fmt: skip
    return runs


def max_dev_before_limit_mm(r: SimulationResult) -> float:
    """Largest |r_e - r_c| (mm) before joint 2's stop first pushes (the whole run if never)."""
    t_lim = limit_contact_time(r)
    dev = deviation_mm(r)
    return float(dev[r.t < t_lim].max() if t_lim is not None else dev.max())


def stop_floor_mm(target_world) -> float:
    """Distance (mm) from a tip position (m, world, from the base) to the tip positions
    joint 2's stop allows.

    With q2 held at or above the stop angle (the elbow branch of the start), the tip lies
    within ``R = sqrt(L1^2 + L2^2 + 2 L1 L2 cos q2_lim)`` of the base, so no controller
    gets closer than ``max(0, |target| - R)`` to a target outside that disc.
    """
    links = FingerParameters().links
    L1, L2 = links[0].length, links[1].length
    R = np.sqrt(L1 * L1 + L2 * L2 + 2.0 * L1 * L2 * np.cos(joint2_limit_angle()))
    return 1e3 * max(0.0, float(np.linalg.norm(np.asarray(target_world)[:2])) - R)


_FIG12_CASE = {
    "stop": "virtual_force_no_stop",
    "dry_friction": "virtual_force_no_dry_friction",
    "static_peak": "virtual_force_no_static_peak",
}


def metrics_fig12(runs: dict[str, SimulationResult]) -> list[dict[str, Any]]:
    out = []
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    for kind, r in runs.items():
        dev = deviation_mm(r)
        desired = np.linalg.norm(r.r_c_world[-1])
        moved = np.linalg.norm(r.r_e_true_world[-1])
        moving = np.abs(r.dq) > 1e-6
        start = [
            float(r.t[np.argmax(moving[:, j])]) if moving[:, j].any() else None for j in (0, 1)
        ]
        out.append(
            _rec(
                "fig12", _FIG12_CASE.get(kind.rsplit("_no_", 1)[-1], "virtual_force"), kind,
                travel_fraction=moved / desired, max_dev_mm=dev.max(),
                max_dev_before_limit_mm=max_dev_before_limit_mm(r),
                limit_contact_s=limit_contact_time(r),
                end_dev_mm=dev[-1], stop_floor_mm=stop_floor_mm(tip0[:2] + r.r_c_world[-1]),
                path_dev_mm=path_deviation_mm(r), final_true_m=r.r_e_true_world[-1],
                desired_final_m=r.r_c_world[-1], joint_start_s=start,
                max_abs_tau_nm=np.abs(r.tau).max(axis=0),
            )
        )  # fmt: skip
    return out


# -- experiment 2: a human finger pushes (Figs. 13-16) ---------------------------------------
def run_push(
    ctrl, plant: Plant | None = None, env=None, sensor: ForceSensor | None = None, **meta
) -> SimulationResult:
    """Experiment 2's run: ``env`` (:func:`human_push` by default) until 0.2 s after its end.

    ``plant``: the true finger, :func:`section5_plant` by default; ``sensor``: an ideal
    :class:`~sim.world.sensor.ForceSensor` (no noise, no bias) by default.
    """
    env = human_push() if env is None else env
    plant = section5_plant() if plant is None else plant
    sensor = ForceSensor() if sensor is None else sensor
    return _run(ctrl, plant, env, env.end_time + 0.2, sensor, **meta)


def run_fig14() -> dict[str, SimulationResult]:
    runs = {
        kind: run_push(make_controller(kind), scenario="fig14", controller=kind)
        for kind in ("nominal", "ipl")
    }
    # the paper's nominal run passes the stretched configuration, which joint 2's stop
    # forbids: the same push without the stop shows where nominal control goes
    no_stop = section5_plant(joint_limit=False)
    runs["nominal_nostop"] = run_push(
        make_controller("nominal"), no_stop, scenario="fig14", controller="nominal_nostop"
    )
    # and as the paper ran it: no singularity handling either (the plain inverse of J)
    runs["nominal_paper"] = run_push(
        make_controller("nominal", singular_threshold=0.0), section5_plant(joint_limit=False),
        scenario="fig14", controller="nominal_paper",
    )  # fmt: skip
    # the paper's nominal run passed the singular configuration while the person pushed:
    # the same controller and plant under a human who keeps pushing on to full stretch
    follow = human_push(**PUSH_FOLLOW)
    runs["nominal_paper_follow"] = run_push(
        make_controller("nominal", singular_threshold=0.0), section5_plant(joint_limit=False),
        follow, scenario="fig14", controller="nominal_paper_follow",
    )  # fmt: skip
    # the same push with the damped inverse, nominal and IPL (no stop either): what is the
    # push's doing (reaching the stretch) and what the plain inverse's (the vibration)
    for kind in ("nominal", "ipl"):
        runs[f"{kind}_follow"] = run_push(
            make_controller(kind), section5_plant(joint_limit=False), follow,
            scenario="fig14", controller=f"{kind}_follow",
        )  # fmt: skip
    return runs


def push_of(kind: str) -> HumanFinger:
    """The human push a fig14 / joint_limit run used (:data:`PUSH_FOLLOW` for ``*_follow``)."""
    return human_push(**PUSH_FOLLOW) if kind.endswith("_follow") else human_push()


def limit_contact_time(r: SimulationResult) -> float | None:
    """First time joint 2's stop pushes (s), None if never."""
    hit = r.tau_limit_peak[:, 1] > 0.0
    return float(r.t[np.argmax(hit)]) if hit.any() else None


def contact_losses(force: np.ndarray) -> int:
    """How often a contact force (N) drops from > 0 to 0: the contact is lost."""
    on = np.asarray(force) > 0.0
    return int(np.count_nonzero(on[:-1] & ~on[1:]))


TORQUE_JUMP_FRACTION = 0.25  # a step of the applied torque above this x the joint's limit


def torque_jumps(tau_applied: np.ndarray) -> int:
    """Control periods whose applied torque (N m, (N, nv)) steps by more than
    ``TORQUE_JUMP_FRACTION`` of a joint's effort limit (Table 2) on some joint."""
    step = np.abs(np.diff(tau_applied, axis=0))
    return int(np.count_nonzero(np.any(step > TORQUE_JUMP_FRACTION * LIMITS_NM, axis=1)))


def stick_slip_cycles(dq: np.ndarray, min_stick_steps: int = 5, v_stuck: float = 1e-6) -> int:
    """Stick -> slip transitions: every joint below ``v_stuck`` (rad/s) for at least
    ``min_stick_steps`` log steps, then some joint moving."""
    stuck = np.all(np.abs(dq) < v_stuck, axis=1)
    count, run = 0, 0
    for s in stuck:
        if s:
            run += 1
        else:
            if run >= min_stick_steps:
                count += 1
            run = 0
    return count


def breakaway_force_n(r: SimulationResult, t_from: float) -> float | None:
    """Contact force x (N) when the tip first moves (any |dq| > 1e-6 rad/s) after t_from."""
    moving = (r.t >= t_from) & np.any(np.abs(r.dq) > 1e-6, axis=1)
    return float(r.force_true_world[np.argmax(moving), 0]) if moving.any() else None


def metrics_fig14(runs: dict[str, SimulationResult], scenario: str = "fig14"):
    out = []
    q2_lim = joint2_limit_angle()
    for kind, r in runs.items():
        env = push_of(kind)
        push = (r.t >= env.t_start) & (r.t < env.t_release)
        t_lim = limit_contact_time(r)
        before = push & (r.t < t_lim) if t_lim is not None else push
        v = tip_velocity_world(r)
        fx = r.force_true_world[:, 0]
        singular = r.sigma_min < SIGMA_STRETCHED
        t_sing = float(r.t[np.argmax(singular)]) if singular.any() else None
        pre = push & (r.t < t_sing) if t_sing is not None else push  # pushed, not yet stretched
        out.append(
            _rec(
                scenario, "human_push", kind,
                velocity_reversals=velocity_reversals(v[before, 0]),
                velocity_reversals_push=velocity_reversals(v[push, 0]),
                velocity_reversals_run=velocity_reversals(v[:, 0]),
                contact_losses_push=contact_losses(fx[push]),
                torque_jumps_push=torque_jumps(r.tau_applied[push]),
                saturated_fraction_push=float(np.mean(r.saturated[push])),
                stick_slip_cycles_push=stick_slip_cycles(r.dq[push]),
                breakaway_force_n=breakaway_force_n(r, env.t_start),
                velocity_reversals_push_before_stretch=velocity_reversals(v[pre, 0]),
                velocity_reversals_push_after_stretch=velocity_reversals(v[push & ~pre, 0]),
                contact_losses_push_before_stretch=contact_losses(fx[pre]),
                stretched_s=t_sing, stretched_while_pushed=bool(np.any(singular & push)),
                push_travel_m=env.travel, release_s=env.t_release,
                saturated_fraction=r.saturated_fraction,
                max_abs_tau_cmd_nm=np.abs(r.tau).max(axis=0),
                peak_force_n=fx[before].max(), peak_force_push_n=fx[push].max(),
                peak_measured_force_n=np.linalg.norm(r.force_world[before], axis=1).max(),
                limit_contact_s=t_lim, x_travel_at_limit_m=(
                    float(r.r_e_true_world[r.t == t_lim, 0][0]) if t_lim is not None else None
                ),
                max_x_travel_m=r.r_e_true_world[:, 0].max(),
                min_sigma_m_per_rad=r.sigma_min.min(),
                min_q2_deg=np.degrees(r.q[:, 1].min()), q2_limit_deg=np.degrees(q2_lim),
                peak_limit_torque_nm=r.tau_limit_peak[:, 1].max(),
                ref_robot_gap_end_mm=deviation_mm(r)[-1],
                ref_robot_gap_release_mm=deviation_mm(r)[np.searchsorted(r.t, env.t_release)],
                final_true_m=r.r_e_true_world[-1],
            )
        )  # fmt: skip
    return out


# -- future work: singularities --------------------------------------------------------------
STRETCH_MARGIN = 0.002  # m: the reference's workspace wall, inside the reach L1 + L2
SINGULAR_PUSH = ForceSequence([((0.3, 0.0), 1.0), ((-0.3, 0.0), 0.75)])


def run_singularity() -> dict[str, SimulationResult]:
    runs = {}
    for case, thr in (("damped", 0.01), ("plain", 0.0)):
        ctrl = make_controller("ipl", singular_threshold=thr)
        runs[case] = _run(
            ctrl, section5_plant(joint_limit=False, dry_friction=False), SINGULAR_PUSH, 3.5,
            ForceSensor(),
            scenario="singularity", controller=case,
        )  # fmt: skip
    # the reference kept out of the stretched configuration: a workspace wall 2 mm inside
    # the reach L1 + L2 (sigma_min(J) stays above the damping threshold there)
    links = FingerParameters().links
    ws = WorkspaceWall([0.0, 0.0], links[0].length + links[1].length, margin=STRETCH_MARGIN)
    ctrl = LimitedPlasticController(
        controller_model(), deformation(), None, G_p=G_P, G_v=G_V, workspace=ws
    )
    runs["damped_wall"] = _run(
        ctrl, section5_plant(joint_limit=False, dry_friction=False), SINGULAR_PUSH, 3.5,
        ForceSensor(), scenario="singularity", controller="damped_wall",
    )  # fmt: skip
    # the damped inverse behind the library's safety guard, as a real finger would run it:
    # the emitted torque is clipped, rate-limited, and the reference kept on a leash
    guard = SafetyGuard(make_controller("ipl", singular_threshold=0.01), guarded_settings())
    runs["damped_guarded"] = run_guarded(
        guard, section5_plant(joint_limit=False, dry_friction=False),
        lambda t: np.asarray(SINGULAR_PUSH(t), dtype=float), 3.5, Q_INITIAL.copy(),
    )  # fmt: skip
    return runs


#: The safety guard of the ``damped_guarded`` case: clipping at the effort limits, the
#: anti-windup leash (0.5 mm) and a torque rate limit of 20 N m/s (0.02 N m per period,
#: a tenth of joint 2's limit); every other protection off (no force here to tare).
GUARD_RATE = 20.0  # N m/s


def guarded_settings() -> GuardSettings:
    return dataclasses.replace(
        GuardSettings.off(), saturate=True, windup_leash=5e-4, max_torque_rate=GUARD_RATE
    )


def metrics_guarded_singularity(r: GuardedRun) -> dict[str, Any]:
    """The singularity record of a :func:`sim.loop.guarded_loop.run_guarded` run.

    The torque is the emitted one.
    """
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    v = np.gradient(r.tip_world, r.t, axis=0)
    return _rec(
        "singularity", "stretch", "damped_guarded",
        min_sigma_m_per_rad=r.sigma_min.min(),
        max_reach_m=np.linalg.norm(r.tip_world[:, :2], axis=1).max(),
        min_q2_deg=np.degrees(np.abs(r.q[:, 1]).min()),
        max_abs_tau_cmd_nm=np.abs(r.tau).max(axis=0), finite=r.all_finite,
        limited_fraction=r.limited_steps / len(r.t),
        max_torque_step_nm=np.abs(np.diff(r.tau, axis=0)).max(axis=0),
        torque_jumps=torque_jumps(r.tau),
        velocity_reversals=velocity_reversals(v[:, 0]) + velocity_reversals(v[:, 1]),
        max_tip_speed_mps=np.linalg.norm(v, axis=1).max(),
        final_true_m=(r.tip_world[-1] - tip0)[:2], desired_final_m=r.r_c_world[-1],
        final_q2_deg=np.degrees(r.q[-1, 1]),
    )  # fmt: skip


def metrics_singularity(runs):
    out = []
    for case, r in runs.items():
        if isinstance(r, GuardedRun):
            out.append(metrics_guarded_singularity(r))
            continue
        v = tip_velocity_world(r)
        after = r.t >= SINGULAR_PUSH.end_time + 0.75
        dq_after = np.abs(r.dq[r.t >= SINGULAR_PUSH.end_time]).max()
        out.append(
            _rec(
                "singularity", "stretch", case,
                min_sigma_m_per_rad=r.sigma_min.min(),
                min_q2_deg=np.degrees(np.abs(r.q[:, 1]).min()),
                max_abs_tau_cmd_nm=np.abs(r.tau).max(axis=0), finite=bool(np.isfinite(r.tau).all()),
                saturated_fraction=r.saturated_fraction,
                max_abs_tau_applied_nm=np.abs(r.tau_applied).max(axis=0),
                velocity_reversals=velocity_reversals(v[:, 0]) + velocity_reversals(v[:, 1]),
                max_tip_speed_mps=np.linalg.norm(v, axis=1).max(),
                torque_jumps=torque_jumps(r.tau_applied),
                max_dev_after_mm=deviation_mm(r)[after].max(),
                max_joint_speed_recovery_rad_s=dq_after,
                final_true_m=r.r_e_true_world[-1], desired_final_m=r.r_c_world[-1],
                final_q2_deg=np.degrees(r.q[-1, 1]),
            )
        )  # fmt: skip
    return out


# -- future work: joint limits in the reference ------------------------------------------------
def reference_wall() -> ReferenceWall:
    """Joint 2's stop (and nothing else) as a wall of the reference, 3 deg margin."""
    return ReferenceWall([-np.inf, joint2_limit_angle()], [np.inf, np.inf])


def walled_controller(G_p=G_P, G_v=G_V) -> LimitedPlasticController:
    """Task-space IPL with :func:`reference_wall` (gains 1/s^2, 1/s; the paper's by default)."""
    return LimitedPlasticController(
        controller_model(), deformation(), reference_wall(), G_p=G_p, G_v=G_v
    )


def run_joint_limit() -> dict[str, SimulationResult]:
    meta = {"scenario": "joint_limit"}
    return {
        "ipl_wall": run_push(walled_controller(), controller="ipl_wall", **meta),
        # without dry friction: what is left of the gap is not the stiction deadband
        "ipl_wall_viscous": run_push(
            walled_controller(),
            section5_plant(dry_friction=False),
            controller="ipl_wall_viscous",
            **meta,
        ),  # fmt: skip
        # the task gains of the deadband rule (stiff_task_gains)
        "ipl_wall_stiff": run_push(
            walled_controller(*stiff_task_gains()), controller="ipl_wall_stiff", **meta
        ),
    }


# -- baselines: Voigt and Zener through the same machinery ----------------------------------
#: A person grips the fingertip, moves it 20 mm along +x in 0.5 s, holds it still for 1 s
#: (the held obstacle) and lets go; the grip is as stiff and damped as the finger pad.
GRIP = dict(travel=0.02, t_start=0.1, t_move=0.5, t_hold=1.0)


def human_grip() -> HumanGrip:
    """:data:`GRIP` on the tip at the start posture (a two-sided pinch, :class:`HumanGrip`)."""
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    return HumanGrip(tip0, (1.0, 0.0, 0.0), stiffness=PAD_STIFFNESS, damping=PAD_DAMPING, **GRIP)


AFTER_RELEASE = 2.0  # s: Voigt's free return (damping ratio 0.14) settles to ~2%


def run_voigt_vs_maxwell() -> dict[str, SimulationResult]:
    """Grip, move, hold, let go (:func:`human_grip`): Voigt, Maxwell and Zener with IPL.

    The comparison is of the deformation models, so the finger has its viscous friction
    but no stiction (the paper's gains, 4000 1/s^2, 520 1/s). The ``*_stiction`` keys are
    the same runs on the Section 5 plant with stiction, whose IPL deadband (4-6 mm at the
    tip) and hunting overlay the models' behaviour.
    """
    runs = {}
    for model in ("voigt", "maxwell", "zener"):
        for dry, key in ((False, model), (True, f"{model}_stiction")):
            env = human_grip()
            runs[key] = _run(
                make_controller("ipl", model), section5_plant(dry_friction=dry), env,
                env.end_time + AFTER_RELEASE, ForceSensor(), scenario="voigt_vs_maxwell",
                controller=key,
            )  # fmt: skip
    return runs


def metrics_voigt_vs_maxwell(runs):
    """The grip's force on the tip, x (N): +x holds the tip out against a pull back
    towards r_0, which is the tip's reaction on the held grip (equal and opposite).

    ``reaction_force_hold_n`` is the mean over the second half of the hold (stiction makes
    the IPL hunt, so one sample is not the force), with its min-max range;
    ``reaction_force_end_n`` the sample just before the grip lets go;
    ``ref_robot_gap_release_mm`` |r_c - r_e| then.
    """
    env = human_grip()
    out = []
    for model, r in runs.items():
        late = (r.t >= env.t_hold_start + 0.5 * env.t_hold) & (r.t < env.t_release)
        i_end = np.searchsorted(r.t, env.t_release) - 1
        i_hold = np.searchsorted(r.t, env.t_hold_start)
        fx = r.force_true_world[:, 0]
        x_hold = float(r.r_e_true_world[late, 0].mean())
        out.append(
            _rec(
                "voigt_vs_maxwell", "grip_hold_release", model,
                reaction_force_hold_start_n=fx[i_hold],
                reaction_force_hold_n=fx[late].mean(),
                reaction_force_hold_range_n=np.array([fx[late].min(), fx[late].max()]),
                reaction_force_end_n=fx[i_end],
                measured_force_hold_n=r.force_world[late, 0].mean(),
                x_hold_m=x_hold, K_d_x_hold_n=K_D[0] * x_hold,
                K_e_x_hold_n=ZENER_K_E[0] * x_hold,
                grip_travel_m=env.travel,
                ref_robot_gap_release_mm=deviation_mm(r)[i_end],
                peak_force_n=np.abs(fx).max(),
                limit_contact_s=limit_contact_time(r),
                final_displacement_m=r.r_e_true_world[-1],
                final_distance_m=np.linalg.norm(r.r_e_true_world[-1]),
            )
        )  # fmt: skip
    return out


# -- future work: impact absorption (catching) -------------------------------------------------
IMPACT = dict(mass=0.05, speed=0.3, gap=0.001, stiffness=2000.0, damping=1.0)


def impact_body() -> FreeBody:
    tip0 = finger_model().tip_position_world(Q_INITIAL)
    n = np.array([0.0, 1.0, 0.0])  # the body comes from -y, moving +y (across the distal link)
    return FreeBody(
        IMPACT["mass"], tip0 - IMPACT["gap"] * n, IMPACT["speed"] * n, n,
        IMPACT["stiffness"], IMPACT["damping"],
    )  # fmt: skip


def run_impact() -> dict[str, SimulationResult]:
    runs = {}
    for case, kind, model in (("voigt", "ipl", "voigt"), ("maxwell_nominal", "nominal", "maxwell"),
                              ("maxwell_ipl", "ipl", "maxwell")):  # fmt: skip
        runs[case] = _run(
            make_controller(kind, model), section5_plant(), impact_body(), 0.6,
            ForceSensor(), scenario="impact", controller=case,
        )  # fmt: skip
    # what does absorb it: the virtual mass M_d matched to the body's mass
    md = (IMPACT["mass"], IMPACT["mass"])
    ctrl = PlasticDeformationController(
        controller_model(), MaxwellModel(md, K_D, C_D), ipl=True, G_p=G_P, G_v=G_V
    )
    runs["maxwell_ipl_light"] = _run(
        ctrl, section5_plant(), impact_body(), 0.6, ForceSensor(), scenario="impact",
        controller="maxwell_ipl_light", M_d=list(md),
    )  # fmt: skip
    return runs


def metrics_impact(runs):
    out = []
    n = np.array([0.0, 1.0])
    for case, r in runs.items():
        v_body = r.env_state[:, 3:5] @ n
        out.append(
            _rec(
                "impact", "free_body", case,
                peak_force_n=np.linalg.norm(r.force_true_world, axis=1).max(),
                rebound_speed_mps=-v_body[-1], body_speed_in_mps=IMPACT["speed"],
                tip_final_displacement_m=r.r_e_true_world[-1],
                tip_final_along_normal_m=float(r.r_e_true_world[-1] @ n),
                contact_time_s=float(np.count_nonzero(
                    np.linalg.norm(r.force_true_world, axis=1) > 0) * r.meta["dt"]),
            )
        )  # fmt: skip
    return out


# -- registry ---------------------------------------------------------------------------------
def metrics_fig16(r: SimulationResult) -> dict[str, Any]:
    """Fig. 16 (the IPL run of fig14): joint 2 reaches its stop; y leaves the desired path."""
    env = human_push()
    t_lim = limit_contact_time(r)
    i_rel = np.searchsorted(r.t, env.t_release)
    y_dev = 1e3 * np.abs(r.r_e_true_world[:, 1] - r.r_c_world[:, 1])
    before = r.t < t_lim if t_lim is not None else np.ones(len(r.t), bool)
    i_lim = int(np.argmax(r.t == t_lim)) if t_lim is not None else None
    return _rec(
        "fig16", "human_push", "ipl",
        limit_contact_s=t_lim, q2_limit_deg=np.degrees(joint2_limit_angle()),
        q2_at_limit_deg=np.degrees(r.q[i_lim, 1]) if i_lim is not None else None,
        x_travel_at_limit_m=r.r_e_true_world[i_lim, 0] if i_lim is not None else None,
        y_dev_before_limit_mm=y_dev[before].max(), y_dev_release_mm=y_dev[i_rel],
        ref_robot_gap_release_mm=deviation_mm(r)[i_rel],
        min_q2_deg=np.degrees(r.q[:, 1].min()),
    )  # fmt: skip


def _fig14_records(runs):
    return metrics_fig14(runs) + [metrics_fig16(runs["ipl"])]


def _joint_limit_records(runs):
    recs = metrics_fig14(runs, scenario="joint_limit")
    for r in recs:
        r["case"] = "human_push_wall"
    return recs


SCENARIOS: dict[str, tuple[Callable[[], dict], Callable[[dict], list]]] = {
    "fig12": (run_fig12, metrics_fig12),
    "fig14": (run_fig14, _fig14_records),
    "singularity": (run_singularity, metrics_singularity),
    "joint_limit": (run_joint_limit, _joint_limit_records),
    "voigt_vs_maxwell": (run_voigt_vs_maxwell, metrics_voigt_vs_maxwell),
    "impact": (run_impact, metrics_impact),
}


def run_scenario(name: str) -> tuple[dict[str, SimulationResult], list[dict[str, Any]]]:
    """Run one Section 5 scenario: (runs by controller/case, metric records)."""
    if name not in SCENARIOS:
        raise ParameterError("scenario", name, f"must be one of {list(SCENARIOS)}")
    run, metrics = SCENARIOS[name]
    runs = run()
    records = metrics(runs)
    for rec in records:  # what no run may hide: a clipped sensor, an unconverged solve
        meta = getattr(runs[rec["controller"]], "meta", {})  # a GuardedRun has none
        rec["sensor_clipped_steps"] = meta.get("sensor_clipped_steps")
        rec["friction_unconverged_solves"] = meta.get("friction_unconverged_solves")
        rec["max_reference_ik_residual_m"] = meta.get("max_reference_ik_residual_m")
    return runs, records
