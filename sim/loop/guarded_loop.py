"""A lean closed loop for the safety guard: sensor -> guard -> controller -> plant.

Unlike :func:`sim.loop.runner.simulate` it logs only every ``record_every``-th step (plus a few
running statistics over every step), so that long runs (10 minutes simulated, 600,000
control steps) stay cheap in time and memory. Data flow per step k (t_k = k dt):

    true force F(t_k) (profile + the plant's contact force, if it has one)
    -> sensor.read -> guard.step(q, dq, reading, seq) -> tau -> plant.step(tau, F_profile)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from maxwell_control import ParameterError
from maxwell_control.safety import SafetyGuard
from sim.physics.plant import Plant
from sim.world.sensor_faults import FaultySensor

_PAGE_KIB = 4


def rss_kib() -> int:
    """Resident set size of this process, KiB (Linux ``/proc/self/statm``; 0 elsewhere)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, ValueError, IndexError):
        return 0
    return pages * _PAGE_KIB


@dataclass
class GuardedRun:
    """What :func:`run_guarded` kept.

    Attributes (N_rec recorded rows, every ``record_every``-th step, time t_k before it):
        t (N_rec,) s; tip_world (N_rec, 3) true tip position, m; r_c_world (N_rec, m)
        reference displacement, m; tau (N_rec, nv) emitted torque, N m;
        force_task (N_rec, m) true force rows, N; q (N_rec, nq) joint positions, rad;
        sigma_min (N_rec,) the controller's smallest singular value of J, m/rad.
    Statistics over every step:
        max_abs_tau N m; max_dtau largest per-step change of any joint's torque, N m;
        all_finite every torque, q and dq finite; limited_steps steps changed by
        saturation or the rate limit; rss_kib [(t s, RSS KiB)] ten samples over the run.
    """

    t: np.ndarray
    tip_world: np.ndarray
    r_c_world: np.ndarray
    tau: np.ndarray
    force_task: np.ndarray
    max_abs_tau: float
    max_dtau: float
    all_finite: bool
    limited_steps: int
    rss_kib: list[tuple[float, int]] = field(default_factory=list)
    q: np.ndarray | None = None
    sigma_min: np.ndarray | None = None


def run_guarded(
    guard: SafetyGuard,
    plant: Plant,
    force: Callable[[float], np.ndarray],
    duration: float,
    q0,
    sensor: FaultySensor | None = None,
    record_every: int = 1,
    events: dict[int, Callable[[SafetyGuard], None]] | None = None,
) -> GuardedRun:
    """Run the guarded loop for ``duration`` s at the controller's period.

    Args:
        guard: The guard (its controller sets dt); it is reset at q0.
        plant: The true robot; it starts at q0 (rad) at rest.
        force: ``t -> force_world`` (3,), N: the external (human) force on the tip.
        sensor: Force sensor model (None: ideal, a new sample every step).
        record_every: Keep every n-th step in the arrays (>= 1).
        events: {step index: function(guard)} called before that step's guard.step.
    """
    dt = guard.dt
    n = int(round(duration / dt))
    if n < 1:
        raise ParameterError("duration", duration, f"must be at least one period ({dt} s)")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ParameterError("record_every", record_every, "must be an integer >= 1")
    events = events or {}
    rows = guard.robot.task_rows
    m, nv = len(rows), plant.model.nv
    sensor = sensor if sensor is not None else FaultySensor(m)
    plant.reset(q0)
    guard.reset(plant.q)
    n_rec = (n + record_every - 1) // record_every
    t_log = np.empty(n_rec)
    tip = np.empty((n_rec, 3))
    r_c = np.empty((n_rec, m))
    tau_log = np.empty((n_rec, nv))
    f_log = np.empty((n_rec, m))
    q_log = np.empty((n_rec, plant.model.nq))
    sigma_log = np.empty(n_rec)
    rss_every = max(1, n // 10)
    rss: list[tuple[float, int]] = []
    prev = np.zeros(nv)
    max_abs, max_d, finite, limited = 0.0, 0.0, True, 0
    contact = getattr(plant, "contact_force_world", None)
    for k in range(n):
        t = k * dt
        f_ext = np.asarray(force(t), dtype=float)
        f_true = f_ext + plant.contact_force_world if contact is not None else f_ext
        reading, seq = sensor.read(k, t, f_true[rows])
        if k in events:
            events[k](guard)
        tau = guard.step(plant.q, plant.dq, reading, seq)
        a = float(np.max(np.abs(tau)))
        d = float(np.max(np.abs(tau - prev)))
        max_abs = a if a > max_abs else max_abs
        max_d = d if d > max_d else max_d
        limited += guard.limited
        prev = tau
        if k % record_every == 0:
            i = k // record_every
            t_log[i] = t
            tip[i] = plant.tip_position_world()
            r_c[i] = guard.controller.r_c_world
            tau_log[i] = tau
            f_log[i] = f_true[rows]
            q_log[i] = plant.q
            sigma_log[i] = guard.controller.sigma_min
        if k % rss_every == 0:
            rss.append((t, rss_kib()))
        plant.step(tau, f_ext, dt)
        if not (np.isfinite(plant.q).all() and np.isfinite(plant.dq).all()):
            finite = False
            break
    finite = finite and bool(np.isfinite(max_abs))
    return GuardedRun(
        t_log, tip, r_c, tau_log, f_log, max_abs, max_d, finite, limited, rss, q_log, sigma_log
    )
