"""Experiment 2 (Figs. 13-16): a human fingertip pushes the tip along +x."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    LIMITS_NM,
    PUSH_FOLLOW,
    SIGMA_STRETCHED,
    deviation_mm,
    human_push,
    joint2_limit_angle,
    limit_contact_time,
    make_controller,
    make_record,
    run_loop,
    section5_plant,
    tip_velocity_world,
    velocity_reversals,
)
from sim.physics.plant import Plant
from sim.world.contact import HumanFinger
from sim.world.sensor import ForceSensor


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
    return run_loop(ctrl, plant, env, env.end_time + 0.2, sensor, **meta)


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
            make_record(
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


def metrics_fig16(r: SimulationResult) -> dict[str, Any]:
    """Fig. 16 (the IPL run of fig14): joint 2 reaches its stop; y leaves the desired path."""
    env = human_push()
    t_lim = limit_contact_time(r)
    i_rel = np.searchsorted(r.t, env.t_release)
    y_dev = 1e3 * np.abs(r.r_e_true_world[:, 1] - r.r_c_world[:, 1])
    before = r.t < t_lim if t_lim is not None else np.ones(len(r.t), bool)
    i_lim = int(np.argmax(r.t == t_lim)) if t_lim is not None else None
    return make_record(
        "fig16", "human_push", "ipl",
        limit_contact_s=t_lim, q2_limit_deg=np.degrees(joint2_limit_angle()),
        q2_at_limit_deg=np.degrees(r.q[i_lim, 1]) if i_lim is not None else None,
        x_travel_at_limit_m=r.r_e_true_world[i_lim, 0] if i_lim is not None else None,
        y_dev_before_limit_mm=y_dev[before].max(), y_dev_release_mm=y_dev[i_rel],
        ref_robot_gap_release_mm=deviation_mm(r)[i_rel],
        min_q2_deg=np.degrees(r.q[:, 1].min()),
    )  # fmt: skip


def records_fig14(runs):
    return metrics_fig14(runs) + [metrics_fig16(runs["ipl"])]
