"""A safety guard around :class:`PlasticDeformationController`.

A controller that integrates the measured force (``∫F dt`` in the Maxwell model) runs
away on any sensor bias, and one non-finite or jumping torque can hurt a person. The
:class:`SafetyGuard` sits between the sensors and the controller and between the
controller and the motors. Per control period (``dt`` of the controller) it

1. **rejects non-finite samples**: a NaN (quiet or signalling), ±Inf or a magnitude above
   ``MAX_ABS_SAMPLE`` (1e6 in SI units) in any element of ``q``, ``dq`` or the force
   leaves the controller's state (``r_c``, ``dr_c``, ``∫F``) untouched and emits the
   *safe torque* (below). After ``max_bad_samples`` consecutive bad samples (default 10,
   i.e. 10 ms at 1 kHz) it latches a fault;
   **Implausible forces**: an element beyond ``force_range`` (N, on force rows; by
   default twice the largest task force the effort limits can hold at the start pose,
   :func:`default_force_range`) or ``force_range_torque`` (N m, on torque rows; twice
   the largest torque they hold) is a bad sample too. A jump of more than
   ``max_force_step`` (N; a quarter of the range by default), or ``max_force_step_torque``
   (N m) on a torque row, from both the last
   accepted and the previous reading is not believed yet: the controller gets the last
   accepted force for that sample. So a single-sample spike is dropped, and a real step
   arrives one sample late. ``max_bad_samples`` implausible readings in a row latch an
   ``"implausible force"`` fault (a sensor that keeps jumping is not held for ever). The
   automatic range is the start pose's: near a singularity a force along the stretched
   links needs little torque, and more than the range there is taken as a fault;
2. **watches the force sensor's freshness**: a sample is new when ``force_world`` is not
   None and (if given) ``force_seq`` changed. Older than ``stale_timeout`` (10 ms): the
   controller runs on ``F = 0``, so ``∫F`` stops and the plastic rest point
   ``C_d^-1 ∫F dt`` holds (the reference settles onto it along the force-free model, no
   jump). Older than ``stale_fault_timeout`` (100 ms): a latched fault. Before the first
   sample the controller does not start (the safe torque is emitted);
3. **tares** the sensor at start: the first ``tare_time`` (0.2 s) of samples, taken while
   the safe torque holds the robot, give the bias ``b`` (their mean). A window whose
   samples spread (max - min) more than ``tare_max_spread`` (0.05 N) on a force row, or
   ``tare_max_spread_torque`` (0.0025 N m) on a torque row, is discarded and started
   again (the robot was touched). Still taring after ``tare_fault_time`` (``"auto"``:
   5 ``tare_time``, 1 s; counted in force samples, as the window is): a
   ``"tare failed"`` fault whose reason gives the spread of the last ``tare_time`` of
   samples per row group and the setting to raise (a sensor noisier than the defaults,
   which are sized for the paper's finger sensor, would otherwise never finish); no
   new sample for ``stale_fault_timeout`` while taring: a ``"stale force sensor"`` fault;
4. **conditions the force**, per row group: force rows (task rows x, y, z; N) with
   ``d = deadband``, torque rows (rx, ry, rz; N m) with ``d = deadband_torque``, each
   group ``F_c`` with its own norm. ``F_c = F - b``; while ``|F_c| < d`` the group's bias
   tracks the reading, ``b += (F - b) dt / bias_tracking_time`` (drift compensation); the
   controller sees the soft deadband ``F_c max(0, 1 - d / |F_c|)`` (continuous);
   optionally the Maxwell integral leaks, ``w <- w exp(-dt / leak_time)``. The tracker
   follows a drift up to ``deadband / bias_tracking_time`` (0.01 N/s); a faster drift
   leaves the deadband slowly, and a bias-corrected force that stays between
   ``deadband`` and ``3 deadband`` for ``drift_fault_time`` (0.5 s) latches a
   ``"sensor drift"`` fault instead of creeping. That catches drifts up to
   ``2 deadband / drift_fault_time`` (0.08 N/s); a faster one is as fast as a gentle
   push and cannot be told from it (a person who holds a force of 0.02-0.06 N still
   for 0.5 s latches the fault too). With both groups a period counts towards the
   drift fault when one group is in its band and neither is beyond three times its ``d``;
5. **limits the torque**: optional rate limit ``|tau_k - tau_{k-1}| <= max_torque_rate dt``
   per joint (libfranka: 1000 N m/s) and clipping at the model's effort limits;
6. **anti-windup**: while the emitted torque is clipped at the effort limits (saturation;
   a rate-limited step, over in a few periods, does not engage it: on the Panda a step push
   locked the two into a loop that never settled) the reference is kept on a leash of
   ``windup_leash`` per row (0.5 mm on a
   position row, 0.5 mrad on a rotation row) around the robot and moves with the
   robot's velocity; for the Maxwell model the damper position
   ``p = C_d^-1 (w - M_d dx)`` is kept, so the plastic state stays consistent (``w``
   then includes the impulse of the constraint);
7. **bumpless transfer**: activation (after the tare, after :meth:`clear_fault`) starts
   the controller at the measured pose with the reference moving at the measured
   velocity. There, after a run of bad samples and after :meth:`set_parameters`, the
   output blends from the last emitted torque ``tau_hold`` to the controller's over
   ``N = ramp_time / dt`` periods (20 ms): ``tau_k = (1 - a_k) tau_hold + a_k tau_ctrl,k``
   with ``a_k = k / N``, k = 0..N. The first output equals ``tau_hold``; per step the
   output then changes by at most ``|tau_ctrl,k - tau_hold| / N + a_k |tau_ctrl,k -
   tau_ctrl,k-1|``: the offset fades linearly and the controller's own transient right
   after the switch (fast, the IPL's velocity loop has G_v dt = 1) is scaled down.

8. **contact stability**: the deformation model must damp the endpoint enough for the
   stiffest contact expected (``contact_stiffness``, 1e4 N/m), see
   :func:`maxwell_control.model_checks.check_contact_stability`; checked at construction
   and by :meth:`set_parameters`.

Safe torque: ``tau_safe = g(q_good) - safe_damping * dq_good`` (gravity at the last finite
``q``, joint damping on the last finite ``dq``, element by element), clipped like every
output. It holds the arm against gravity and brakes it; it never uses the force.

The numbers, the defaults and the test that shows each are in ``docs/safety.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .controller import PlasticDeformationController
from .deformation import DeformationModel, MaxwellModel
from .exceptions import MaxwellControlError, NumericalError, ParameterError
from .model_checks import check_contact_stability, check_rk4_stability, check_velocity_loop
from .robot_model import RobotModel
from .validation import as_finite_vector, as_matrix, as_positive_scalar, as_real_array

MODES = ("waiting", "taring", "active", "fault")
#: Largest magnitude of any sample element accepted (rad, rad/s, N): beyond it a sample is
#: as bad as a NaN (no sensor reads 1e300; the torque from it would overflow).
MAX_ABS_SAMPLE = 1e6


class SafetyFault(MaxwellControlError):
    """The guard latched a fault (raised only with ``raise_on_fault=True``).

    Attributes:
        reason: What happened (``"non-finite samples"``, ``"stale force sensor"``).
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"safety fault: {reason}")


@dataclass(frozen=True)
class GuardSettings:
    """Settings of :class:`SafetyGuard` (SI units; ``None`` turns a protection off).

    Attributes:
        max_bad_samples: Consecutive non-finite samples before a fault (>= 1).
        safe_damping: Joint damping of the safe torque, N m s/rad (>= 0).
        stale_timeout: Force age after which integration stops, s (rounded to periods).
        stale_fault_timeout: Force age after which a fault latches, s (> stale_timeout).
        tare_time: Length of the tare window, s (None: no tare, bias 0).
        tare_max_spread: Largest max-min spread per force row (x, y, z) accepted in the
            window, N. It must exceed the sensor's peak-to-peak noise over ``tare_time``;
            the default is sized for the paper's finger sensor (noise std below ~8 mN).
        tare_max_spread_torque: The same on torque rows (rx, ry, rz), N m; the default
            (0.0025 N m) is the default ``tare_max_spread`` at a 0.05 m lever.
        tare_fault_time: Longest time the guard may stay in ``"taring"`` before it
            latches a ``"tare failed"`` fault, s (> ``tare_time``; None: off; ``"auto"``:
            5 ``tare_time``, 1 s at the default). Counted, as the tare window is, in force
            samples at the control period: with a sensor slower than the loop both are
            longer in wall time by the same factor.
        deadband: Soft deadband on the norm of the bias-corrected force rows, N (None: off).
        deadband_torque: Soft deadband on the norm of the bias-corrected torque rows, N m
            (None: off); the default (0.001 N m) is the default ``deadband`` at a 0.05 m
            lever. Force and torque rows are two groups, each with its own norm and
            deadband.
        bias_tracking_time: Time constant of the drift tracker, s (None: off; needs a
            deadband, which gates it; torque rows track only with ``deadband_torque``).
        leak_time: Leak time constant of the Maxwell integral, s (None: off).
        max_torque_rate: Per-joint torque rate limit, N m/s (None: off).
        saturate: Clip the output at the robot model's effort limits.
        windup_leash: Anti-windup leash of the reference around the robot, per row: m on
            position rows, rad on rotation rows (None: off).
        ramp_time: Fade-out time of a torque offset at a bumpless transfer, s (None: off).
        raise_on_fault: Raise :class:`SafetyFault` when a fault latches.
        contact_stiffness: Stiffest contact the robot is expected to meet, N/m; the
            model must be damped enough for it (:func:`check_contact_stability`; None: off).
        force_range: Largest plausible magnitude of an element of the force rows (x, y,
            z), N; ``"auto"``: :func:`default_force_range` at the start pose; None: off.
        force_range_torque: The same on torque rows (rx, ry, rz), N m; ``"auto"``:
            ``default_force_range(robot, q, "torque")``; None: off.
        max_force_step: Largest plausible change of a force-row element between
            samples, N; ``"auto"``: a quarter of ``force_range``; None: off.
        max_force_step_torque: The same on torque rows, N m; ``"auto"``: a quarter of
            ``force_range_torque``; None: off.
        drift_fault_time: Longest time the bias-corrected force may dwell between the
            deadband and three times it before a drift fault, s (None: off; off, too,
            without a deadband). With force and torque rows: a period dwells when one
            group is in its band and none is beyond three times its deadband.
    """

    max_bad_samples: int = 10
    safe_damping: float = 0.02
    stale_timeout: float = 0.010
    stale_fault_timeout: float = 0.100
    tare_time: float | None = 0.2
    tare_max_spread: float = 0.05
    tare_max_spread_torque: float = 0.0025
    tare_fault_time: float | str | None = "auto"
    deadband: float | None = 0.02
    deadband_torque: float | None = 0.001
    bias_tracking_time: float | None = 2.0
    leak_time: float | None = None
    max_torque_rate: float | None = 1000.0
    saturate: bool = True
    windup_leash: float | None = 5e-4
    ramp_time: float | None = 0.02
    raise_on_fault: bool = False
    contact_stiffness: float | None = 1e4
    force_range: float | str | None = "auto"
    max_force_step: float | str | None = "auto"
    force_range_torque: float | str | None = "auto"
    max_force_step_torque: float | str | None = "auto"
    drift_fault_time: float | None = 0.5

    def __post_init__(self) -> None:
        n = self.max_bad_samples
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError("max_bad_samples", n, "must be an integer >= 1")
        as_positive_scalar("stale_timeout", self.stale_timeout)
        as_positive_scalar("stale_fault_timeout", self.stale_fault_timeout)
        as_positive_scalar("tare_max_spread", self.tare_max_spread)
        as_positive_scalar("tare_max_spread_torque", self.tare_max_spread_torque)
        if not self.stale_fault_timeout > self.stale_timeout:
            raise ParameterError(
                "stale_fault_timeout",
                self.stale_fault_timeout,
                f"must be > stale_timeout={self.stale_timeout}",
            )
        d = float(self.safe_damping) if _is_number(self.safe_damping) else np.nan
        if not np.isfinite(d) or d < 0.0:
            raise ParameterError("safe_damping", self.safe_damping, "must be finite and >= 0")
        for name in (
            "tare_time",
            "deadband",
            "deadband_torque",
            "bias_tracking_time",
            "leak_time",
            "max_torque_rate",
            "windup_leash",
            "ramp_time",
            "contact_stiffness",
        ):
            value = getattr(self, name)
            if value is not None:
                as_positive_scalar(name, value)
        for name in (
            "force_range",
            "max_force_step",
            "force_range_torque",
            "max_force_step_torque",
        ):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, str) and value == "auto"):
                object.__setattr__(self, name, as_positive_scalar(name, value))
        if self.drift_fault_time is not None:
            value = as_positive_scalar("drift_fault_time", self.drift_fault_time)
            object.__setattr__(self, "drift_fault_time", value)
        fault_time = self.tare_fault_time
        if fault_time is not None and not (isinstance(fault_time, str) and fault_time == "auto"):
            fault_time = as_positive_scalar("tare_fault_time", fault_time)
            object.__setattr__(self, "tare_fault_time", fault_time)
        if (
            self.tare_time is not None
            and isinstance(fault_time, float)
            and not fault_time > self.tare_time
        ):
            raise ParameterError(
                "tare_fault_time",
                self.tare_fault_time,
                f"must be > tare_time={self.tare_time} (or None: no tare fault, or 'auto')",
            )
        if self.bias_tracking_time is not None and self.deadband is None:
            raise ParameterError(
                "bias_tracking_time",
                self.bias_tracking_time,
                "needs a deadband (it tracks only while |F - b| < deadband)",
            )
        for name in ("saturate", "raise_on_fault"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "must be True or False")

    @classmethod
    def off(cls) -> GuardSettings:
        """Every conditioning and limiting protection off (the bare controller's behaviour
        on finite samples); the non-finite and stale checks stay."""
        return cls(
            tare_time=None,
            deadband=None,
            deadband_torque=None,
            bias_tracking_time=None,
            drift_fault_time=None,
            force_range=None,
            max_force_step=None,
            force_range_torque=None,
            max_force_step_torque=None,
            leak_time=None,
            max_torque_rate=None,
            saturate=False,
            windup_leash=None,
            ramp_time=None,
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> GuardSettings:
        """Settings from a plain mapping; unknown keys are an error naming the key."""
        if not isinstance(data, dict):
            raise ParameterError("settings", data, "must be a mapping of setting names")
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ParameterError(
                    str(key), data[key], f"unknown setting; known: {sorted(known)}"
                )
        return cls(**data)

    @classmethod
    def from_json_file(cls, path: str | Path) -> GuardSettings:
        """Settings from a JSON file (parsed with :func:`json.loads`: data only, no code).

        Raises:
            ParameterError: unreadable file, invalid JSON, an unknown key or a bad value.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ParameterError("path", str(path), f"cannot read the file: {exc}") from exc
        try:
            data = json.loads(text, parse_constant=_reject_constant)
        except (json.JSONDecodeError, ValueError) as exc:
            raise ParameterError("path", str(path), f"not valid JSON: {exc}") from exc
        return cls.from_dict(data)


def default_force_range(robot: RobotModel, q, group: str = "force") -> float:
    """Twice the largest force (``group="force"``: over the task's x, y, z rows, N) or
    torque (``"torque"``: over its rx, ry, rz rows, N m) the effort limits hold at q.

    Along task axis i the joints hold a force F_i while ``|J_ji| |F_i| <= tau_max,j`` for
    every joint j: ``F_i,max = min_j tau_max,j / |J_ji|``. The range is
    ``2 max_i F_i,max`` over the group's rows: a reading above it could not have been
    resisted by the robot at all, so it is taken as a sensor fault. (Finger at its start
    pose: 27.7 N; UR5: 680 N; Panda: 273 N; tested.)

    Raises:
        ParameterError: ``group`` is not ``"force"`` or ``"torque"``, or the task has no
            rows of it (named ``group``); no joint can push along the group's axes
            (named ``force_range``).
    """
    q = as_finite_vector("q", q, robot.nq)
    if group not in ("force", "torque"):
        raise ParameterError("group", group, "must be 'force' or 'torque'")
    rows = robot.task_rows
    rows = rows[rows < 3] if group == "force" else rows[rows >= 3]
    if rows.size == 0:
        raise ParameterError("group", group, f"the task rows {robot.task_rows.tolist()} have none")
    J6 = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    J = np.abs(J6[rows])
    limit = robot.effort_limit
    with np.errstate(divide="ignore"):
        cap = np.where(J > 0.0, limit[None, :] / np.where(J > 0.0, J, 1.0), np.inf).min(axis=1)
    finite = cap[np.isfinite(cap)]
    if finite.size == 0:
        setting = "force_range" if group == "force" else "force_range_torque"
        raise ParameterError(setting, "auto", f"no joint can push along the task's {group} axes")
    return 2.0 * float(finite.max())


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not allowed in a settings file")


def _deadband_groups(rows: np.ndarray, deadband, deadband_torque) -> list[tuple]:
    """``(rows, deadband, unit)`` per row group with a deadband: force rows (task rows
    x, y, z; N) and torque rows (rx, ry, rz; N m). A group that is the whole task is the
    slice ``[:]``."""
    groups = []
    for sel, d, unit in ((rows < 3, deadband, "N"), (rows >= 3, deadband_torque, "N m")):
        if d is None or not sel.any():
            continue
        groups.append((slice(None) if sel.all() else np.flatnonzero(sel), float(d), unit))
    return groups


def _jumps(values: list[float], before: np.ndarray, steps: list[float]) -> bool:
    """True when an element moved by more than its row's step (N, N m) from ``before``."""
    return any(abs(x - y) > st for x, y, st in zip(values, before.tolist(), steps, strict=True))


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)


@dataclass
class GuardStatus:
    """What the guard is doing (a copy; reading it changes nothing).

    Attributes:
        mode: ``"waiting"`` (no force sample yet), ``"taring"``, ``"active"``, ``"fault"``.
        fault: Why the fault latched, or None.
        bad_samples: Current run of consecutive non-finite samples.
        bad_samples_total: All non-finite samples since construction.
        force_age: Age of the last force sample, s (inf before the first).
        stale: The force is older than ``stale_timeout``.
        bias_world: Current bias estimate (task rows, world axes): N on force rows, N m
            on torque rows.
        tare_restarts: Tare windows discarded for too much spread.
        limited: The last output was changed by saturation or the rate limit.
        steps: Control periods since construction.
        implausible_forces: Force readings rejected as out of range or jumping.
        force_range: The force rows' range in use, N (None: off, not yet known, or no
            force rows).
        force_range_torque: The torque rows' range in use, N m (None likewise).
    """

    mode: str
    fault: str | None
    bad_samples: int
    bad_samples_total: int
    force_age: float
    stale: bool
    bias_world: np.ndarray
    tare_restarts: int
    limited: bool
    steps: int
    implausible_forces: int = 0
    force_range: float | None = None
    force_range_torque: float | None = None


def _set_model_and_velocity_gain(
    ctrl: PlasticDeformationController, model: DeformationModel, G_v: np.ndarray
) -> None:
    """Set both: one of the two orders passes the setters' checks when the end state does
    (each setter checks the pair it leaves). When neither does, the first order's error
    (the new model's own, e.g. a limited controller's wall) is raised."""
    try:
        ctrl.deformation = model
        ctrl.G_v = G_v
    except ParameterError as first:
        try:
            ctrl.G_v = G_v
            ctrl.deformation = model
        except ParameterError:
            raise first from None


class SafetyGuard:
    """Input checks, sensor conditioning, torque limits and bumpless transfer.

    Args:
        controller: The controller to guard (the guard calls its ``reset`` and ``step``).
        settings: Protections and their parameters (see :class:`GuardSettings`).

    Raises:
        ParameterError: ``controller`` is not a PlasticDeformationController, its model is
            too lightly damped for ``contact_stiffness``, or a leak is asked for with a
            model other than Maxwell, or ``bias_tracking_time`` is not longer than dt.
    """

    def __init__(
        self, controller: PlasticDeformationController, settings: GuardSettings | None = None
    ) -> None:
        if not isinstance(controller, PlasticDeformationController):
            raise ParameterError("controller", controller, "must be a PlasticDeformationController")
        self.settings = settings if settings is not None else GuardSettings()
        if not isinstance(self.settings, GuardSettings):
            raise ParameterError("settings", settings, "must be a GuardSettings")
        self.controller = controller
        self._check_model(controller.deformation, controller.dt)
        robot = controller.robot
        self.robot = robot
        self.dt = controller.dt
        nv, m = robot.nv, robot.task_dim
        self._gravity_data = robot.model.createData()
        self._limit = robot.effort_limit
        s = self.settings
        self._tare_steps = 0 if s.tare_time is None else max(1, int(round(s.tare_time / self.dt)))
        fault_time = s.tare_fault_time
        if fault_time == "auto":
            fault_time = None if s.tare_time is None else 5.0 * s.tare_time
        self._tare_fault_time = fault_time
        self._tare_fault_steps = (
            None if fault_time is None or not self._tare_steps else int(round(fault_time / self.dt))
        )
        rows = robot.task_rows
        #: per-row tare spread limit: N on force rows, N m on torque rows
        self._spread_limit = np.where(rows < 3, s.tare_max_spread, s.tare_max_spread_torque)
        self._bands = _deadband_groups(rows, s.deadband, s.deadband_torque)
        self._ramp_steps = 0 if s.ramp_time is None else max(1, int(round(s.ramp_time / self.dt)))
        self._max_dtau = None if s.max_torque_rate is None else s.max_torque_rate * self.dt
        self._leak = None if s.leak_time is None else float(np.exp(-self.dt / s.leak_time))
        self._track = None if s.bias_tracking_time is None else self.dt / s.bias_tracking_time
        if self._track is not None and not self._track < 1.0:
            raise ParameterError(
                "bias_tracking_time",
                s.bias_tracking_time,
                f"must be longer than the control period dt = {self.dt} s (the tracker "
                "b += (F - b) dt / bias_tracking_time overshoots and is unstable beyond it)",
            )
        self._stale_steps = int(round(s.stale_timeout / self.dt))
        self._fault_steps = int(round(s.stale_fault_timeout / self.dt))
        self._steps = 0
        self._mode = "waiting"
        self._fault: str | None = None
        self._bad = 0
        self._bad_total = 0
        self._age_steps: int | None = None
        self._last_seq: Any = None
        self._force = np.zeros(m)
        self._bias = np.zeros(m)
        self._tare_sum = np.zeros(m)
        self._tare_min = np.full(m, np.inf)
        self._tare_max = np.full(m, -np.inf)
        self._tare_count = 0
        self._tare_restarts = 0
        self._tare_done = False
        self._tare_periods = 0
        self._tare_restarts_start = 0
        self._tare_ring = np.zeros((self._tare_steps, m))
        self._tare_ring_count = 0
        self._q_good = robot.neutral()
        self._dq_good = np.zeros(nv)
        self._have_good = False
        self._tau = np.zeros(nv)
        self._limited = False
        self._saturated = False
        self._ramp_hold = np.zeros(nv)
        self._ramp_left = 0
        self._pending_ramp = False
        self._stale = False
        #: per row group ("force", "torque"): its range and step in use (None: off)
        self._limits: dict[str, tuple[float | None, float | None]] = {}
        self._range_rows: list[float] = []  # per task row: N or N m (inf: off)
        self._step_rows: list[float] = []
        self._f_accepted: np.ndarray | None = None
        self._f_previous: np.ndarray | None = None
        self._drift_steps = 0
        self._drift_limit = (
            None
            if s.drift_fault_time is None or not self._bands
            else int(round(s.drift_fault_time / self.dt))
        )
        self._implausible_total = 0
        self._implausible_run = 0

    # -- queries (none of them changes state) ---------------------------------------
    @property
    def status(self) -> GuardStatus:
        """A snapshot of the guard's state (see :class:`GuardStatus`)."""
        age = np.inf if self._age_steps is None else self._age_steps * self.dt
        return GuardStatus(
            mode=self._mode,
            fault=self._fault,
            bad_samples=self._bad,
            bad_samples_total=self._bad_total,
            force_age=age,
            stale=self._stale,
            bias_world=self._bias.copy(),
            tare_restarts=self._tare_restarts,
            limited=self._limited,
            steps=self._steps,
            implausible_forces=self._implausible_total,
            force_range=self._limits.get("force", (None, None))[0],
            force_range_torque=self._limits.get("torque", (None, None))[0],
        )

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def tau(self) -> np.ndarray:
        """The last emitted torque, N m (copy)."""
        return self._tau.copy()

    def safe_torque(self, q=None, dq=None) -> np.ndarray:
        """``g(q) - safe_damping dq`` clipped at the effort limits, N m (see the module).

        Non-finite (or above ``MAX_ABS_SAMPLE``) or missing elements of q (rad) and dq
        (rad/s) are replaced by the last good sample's (the neutral pose and rest before any).
        """
        q_use = self._merge(q, self._q_good)
        dq_use = self._merge(dq, self._dq_good)
        g = pin.computeGeneralizedGravity(self.robot.model, self._gravity_data, q_use)
        tau = g - self.settings.safe_damping * dq_use
        return np.clip(tau, -self._limit, self._limit)

    # -- commands --------------------------------------------------------------------
    @property
    def limited(self) -> bool:
        """True when the last emitted torque was changed by saturation or the rate limit."""
        return self._limited

    @property
    def tare_fault_time(self) -> float | None:
        """The tare fault's time, s (None: off), with ``"auto"`` resolved (read-only: set
        it in :class:`GuardSettings`)."""
        return self._tare_fault_time

    def __getstate__(self) -> dict:
        """Pickling leaves out the Pinocchio workspaces (``pin.Data``: an unpickled one of
        Pinocchio 4.1 lacks its Cholesky structure and crashes the process); unpickling
        makes them anew from the model."""
        return {**self.__dict__, "_gravity_data": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._gravity_data = self.robot.model.createData()

    def reset(self, q=None, tau_applied=None) -> None:
        """Start over: no force sample seen, no fault, tare again.

        Args:
            q: The pose now, rad (nq,).
            tau_applied: The torque the motors apply now, N m (nv,): where the rate limit
                starts. Not given: the safe torque at q (the gravity hold), so that a
                gravity-loaded arm is held from the first period instead of falling while
                the rate limit ramps up from zero (give ``np.zeros(nv)`` for a robot on
                its brakes whose torque must rise gently).
        """
        if q is not None:
            q = as_finite_vector("q", q, self.robot.nq)
        if tau_applied is not None:  # checked before anything changes
            tau_applied = as_finite_vector("tau_applied", tau_applied, self.robot.nv)
        if q is not None:
            self._q_good = q.copy()
            self._have_good = True
            self._set_force_limits(q)
        if tau_applied is not None:
            self._tau = tau_applied
        elif q is not None:
            self._tau = self.safe_torque(q, np.zeros(self.robot.nv))
        self._f_accepted = self._f_previous = None
        self._drift_steps = 0
        self._implausible_run = 0
        self._mode = "waiting"
        self._fault = None
        self._bad = 0
        self._age_steps = None
        self._last_seq = None
        self._tare_done = False
        self._bias[:] = 0.0
        self._restart_tare()
        self._ramp_left = 0
        self._pending_ramp = False
        self._stale = False

    def clear_fault(self) -> None:
        """Leave a latched fault. The controller restarts (at the pose then measured, with
        the bias already found) on the next fresh, finite sample, bumplessly."""
        if self._mode == "fault":
            self._mode = "waiting"
            self._fault = None
            self._bad = 0
            self._age_steps = None
            self._last_seq = None

    def set_parameters(
        self, deformation: DeformationModel | None = None, G_p=None, G_v=None
    ) -> None:
        """Change the deformation model (M_d, K_d, C_d) and/or the IPL gains online.

        The guarded controller is changed in place (its setters rebuild its maps; r_0,
        the null-space posture and the reference stay). The reference keeps the position x
        and velocity dx; for the Maxwell model also the damper position
        ``p = C_d^-1 (w - M_d dx)`` (so the plastic deformation made so far stays where it
        is): ``w_new = C_new p + M_new dx``. The output blends from the last emitted torque
        to the changed controller's over ``ramp_time`` (see the module, 7.). Everything is
        checked before anything changes.

        Args:
            deformation: New model of the same class (None: keep).
            G_p: New position gain, 1/s^2 (None: keep). G_v: velocity gain, 1/s (None: keep).

        Raises:
            ParameterError: a model of another class or dimension, bad gains, or a
                combination the stability checks reject, the guard's or the controller's
                own (a limited controller's wall at its reset pose); nothing is changed
                then. Before activation the controller is not reset, and a check that
                needs its reset pose runs at the activation (a refusal there latches the
                fault "activation refused").
        """
        ctrl = self.controller
        old_model = ctrl.deformation
        new_model = old_model if deformation is None else deformation
        if type(new_model) is not type(old_model) or new_model.dim != old_model.dim:
            raise ParameterError(
                "deformation",
                deformation,
                f"must be a {type(old_model).__name__} of dimension {old_model.dim} like "
                "the running one",
            )
        m = self.robot.task_dim
        G_p_new = ctrl.G_p if G_p is None else as_matrix("G_p", G_p, m, spd=False, allow_zero=True)
        G_v_new = ctrl.G_v if G_v is None else as_matrix("G_v", G_v, m, spd=False, allow_zero=True)
        self._check_model(new_model, ctrl.dt)
        check_rk4_stability(new_model, ctrl.dt)
        check_velocity_loop(new_model, G_v_new if ctrl.ipl else None, ctrl.dt)
        ref = ctrl.reference
        old_G_v = ctrl.G_v
        try:
            _set_model_and_velocity_gain(ctrl, new_model, G_v_new)
        except ParameterError:  # a check of the controller's own (a limited controller's
            _set_model_and_velocity_gain(ctrl, old_model, old_G_v)  # wall): nothing changed
            raise
        ctrl.G_p = G_p_new
        if self._mode == "active":
            if isinstance(new_model, MaxwellModel):
                p = old_model.C_d_inv @ (ref.internal - old_model.M_d @ ref.dx)
                ref.internal = new_model.C_d @ p + new_model.M_d @ ref.dx
            ctrl.set_reference(ref)
            self._pending_ramp = True

    def step(self, q, dq, force_world, force_seq: Any = None) -> np.ndarray:
        """One control period: the torque to send, N m (nv,), always finite.

        Args:
            q: Measured joint positions, rad (nq,).
            dq: Measured joint velocities, rad/s (nv,).
            force_world: The force sensor's sample in world axes, task rows (m,): N on
                force rows (x, y, z), N m on torque rows (rx, ry, rz); or None when no new
                sample arrived this period.
            force_seq: Optional sequence number (or timestamp) of the sample; a sample
                whose ``force_seq`` equals the previous one is not new.

        Raises:
            ParameterError: an argument has the wrong size (a programming error, unlike
                non-finite values, which are handled).
            SafetyFault: a fault latched and ``raise_on_fault`` is set.
        """
        self._steps += 1
        robot = self.robot
        q_arr = self._shaped("q", q, robot.nq)
        dq_arr = self._shaped("dq", dq, robot.nv)
        f_arr = (
            None
            if force_world is None
            else self._shaped("force_world", force_world, robot.task_dim)
        )
        # element by element, on Python floats (no FP exception on a signalling NaN, as a
        # numpy sum would raise); |x| <= MAX_ABS_SAMPLE also rejects NaN (comparisons with
        # NaN are False)
        values = q_arr.tolist() + dq_arr.tolist() + ([] if f_arr is None else f_arr.tolist())
        finite = all(abs(v) <= MAX_ABS_SAMPLE for v in values)
        if not finite:
            return self._bad_sample(q_arr, dq_arr)
        if f_arr is not None:
            verdict = self._plausibility(f_arr, q_arr)
            if verdict == "ok":
                self._implausible_run = 0
            else:
                self._implausible_total += 1
                self._implausible_run += 1
                run_long = self._implausible_run >= self.settings.max_bad_samples
                if run_long and self._mode != "fault":
                    detail = (
                        f"{self._implausible_run} consecutive force readings beyond "
                        f"their range or jumping more than their step ({self._limits_text()})"
                    )
                    self._bad_total += 1
                    return self._latch("implausible force", detail)
                if verdict == "range":
                    return self._bad_sample(q_arr, dq_arr)
                f_arr = self._f_accepted.copy()  # a jump: hold the last accepted force
        prev_good = (self._q_good, self._dq_good)
        self._bad = 0
        self._q_good, self._dq_good, self._have_good = q_arr, dq_arr, True
        new = f_arr is not None and (force_seq is None or force_seq != self._last_seq)
        if new:
            self._last_seq = force_seq
            self._age_steps = 0
            self._force = f_arr
        elif self._age_steps is not None:
            self._age_steps += 1
        if self._mode == "fault":
            return self._emit(self.safe_torque(), safe=True)
        if self._mode == "waiting":
            if not new:
                return self._emit(self.safe_torque(), safe=True)
            self._mode = "taring" if self._tare_steps and not self._tare_done else "active"
            if self._mode == "active" and (refused := self._activate(q_arr, dq_arr)) is not None:
                return refused
            if self._mode == "taring":
                self._restart_tare()
                self._tare_periods = 0
                self._tare_ring_count = 0
                self._tare_restarts_start = self._tare_restarts
        if self._mode == "taring":
            if new and self._tare(f_arr):
                if (refused := self._activate(q_arr, dq_arr)) is not None:
                    return refused
            else:
                self._tare_periods += int(new)  # in samples, as the window (a slow sensor waits)
                if self._age_steps > self._fault_steps:
                    return self._latch(
                        "stale force sensor",
                        f"no new force sample for {self._age_steps} periods while taring",
                    )
                limit = self._tare_fault_steps
                if limit is not None and self._tare_periods > limit:
                    return self._latch("tare failed", self._tare_failure())
                return self._emit(self.safe_torque(), safe=True)
        # active
        age = self._age_steps
        if age > self._fault_steps:
            return self._latch("stale force sensor", f"no new force sample for {age} periods")
        self._stale = age > self._stale_steps
        F = np.zeros(robot.task_dim) if self._stale else self._condition(self._force, new)
        if self._drift_limit is not None and self._drift_steps > self._drift_limit:
            return self._latch(
                "sensor drift",
                f"the bias-corrected force stayed within {self._drift_band()} for "
                f"{self._drift_steps} periods",
            )
        ctrl = self.controller
        try:
            tau_ctrl = ctrl.step(q_arr, dq_arr, F)
        except NumericalError:  # finite but absurd sample (e.g. dq = 1e300): reject it
            self._q_good, self._dq_good = prev_good
            self._age_steps -= 1  # _bad_sample counts this period again
            return self._bad_sample(self._q_good, self._dq_good)
        if self._leak is not None:
            ref = ctrl.reference
            ref.internal = ref.internal * self._leak
            ctrl.set_reference(ref)
        tau = self._emit(tau_ctrl, safe=False)
        if self._saturated and self.settings.windup_leash is not None:
            self._leash()  # saturation only: a rate-limited step is over in a few periods
        return tau

    # -- internals -------------------------------------------------------------------
    def _check_model(self, model: DeformationModel, dt: float) -> None:
        if self.settings.contact_stiffness is not None:
            check_contact_stability(model, dt, self.settings.contact_stiffness)
        if self.settings.leak_time is not None and not isinstance(model, MaxwellModel):
            raise ParameterError(
                "leak_time", self.settings.leak_time, "a leak is defined for MaxwellModel only"
            )

    @staticmethod
    def _shaped(name: str, value, size: int) -> np.ndarray:
        arr = as_real_array(name, value).reshape(-1)  # may hold NaN: a fault sample
        if arr.shape != (size,):
            raise ParameterError(name, value, f"must have shape ({size},), got {arr.shape}")
        return arr

    @staticmethod
    def _merge(value, good: np.ndarray) -> np.ndarray:
        if value is None:
            return good.copy()
        arr = np.array(value, dtype=float).reshape(-1)
        if arr.shape != good.shape:
            return good.copy()
        return np.where(np.abs(arr) <= MAX_ABS_SAMPLE, arr, good)

    def _set_force_limits(self, q: np.ndarray) -> None:
        """The range and step of each row group present in the task, "auto" resolved at
        q (rad): force rows in N, torque rows in N m."""
        s, rows = self.settings, self.robot.task_rows
        groups = (
            ("force", rows < 3, s.force_range, s.max_force_step),
            ("torque", rows >= 3, s.force_range_torque, s.max_force_step_torque),
        )
        self._limits = {}
        range_rows, step_rows = np.full(len(rows), np.inf), np.full(len(rows), np.inf)
        for group, sel, rng, step in groups:
            if not sel.any():
                continue
            if rng == "auto":
                rng = default_force_range(self.robot, q, group)
            if step == "auto":
                step = None if rng is None else 0.25 * rng
            self._limits[group] = (rng, step)
            range_rows[sel] = np.inf if rng is None else rng
            step_rows[sel] = np.inf if step is None else step
        self._range_rows, self._step_rows = range_rows.tolist(), step_rows.tolist()

    def _limits_text(self) -> str:
        units = {"force": ("", "N"), "torque": ("_torque", "N m")}
        return ", ".join(
            f"force_range{units[g][0]} = {r} {units[g][1]}, max_force_step{units[g][0]} = "
            f"{st} {units[g][1]}"
            for g, (r, st) in self._limits.items()
        )

    def _plausibility(self, f: np.ndarray, q: np.ndarray) -> str:
        """``"range"`` beyond a row's range; ``"jump"`` for a jump beyond a row's step from
        both the last accepted and the previous reading; else ``"ok"`` (and f is the last
        accepted)."""
        if not self._limits:
            self._set_force_limits(q)  # the first pose seen
        previous, self._f_previous = self._f_previous, f
        values = f.tolist()
        if any(abs(x) > r for x, r in zip(values, self._range_rows, strict=True)):
            return "range"
        if self._f_accepted is not None and _jumps(values, self._f_accepted, self._step_rows):
            if previous is None or _jumps(values, previous, self._step_rows):
                return "jump"
        self._f_accepted = f
        return "ok"

    def _bad_sample(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        self._bad += 1
        self._bad_total += 1
        if self._age_steps is not None:
            self._age_steps += 1
        self._q_good = self._merge(q, self._q_good)
        self._dq_good = self._merge(dq, self._dq_good)
        if self._bad >= self.settings.max_bad_samples and self._mode != "fault":
            return self._latch("non-finite samples", f"{self._bad} consecutive non-finite samples")
        return self._emit(self.safe_torque(), safe=True)

    def _latch(self, reason: str, detail: str) -> np.ndarray:
        self._mode = "fault"
        self._fault = f"{reason}: {detail}"
        tau = self._emit(self.safe_torque(), safe=True)
        if self.settings.raise_on_fault:
            raise SafetyFault(self._fault)
        return tau

    def _restart_tare(self) -> None:
        self._tare_sum[:] = 0.0
        self._tare_min[:] = np.inf
        self._tare_max[:] = -np.inf
        self._tare_count = 0

    def _tare(self, f: np.ndarray) -> bool:
        """Add a sample to the window; True when the bias is known."""
        if self._tare_fault_steps is not None:  # the last tare_steps samples, for the fault
            self._tare_ring[self._tare_ring_count % self._tare_steps] = f
            self._tare_ring_count += 1
        self._tare_sum += f
        np.minimum(self._tare_min, f, out=self._tare_min)
        np.maximum(self._tare_max, f, out=self._tare_max)
        self._tare_count += 1
        if np.any(self._tare_max - self._tare_min > self._spread_limit):
            self._tare_restarts += 1
            self._restart_tare()
            return False
        if self._tare_count < self._tare_steps:
            return False
        self._bias = self._tare_sum / self._tare_count
        self._tare_done = True
        return True

    def _tare_failure(self) -> str:
        """The tare fault's detail: the spread of the last full window and what to set."""
        s = self.settings
        n = min(self._tare_ring_count, self._tare_steps)
        window = self._tare_ring[:n]
        spread = window.max(axis=0) - window.min(axis=0) if n else np.zeros(len(self._bias))
        rows = self.robot.task_rows
        discarded = self._tare_restarts - self._tare_restarts_start
        parts = []
        for is_force, name, unit, limit in (
            (True, "tare_max_spread", "N", s.tare_max_spread),
            (False, "tare_max_spread_torque", "N m", s.tare_max_spread_torque),
        ):
            sel = (rows < 3) == is_force
            if sel.any():
                x = float(spread[sel].max())
                where = f"{x:.3g} {unit} on the {'force' if is_force else 'torque'} rows"
                if x > limit:
                    parts.append(
                        f"{where}, more than {name} = {limit:g} {unit} (to accept it, set "
                        f"{name} above {x:.3g} {unit}, e.g. {1.5 * x:.2g})"
                    )
                else:
                    parts.append(f"{where} (within {name} = {limit:g} {unit})")
        return (
            f"still taring after {self._tare_periods} force samples (tare_fault_time = "
            f"{self._tare_fault_time:g} s at dt = {self.dt:g} s): {discarded} tare windows "
            f"discarded, the last {n} samples spread {'; '.join(parts)}. If nothing "
            "touched the robot, the sensor is noisier than the defaults assume (they are "
            "sized for the paper's finger sensor): the spread limits must exceed the "
            f"sensor's peak-to-peak noise over tare_time = {s.tare_time:g} s"
        )

    def _drift_band(self) -> str:
        """The drift band(s) as text, for the fault message."""
        bands = [f"[{d:g}, {3 * d:g}] {unit}" for _, d, unit in self._bands]
        return " and ".join(bands) + ("" if len(bands) < 2 else " (force and torque rows)")

    def _activate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray | None:
        """Start the controller at the measured pose, the reference moving with the robot.

        The controller's reset may refuse the pose (its sampled loop, a limited
        controller's wall with a model set before activation): that latches a fault,
        whose torque is returned; None when the controller runs."""
        ctrl = self.controller
        try:
            ctrl.reset(q)
        except ParameterError as exc:
            return self._latch("activation refused", f"the controller's reset at q: {exc}")
        robot = self.robot
        robot.update(q, dq)
        ref = ctrl.reference
        ref.dx = robot.dr_task_world.copy()
        if isinstance(ctrl.deformation, MaxwellModel):
            ref.internal = ctrl.deformation.M_d @ ref.dx  # damper at r_0: p = 0
        ctrl.set_reference(ref)
        self._mode = "active"
        self._pending_ramp = True
        return None

    def _condition(self, f_raw: np.ndarray, new: bool) -> np.ndarray:
        """Bias, soft deadband and drift tracking, per row group (see the module, 4.)."""
        fc = f_raw - self._bias
        if not self._bands:
            return fc
        in_band = beyond = False
        for rows, d, _ in self._bands:
            part = fc[rows]
            norm = float(np.sqrt(part @ part))
            if norm >= 3 * d:
                beyond = True
            elif norm >= d:
                in_band = True
            if norm < d:
                if new and self._track is not None:
                    self._bias[rows] += self._track * (f_raw[rows] - self._bias[rows])
                fc[rows] = 0.0
            else:
                fc[rows] = part * (1.0 - d / norm)
        if self._drift_limit is not None:
            self._drift_steps = self._drift_steps + 1 if in_band and not beyond else 0
        return fc

    def _emit(self, tau_target: np.ndarray, safe: bool) -> np.ndarray:
        if safe:
            self._pending_ramp = True
            self._ramp_left = 0
        elif self._pending_ramp:
            self._pending_ramp = False
            if self._ramp_steps:
                self._ramp_hold = self._tau.copy()
                self._ramp_left = self._ramp_steps
        target = tau_target
        if not safe and self._ramp_left > 0:
            beta = self._ramp_left / self._ramp_steps  # 1 -> 1/N; alpha = 1 - beta
            target = tau_target + beta * (self._ramp_hold - tau_target)
            self._ramp_left -= 1
        tau = target
        if self._max_dtau is not None:
            step = tau - self._tau
            over = np.abs(step) > self._max_dtau
            if over.any():
                tau = np.where(over, self._tau + np.copysign(self._max_dtau, step), tau)
        self._saturated = False
        if self.settings.saturate:
            clipped = np.minimum(np.maximum(tau, -self._limit), self._limit)
            self._saturated = not np.array_equal(clipped, tau)
            tau = clipped
        if not math.isfinite(tau.sum()):  # cannot happen; never emit it
            tau = self.safe_torque()
        self._limited = not np.array_equal(tau, target)
        self._tau = tau
        return tau.copy()

    def _leash(self) -> None:
        """Anti-windup: keep the reference within windup_leash of the robot (see module)."""
        ctrl = self.controller
        leash = self.settings.windup_leash
        r_e_next = ctrl.r_e_world + self.dt * ctrl.dr_e_world
        ref = ctrl.reference
        x = r_e_next + np.clip(ref.x - r_e_next, -leash, leash)
        dx = ctrl.dr_e_world.copy()
        model = ctrl.deformation
        if isinstance(model, MaxwellModel):
            p = model.C_d_inv @ (ref.internal - model.M_d @ ref.dx)
            ref.internal = model.C_d @ p + model.M_d @ dx
        ref.x, ref.dx = x, dx
        ctrl.set_reference(ref)


__all__ = [
    "MODES",
    "GuardSettings",
    "GuardStatus",
    "SafetyFault",
    "SafetyGuard",
    "default_force_range",
]
