"""Future work: joint 2's limit as a virtual wall in the reference (no windup)."""

from __future__ import annotations

import numpy as np

from maxwell_control.reference_limits import (
    LimitedPlasticController,
    ReferenceWall,
)
from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    G_P,
    G_V,
    controller_model,
    deformation,
    joint2_limit_angle,
    section5_plant,
    stiff_task_gains,
)
from sim.paper.section5.push import (
    metrics_fig14,
    run_push,
)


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


def records_joint_limit(runs):
    recs = metrics_fig14(runs, scenario="joint_limit")
    for r in recs:
        r["case"] = "human_push_wall"
    return recs
