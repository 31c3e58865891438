"""Experiment 1 (Figs. 11, 12): a virtual constant force written over the sensor reading."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.loop.runner import SimulationResult
from sim.paper.section5.common import (
    CONTROLLER_KINDS,
    TIP_START_WORLD,
    deviation_mm,
    joint2_limit_angle,
    limit_contact_time,
    make_controller,
    make_record,
    path_deviation_mm,
    run_loop,
    section5_plant,
)
from sim.physics.finger import FingerParameters, finger_model
from sim.physics.friction import (
    FINGER_COULOMB,
    FINGER_STRIBECK,
    FINGER_VISCOUS,
    JointFriction,
)
from sim.physics.plant import Plant
from sim.world.contact import ProfileEnvironment
from sim.world.forces import ConstantForce
from sim.world.sensor import ForceSensor


# -- experiment 1: virtual constant force (Figs. 11, 12) -------------------------------------
def run_virtual_force(ctrl, plant: Plant | None = None, **meta) -> SimulationResult:
    """Experiment 1's run (2 s): virtual F = (0.2, 0.2) N for 0.5 s over the sensor reading.

    ``plant``: the true finger, :func:`section5_plant` by default.
    """
    virtual = ConstantForce([0.2, 0.2], 0.0, 0.5)
    env = ProfileEnvironment(ConstantForce([0.0, 0.0], 0.0, 0.5))  # nothing touches it
    plant = section5_plant() if plant is None else plant
    return run_loop(ctrl, plant, env, 2.0, ForceSensor(virtual=virtual), **meta)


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
    for kind, r in runs.items():
        dev = deviation_mm(r)
        desired = np.linalg.norm(r.r_c_world[-1])
        moved = np.linalg.norm(r.r_e_true_world[-1])
        moving = np.abs(r.dq) > 1e-6
        start = [
            float(r.t[np.argmax(moving[:, j])]) if moving[:, j].any() else None for j in (0, 1)
        ]
        out.append(
            make_record(
                "fig12", _FIG12_CASE.get(kind.rsplit("_no_", 1)[-1], "virtual_force"), kind,
                travel_fraction=moved / desired, max_dev_mm=dev.max(),
                max_dev_before_limit_mm=max_dev_before_limit_mm(r),
                limit_contact_s=limit_contact_time(r),
                end_dev_mm=dev[-1],
                stop_floor_mm=stop_floor_mm(TIP_START_WORLD[:2] + r.r_c_world[-1]),
                path_dev_mm=path_deviation_mm(r), final_true_m=r.r_e_true_world[-1],
                desired_final_m=r.r_c_world[-1], joint_start_s=start,
                max_abs_tau_nm=np.abs(r.tau).max(axis=0),
            )
        )  # fmt: skip
    return out
