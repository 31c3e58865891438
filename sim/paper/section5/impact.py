"""Future work: impact absorption (catching): a free body hits the fingertip."""

from __future__ import annotations

import numpy as np

from maxwell_control import (
    MaxwellModel,
)
from maxwell_control.fast_planar import PlanarTwoJointController
from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    C_D,
    G_P,
    G_V,
    K_D,
    TIP_START_WORLD,
    controller_model,
    make_controller,
    make_record,
    run_loop,
    section5_plant,
)
from sim.world.contact import FreeBody
from sim.world.sensor import ForceSensor

# -- future work: impact absorption (catching) -------------------------------------------------
IMPACT = dict(mass=0.05, speed=0.3, gap=0.001, stiffness=2000.0, damping=1.0)


def impact_body() -> FreeBody:
    n = np.array([0.0, 1.0, 0.0])  # the body comes from -y, moving +y (across the distal link)
    return FreeBody(
        IMPACT["mass"], TIP_START_WORLD - IMPACT["gap"] * n, IMPACT["speed"] * n, n,
        IMPACT["stiffness"], IMPACT["damping"],
    )  # fmt: skip


def run_impact() -> dict[str, SimulationResult]:
    runs = {}
    for case, kind, model in (("voigt", "ipl", "voigt"), ("maxwell_nominal", "nominal", "maxwell"),
                              ("maxwell_ipl", "ipl", "maxwell")):  # fmt: skip
        runs[case] = run_loop(
            make_controller(kind, model), section5_plant(), impact_body(), 0.6,
            ForceSensor(), scenario="impact", controller=case,
        )  # fmt: skip
    # what does absorb it: the virtual mass M_d matched to the body's mass
    md = (IMPACT["mass"], IMPACT["mass"])
    ctrl = PlanarTwoJointController(
        controller_model(), MaxwellModel(md, K_D, C_D), ipl=True, G_p=G_P, G_v=G_V
    )
    runs["maxwell_ipl_light"] = run_loop(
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
            make_record(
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
