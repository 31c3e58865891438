"""The paper's Section 5 experiments in simulation, and its future work, as named scenarios.

One module per experiment: :mod:`.virtual_force` (fig12), :mod:`.push` (fig14,
fig16), :mod:`.singularity`, :mod:`.joint_limit`, :mod:`.voigt_vs_maxwell`,
:mod:`.impact`; :mod:`.common` holds what they share. This package re-exports their
public names, and :data:`SCENARIOS` and :func:`run_scenario` run them by name.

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

from collections.abc import Callable
from typing import Any

from maxwell_control import ParameterError
from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    C_D,
    CONTROLLER_KINDS,
    CONTROLLER_VISCOUS,
    G_P,
    G_V,
    K_D,
    LIMIT_X_TRAVEL,
    LIMITS_NM,
    M_D,
    PAD_DAMPING,
    PAD_STIFFNESS,
    PUSH,
    PUSH_FOLLOW,
    SIGMA_STRETCHED,
    TIP_DEADBAND,
    TIP_START_WORLD,
    V_REVERSAL,
    ZENER_K_E,
    controller_model,
    deadband_gains,
    deformation,
    deviation_mm,
    human_push,
    joint2_limit_angle,
    limit_contact_time,
    make_controller,
    make_record,
    path_deviation_mm,
    run_loop,
    section5_plant,
    stiff_task_gains,
    tip_velocity_world,
    velocity_reversals,
)
from sim.paper.section5.impact import (
    IMPACT,
    impact_body,
    metrics_impact,
    run_impact,
)
from sim.paper.section5.joint_limit import (
    records_joint_limit,
    reference_wall,
    run_joint_limit,
    walled_controller,
)
from sim.paper.section5.push import (
    TORQUE_JUMP_FRACTION,
    breakaway_force_n,
    contact_losses,
    metrics_fig14,
    metrics_fig16,
    push_of,
    records_fig14,
    run_fig14,
    run_push,
    stick_slip_cycles,
    torque_jumps,
)
from sim.paper.section5.singularity import (
    GUARD_RATE,
    SINGULAR_PUSH,
    STRETCH_MARGIN,
    guarded_settings,
    metrics_guarded_singularity,
    metrics_singularity,
    run_singularity,
)
from sim.paper.section5.virtual_force import (
    NO_STOP_KINDS,
    max_dev_before_limit_mm,
    metrics_fig12,
    run_fig12,
    run_virtual_force,
    stop_floor_mm,
)
from sim.paper.section5.voigt_vs_maxwell import (
    AFTER_RELEASE,
    GRIP,
    human_grip,
    metrics_voigt_vs_maxwell,
    run_voigt_vs_maxwell,
)

SCENARIOS: dict[str, tuple[Callable[[], dict], Callable[[dict], list]]] = {
    "fig12": (run_fig12, metrics_fig12),
    "fig14": (run_fig14, records_fig14),
    "singularity": (run_singularity, metrics_singularity),
    "joint_limit": (run_joint_limit, records_joint_limit),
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


__all__ = [
    "AFTER_RELEASE",
    "CONTROLLER_KINDS",
    "CONTROLLER_VISCOUS",
    "C_D",
    "GRIP",
    "GUARD_RATE",
    "G_P",
    "G_V",
    "IMPACT",
    "K_D",
    "LIMITS_NM",
    "LIMIT_X_TRAVEL",
    "M_D",
    "NO_STOP_KINDS",
    "PAD_DAMPING",
    "PAD_STIFFNESS",
    "PUSH",
    "PUSH_FOLLOW",
    "SCENARIOS",
    "SIGMA_STRETCHED",
    "SINGULAR_PUSH",
    "STRETCH_MARGIN",
    "TIP_DEADBAND",
    "TIP_START_WORLD",
    "TORQUE_JUMP_FRACTION",
    "V_REVERSAL",
    "ZENER_K_E",
    "breakaway_force_n",
    "contact_losses",
    "controller_model",
    "deadband_gains",
    "deformation",
    "deviation_mm",
    "guarded_settings",
    "human_grip",
    "human_push",
    "impact_body",
    "joint2_limit_angle",
    "limit_contact_time",
    "make_controller",
    "make_record",
    "max_dev_before_limit_mm",
    "metrics_fig12",
    "metrics_fig14",
    "metrics_fig16",
    "metrics_guarded_singularity",
    "metrics_impact",
    "metrics_singularity",
    "metrics_voigt_vs_maxwell",
    "path_deviation_mm",
    "push_of",
    "records_fig14",
    "records_joint_limit",
    "reference_wall",
    "run_fig12",
    "run_fig14",
    "run_impact",
    "run_joint_limit",
    "run_loop",
    "run_push",
    "run_scenario",
    "run_singularity",
    "run_virtual_force",
    "run_voigt_vs_maxwell",
    "section5_plant",
    "stick_slip_cycles",
    "stiff_task_gains",
    "stop_floor_mm",
    "tip_velocity_world",
    "torque_jumps",
    "velocity_reversals",
    "walled_controller",
]
