"""The 1 kHz closed loop and its log.

Data flows one way: environment (a force profile or a contact model) -> sensor ->
controller -> torque -> plant -> state. At step k (t_k = k dt) the controller sees the
state and the force sample at t_k; the plant then integrates to t_{k+1} under the held
torque. A force profile is held over the period (Section 4); a contact model
(:class:`sim.world.contact.Environment`) is evaluated from the plant state at every plant
sub-step. Without a sensor the controller gets the true force's task rows (ideal
sensor); with a :class:`sim.world.sensor.ForceSensor` it gets the reading, in sensor axes,
turned into world axes with the controller's model kinematics, or the sensor's virtual
force when one is set.

Two loops share this module. :func:`simulate` logs every control step (the paper's
figures). :func:`run_guarded` runs the loop behind a :class:`SafetyGuard` with a faulty
sensor, keeps every ``record_every``-th step and running statistics, so that runs of
minutes (600,000 steps) stay cheap: true force -> ``sensor.read`` -> ``guard.step(q, dq,
reading, seq)`` -> torque -> ``plant.step``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from maxwell_control import ParameterError, PlasticDeformationController
from maxwell_control.safety import SafetyGuard
from maxwell_control.sensor_frame import sensor_force_to_world
from maxwell_control.validation import as_positive_scalar
from sim.physics.plant import Plant
from sim.world.contact import Environment, ProfileEnvironment
from sim.world.forces import ForceProfile
from sim.world.sensor import ForceSensor
from sim.world.sensor_faults import FaultySensor

_ARRAYS = (
    "t", "q", "dq", "tau", "tau_applied", "tau_nc", "tau_ve", "tau_in", "tau_pl",
    "force_world", "r_tip_true_world", "r_e_model_world", "r_c_world", "dr_c_world",
    "impulse_world", "saturated",
)  # fmt: skip
#: Optional arrays (None when a run does not produce them); saved only when present.
_OPTIONAL = (
    "force_true_world", "force_sensor_local", "env_state", "sigma_min", "tau_limit_peak",
    "q_ref",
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
    Optional arrays (None unless the run has an environment or a sensor):
        force_true_world (N, 3) true force on the tip at t_k, N; force_sensor_local (N, 3)
        the sensor reading in sensor axes, N; env_state (N, k) the environment's state
        (``meta["env_state_names"]``); sigma_min (N,) smallest singular value of the
        controller's J, m/rad; tau_limit_peak (N, nv) largest |joint-stop torque| over
        each period, N m; q_ref (N, nq) the joint-space reference of a joint-space
        controller, rad.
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
    force_true_world: np.ndarray | None = None
    force_sensor_local: np.ndarray | None = None
    env_state: np.ndarray | None = None
    sigma_min: np.ndarray | None = None
    tau_limit_peak: np.ndarray | None = None
    q_ref: np.ndarray | None = None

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
        arrays.update({k: getattr(self, k) for k in _OPTIONAL if getattr(self, k) is not None})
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
            kwargs.update({k: z[k] for k in _OPTIONAL if k in z.files})
            kwargs["meta"] = json.loads(str(z["meta_json"]))
        return cls(**kwargs)


def simulate(
    controller: PlasticDeformationController,
    plant: Plant,
    force: ForceProfile | Environment,
    duration: float,
    q0,
    dq0=None,
    meta: dict[str, Any] | None = None,
    sensor: ForceSensor | None = None,
    observer: Callable[[int, dict[str, np.ndarray]], None] | None = None,
) -> SimulationResult:
    """Run the closed loop for ``duration`` seconds at the controller's period.

    Args:
        controller: The controller (its model may differ from the plant's).
        plant: The true robot.
        force: External force: a profile (N, world axes, held over each period) or an
            environment (a contact model evaluated at every plant sub-step).
        duration: Simulated time, s.
        q0: Initial joint positions, rad; also the deformation equilibrium point r_0.
        dq0: Initial joint velocities, rad/s (zero by default).
        meta: Extra description stored with the result.
        sensor: Force sensor model; None = ideal (the true force's task rows).
        observer: Called as ``observer(k, log)`` after step k, with the log's arrays
            filled up to row k (read them, do not write); e.g. a live viewer.
    """
    duration = as_positive_scalar("duration", duration)
    if not isinstance(force, ForceProfile | Environment):
        raise ParameterError("force", force, "must be a ForceProfile or an Environment")
    if sensor is not None and not isinstance(sensor, ForceSensor):
        raise ParameterError("sensor", sensor, "must be a ForceSensor or None")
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
    info = {"dt": dt, "dt_sub": plant.dt_sub, "duration": duration, "ipl": controller.ipl}
    if isinstance(force, ForceProfile) and sensor is None:
        _loop_profile(controller, plant, force, log, n, dt, observer)
    else:
        env = force if isinstance(force, Environment) else ProfileEnvironment(force)
        _loop_general(
            controller, plant, env, isinstance(force, Environment), sensor, log, n, dt, observer
        )
        info["env_state_names"] = list(env.state_names)
        info.update(log.pop("_meta"))
        info["sensor"] = (
            None
            if sensor is None
            else {
                "noise_std": sensor.noise_std.tolist(),
                "bias": sensor.bias.tolist(),
                "range": sensor.range.tolist(),
                "virtual": sensor.virtual is not None,
            }
        )
    friction = getattr(plant, "friction", None)
    if friction is not None:
        info["friction_unconverged_solves"] = friction.unconverged_solves
    info.update(meta or {})
    return SimulationResult(meta=info, **log)


def _loop_profile(controller, plant, force, log, n, dt, observer=None) -> None:
    """Section 4: a force profile held over each period, an ideal sensor.

    The true tip position at t_k comes from the plant's first sub-step
    (:attr:`Plant.tip_start_world`) when the plant has its own step, else from its
    forward kinematics before the step.
    """
    rows = controller.robot.task_rows
    own_step = type(plant).step is Plant.step
    for k in range(n):
        f_world = force(k * dt)
        f_task = f_world[rows]
        ref = controller.reference  # at t_k
        log["q"][k] = plant.q
        log["dq"][k] = plant.dq
        log["r_c_world"][k] = ref.x
        log["dr_c_world"][k] = ref.dx
        log["impulse_world"][k] = ref.impulse
        if not own_step:
            log["r_tip_true_world"][k] = plant.tip_position_world()
        tau = controller.step(plant.q, plant.dq, f_task)
        _log_step(log, k, controller, f_task, tau)
        log["saturated"][k] = plant.step(tau, f_world, dt)
        if own_step:
            log["r_tip_true_world"][k] = plant.tip_start_world
        log["tau_applied"][k] = plant.tau_applied
        if observer is not None:
            observer(k, log)


def _log_step(log, k, controller, f_task, tau) -> None:
    """Row k of what the controller's step gave: r_e, the force, the torque, its terms."""
    terms = controller.terms
    log["r_e_model_world"][k] = controller.r_e_world
    log["force_world"][k] = f_task
    log["tau"][k] = tau
    log["tau_nc"][k] = terms.nc
    log["tau_ve"][k] = terms.ve
    log["tau_in"][k] = terms.in_
    log["tau_pl"][k] = terms.pl


def _loop_general(controller, plant, env, per_substep, sensor, log, n, dt, observer=None) -> None:
    """Environment -> sensor -> controller -> plant, with the optional arrays logged."""
    rows = controller.robot.task_rows
    nq, nv = plant.model.nq, plant.model.nv
    env.reset()
    log["force_true_world"] = np.empty((n, 3))
    log["force_sensor_local"] = np.empty((n, 3))
    log["env_state"] = np.empty((n, len(env.state_names)))
    log["sigma_min"] = np.empty(n)
    log["tau_limit_peak"] = np.zeros((n, nv))
    clipped = np.zeros(n, dtype=bool)  # the sensor's reading clipped at its range
    has_q_ref = hasattr(controller, "q_ref")
    if has_q_ref:
        log["q_ref"] = np.empty((n, nq))
    joint_ref = getattr(controller, "joint_reference", None)  # its IK residual, m
    ik_residual = 0.0 if joint_ref is not None else None
    for k in range(n):
        t = k * dt
        r_tip, v_tip, R_tip = plant.tip_state_world()
        f_true = env.force_world(t, r_tip, v_tip)
        if sensor is None:
            f_local = R_tip.T @ f_true
            f_task = f_true[rows]
        else:
            f_local = sensor.measure(f_true, R_tip)
            clipped[k] = sensor.clipped
            if sensor.virtual is not None:
                f_task = sensor.virtual(t)[rows]
            else:
                f_task = sensor_force_to_world(controller.robot, plant.q, f_local)[rows]
        log["q"][k] = plant.q
        log["dq"][k] = plant.dq
        log["r_tip_true_world"][k] = r_tip
        ref = controller.reference  # at t_k
        log["r_c_world"][k] = ref.x
        log["dr_c_world"][k] = ref.dx
        log["impulse_world"][k] = ref.impulse
        log["env_state"][k] = env.state()
        log["force_true_world"][k] = f_true
        log["force_sensor_local"][k] = f_local
        tau = controller.step(plant.q, plant.dq, f_task)
        if has_q_ref:
            log["q_ref"][k] = controller.q_ref
            if joint_ref is not None:
                ik_residual = max(ik_residual, joint_ref.residual_m)
        log["sigma_min"][k] = controller.sigma_min
        _log_step(log, k, controller, f_task, tau)
        if per_substep:
            log["saturated"][k] = plant.step(tau, None, dt, environment=env)
        else:
            log["saturated"][k] = plant.step(tau, f_true, dt)
            env.advance(t, dt, f_true)
        log["tau_applied"][k] = plant.tau_applied
        log["tau_limit_peak"][k] = plant.tau_limit_peak
        if observer is not None:
            observer(k, log)
    log["_meta"] = {"sensor_clipped_steps": int(np.count_nonzero(clipped))}
    if ik_residual is not None:
        log["_meta"]["max_reference_ik_residual_m"] = ik_residual


# -- the guarded loop ------------------------------------------------------------------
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
