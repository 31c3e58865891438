"""The 1 kHz closed loop and its log.

Data flows one way: force profile -> sensor (here: ideal, the true force's task rows) ->
controller -> torque -> plant -> state. At step k (t_k = k dt) the controller sees the
state and the force sample at t_k; the plant then integrates to t_{k+1} under the held
torque and force.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maxwell_control import ParameterError, PlasticDeformationController
from maxwell_control._validation import as_positive_scalar

from .forces import ForceProfile
from .plant import Plant

_ARRAYS = (
    "t", "q", "dq", "tau", "tau_applied", "tau_nc", "tau_ve", "tau_in", "tau_pl",
    "force_world", "r_tip_true_world", "r_e_model_world", "r_c_world", "dr_c_world",
    "impulse_world", "saturated",
)  # fmt: skip


@dataclass
class SimulationResult:
    """Log of one closed-loop run; one row per control step (time t_k, before the step).

    Arrays (N = number of steps, nv joints, m task rows):
        t (N,) s; q (N, nq) rad; dq (N, nv) rad/s; tau (N, nv) commanded N m;
        tau_applied (N, nv) after saturation; tau_nc, tau_ve, tau_in, tau_pl (N, nv) the
        four terms of eq. 9/12; force_world (N, m) measured force N; r_tip_true_world
        (N, 3) true fingertip position m; r_e_model_world (N, m) endpoint displacement
        from r_0 through the controller's model kinematics m; r_c_world, dr_c_world (N, m)
        reference displacement m and velocity m/s; impulse_world (N, m) ∫F dt N s;
        saturated (N,) bool, a joint's command was clipped.
    meta: JSON-serialisable description (scenario, controller, parameters).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    tau_nc: np.ndarray
    tau_ve: np.ndarray
    tau_in: np.ndarray
    tau_pl: np.ndarray
    force_world: np.ndarray
    r_tip_true_world: np.ndarray
    r_e_model_world: np.ndarray
    r_c_world: np.ndarray
    dr_c_world: np.ndarray
    impulse_world: np.ndarray
    saturated: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def r_e_true_world(self) -> np.ndarray:
        """True endpoint displacement from its start, task rows x, y, m (N, 2)."""
        d = self.r_tip_true_world - self.r_tip_true_world[0]
        return d[:, : self.r_c_world.shape[1]]

    @property
    def saturated_fraction(self) -> float:
        return float(np.mean(self.saturated)) if len(self.saturated) else 0.0

    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (no pickles; ``meta`` stored as JSON text)."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        np.savez_compressed(path, meta_json=np.array(json.dumps(self.meta)), **arrays)
        return path if path.suffix == ".npz" else path.with_suffix(path.suffix + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save` (``allow_pickle=False``)."""
        with np.load(Path(path), allow_pickle=False) as z:
            missing = [k for k in (*_ARRAYS, "meta_json") if k not in z.files]
            if missing:
                raise ParameterError("path", str(path), f"not a simulation result; lacks {missing}")
            kwargs = {k: z[k] for k in _ARRAYS}
            kwargs["meta"] = json.loads(str(z["meta_json"]))
        return cls(**kwargs)


def simulate(
    controller: PlasticDeformationController,
    plant: Plant,
    force: ForceProfile,
    duration: float,
    q0,
    dq0=None,
    meta: dict[str, Any] | None = None,
    observer: Callable[[int, dict[str, np.ndarray]], None] | None = None,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

    Args:
        controller: The controller (its model may differ from the plant's).
        plant: The true robot.
        force: External force profile, N, world axes.
        duration: Simulated time, s.
        q0: Initial joint positions, rad; also the deformation equilibrium point r_0.
        dq0: Initial joint velocities, rad/s (zero by default).
        meta: Extra description stored with the result.
        observer: Called as ``observer(k, log)`` after step k, with the log's arrays
            filled up to row k (read them, do not write); e.g. a live viewer.
    """
    duration = as_positive_scalar("duration", duration)
    dt = controller.dt
    n = int(round(duration / dt))
    plant.reset(q0, dq0)
    controller.reset(plant.q)
    rows = controller.robot.task_rows
    m, nq, nv = len(rows), plant.model.nq, plant.model.nv
    log = {
        "t": np.arange(n) * dt,
        "q": np.empty((n, nq)),
        "dq": np.empty((n, nv)),
        "force_world": np.empty((n, m)),
        "r_tip_true_world": np.empty((n, 3)),
        "r_e_model_world": np.empty((n, m)),
        "r_c_world": np.empty((n, m)),
        "dr_c_world": np.empty((n, m)),
        "impulse_world": np.empty((n, m)),
        "saturated": np.zeros(n, dtype=bool),
    }
    for k in ("tau", "tau_applied", "tau_nc", "tau_ve", "tau_in", "tau_pl"):
        log[k] = np.empty((n, nv))
    terms = controller.terms
    for k in range(n):
        t = k * dt
        f_world = force(t)
        f_task = f_world[rows]
        log["q"][k] = plant.q
        log["dq"][k] = plant.dq
        log["r_tip_true_world"][k] = plant.tip_position_world()
        log["r_c_world"][k] = controller._s[:m]
        log["dr_c_world"][k] = controller._s[m : 2 * m]
        log["impulse_world"][k] = controller._impulse
        tau = controller.step(plant.q, plant.dq, f_task)
        log["r_e_model_world"][k] = controller.r_e_world
        log["force_world"][k] = f_task
        log["tau"][k] = tau
        log["tau_nc"][k] = terms.nc
        log["tau_ve"][k] = terms.ve
        log["tau_in"][k] = terms.in_
        log["tau_pl"][k] = terms.pl
        log["saturated"][k] = plant.step(tau, f_world, dt)
        log["tau_applied"][k] = plant.tau_applied
        if observer is not None:
            observer(k, log)
    info = {"dt": dt, "dt_sub": plant.dt_sub, "duration": duration, "ipl": controller.ipl}
    info.update(meta or {})
    return SimulationResult(meta=info, **log)
