"""How the Section 5 findings depend on the assumed static friction (not given by the paper).

``python -m sim.section5_sensitivity [--fractions 0.05 0.10 0.15]`` reruns experiment 1
(fig12) and the human push (fig14) with static friction F_s set to each fraction of the
joints' maximum torques (Table 2; Coulomb 0.7 F_s) and prints one line per fraction:
nominal travel, the task IPL's and the joint-space IPL's maximum deviation until joint
2's stop (the per-joint gains recomputed from that F_s by the deadband rule), the nominal
human push's peak force and velocity reversals while pushed, and the walled IPL's
reference-robot gap at release at the paper's gains. The documented values
(``docs/section5.md``) use 0.10.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from maxwell_control import PlasticDeformationController
from maxwell_control.joint_space import JointSpacePlasticController
from maxwell_control.reference_limits import LimitedPlasticController

from .contact import ProfileEnvironment
from .forces import ConstantForce
from .friction import FINGER_MAX_TORQUE, FINGER_STATIC
from .section5 import (
    G_P,
    G_V,
    _run,
    controller_model,
    deadband_gains,
    deformation,
    deviation_mm,
    human_push,
    limit_contact_time,
    reference_wall,
    section5_plant,
    tip_velocity_world,
    velocity_reversals,
)
from .sensor import ForceSensor


def _before_stop_max_dev(r) -> float:
    t_lim = limit_contact_time(r)
    dev = deviation_mm(r)
    return float(dev[r.t < t_lim].max() if t_lim is not None else dev.max())


def sensitivity(static_fraction: float) -> dict[str, Any]:
    """The Section 5 numbers at one static-friction fraction (see the module docstring)."""
    plant = lambda: section5_plant(static_fraction=static_fraction)  # noqa: E731
    f_s = static_fraction * np.array(FINGER_MAX_TORQUE)
    virtual = ConstantForce([0.2, 0.2], 0.0, 0.5)
    G_p, G_v = deadband_gains(f_s)
    ctrls = {
        "nominal": PlasticDeformationController(controller_model(), deformation(), ipl=False),
        "ipl": PlasticDeformationController(
            controller_model(), deformation(), ipl=True, G_p=G_P, G_v=G_V
        ),
        "joint": JointSpacePlasticController(
            controller_model(), deformation(), G_p_joint=G_p, G_v_joint=G_v
        ),
    }
    fig12 = {}
    for kind, ctrl in ctrls.items():
        env = ProfileEnvironment(ConstantForce([0.0, 0.0], 0.0, 0.5))
        fig12[kind] = _run(ctrl, plant(), env, 2.0, ForceSensor(virtual=virtual))
    nominal = fig12["nominal"]
    travel = np.linalg.norm(nominal.r_e_true_world[-1]) / np.linalg.norm(nominal.r_c_world[-1])
    env = human_push()
    push = _run(
        PlasticDeformationController(controller_model(), deformation(), ipl=False), plant(),
        human_push(), env.end_time + 0.2, ForceSensor(),
    )  # fmt: skip
    during = (push.t >= env.t_start) & (push.t < env.t_release)
    walled = _run(
        LimitedPlasticController(controller_model(), deformation(), reference_wall(), G_p=G_P,
                                 G_v=G_V),
        plant(), human_push(), env.end_time + 0.2, ForceSensor(),
    )  # fmt: skip
    i_rel = np.searchsorted(walled.t, env.t_release)
    return {
        "static_fraction": static_fraction,
        "static_friction_nm": f_s.tolist(),
        "fig12_nominal_travel_fraction": float(travel),
        "fig12_ipl_max_dev_before_limit_mm": _before_stop_max_dev(fig12["ipl"]),
        "fig12_joint_max_dev_before_limit_mm": _before_stop_max_dev(fig12["joint"]),
        "fig14_nominal_peak_force_n": float(push.force_true_world[during, 0].max()),
        "fig14_nominal_reversals_push": velocity_reversals(tip_velocity_world(push)[during, 0]),
        "joint_limit_gap_release_mm": float(deviation_mm(walled)[i_rel]),
    }


def pad_sensitivity(stiffness: float, damping: float, t_push: float) -> dict[str, Any]:
    """Nominal control under the human push with another pad (N/m, N s/m) or push time (s)."""
    env = human_push(t_push=t_push, stiffness=stiffness, damping=damping)
    r = _run(
        PlasticDeformationController(controller_model(), deformation(), ipl=False),
        section5_plant(), env, env.end_time + 0.2, ForceSensor(),
    )  # fmt: skip
    during = (r.t >= env.t_start) & (r.t < env.t_release)
    touching = r.force_true_world[during, 0] > 0.0
    return {
        "pad_stiffness_n_per_m": stiffness, "pad_damping_ns_per_m": damping, "t_push_s": t_push,
        "velocity_reversals_push": velocity_reversals(tip_velocity_world(r)[during, 0]),
        "contact_losses_push": int(np.count_nonzero(touching[:-1] & ~touching[1:])),
        "peak_force_n": float(r.force_true_world[during, 0].max()),
    }  # fmt: skip


def identification_sensitivity(factor: float) -> dict[str, Any]:
    """fig12's joint-space IPL when the breakaway torques behind its gains are off by factor."""
    G_p, G_v = deadband_gains(factor * np.array(FINGER_STATIC))
    ctrl = JointSpacePlasticController(
        controller_model(), deformation(), G_p_joint=G_p, G_v_joint=G_v
    )
    env = ProfileEnvironment(ConstantForce([0.0, 0.0], 0.0, 0.5))
    virtual = ConstantForce([0.2, 0.2], 0.0, 0.5)
    r = _run(ctrl, section5_plant(), env, 2.0, ForceSensor(virtual=virtual))
    return {
        "identified_over_true": factor, "G_p_joint": G_p.tolist(),
        "max_dev_before_limit_mm": _before_stop_max_dev(r),
    }  # fmt: skip


PADS = ((200.0, 1.0), (500.0, 2.0), (2000.0, 5.0), (5000.0, 10.0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.section5_sensitivity", description=__doc__)
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.05, 0.10, 0.15])
    ap.add_argument("--pads", action="store_true", help="also vary the finger pad and push time")
    ap.add_argument(
        "--identification", action="store_true",
        help="also give the per-joint gain rule breakaway torques 0.5-1.5x the true ones",
    )  # fmt: skip
    args = ap.parse_args(argv)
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
            for t_push in (1.0, 0.5):
                row = pad_sensitivity(k, c, t_push)
                print(
                    f"pad {k:g} N/m, {c:g} N s/m, push in {t_push:g} s: nominal reversals "
                    f"while pushed {row['velocity_reversals_push']}, contact losses "
                    f"{row['contact_losses_push']}, peak force {row['peak_force_n']:.2f} N",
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
