"""Future work: the stretched singularity, damped vs plain inverse, a workspace wall, the
safety guard."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from maxwell_control.reference_limits import (
    LimitedPlasticController,
    WorkspaceWall,
)
from maxwell_control.safety import GuardSettings, SafetyGuard
from sim.loop.runner import GuardedRun, SimulationResult, run_guarded
from sim.paper.section5.common import (
    G_P,
    G_V,
    TIP_START_WORLD,
    controller_model,
    deformation,
    deviation_mm,
    make_controller,
    make_record,
    run_loop,
    section5_plant,
    tip_velocity_world,
    velocity_reversals,
)
from sim.paper.section5.push import (
    torque_jumps,
)
from sim.physics.finger import Q_INITIAL, FingerParameters
from sim.world.forces import ForceSequence
from sim.world.sensor import ForceSensor

# -- future work: singularities --------------------------------------------------------------
STRETCH_MARGIN = 0.002  # m: the reference's workspace wall, inside the reach L1 + L2
SINGULAR_PUSH = ForceSequence([((0.3, 0.0), 1.0), ((-0.3, 0.0), 0.75)])


def run_singularity() -> dict[str, SimulationResult]:
    runs = {}
    for case, thr in (("damped", 0.01), ("plain", 0.0)):
        ctrl = make_controller("ipl", singular_threshold=thr)
        runs[case] = run_loop(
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
    runs["damped_wall"] = run_loop(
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
    """The singularity record of a :func:`sim.loop.runner.run_guarded` run.

    The torque is the emitted one.
    """
    v = np.gradient(r.tip_world, r.t, axis=0)
    return make_record(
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
        final_true_m=(r.tip_world[-1] - TIP_START_WORLD)[:2], desired_final_m=r.r_c_world[-1],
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
            make_record(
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
