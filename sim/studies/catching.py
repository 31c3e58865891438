"""Catching, as a study: a 20 or 50 g ball at 1-3 m/s into a fingertip of the paper's hand.

The hand is the paper's (:mod:`sim.physics.hand`: three fingers on a fixed palm, in
horizontal planes 30 mm apart along z). The ball (:mod:`sim.world.ball`, radius
:data:`BALL_RADIUS`) flies in the plane of finger 2 (z = 0), head-on at its fingertip
along -x (along the distal link, towards the palm), its centre on the tip's centre line;
it starts :data:`START_GAP` from contact. Fingers 1 and 3 (z = -/+30 mm) can never touch
it: R + r = 27 mm < 30 mm, and their link cylinders (radius 8 mm) stay at
|z| >= 22 mm > R. **Gravity is off** (the ball moves in the horizontal plane, as on a
frictionless table; gravity along -z would do no work on the planar motion and no
vertical force is modelled). The contact (:class:`sim.world.ball.SphereContact`):
k = 2000 N/m, c = 1 N s/m (the Section 5 impact experiment's soft surface), fingertip
spheres of r = 7 mm (the distal link's radius), the force never pulls.

The loop, per control step k (dt = 1 ms): the controller sees the true joint state and,
per fingertip, the mean contact force over the previous period (an ideal, box-filtered
sensor: its ∫F dt is the true impulse, one period late); its torque is clipped at the
effort limits; ball and hand are then integrated in lockstep over the period at the
sub-step :data:`SUB_STEP` (:class:`sim.world.ball.BallHandWorld`; the plant is
:class:`sim.physics.plant.Plant`, trapezoidal, ``saturate=False``). A contact lasts
~10 ms, ~200 sub-steps; halving the sub-step changes the table's numbers by little
(``tests/test_catching.py``).

Controllers (:class:`maxwell_control.hand.MultiFingertipController`, one (x, y) task per
fingertip, every fingertip with the same model): ``voigt`` (impedance, :class:`VoigtModel`,
with the IPL), ``nominal`` (Maxwell, eq. 9), ``ipl`` (Maxwell, eq. 12). The controller's
hand carries the Section 4 friction error (-0.01 N m s/rad on every joint), as in
:mod:`sim.studies.hand`. K_d = 100 N/m and C_d = 2 N s/m (the paper's), IPL gains
G_p = 1e4 1/s^2, G_v = 1000 1/s.

**The M_d rule: M_d = the ball's mass** (per axis). A momentum-matched impact: a ball
hitting a free mass M_d through a contact of restitution e leaves with
v (m - e M_d) / (m + M_d), so M_d = m stops it for e -> 1 and leaves it
v (1 - e) / 2 for a lossy contact, while the paper's M_d = 0.5 kg (25 and 10 times the
ball) would return it at nearly e v. It is a rule about the *target*: the finger's true
apparent mass along x at the start is 83 g, and rendering 20 or 50 g against a contact
force of several N needs torques beyond the limits (the table says how often they clip).

Metrics per run (:func:`catch_run`): the peak contact force, the contact time, the ball's
speed after :data:`DURATION` s (the rebound, also over the incoming speed) and its
velocity component against the incoming direction (``back``), where the ball is then
(relative to the target fingertip's start) and whether it left the hand (its surface more
than :data:`NEAR_GAP` from every fingertip's), the target fingertip's final displacement
and its Maxwell rest C_d^-1 ∫F dt, and the fraction of steps with a clipped torque.

The stretch (:func:`closure_rows`): fingers caging a ball must share its plane, so it runs
on :func:`catching_hand` (the same fingers, all in z = 0, two closers either side of the
ball's path). At the trigger (the sensed force on the target tip above
:data:`TRIGGER_FORCE`) the closers switch to :func:`closure_controller`, an impedance
whose equilibrium is the closed posture; the target keeps its law. Caught: slower than
:data:`CAUGHT_SPEED` and within :data:`NEAR_GAP` of a fingertip from some time on to the
end, for at least :data:`CAUGHT_HOLD` s. This is a cage held by impedance, not an
object-level hold.

The real catch (:func:`catch_hold_run`), by default with the closers ahead of the contact
point (:data:`LAYOUTS`): at the trigger the closers become tracked fingertips closing a
cage around the target tip (:class:`AnchoredClosure`); once the impact is over the target
returns to where it then is and the cage is anchored there; once every fingertip's
sensed force is above :data:`HOLD_CONTACT_FORCE` and steady (:data:`HOLD_FORCE_SPREAD`)
and every fingertip is slower than :data:`HOLD_TIP_SPEED` for :data:`HOLD_SAMPLES`
periods, every fingertip
switches to :class:`maxwell_control.grasp.ObjectHoldController` (the object-level Maxwell
model :data:`HOLD_OBJECT` and the grip regulator :data:`HOLD_GRIP`), reset at the current
posture with the sensed normals (a frictionless contact's force is along its normal) and
no tare; then a person pushes the held ball. The ball's contacts stay frictionless: three
normals that positively span the plane hold it by normal forces alone (docs/hand.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from maxwell_control import MaxwellModel, ParameterError, VoigtModel
from maxwell_control.grasp import GripRegulator, ObjectHoldController
from maxwell_control.hand import FingertipTask, MultiFingertipController
from maxwell_control.validation import as_finite_vector, as_nonnegative_scalar, as_positive_scalar
from sim.paper.section4 import FRICTION_ERROR
from sim.physics.finger import Q_INITIAL
from sim.physics.hand import (
    FingerPlacement,
    HandParameters,
    hand_robot_model,
    load_hand,
    with_finger_errors,
)
from sim.physics.plant import Plant
from sim.studies.grasp import OBJECT_MODEL
from sim.studies.hand import G_P_HAND, G_V_HAND
from sim.view.markdown import markdown_table
from sim.world.ball import Ball, BallHandWorld, SphereContact
from sim.world.contact import minimum_jerk

#: Ball radius, m (a 40 mm ball; 20-50 g is a foam or rubber ball of that size).
BALL_RADIUS = 0.020
#: The contact law (k N/m, c N s/m, fingertip sphere radius m).
CONTACT = SphereContact(stiffness=2000.0, damping=1.0, tip_radius=0.007)
#: Control period, s, and the lockstep sub-step of ball and hand, s.
DT = 1e-3
SUB_STEP = 5e-5
#: Gap between ball and fingertip surfaces at t = 0, m.
START_GAP = 0.005
#: Simulated time per run, s ("where the ball ends" is its place at this time).
DURATION = 0.5
#: A ball whose surface is farther than this from every fingertip's has left the hand, m.
NEAR_GAP = 0.010
#: The paper's K_d, N/m, and C_d, N s/m (M_d follows the rule: the ball's mass).
K_D = 100.0
C_D = 2.0
MASSES = (0.020, 0.050)
SPEEDS = (1.0, 2.0, 3.0)
CONTROLLERS = ("voigt", "nominal", "ipl")
#: The fingertip the ball is thrown at (index into the hand's fingertips: finger 2, z = 0).
TARGET = 1
#: The ball's incoming direction (unit, world).
INCOMING = np.array([-1.0, 0.0, 0.0])


def catch_controller(
    kind: str, M_d: float, params: HandParameters | None = None
) -> MultiFingertipController:
    """The hand's controller for ``kind`` ('voigt', 'nominal', 'ipl') with M_d (kg) on
    every fingertip, the paper's K_d and C_d, on the hand with the friction error."""
    if kind not in CONTROLLERS:
        raise ParameterError("controller", kind, f"must be one of {CONTROLLERS}")
    p = params or HandParameters()
    wrong = with_finger_errors(p, (FRICTION_ERROR,))
    model, tips = load_hand(wrong)
    cls = VoigtModel if kind == "voigt" else MaxwellModel
    tasks = [
        FingertipTask(f, cls((M_d, M_d), (K_D, K_D), (C_D, C_D)), ("x", "y"), G_P_HAND, G_V_HAND)
        for f in tips
    ]
    return MultiFingertipController(model, tasks, dt=DT, ipl=kind != "nominal")


def _throw(p, target, q0, ctrl, mass, speed, sub_step, skip_free_flight):
    """The plant of hand ``p`` at q0 with ``ctrl`` reset there, its fingertip frames, the
    closers' joints (fingers 2 and 3: their velocity indices), the ball's world, the ball
    (on the target tip's centre line, START_GAP from contact, moving along INCOMING at
    ``speed`` m/s) and the fingertips' centres at the start (m)."""
    plant = Plant(hand_robot_model(p), dt_sub=sub_step, saturate=False, integrator="trapezoidal")
    tips = p.tip_frames()
    closer_joints = np.array(
        [
            plant.model.joints[j].idx_v
            for j in range(1, plant.model.njoints)
            if plant.model.names[j].startswith(("finger2_", "finger3_"))
        ]
    )
    plant.reset(q0)
    ctrl.reset(plant.q)
    probe = BallHandWorld(plant, Ball(mass, BALL_RADIUS, (0, 0, 0), (0, 0, 0)), tips, CONTACT)
    c0, _ = probe.tips_world()
    start = c0[target] - INCOMING * (BALL_RADIUS + CONTACT.tip_radius + START_GAP)
    ball = Ball(mass, BALL_RADIUS, start, speed * INCOMING)
    world = BallHandWorld(plant, ball, tips, CONTACT, skip_free_flight)
    return plant, tips, closer_joints, world, ball, c0


def catch_run(
    mass: float,
    speed: float,
    controller: str,
    duration: float = DURATION,
    sub_step: float = SUB_STEP,
    M_d: float | None = None,
    skip_free_flight: bool = True,
    hand: str = "paper",
    closure: bool = False,
) -> dict:
    """One throw: ball of ``mass`` kg at ``speed`` m/s into the target fingertip.

    Args:
        mass: Ball mass, kg. speed: Its speed, m/s. controller: 'voigt', 'nominal', 'ipl'
            (the law of every fingertip; after a closure, of the target's).
        duration: Simulated time, s. sub_step: The lockstep sub-step, s.
        M_d: The fingertips' virtual mass, kg; None: the rule (the ball's mass).
        skip_free_flight: see :class:`BallHandWorld`.
        hand: 'paper' (the paper's hand, the ball at finger 2) or 'catching'
            (:func:`catching_hand`, the ball at finger 1, the closers open).
        closure: On the catching hand only: at the trigger the closers switch to
            :func:`closure_controller` (the stretch; see docs/hand.md).

    Returns:
        The run's metrics (the module docstring) and its logs (``log``: t, ball p and v,
        the target tip's position, the force on it, the ball's gap to the nearest tip).
    """
    mass, speed = as_positive_scalar("mass", mass), as_positive_scalar("speed", speed)
    if hand not in ("paper", "catching"):
        raise ParameterError("hand", hand, "must be 'paper' or 'catching'")
    if closure and hand != "catching":
        raise ParameterError("closure", closure, "needs hand='catching' (fingers in one plane)")
    M_d = mass if M_d is None else M_d
    if hand == "paper":
        p, target, q0 = HandParameters(), TARGET, HandParameters().q_initial()
    else:
        p, target, q0 = catching_hand(), 0, catching_postures()[0]
    ctrl = catch_controller(controller, M_d, p)
    closer = closure_controller(M_d) if closure else None
    plant, tips, closer_joints, world, ball, c0 = _throw(
        p, target, q0, ctrl, mass, speed, sub_step, skip_free_flight
    )
    lim = plant.effort_limit
    n = int(round(duration / DT))
    t = np.arange(n + 1) * DT
    log_p, log_v = np.empty((n + 1, 3)), np.empty((n + 1, 3))
    log_tip = np.empty((n + 1, 3))
    log_f = np.zeros((n + 1, 3))
    log_gap = np.empty(n + 1)
    saturated = np.zeros(n, dtype=bool)
    touching = np.zeros(n, dtype=bool)
    peak, contact_time = 0.0, 0.0
    impulse_ball = np.zeros(3)
    measured = {f: np.zeros(2) for f in tips}
    t_trigger = None
    for k in range(n):
        c, _ = world.tips_world()
        log_p[k], log_v[k], log_tip[k] = ball.p, ball.v, c[target]
        log_gap[k] = (np.linalg.norm(ball.p - c, axis=1) - BALL_RADIUS - CONTACT.tip_radius).min()
        tau = ctrl.step(plant.q, plant.dq, measured)
        if closer is not None:
            if t_trigger is None and np.linalg.norm(measured[tips[target]]) > TRIGGER_FORCE:
                t_trigger = k * DT
            if t_trigger is not None:
                tau_c = closer.step(plant.q, plant.dq, {f: measured[f] for f in closer.frames})
                tau[closer_joints] = tau_c[closer_joints]
        tau_sat = np.clip(tau, -lim, lim)
        saturated[k] = bool(np.any(tau_sat != tau))
        out = world.step(tau_sat, DT)
        measured = {f: out.mean_force_tip_world[i, :2] for i, f in enumerate(tips)}
        log_f[k + 1] = out.mean_force_tip_world[target]
        touching[k] = bool(out.in_contact.any())
        peak = max(peak, out.peak_force)
        contact_time += out.contact_time
        impulse_ball += out.impulse_ball_world
    c, _ = world.tips_world()
    log_p[n], log_v[n], log_tip[n] = ball.p, ball.v, c[target]
    gaps = np.linalg.norm(ball.p - c, axis=1) - BALL_RADIUS - CONTACT.tip_radius
    log_gap[n] = gaps.min()
    tip_d = log_tip[n] - log_tip[0]
    ball_rel = ball.p - c0[target]
    episodes = int(np.count_nonzero(np.diff(np.concatenate(([0], touching.astype(int)))) == 1))
    # caught: from some time on, slow and near a fingertip to the end, for CAUGHT_HOLD s
    held = (np.linalg.norm(log_v, axis=1) < CAUGHT_SPEED) & (log_gap < NEAR_GAP)
    bad = np.flatnonzero(~held)
    t_held = float(t[bad[-1] + 1]) if bad.size and bad[-1] < n else (0.0 if not bad.size else None)
    row = {
        "mass_kg": mass,
        "speed_mps": speed,
        "controller": controller,
        "hand": hand,
        "closure": closure,
        "M_d_kg": M_d,
        "peak_force_n": peak,
        "contact_time_s": contact_time,
        "contacts": episodes,
        "rebound_mps": float(np.linalg.norm(ball.v)),
        "rebound_ratio": float(np.linalg.norm(ball.v)) / speed,
        "back_mps": float(-ball.v @ INCOMING),
        "ball_end_x_mm": 1e3 * float(ball_rel[0]),
        "ball_end_y_mm": 1e3 * float(ball_rel[1]),
        "ball_gap_end_mm": 1e3 * float(gaps.min()),
        "left_hand": bool(gaps.min() > NEAR_GAP),
        "tip_end_x_mm": 1e3 * float(tip_d[0]),
        "tip_end_y_mm": 1e3 * float(tip_d[1]),
        "tip_rest_x_mm": 1e3 * float(ctrl.predicted_rest_world(tips[target])[0])
        if controller != "voigt"
        else 0.0,
        "saturated_fraction": float(saturated.mean()),
        "trigger_s": t_trigger,
        "caught": t_held is not None and duration - t_held >= CAUGHT_HOLD,
        "held_from_s": t_held,
        "impulse_ball_world": impulse_ball,
        "log": {
            "t": t, "p": log_p, "v": log_v, "tip": log_tip, "force_tip": log_f, "gap": log_gap,
        },
    }  # fmt: skip
    return row


def closure_controller(M_d: float) -> MultiFingertipController:
    """The closers' law after the trigger: Voigt (impedance) with the IPL on fingers 2 and
    3 of the catching hand (controller's model with the friction error), M_d (kg), the
    paper's K_d and C_d, its equilibrium at the closed posture (:func:`catching_postures`).
    Only its torque on the closers' joints is used (the palm is fixed, so it equals a
    controller of the closers alone)."""
    p = catching_hand()
    wrong = with_finger_errors(p, (FRICTION_ERROR,))
    model, tips = load_hand(wrong)
    model_d = VoigtModel((M_d, M_d), (K_D, K_D), (C_D, C_D))
    tasks = [FingertipTask(f, model_d, ("x", "y"), G_P_HAND, G_V_HAND) for f in tips[1:]]
    ctrl = MultiFingertipController(model, tasks, dt=DT, ipl=True)
    ctrl.reset(catching_postures()[1])
    return ctrl


#: The rows with the paper's M_d = 0.5 kg instead of the rule, for comparison: (mass, speed).
PAPER_MD_CASES = ((0.020, 2.0), (0.050, 3.0))
PAPER_MD = 0.5


def _strip(row: dict) -> dict:
    row = dict(row)
    row.pop("log")
    row.pop("impulse_ball_world")
    return row


def study_rows(
    masses: Sequence[float] = MASSES,
    speeds: Sequence[float] = SPEEDS,
    controllers: Sequence[str] = CONTROLLERS,
    duration: float = DURATION,
    paper_md_cases: Sequence[tuple[float, float]] = PAPER_MD_CASES,
) -> list[dict]:
    """Every (mass, speed, controller) run on the paper's hand with the M_d rule, then the
    ``paper_md_cases`` with M_d = 0.5 kg; without the logs."""
    rows = [
        _strip(catch_run(m, v, c, duration)) for m in masses for v in speeds for c in controllers
    ]
    rows += [
        _strip(catch_run(m, v, c, duration, M_d=PAPER_MD))
        for m, v in paper_md_cases
        for c in controllers
    ]
    return rows


#: The stretch's runs on the catching hand: every throw, the target Voigt or Maxwell IPL,
#: without and with the closure.
CLOSURE_CONTROLLERS = ("voigt", "ipl")
#: Simulated time of a closure run, s (a catch must hold for CAUGHT_HOLD of it).
CLOSURE_DURATION = 1.5


def closure_rows(
    masses: Sequence[float] = MASSES,
    speeds: Sequence[float] = SPEEDS,
    controllers: Sequence[str] = CLOSURE_CONTROLLERS,
    duration: float | None = None,
) -> list[dict]:
    """The stretch: every throw on the catching hand, without and with the closure."""
    duration = CLOSURE_DURATION if duration is None else duration
    return [
        _strip(catch_run(m, v, c, duration, hand="catching", closure=cl))
        for m in masses
        for v in speeds
        for c in controllers
        for cl in (False, True)
    ]


def _xy(a: str, b: str, fmt: str = "{:.0f}"):
    return lambda r: f"{fmt.format(r[a])}, {fmt.format(r[b])}"


_COLUMNS = (
    ("ball g", lambda r: f"{1e3 * r['mass_kg']:.0f}"),
    ("speed m/s", lambda r: f"{r['speed_mps']:.0f}"),
    ("control", lambda r: r["controller"]),
    ("M_d g", lambda r: f"{1e3 * r['M_d_kg']:.0f}"),
    ("peak force N", lambda r: f"{r['peak_force_n']:.2f}"),
    ("contact ms", lambda r: f"{1e3 * r['contact_time_s']:.1f}"),
    ("contacts", lambda r: f"{r['contacts']}"),
    ("rebound m/s", lambda r: f"{r['rebound_mps']:.3f}"),
    ("rebound / in", lambda r: f"{r['rebound_ratio']:.3f}"),
    ("back m/s", lambda r: f"{r['back_mps']:.3f}"),
    ("ball end x, y mm", _xy("ball_end_x_mm", "ball_end_y_mm")),
    ("left hand", lambda r: "yes" if r["left_hand"] else "no"),
    ("tip end x, y mm", _xy("tip_end_x_mm", "tip_end_y_mm", "{:.1f}")),
    (
        "Maxwell rest x mm",
        lambda r: "-" if r["controller"] == "voigt" else f"{r['tip_rest_x_mm']:.1f}",
    ),
    ("saturated", lambda r: f"{r['saturated_fraction']:.3f}"),
)
_CLOSURE_COLUMNS = (
    ("ball g", lambda r: f"{1e3 * r['mass_kg']:.0f}"),
    ("speed m/s", lambda r: f"{r['speed_mps']:.0f}"),
    ("target control", lambda r: r["controller"]),
    ("closure", lambda r: "yes" if r["closure"] else "no"),
    ("trigger ms", lambda r: "-" if r["trigger_s"] is None else f"{1e3 * r['trigger_s']:.0f}"),
    ("contacts", lambda r: f"{r['contacts']}"),
    ("ball speed at end m/s", lambda r: f"{r['rebound_mps']:.3f}"),
    ("ball end x, y mm", _xy("ball_end_x_mm", "ball_end_y_mm")),
    ("gap at end mm", lambda r: f"{r['ball_gap_end_mm']:.1f}"),
    ("target tip end x mm", lambda r: f"{r['tip_end_x_mm']:.1f}"),
    ("caught", lambda r: "yes" if r["caught"] else "no"),
    ("held from s", lambda r: "-" if r["held_from_s"] is None else f"{r['held_from_s']:.3f}"),
    ("saturated", lambda r: f"{r['saturated_fraction']:.3f}"),
)


def _table(rows: Sequence[dict], columns) -> str:
    return markdown_table([c[0] for c in columns], ([f(r) for _, f in columns] for r in rows))


def study_table(rows: Sequence[dict]) -> str:
    """The study's rows (:func:`study_rows`) as a Markdown table (docs/hand.md)."""
    return _table(rows, _COLUMNS)


def closure_table(rows: Sequence[dict]) -> str:
    """The stretch's rows (:func:`closure_rows`) as a Markdown table (docs/hand.md)."""
    return _table(rows, _CLOSURE_COLUMNS)


def holdable_force(direction=INCOMING, params: HandParameters | None = None) -> float:
    """The largest force (N) along ``direction`` (world, unit) on the target fingertip
    that the effort limits hold statically at the initial posture: min_j lim_j / |J_j . u|
    over the target finger's joints j (J: the tip's x, y, z Jacobian rows)."""
    p = params or HandParameters()
    model, tips = load_hand(p)
    data = model.createData()
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    J = pin.computeFrameJacobian(
        model, data, p.q_initial(), model.getFrameId(tips[TARGET]), pin.LOCAL_WORLD_ALIGNED
    )[:3]
    torque = np.abs(J.T @ u)
    used = torque > 1e-12
    return float(np.min(model.effortLimit[used] / torque[used]))


# -- the stretch: closure at first contact, then a hold ------------------------------------------
#: Where the ball's centre is when it first touches the target tip at rest, world, m.
CONTACT_POINT = np.array([0.060 + BALL_RADIUS + CONTACT.tip_radius, -0.065, 0.0])
#: The catching hand's closers (fingers 2 and 3): joint 1 placement (m, palm = world).
CLOSER_BASES = ((0.080, 0.060), (0.080, -0.190))
#: Closer tip positions relative to CONTACT_POINT, m: open (the ball passes 9 mm clear of
#: each) and closed (behind the ball, 25 mm from its centre at CONTACT_POINT: a 2 mm
#: overlap with the ball there, held by the closers' impedance).
CLOSER_OPEN = ((0.010, 0.036), (0.010, -0.036))
CLOSER_CLOSED = ((0.015, 0.020), (0.015, -0.020))
#: The trigger: the sensor's mean force on the target tip over a period above this, N.
TRIGGER_FORCE = 0.05
#: Caught: the ball slower than this (m/s), within NEAR_GAP of a fingertip, for CAUGHT_HOLD s.
CAUGHT_SPEED = 0.02
CAUGHT_HOLD = 0.5


def planar_ik(base_xy, tip_xy, elbow: float, link_lengths=(0.065, 0.060)) -> np.ndarray:
    """Joint angles (rad, (2,), in (-pi, pi]) of a two-link planar finger at ``base_xy``
    (m, yaw 0) putting its tip at ``tip_xy`` (m); ``elbow`` +1 or -1 picks the branch
    (the sign of q2)."""
    L1, L2 = link_lengths
    d = np.asarray(tip_xy, float) - np.asarray(base_xy, float)
    r = float(np.hypot(d[0], d[1]))
    if not abs(L1 - L2) < r < L1 + L2:
        raise ParameterError("tip_xy", tip_xy, f"out of reach ({r:.4f} m from the base)")
    q2 = elbow * np.arccos((r * r - L1 * L1 - L2 * L2) / (2.0 * L1 * L2))
    q1 = np.arctan2(d[1], d[0]) - np.arctan2(L2 * np.sin(q2), L1 + L2 * np.cos(q2))
    return np.array([np.angle(np.exp(1j * q1)), q2])


def catching_hand(bases=CLOSER_BASES) -> HandParameters:
    """The catching hand: the paper's three fingers, all in the plane z = 0. Finger 1 (the
    target) sits where the paper's hand has its fingers (joint 1 at the origin); fingers 2
    and 3 (the closers) sit at :data:`CLOSER_BASES`, on either side of the ball's path,
    elbows out (away from the path)."""
    placements = (FingerPlacement((0.0, 0.0, 0.0)),) + tuple(
        FingerPlacement((x, y, 0.0)) for x, y in bases
    )
    return HandParameters(placements=placements, name="maxwell_catching_hand")


def catching_postures(
    open_tips=CLOSER_OPEN, bases=CLOSER_BASES, elbows=(1.0, -1.0)
) -> tuple[np.ndarray, np.ndarray]:
    """(q_open, q_closed), rad (6,): the target at the paper's initial posture, the closers
    at ``open_tips`` (m, relative to :data:`CONTACT_POINT`; :data:`CLOSER_OPEN` by default)
    and :data:`CLOSER_CLOSED`."""
    qs = []
    for tips in (open_tips, CLOSER_CLOSED):
        q = [Q_INITIAL]
        for (bx, by), (dx, dy), elbow in zip(bases, tips, elbows, strict=True):
            q.append(planar_ik((bx, by), CONTACT_POINT[:2] + (dx, dy), elbow))
        qs.append(np.concatenate(q))
    return qs[0], qs[1]


#: The reduced set of :func:`reproduce_records`: (case, mass kg, speed m/s).
REPRODUCE_CASES = (("20g_2mps", 0.020, 2.0), ("50g_3mps", 0.050, 3.0))
#: Every metric key of a record: (JSON type, unit, meaning).
RECORD_KEYS: dict[str, tuple[str, str, str]] = {
    "mass_kg": ("number", "kg", "ball mass"),
    "body_speed_in_mps": ("number", "m/s", "ball speed before the impact"),
    "M_d_kg": ("number", "kg", "fingertip virtual mass (the rule: the ball's mass)"),
    "peak_force_n": ("number", "N", "largest contact force on the ball"),
    "contact_time_s": ("number", "s", "total time with a contact force"),
    "rebound_speed_mps": ("number", "m/s", "ball speed at the end of the run"),
    "rebound_ratio": ("number", "1", "rebound_speed_mps over the incoming speed"),
    "back_mps": ("number", "m/s", "ball velocity against its incoming direction at the end"),
    "ball_end_mm": (
        "number",
        "mm",
        "ball centre's distance from the target tip's start, at the end",
    ),
    "ball_gap_end_mm": ("number", "mm", "gap between the ball's and the nearest tip's surfaces"),
    "left_hand": ("boolean", "", "the ball is farther than NEAR_GAP from every fingertip"),
    "tip_end_mm": ("number", "mm", "target fingertip's final displacement along x"),
    "tip_rest_mm": ("number", "mm", "Maxwell rest C_d^-1 ∫F dt along x (0 for Voigt)"),
    "saturated_fraction": ("number", "", "fraction of control steps with a clipped torque"),
    "duration_s": ("number", "s", "simulated time of the run"),
}


def reproduce_records(duration: float = 0.25) -> list[dict]:
    """A reduced set of the study, quick (under 1 s on one core): :data:`REPRODUCE_CASES` for every
    controller on the paper's hand with the M_d rule, ``duration`` s each; one flat record
    per run with the keys ``scenario``, ``case``, ``controller`` and :data:`RECORD_KEYS`."""
    out = []
    for case, m, v in REPRODUCE_CASES:
        for c in CONTROLLERS:
            r = catch_run(m, v, c, duration)
            end = np.hypot(r["ball_end_x_mm"], r["ball_end_y_mm"])
            values = {
                "mass_kg": m,
                "body_speed_in_mps": v,
                "M_d_kg": r["M_d_kg"],
                "peak_force_n": r["peak_force_n"],
                "contact_time_s": r["contact_time_s"],
                "rebound_speed_mps": r["rebound_mps"],
                "rebound_ratio": r["rebound_ratio"],
                "back_mps": r["back_mps"],
                "ball_end_mm": float(end),
                "ball_gap_end_mm": r["ball_gap_end_mm"],
                "left_hand": r["left_hand"],
                "tip_end_mm": r["tip_end_x_mm"],
                "tip_rest_mm": r["tip_rest_x_mm"],
                "saturated_fraction": r["saturated_fraction"],
                "duration_s": duration,
            }
            out.append({"scenario": "catch", "case": case, "controller": c, **values})
    return out


# -- the real catch: an anchored closure, then the object-level hold ---------------------------
#: The cage the anchored closure closes (relative to the target tip, whose contact normal
#: is +x): the closers' tips at the angles +/- CAGE_ANGLE about the ball's expected centre
#: b = r_target + (R + r) x, rad (atan2(0.8, 0.6): the fixed closure's CLOSER_CLOSED).
CAGE_ANGLE = float(np.arctan2(0.8, 0.6))
#: How far inside the ball's surface the closed cage puts the closers' tips, m.
CAGE_OVERLAP = 0.0005
#: Duration of the closers' minimum-jerk move from open to closed, s.
CLOSE_TIME = 0.02
#: After the impact the target returns to where it was at the release, critically damped
#: with this time constant, s (it stops within STOP_TIME |v| / e of it).
STOP_TIME = 0.01
#: The switch to the hold: every fingertip's sensed force above HOLD_CONTACT_FORCE (N) and
#: every fingertip slower than HOLD_TIP_SPEED (m/s, the controller's kinematics) for
#: HOLD_SAMPLES consecutive control periods.
HOLD_CONTACT_FORCE = 0.02
HOLD_TIP_SPEED = 0.05
HOLD_SAMPLES = 20
#: ... and each of those forces steady: its spread over the window below this fraction of
#: its mean (the ball no longer rattles in the cage).
HOLD_FORCE_SPREAD = 0.5
#: The held ball's Maxwell model (the grasp study's object model: 0.5 kg, 100 N/m, 4 N s/m).
HOLD_OBJECT = OBJECT_MODEL
#: The grip regulator of the hold: frictionless contacts, so no friction-cone adaptation.
HOLD_GRIP = GripRegulator(grip_n=0.5, mu_estimate=None)
#: The person's push on the held ball: PUSH_DELAY s after the switch, for PUSH_TIME s.
PUSH_DELAY = 0.2
PUSH_TIME = 0.3
#: What is watched after the push, s.
AFTER_PUSH = 0.7
#: A run without a switch ends here, s.
CATCH_HOLD_MAX = 1.5


#: The closers' layouts of the real catch: name -> (bases m, open tips m relative to
#: CONTACT_POINT, elbow branches). "side": the catching hand's (CLOSER_BASES, CLOSER_OPEN);
#: "ahead": the closers' joint 1 75 mm beyond the contact point and 45 mm to either side
#: of the ball's path, the fingers pointing back along it, so that closing across the
#: path is mostly a rotation of joint 1 (0.9 N m) rather than of joint 2 (0.21 N m).
LAYOUTS = {
    "side": (CLOSER_BASES, CLOSER_OPEN, (1.0, -1.0)),
    "ahead": (
        ((CONTACT_POINT[0] + 0.075, CONTACT_POINT[1] + 0.045),
         (CONTACT_POINT[0] + 0.075, CONTACT_POINT[1] - 0.045)),
        CLOSER_OPEN,
        (1.0, -1.0),
    ),
}  # fmt: skip


def cage_offsets(overlap: float = CAGE_OVERLAP) -> np.ndarray:
    """The closers' closed tips relative to the target tip, m (2, 2): the ball's expected
    centre (R + r) x ahead of the target tip, each closer (R + r - overlap) from it at the
    angle +/- :data:`CAGE_ANGLE`."""
    rr = BALL_RADIUS + CONTACT.tip_radius
    b = np.array([rr, 0.0])
    return np.array(
        [b + (rr - overlap) * np.array([np.cos(a), np.sin(a)]) for a in (CAGE_ANGLE, -CAGE_ANGLE)]
    )


def _wrong_catching_model(bases=CLOSER_BASES) -> pin.Model:
    p = catching_hand(bases)
    wrong = with_finger_errors(p, (FRICTION_ERROR,))
    return load_hand(wrong)[0]


class AnchoredClosure:
    """The closure law after the trigger, on tracked fingertips of one
    :class:`MultiFingertipController` (IPL, the paper's gains, the controller's hand with
    the friction error):

    - the closers close a cage around an anchor: closer k's tip at
      r_a(t) + (1 - s) a_k + s d_k, with a_k its offset from the target tip at the
      trigger, d_k :func:`cage_offsets` and s a minimum-jerk ramp over ``close_time`` s.
      The anchor r_a is the target tip (controller kinematics) until the impact is over,
      then the target tip's position at that moment, fixed;
    - once the impact is over (:meth:`release_target`) the target tracks a return to
      that position, critically damped from the velocity it then has
      (r = r_0 + v_0 t e^{-t / tau}, tau = :data:`STOP_TIME`): it has absorbed the
      impact and no longer yields to the cage's squeeze.

    Before :meth:`release_target` the target's torque is not this law's (the caller
    keeps the target's catch law); on the fixed palm the closers' torques do not depend
    on the target's task."""

    def __init__(
        self, overlap: float = CAGE_OVERLAP, close_time: float = CLOSE_TIME, bases=CLOSER_BASES
    ) -> None:
        self.model = _wrong_catching_model(bases)
        self.data = self.model.createData()
        self.frames = catching_hand().tip_frames()
        tasks = [FingertipTask(f, None, ("x", "y"), G_P_HAND, G_V_HAND) for f in self.frames]
        self.ctrl = MultiFingertipController(self.model, tasks, dt=DT, ipl=True)
        overlap = as_nonnegative_scalar("overlap", overlap)
        radii = BALL_RADIUS + CONTACT.tip_radius
        if not overlap < radii:
            raise ParameterError("overlap", overlap, f"must be below the radii's sum {radii} m")
        self.closed = cage_offsets(overlap)
        self.close_time = as_positive_scalar("close_time", close_time)
        self._fid = self.model.getFrameId(self.frames[0])
        self._free = None

    def _target(self, q, dq) -> tuple[np.ndarray, np.ndarray]:
        pin.forwardKinematics(self.model, self.data, q, dq)
        r = pin.updateFramePlacement(self.model, self.data, self._fid).translation[:2]
        v = pin.getFrameVelocity(self.model, self.data, self._fid, pin.LOCAL_WORLD_ALIGNED)
        return r.copy(), v.linear[:2].copy()

    def reset(self, q) -> None:
        """At the trigger (q rad): the fingertips' placements and the closers' open
        offsets a_k from the target tip."""
        self.ctrl.reset(q)
        r_t, _ = self._target(q, np.zeros(self.model.nv))
        self._p0 = np.array([self.ctrl.placement_0(f).translation[:2] for f in self.frames])
        self._open = self._p0[1:] - r_t
        self._k = 0
        self._free = None

    def release_target(self, q, dq) -> None:
        """The impact is over (q rad, dq rad/s): from now on the target returns to where
        it is now, and the cage is anchored there."""
        r_t, v_t = self._target(q, dq)
        self._free = (r_t - self._p0[0], v_t, self._k)

    @property
    def target_released(self) -> bool:
        """True once the impact is over (:meth:`release_target`)."""
        return self._free is not None

    def step(self, q, dq, forces_world) -> np.ndarray:
        """Joint torque, N m (nv,)."""
        r_t, v_t = self._target(q, dq)
        if self._free is None:
            self.ctrl.set_reference(self.frames[0], r_t - self._p0[0], v_t)
        else:
            # after the impact: back to where it was at the release, critically damped
            r0, v0, k0 = self._free
            tau, t = STOP_TIME, (self._k - k0) * DT
            e = np.exp(-t / tau)
            x, dx, ddx = v0 * t * e, v0 * (1 - t / tau) * e, v0 * (t / tau - 2) / tau * e
            self.ctrl.set_reference(self.frames[0], r0 + x, dx, ddx)
            r_t, v_t = r0 + self._p0[0], np.zeros(2)  # the cage's anchor from now on
        s, ds, dds = minimum_jerk(self._k * DT / self.close_time)
        T = self.close_time
        for i, f in enumerate(self.frames[1:]):
            d = self.closed[i] - self._open[i]
            r_c = r_t + self._open[i] + s * d - self._p0[i + 1]
            self.ctrl.set_reference(f, r_c, v_t + ds / T * d, dds / T**2 * d)
        self._k += 1
        return self.ctrl.step(q, dq, forces_world)


def _steady(window: Sequence[np.ndarray]) -> bool:
    """Every fingertip's sensed force magnitude varies over the window by less than
    :data:`HOLD_FORCE_SPREAD` times its mean."""
    f = np.linalg.norm(np.asarray(window), axis=2)  # (samples, fingertips)
    return bool(np.all(np.ptp(f, axis=0) < HOLD_FORCE_SPREAD * f.mean(axis=0)))


def catch_hold_run(
    mass: float,
    speed: float,
    controller: str = "ipl",
    push_world=(-0.2, 0.0),
    tare: bool = False,
    hold: bool = True,
    overlap: float = CAGE_OVERLAP,
    close_time: float = CLOSE_TIME,
    sub_step: float = SUB_STEP,
    max_duration: float = CATCH_HOLD_MAX,
    open_tips=None,
    layout: str = "ahead",
) -> dict:
    """A real catch on the catching hand: the throw, the anchored closure at the trigger
    (:class:`AnchoredClosure`), the switch to :class:`ObjectHoldController` once the ball
    rests in the cage (:data:`HOLD_SAMPLES`), then a push ``push_world`` (N, world (2,))
    on the held ball for :data:`PUSH_TIME` s, :data:`PUSH_DELAY` s after the switch.

    Args:
        mass: kg. speed: m/s. controller: the target's law during the throw ('voigt',
            'nominal', 'ipl'). tare: the hold tares its estimate at the switch.
        hold: False keeps the closure's law after the switch (the counterfactual: the
            same push on the ball caged by tracked fingertips).
        layout: the closers' placement, a key of :data:`LAYOUTS` ("ahead" by default;
            "side": the catching hand of :func:`catch_run`).
        open_tips: the closers' open tips (m, relative to :data:`CONTACT_POINT`; None:
            the layout's).
        overlap, close_time: the cage (m) and the closing time (s).

    Returns:
        Metrics (see docs/hand.md) and ``log``.
    """
    mass, speed = as_positive_scalar("mass", mass), as_positive_scalar("speed", speed)
    push_world = as_finite_vector("push_world", push_world, 2)  # N, in the hand's plane
    if layout not in LAYOUTS:
        raise ParameterError("layout", layout, f"must be one of {list(LAYOUTS)}")
    if tare and not hold:
        raise ParameterError("tare", tare, "needs hold=True (the tare is the hold's)")
    bases, open_default, elbows = LAYOUTS[layout]
    open_tips = open_default if open_tips is None else open_tips
    p, target, q0 = catching_hand(bases), 0, catching_postures(open_tips, bases, elbows)[0]
    ctrl = catch_controller(controller, mass, p)
    closure = AnchoredClosure(overlap, close_time, bases)
    plant, tips, closer_joints, world, ball, _ = _throw(
        p, target, q0, ctrl, mass, speed, sub_step, False
    )
    lim = plant.effort_limit
    push = np.asarray(push_world, dtype=float)
    hold_model = MaxwellModel(**HOLD_OBJECT)
    C_o = np.asarray(HOLD_OBJECT["C_d"])
    n_max = int(round(max_duration / DT))
    logs = {
        k: [] for k in ("t", "p", "v", "tips", "force", "phase", "w_hat", "grip", "push", "touch")
    }
    measured = {f: np.zeros(2) for f in tips}
    window: list[np.ndarray] = []
    k_trigger = k_switch = k_release = None
    k_end = n_max
    saturated = 0
    normals_sensed = normals_true = None
    holder = None
    k = 0
    while k < k_end:
        c, dc = world.tips_world()
        F = np.array([measured[f] for f in tips])
        phase = 0 if k_trigger is None else (1 if k_switch is None else 2)
        if phase == 1:
            speeds_ok = np.all(np.linalg.norm(dc[:, :2], axis=1) < HOLD_TIP_SPEED)
            touch_ok = np.all(np.linalg.norm(F, axis=1) > HOLD_CONTACT_FORCE)
            window = (window + [F])[-HOLD_SAMPLES:] if (speeds_ok and touch_ok) else []
            if len(window) == HOLD_SAMPLES and _steady(window):
                mean = np.mean(window, axis=0)
                normals_sensed = -mean / np.linalg.norm(mean, axis=1)[:, None]
                d = ball.p[:2] - c[:, :2]
                normals_true = d / np.linalg.norm(d, axis=1)[:, None]
                if hold:
                    holder = ObjectHoldController(
                        _wrong_catching_model(bases), tips, normals_sensed, hold_model, HOLD_GRIP,
                        G_p=G_P_HAND, G_v=G_V_HAND,
                    )  # fmt: skip
                    holder.reset(plant.q, {f: F[i] for i, f in enumerate(tips)}, tare=tare)
                k_switch = k
                k_end = k + int(round((PUSH_DELAY + PUSH_TIME + AFTER_PUSH) / DT))
                phase = 2
        if holder is not None:
            tau = holder.step(plant.q, plant.dq, measured)
        else:
            tau = ctrl.step(plant.q, plant.dq, measured)
            if k_trigger is None and np.linalg.norm(measured[tips[target]]) > TRIGGER_FORCE:
                k_trigger = k
                closure.reset(plant.q)
                phase = 1
            if phase >= 1:
                f_t = np.linalg.norm(measured[tips[target]])
                if not closure.target_released and k > k_trigger and f_t < TRIGGER_FORCE:
                    k_release = k
                    closure.release_target(plant.q, plant.dq)
                tau_c = closure.step(plant.q, plant.dq, measured)
                if closure.target_released:
                    tau = tau_c
                else:
                    tau[closer_joints] = tau_c[closer_joints]
        tau_sat = np.clip(tau, -lim, lim)
        saturated += bool(np.any(tau_sat != tau))
        t_push = (k - k_switch) * DT if k_switch is not None else -1.0
        P = push if PUSH_DELAY <= t_push < PUSH_DELAY + PUSH_TIME - 1e-12 else np.zeros(2)
        logs["t"].append(k * DT)
        logs["p"].append(ball.p[:2].copy())
        logs["v"].append(ball.v[:2].copy())
        logs["tips"].append(c[:, :2].copy())
        logs["force"].append(F)
        logs["phase"].append(phase)
        logs["w_hat"].append(holder.wrench_estimate_world if holder else np.zeros(2))
        logs["grip"].append(holder.grip_state.grip_target_n if holder else 0.0)
        logs["push"].append(P)
        out = world.step(tau_sat, DT, P)
        logs["touch"].append(out.in_contact.copy())
        measured = {f: out.mean_force_tip_world[i, :2] for i, f in enumerate(tips)}
        k += 1
    log = {key: np.array(val) for key, val in logs.items()}
    log["force_last"] = out.mean_force_tip_world[:, :2].copy()  # the last period's reading
    row = {
        "mass_kg": mass,
        "speed_mps": speed,
        "controller": controller,
        "tare": tare,
        "hold": hold,
        "layout": layout,
        "trigger_s": None if k_trigger is None else k_trigger * DT,
        "release_s": None if k_release is None else k_release * DT,
        "switch_s": None if k_switch is None else k_switch * DT,
        "saturated_fraction": saturated / k,
        "log": log,
    }
    if k_switch is None:
        return row | {"held": False}
    held = log["phase"] == 2
    x_switch = log["p"][k_switch]
    k_push = k_switch + int(round(PUSH_DELAY / DT))
    d_end = ball.p[:2] - x_switch
    # C_o^-1 ∫w_hat dt over the hold from the logged sensor readings (less the tare): the
    # readings of the hold's periods (row k + 1 is period k's), the last one not yet seen
    # by the controller
    readings = np.vstack((log["force"][held][1:], log["force_last"][None]))
    w_log = readings.sum(axis=1) - (holder.tare_world if holder else 0.0)
    target = w_log.sum(axis=0) * DT / C_o
    # a bookkeeping check (the ideal sensors read the contact impulse): the same from the
    # ball's momentum, ∫w dt = ∫P dt - m (v_end - v_switch), less the tare
    momentum = log["push"].sum(axis=0) * DT - mass * (ball.v[:2] - log["v"][k_switch])
    momentum = (momentum - (holder.tare_world if holder else 0.0) * DT * len(w_log)) / C_o
    tail = log["t"] >= log["t"][-1] - 0.3 + 1e-9
    fn = np.linalg.norm(log["force"][held][1:], axis=2)
    angle = np.einsum("ij,ij->i", normals_sensed, normals_true)
    rest = holder.predicted_object_rest_world() if holder else None
    return row | {
        "held": True,
        "ball_speed_at_switch_mps": float(np.linalg.norm(log["v"][k_switch])),
        "normal_error_deg": float(np.degrees(np.arccos(np.clip(angle, -1, 1))).max()),
        "push_x_n": float(push[0]),
        "push_y_n": float(push[1]),
        "end_x_mm": 1e3 * float(d_end[0]),
        "end_y_mm": 1e3 * float(d_end[1]),
        "target_x_mm": 1e3 * float(target[0]),
        "target_y_mm": 1e3 * float(target[1]),
        "momentum_x_mm": 1e3 * float(momentum[0]),
        "momentum_y_mm": 1e3 * float(momentum[1]),
        "controller_rest_x_mm": 1e3 * float(rest[0]) if holder else None,
        "controller_rest_y_mm": 1e3 * float(rest[1]) if holder else None,
        "end_error_mm": 1e3 * float(np.linalg.norm(d_end - target)),
        "pushed_by_mm": 1e3 * float(np.linalg.norm(ball.p[:2] - log["p"][k_push])),
        "hold_motion_mm": 1e3 * float(np.linalg.norm(log["p"][tail] - ball.p[:2], axis=1).max()),
        "grip_min_n": float(fn.min()),
        "grip_end_n": float(fn[-1].min()),
        "grip_target_max_n": float(np.max(log["grip"][held])) if holder else None,
        "all_touching": bool(log["touch"][held].all()),
        "end_speed_mps": float(np.linalg.norm(ball.v[:2])),
    }


#: The catch-then-hold runs' target laws, and the extra cases: (mass, speed, law, push N,
#: tare, layout).
CATCH_HOLD_CONTROLLERS = ("voigt", "nominal", "ipl")
CATCH_HOLD_EXTRA = (
    (0.020, 1.0, "ipl", (0.0, 0.1), False, "ahead"),
    (0.050, 2.0, "ipl", (0.0, -0.1), False, "ahead"),
    (0.020, 1.0, "ipl", (-0.2, 0.0), True, "ahead"),
    (0.020, 1.0, "ipl", (-0.2, 0.0), False, "side"),
    (0.020, 2.0, "ipl", (-0.2, 0.0), False, "side"),
    (0.050, 2.0, "ipl", (-0.2, 0.0), False, "side"),
)


def catch_hold_rows(
    masses: Sequence[float] = MASSES,
    speeds: Sequence[float] = SPEEDS,
    controllers: Sequence[str] = CATCH_HOLD_CONTROLLERS,
    extra=CATCH_HOLD_EXTRA,
) -> list[dict]:
    """Every throw with the real catch and the default push, then the ``extra`` cases;
    without the logs."""
    rows = [catch_hold_run(m, v, c) for m in masses for v in speeds for c in controllers]
    rows += [
        catch_hold_run(m, v, c, push_world=p, tare=t, layout=lay) for m, v, c, p, t, lay in extra
    ]
    for r in rows:
        r.pop("log")
    return rows


def _held(key: str, fmt: str):
    return lambda r: fmt.format(r[key]) if r["held"] and r[key] is not None else "-"


_HOLD_COLUMNS = (
    ("ball g", lambda r: f"{1e3 * r['mass_kg']:.0f}"),
    ("speed m/s", lambda r: f"{r['speed_mps']:.0f}"),
    ("target control", lambda r: r["controller"]),
    ("closers", lambda r: r["layout"]),
    ("tare", lambda r: "yes" if r["tare"] else "no"),
    ("trigger ms", lambda r: "-" if r["trigger_s"] is None else f"{1e3 * r['trigger_s']:.0f}"),
    ("held", lambda r: "yes" if r["held"] else "no"),
    ("hold from s", _held("switch_s", "{:.3f}")),
    ("ball speed at switch mm/s", lambda r: f"{1e3 * r['ball_speed_at_switch_mps']:.1f}"
     if r["held"] else "-"),
    ("normal error deg", _held("normal_error_deg", "{:.2f}")),
    ("push x, y N", lambda r: f"{r['push_x_n']:.1f}, {r['push_y_n']:.1f}" if r["held"] else "-"),
    ("end x, y mm", lambda r: _xy("end_x_mm", "end_y_mm", "{:.3f}")(r) if r["held"] else "-"),
    ("C_o^-1 ∫ŵ dt x, y mm",
     lambda r: _xy("target_x_mm", "target_y_mm", "{:.3f}")(r) if r["held"] else "-"),
    ("end error mm", _held("end_error_mm", "{:.3f}")),
    ("moved after push start mm", _held("pushed_by_mm", "{:.3f}")),
    ("motion last 0.3 s mm", _held("hold_motion_mm", "{:.4f}")),
    ("grip min N", _held("grip_min_n", "{:.3f}")),
    ("grip end N", _held("grip_end_n", "{:.3f}")),
    ("g_des max N", _held("grip_target_max_n", "{:.3f}")),
    ("saturated", lambda r: f"{r['saturated_fraction']:.3f}"),
)  # fmt: skip


def catch_hold_table(rows: Sequence[dict]) -> str:
    """The catch-then-hold rows (:func:`catch_hold_rows`) as a Markdown table."""
    return _table(rows, _HOLD_COLUMNS)


def main() -> None:
    """Print the study's tables (``python -m sim.studies.catching``)."""
    print(study_table(study_rows()))
    print(closure_table(closure_rows()))
    print(catch_hold_table(catch_hold_rows()), end="")


if __name__ == "__main__":
    main()
