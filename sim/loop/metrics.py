"""Metrics of a run, as the paper measures them (SI units; *_mm in millimetres)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.loop.runner import SimulationResult


def deviation_metrics(result: SimulationResult, C_d: np.ndarray) -> dict[str, Any]:
    """Deviation from the reference and end points of one run.

    - ``max_dev_mm``, ``rms_dev_mm``: distance of the endpoint, as the controller measures
      it through its own model kinematics, from r_c over the run (the paper's measure).
    - ``max_dev_true_mm``: the same for the true endpoint displacement.
    - ``final_m``, ``final_true_m``: endpoint displacement [x, y] at the end, m.
    - ``predicted_final_m``: C_d^-1 ∫F dt at the end, m.
    - ``saturated_fraction``: fraction of steps where a torque was clipped.
    """
    dev = np.linalg.norm(result.r_e_model_world - result.r_c_world, axis=1)
    dev_true = np.linalg.norm(result.r_e_true_world - result.r_c_world, axis=1)
    impulse_end = result.impulse_world[-1] + result.force_world[-1] * result.meta["dt"]
    return {
        "max_dev_mm": float(1e3 * dev.max()),
        "rms_dev_mm": float(1e3 * np.sqrt(np.mean(dev**2))),
        "max_dev_true_mm": float(1e3 * dev_true.max()),
        "final_m": result.r_e_model_world[-1].tolist(),
        "final_true_m": result.r_e_true_world[-1].tolist(),
        "predicted_final_m": (np.linalg.solve(C_d, impulse_end)).tolist(),
        "saturated_fraction": result.saturated_fraction,
        "duration_s": float(result.t[-1] + result.meta["dt"]),
    }
