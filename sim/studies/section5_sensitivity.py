"""How the Section 5 findings depend on the assumed static friction (not given by the paper).

``python -m sim.studies.section5_sensitivity [--fractions 0.05 0.10 0.15]`` reruns experiment 1
(fig12) and the human push (fig14) with static friction F_s set to each fraction of the
joints' maximum torques (Table 2; Coulomb 0.7 F_s) and prints one line per fraction:
nominal travel, the task IPL's and the joint-space IPL's maximum deviation until joint
2's stop (the per-joint gains recomputed from that F_s by the deadband rule), the nominal
human push's peak force and velocity reversals while pushed, and the walled IPL's
reference-robot gap at release at the paper's gains. The documented values
(``docs/section5.md``) use 0.10. ``--pads``, ``--identification``, ``--follow``,
``--sensor`` and ``--encoder`` add other settings the paper does not give (see their
help).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from maxwell_control import PlasticDeformationController
from maxwell_control.joint_space import JointSpacePlasticController
from sim.paper.section5 import (
    G_P,
    G_V,
    SIGMA_STRETCHED,
    contact_losses,
    controller_model,
    deadband_gains,
    deformation,
    deviation_mm,
    human_push,
    limit_contact_time,
    make_controller,
    max_dev_before_limit_mm,
    metrics_fig14,
    run_push,
    run_virtual_force,
    section5_plant,
    tip_velocity_world,
    torque_jumps,
    velocity_reversals,
    walled_controller,
)
from sim.physics.friction import FINGER_MAX_TORQUE, FINGER_STATIC
from sim.world.sensor import ForceSensor


def _joint_ipl(static_friction) -> JointSpacePlasticController:
    """Joint-space IPL with the per-joint gains of the deadband rule for ``static_friction``."""
    G_p, G_v = deadband_gains(static_friction)
    return JointSpacePlasticController(
        controller_model(), deformation(), G_p_joint=G_p, G_v_joint=G_v
    )


def sensitivity(static_fraction: float) -> dict[str, Any]:
    """The Section 5 numbers at one static-friction fraction (see the module docstring)."""
    plant = lambda: section5_plant(static_fraction=static_fraction)  # noqa: E731
    f_s = static_fraction * np.array(FINGER_MAX_TORQUE)
    nominal = run_virtual_force(make_controller("nominal"), plant())
    travel = np.linalg.norm(nominal.r_e_true_world[-1]) / np.linalg.norm(nominal.r_c_world[-1])
    env = human_push()
    push = run_push(make_controller("nominal"), plant())
    during = (push.t >= env.t_start) & (push.t < env.t_release)
    walled = run_push(walled_controller(), plant())
    i_rel = np.searchsorted(walled.t, env.t_release)
    return {
        "static_fraction": static_fraction,
        "static_friction_nm": f_s.tolist(),
        "fig12_nominal_travel_fraction": float(travel),
        "fig12_ipl_max_dev_before_limit_mm": max_dev_before_limit_mm(
            run_virtual_force(make_controller("ipl"), plant())
        ),
        "fig12_joint_max_dev_before_limit_mm": max_dev_before_limit_mm(
            run_virtual_force(_joint_ipl(f_s), plant())
        ),
        "fig14_nominal_peak_force_n": float(push.force_true_world[during, 0].max()),
        "fig14_nominal_reversals_push": velocity_reversals(tip_velocity_world(push)[during, 0]),
        "joint_limit_gap_release_mm": float(deviation_mm(walled)[i_rel]),
    }


def pad_sensitivity(stiffness: float, damping: float, t_push: float) -> dict[str, Any]:
    """Nominal control and the IPL under the human push with another pad (N/m, N s/m) or
    push time (s): fig14's numbers while pushed."""
    env = human_push(t_push=t_push, stiffness=stiffness, damping=damping)
    row: dict[str, Any] = {
        "pad_stiffness_n_per_m": stiffness, "pad_damping_ns_per_m": damping, "t_push_s": t_push,
    }  # fmt: skip
    for kind in ("nominal", "ipl"):
        rec = metrics_fig14({kind: run_push(make_controller(kind), env=env)})[0]
        pre = "" if kind == "nominal" else "ipl_"
        row[f"{pre}velocity_reversals_push"] = rec["velocity_reversals_push"]
        row[f"{pre}contact_losses_push"] = rec["contact_losses_push"]
        row[f"{pre}stick_slip_cycles_push"] = rec["stick_slip_cycles_push"]
        row[f"{pre}breakaway_force_n"] = rec["breakaway_force_n"]
        row[f"{pre}peak_force_n"] = rec["peak_force_push_n"]
        row[f"{pre}max_x_travel_m"] = rec["max_x_travel_m"]
    return row


def identification_sensitivity(factor: float) -> dict[str, Any]:
    """fig12's joint-space IPL when the breakaway torques behind its gains are off by factor."""
    ctrl = _joint_ipl(factor * np.array(FINGER_STATIC))
    return {
        "identified_over_true": factor, "G_p_joint": np.diag(ctrl.G_p_joint).tolist(),
        "max_dev_before_limit_mm": max_dev_before_limit_mm(run_virtual_force(ctrl)),
    }  # fmt: skip


def follow_sensitivity(travel: float, t_push: float, stiffness: float) -> dict[str, Any]:
    """The paper's nominal (no stop, plain J^-1) and the task IPL under a human who pushes
    ``travel`` m in ``t_push`` s through a pad of ``stiffness`` N/m (fig14's
    ``nominal_paper_follow`` and ``ipl`` records, for another push)."""
    env = human_push(travel=travel, t_push=t_push, stiffness=stiffness)
    paper = run_push(
        make_controller("nominal", singular_threshold=0.0), section5_plant(joint_limit=False), env
    )
    ipl = run_push(make_controller("ipl"), env=env)
    during = (paper.t >= env.t_start) & (paper.t < env.t_release)
    t_lim = limit_contact_time(ipl)
    before = during & (ipl.t < t_lim) if t_lim is not None else during
    return {
        "travel_m": travel, "t_push_s": t_push, "pad_stiffness_n_per_m": stiffness,
        "paper_reversals_push": velocity_reversals(tip_velocity_world(paper)[during, 0]),
        "paper_torque_jumps_push": torque_jumps(paper.tau_applied[during]),
        "paper_contact_losses_push": contact_losses(paper.force_true_world[during, 0]),
        "paper_stretched_while_pushed": bool(np.any(paper.sigma_min[during] < SIGMA_STRETCHED)),
        "paper_peak_force_n": float(paper.force_true_world[during, 0].max()),
        "ipl_reversals_until_limit": velocity_reversals(tip_velocity_world(ipl)[before, 0]),
        "ipl_peak_force_until_limit_n": float(ipl.force_true_world[before, 0].max()),
    }  # fmt: skip


def sensor_sensitivity(noise_std: float, bias_x: float, seed: int = 7) -> dict[str, Any]:
    """fig14's nominal and IPL with a force sensor of ``noise_std`` N (seeded) and a bias
    of ``bias_x`` N along the sensor's x axis."""
    row: dict[str, Any] = {"noise_std_n": noise_std, "bias_x_n": bias_x, "seed": seed}
    env = human_push()
    for kind in ("nominal", "ipl"):
        sensor = ForceSensor(noise_std, (bias_x, 0.0, 0.0), rng=np.random.default_rng(seed))
        rec = metrics_fig14({kind: run_push(make_controller(kind), env=env, sensor=sensor)})[0]
        row[f"{kind}_reversals"] = rec["velocity_reversals"]
        row[f"{kind}_peak_force_n"] = rec["peak_force_n"]
        row[f"{kind}_final_x_m"] = rec["final_true_m"][0]
    return row


GEAR_RATIO = 50.0  # Table 2: the encoders sit on the motors, before the harmonic drive


def _encoder_controller(base: type, counts_per_rev: int | None, **kw):
    """``base`` (a controller class) reading q quantised by a motor encoder of
    ``counts_per_rev`` counts (joint resolution 2 pi / (counts N)), and dq as the backward
    difference of that reading over one period, as a real finger's drive would give them;
    None: the true q and dq."""

    class EncoderController(base):
        resolution = 2.0 * np.pi / ((counts_per_rev or 1) * GEAR_RATIO)  # rad at the joint

        def reset(self, q):
            super().reset(q)
            self._q_prev = None

        def step(self, q, dq, force_world):
            if counts_per_rev is None:  # ideal: the plant's own state
                return super().step(q, dq, force_world)
            q_meas = np.round(np.asarray(q) / self.resolution) * self.resolution
            prev = q_meas if self._q_prev is None else self._q_prev
            self._q_prev = q_meas
            return super().step(q_meas, (q_meas - prev) / self.dt, force_world)

    return EncoderController(controller_model(), deformation(), **kw)


def encoder_sensitivity(counts_per_rev: int | None) -> dict[str, Any]:
    """fig12 with quantised joint readings: the task IPL (paper's gains) and the
    joint-space IPL (per-joint deadband gains, G_v dt = 1) until joint 2's stop."""
    G_p, G_v = deadband_gains()
    runs = {
        "ipl": _encoder_controller(PlasticDeformationController, counts_per_rev, ipl=True,
                                   G_p=G_P, G_v=G_V),
        "joint": _encoder_controller(JointSpacePlasticController, counts_per_rev,
                                     G_p_joint=G_p, G_v_joint=G_v),
    }  # fmt: skip
    row: dict[str, Any] = {"counts_per_rev": counts_per_rev}
    for kind, ctrl in runs.items():
        r = run_virtual_force(ctrl)
        row[f"{kind}_max_dev_before_limit_mm"] = max_dev_before_limit_mm(r)
        row[f"{kind}_max_torque_step_nm"] = np.abs(np.diff(r.tau, axis=0)).max(axis=0).tolist()
    return row


ENCODERS = (None, 1 << 16, 1 << 14, 1 << 12, 1 << 10)
SENSORS = ((0.0, 0.0), (0.01, 0.0), (0.03, 0.0), (0.0, 0.05), (0.0, -0.05), (0.03, 0.05))
PADS = ((200.0, 1.0), (500.0, 2.0), (2000.0, 5.0), (5000.0, 10.0), (10000.0, 20.0))
FOLLOW = [(tr, tp, k) for tr in (0.06, 0.063, 0.064, 0.065, 0.07, 0.08) for tp in (1.6, 1.8, 2.2)
          for k in (300.0, 500.0, 1000.0)]  # fmt: skip


#: the optional studies, each a flag of ``main``
OPTIONS = {
    "pads": "also vary the finger pad (200-10000 N/m) and the push time (0.5-2 s)",
    "identification": "also give the per-joint gain rule breakaway torques 0.5-1.5x the true ones",
    "follow": "also vary how far and how fast the person pushes the paper's nominal on to "
    "full stretch (travel 60-80 mm, 1.6-2.2 s, pads 300-1000 N/m)",
    "sensor": "also give fig14's force sensor noise (0.01, 0.03 N) and a bias (+-0.05 N)",
    "encoder": "also read q from motor encoders of 2^16 ... 2^10 counts per turn and dq as "
    "its backward difference (fig12's task and joint-space IPL)",
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m sim.studies.section5_sensitivity", description=__doc__
    )
    ap.add_argument(
        "--fractions", type=float, nargs="*", default=[0.05, 0.10, 0.15],
        help="static friction fractions to run (none: skip)",
    )  # fmt: skip
    for flag, text in OPTIONS.items():
        ap.add_argument(f"--{flag}", action="store_true", help=text)
    args = ap.parse_args(argv)
    if args.encoder:
        for counts in ENCODERS:
            row = encoder_sensitivity(counts)
            print(
                f"encoder {counts or 'ideal'} counts per motor turn: fig12 max dev until the "
                f"stop, task IPL {row['ipl_max_dev_before_limit_mm']:.2f} mm, joint IPL "
                f"(per-joint gains) "
                f"{row['joint_max_dev_before_limit_mm']:.2f} mm; largest torque step per "
                f"period, joint IPL {np.round(row['joint_max_torque_step_nm'], 4).tolist()} N m",
                flush=True,
            )
    if args.sensor:
        for noise, bias in SENSORS:
            row = sensor_sensitivity(noise, bias)
            print(
                f"sensor noise {noise:g} N, bias {bias:+g} N: nominal {row['nominal_reversals']}"
                f" reversals, peak {row['nominal_peak_force_n']:.2f} N; IPL "
                f"{row['ipl_reversals']} reversals, peak {row['ipl_peak_force_n']:.2f} N, ends "
                f"at x = {1e3 * row['ipl_final_x_m']:.1f} mm",
                flush=True,
            )
    if args.follow:
        for tr, tp, k in FOLLOW:
            row = follow_sensitivity(tr, tp, k)
            print(
                f"push {1e3 * tr:g} mm in {tp:g} s, pad {k:g} N/m: nominal as the paper "
                f"{row['paper_reversals_push']} reversals and {row['paper_contact_losses_push']}"
                f" contact losses and {row['paper_torque_jumps_push']} torque jumps while "
                f"pushed, stretched while pushed "
                f"{row['paper_stretched_while_pushed']}, peak force "
                f"{row['paper_peak_force_n']:.2f} N; IPL {row['ipl_reversals_until_limit']} "
                f"reversals, peak force {row['ipl_peak_force_until_limit_n']:.2f} N until the stop",
                flush=True,
            )
    if args.identification:
        for factor in (0.5, 0.7, 1.3, 1.5):
            row = identification_sensitivity(factor)
            print(
                f"F_s identified at {factor:g} x true: joint-space IPL gains "
                f"{np.round(row['G_p_joint']).tolist()} 1/s^2, fig12 max dev until the stop "
                f"{row['max_dev_before_limit_mm']:.2f} mm",
                flush=True,
            )
    if args.pads:
        for k, c in PADS:
            for t_push in (0.5, 1.0, 2.0):
                row = pad_sensitivity(k, c, t_push)
                print(
                    f"pad {k:g} N/m, {c:g} N s/m, push in {t_push:g} s: nominal "
                    f"{row['stick_slip_cycles_push']} stick-slip cycle(s), breakaway "
                    f"{row['breakaway_force_n']:.2f} N, {row['velocity_reversals_push']} "
                    f"reversals, {row['contact_losses_push']} contact losses, peak "
                    f"{row['peak_force_n']:.2f} N, to x = {1e3 * row['max_x_travel_m']:.1f} mm; "
                    f"IPL {row['ipl_stick_slip_cycles_push']} cycle(s), breakaway "
                    f"{row['ipl_breakaway_force_n']:.2f} N, {row['ipl_velocity_reversals_push']} "
                    f"reversals, peak {row['ipl_peak_force_n']:.2f} N",
                    flush=True,
                )
    for f in args.fractions:
        row = sensitivity(f)
        print(
            f"F_s = {f:.2f} x max torque {np.round(row['static_friction_nm'], 4).tolist()} N m: "
            f"fig12 nominal travel {row['fig12_nominal_travel_fraction']:.2f}, max dev until "
            f"the stop: task IPL {row['fig12_ipl_max_dev_before_limit_mm']:.2f} mm, joint IPL "
            f"(per-joint gains) {row['fig12_joint_max_dev_before_limit_mm']:.2f} mm; fig14 "
            f"nominal peak force {row['fig14_nominal_peak_force_n']:.2f} N, reversals while "
            f"pushed {row['fig14_nominal_reversals_push']}; walled IPL gap at release "
            f"{row['joint_limit_gap_release_mm']:.2f} mm",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
