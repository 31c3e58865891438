"""Baselines: a person grips, moves, holds and lets go; Voigt, Maxwell and Zener."""

from __future__ import annotations

import numpy as np

from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    K_D,
    PAD_DAMPING,
    PAD_STIFFNESS,
    TIP_START_WORLD,
    ZENER_K_E,
    deviation_mm,
    limit_contact_time,
    make_controller,
    make_record,
    run_loop,
    section5_plant,
)
from sim.world.contact import HumanGrip
from sim.world.sensor import ForceSensor

# -- baselines: Voigt and Zener through the same machinery ----------------------------------
#: A person grips the fingertip, moves it 20 mm along +x in 0.5 s, holds it still for 1 s
#: (the held obstacle) and lets go; the grip is as stiff and damped as the finger pad.
GRIP = dict(travel=0.02, t_start=0.1, t_move=0.5, t_hold=1.0)


def human_grip() -> HumanGrip:
    """:data:`GRIP` on the tip at the start posture (a two-sided pinch, :class:`HumanGrip`)."""
    return HumanGrip(
        TIP_START_WORLD, (1.0, 0.0, 0.0), stiffness=PAD_STIFFNESS, damping=PAD_DAMPING, **GRIP
    )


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
            runs[key] = run_loop(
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
            make_record(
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
