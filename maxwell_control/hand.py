"""Plastic deformation control of several end-effector frames at once (a hand's fingertips).

Each fingertip task i has its frame, its task rows (m_i of them), its own deformation
model (M_d,i, K_d,i, C_d,i) and its own IPL gains (G_p,i 1/s^2, G_v,i 1/s). The law is
eq. 9 / eq. 12 of :mod:`maxwell_control.controller` with the tasks stacked,

    J = [J_1; ...; J_n]   (sum m_i, nv)      dJ dq = [dJ_1 dq_1; ...]
    J_w = [J_w,1; ...]                       F = [F_1; ...]   (N, N m; world axes)
    M_d, K_d, C_d block-diagonal             a_fb = [a_fb,1; ...]
    J^+ = M_q^-1 J^T Lambda                  (one generalised inverse of the stacked J,
                                              W = M_q: :class:`DampedInverse`)
    E = M_q J^+ M_d^-1

    tau = h + M_q J^+ (a_fb - dJ dq) + E (F + f_ve + f_pl) - J_w^T F + N^T M_q a_0,

so that every fingertip moves as its own model: ``J_i ddq + dJ_i dq_i = M_d,i^-1 (F_i +
f_ve,i + f_pl,i) + a_fb,i`` (with IPL ``a_fb,i = G_v,i (dr_c,i - dr_e,i) + G_p,i (r_c,i
- r_e,i)``, nominal ``a_fb,i = 0``). Joints shared by several fingertips (a palm, a wrist)
are resolved by the generalised inverse; when the hand has more joints than task rows
(nv > sum m_i) the self-motion is held by the inertia-scaled posture loop of the single
controller, ``a_0 = omega_ns^2 (q_p ⊖ q) - 2 zeta_ns omega_ns dq``, projected with
``N^T = I - J^T Lambda J M_q^-1``.

On a fixed-palm hand each finger's joints move one fingertip only: J and M_q are
block-diagonal per finger, so Lambda, M_q J^+ and E are too, and a force on one fingertip
gives no torque on another finger's joints.

The task coordinates of each fingertip are those of :meth:`RobotModel.task_coordinates`
(one :class:`RobotModel` per fingertip on the same Pinocchio model), measured from the
fingertip's placement at :meth:`MultiFingertipController.reset`. Timing as in the single
controller: the torque at t_k uses the references at t_k; each reference is then advanced
by RK4 to t_{k+1} under its fingertip's force sample.

The torque splits into per-fingertip terms (``nc_i = M_q J^+_i (a_fb,i - dJ_i dq)``,
``ve_i = E_i f_ve,i``, ``in_i = E_i F_i - J_w,i^T F_i``, ``pl_i = E_i f_pl,i``, where
``M_q J^+_i`` and ``E_i`` are the columns of fingertip i) and a shared part (``nc = h``,
``ns`` the null-space term); they sum to the torque (:class:`HandTerms`).

**Tracked fingertips.** A task built with ``deformation=None`` has no deformation model:
its reference (r_c m, dr_c m/s, ddr_c m/s^2, task rows, world axes) is set by the caller
before each step (:meth:`MultiFingertipController.set_reference`; an object-level
controller computes it, :mod:`maxwell_control.grasp`). In the stacked law its model
acceleration ``M_d,i^-1 (F_i + f_ve,i + f_pl,i)`` is replaced by the reference's ``ddr_c,i``
and its measured force is cancelled, so that

    J_i ddq + dJ_i dq_i = ddr_c,i + G_v,i (dr_c,i - dr_e,i) + G_p,i (r_c,i - r_e,i),

the IPL of eq. 10 about a given reference (the tip is a stiff position tracker; the
compliance lives in whoever sets r_c). Its terms: ``nc_i = M_q J^+_i (ddr_c,i + a_fb,i -
dJ_i dq)``, ``in_i = -J_w,i^T F_i``, ``ve_i = pl_i = 0``. A tracked task needs the IPL
(``ipl=True``). Between two :meth:`~MultiFingertipController.set_reference` calls the
reference moves on with its acceleration held: ``r_c += dt dr_c + dt^2 ddr_c / 2``,
``dr_c += dt ddr_c``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .controller import (
    TorqueTerms,
    nullspace_torque,
    posture_gains,
    singular_reset_warning,
    warn_outside_position_limits,
)
from .deformation import DeformationModel, ReferenceState
from .exceptions import NumericalError, ParameterError
from .inverse import DampedInverse, smallest_singular_value
from .loop_stability import closed_loop_matrix, radius_of
from .model_checks import VELOCITY_LOOP_LIMIT, check_rk4_stability, check_velocity_loop
from .robot_model import RobotModel, parse_task_rows
from .validation import (
    all_finite,
    as_finite_vector,
    as_flag,
    as_force_map,
    as_matrix,
    as_positive_scalar,
    as_stability_margin,
    freeze_arrays,
)


@dataclass(frozen=True, eq=False)
class FingertipTask:
    """One fingertip of a hand: its frame, task rows, deformation model and IPL gains.

    Args:
        frame: Name of the fingertip frame (``"NAME"`` or ``"NAME:TYPE"``, as
            :class:`RobotModel` takes it).
        deformation: The fingertip's target deformation model; its dimension is the
            number of task rows. None: a *tracked* fingertip whose reference the caller
            sets (:meth:`MultiFingertipController.set_reference`, see the module).
        task_rows: Controlled rows of the frame twist (names, indices or a preset, as
            :class:`RobotModel`); ``("x", "y")`` for the planar fingers.
        G_p: IPL position gain, 1/s^2: scalar, diagonal (m,) or (m, m) PSD matrix (used
            with the IPL only: a nominal controller, ``ipl=False``, has no position loop).
        G_v: IPL velocity gain, 1/s: same forms.

    After construction ``G_p`` and ``G_v`` are (m, m) arrays and ``rows`` the task-row
    indices (0..5).

    Raises:
        ParameterError: bad task rows, a deformation model of another dimension, bad gains.
    """

    frame: str
    deformation: DeformationModel | None
    task_rows: str | Sequence[str | int] = ("x", "y")
    G_p: float | Sequence[float] | np.ndarray = 10000.0
    G_v: float | Sequence[float] | np.ndarray = 1000.0
    rows: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise ParameterError("frame", self.frame, "must be a frame name")
        rows = parse_task_rows(self.task_rows)
        m = len(rows)
        if self.deformation is not None and not isinstance(self.deformation, DeformationModel):
            raise ParameterError(
                "deformation", self.deformation, "must be a DeformationModel or None"
            )
        if self.deformation is not None and self.deformation.dim != m:
            raise ParameterError(
                "deformation",
                self.deformation,
                f"fingertip {self.frame!r}: dimension {self.deformation.dim} does not match "
                f"its {m} task rows {rows.tolist()}",
            )
        object.__setattr__(self, "rows", rows)
        object.__setattr__(self, "G_p", as_matrix("G_p", self.G_p, m, spd=False, allow_zero=True))
        object.__setattr__(self, "G_v", as_matrix("G_v", self.G_v, m, spd=False, allow_zero=True))
        # a task is a value: the controller stacks its gains once (build a new task for others)
        freeze_arrays((self.rows, self.G_p, self.G_v))

    def __setstate__(self, state: dict) -> None:
        """Unpickled or deep-copied, arrays come back writable: read-only again
        (the rows and gains)."""
        vars(self).update(state)
        freeze_arrays((self.rows, self.G_p, self.G_v))

    @property
    def dim(self) -> int:
        """Number of task rows m_i."""
        return len(self.rows)

    @property
    def tracked(self) -> bool:
        """True when the caller sets this fingertip's reference (no deformation model)."""
        return self.deformation is None


@dataclass
class TrackedReference:
    """The reference of a tracked fingertip (task rows, world axes).

    Attributes:
        x: r_c, displacement from the fingertip's reset placement, m (rad for rotation
            rows). dx: dr_c, m/s. ddx: ddr_c, m/s^2. impulse: ∫F dt since reset, N s.
    """

    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    impulse: np.ndarray

    @classmethod
    def zeros(cls, dim: int) -> TrackedReference:
        return cls(*(np.zeros(dim) for _ in range(4)))

    def copy(self) -> TrackedReference:
        return TrackedReference(self.x.copy(), self.dx.copy(), self.ddx.copy(), self.impulse.copy())


class _ReadOnlyDict(dict):
    """A dict that refuses changes (the mapping of a step's record); it copies, pickles
    and converts (``dataclasses.asdict``) as a dict does."""

    def _refuse(self, *args, **kwargs):
        raise TypeError("a step's record is read-only")

    __setitem__ = __delitem__ = __ior__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse

    def __reduce__(self):
        return (type(self), (dict(self),))


@dataclass(frozen=True)
class HandTerms:
    """The torque of one step split by fingertip, N m, each (nv,).

    Attributes:
        fingertips: Per fingertip frame, its terms (``ns`` zero).
        shared: The terms no fingertip owns: ``nc = h`` (dynamics and the model's viscous
            friction) and ``ns`` (the null-space posture term); ``ve, in_, pl`` zero.
    """

    fingertips: Mapping[str, TorqueTerms]
    shared: TorqueTerms

    def __post_init__(self) -> None:  # a record: the mapping is read-only as its arrays
        object.__setattr__(self, "fingertips", _ReadOnlyDict(self.fingertips))

    @property
    def total(self) -> TorqueTerms:
        """The sum over fingertips and the shared part (its ``total`` is the torque)."""
        parts = [*self.fingertips.values(), self.shared]
        return TorqueTerms(
            *(sum(getattr(p, k) for p in parts) for k in ("nc", "ve", "in_", "pl", "ns"))
        )


@dataclass(frozen=True)
class HandStepOutcome:
    """One evaluation of the stacked law (nothing of the controller changes).

    Attributes:
        tau: Commanded torque, N m (nv,). terms: its split by fingertip.
        r_e, dr_e: Per fingertip, displacement from its start (m, rad) and velocity
            (m/s, rad/s), task rows.
        phi: Per fingertip, the unwrapped rotation vector, rad (3,).
        J: The stacked task Jacobian (sum m_i, nv).
        M_q: The joint-space inertia, kg m^2 (nv, nv).
        sigma_min: Smallest singular value of the stacked J, m/rad.
        lambda2: Damping of the generalised inverse, m^2/rad^2.
        next_references: Per fingertip, the reference state at t_{k+1} (a tracked
            fingertip's moved on with its acceleration held).
    """

    tau: np.ndarray
    terms: HandTerms
    r_e: tuple[np.ndarray, ...]
    dr_e: tuple[np.ndarray, ...]
    phi: tuple[np.ndarray, ...]
    J: np.ndarray
    M_q: np.ndarray
    sigma_min: float
    lambda2: float
    next_references: tuple[ReferenceState | TrackedReference, ...]


class MultiFingertipController:
    """Plastic deformation control of several fingertips through one law (see the module).

    Args:
        model: The controller's model of the hand: a ``pinocchio.Model`` or a
            :class:`RobotModel` (its Pinocchio model is used; its frame is not).
        tasks: The fingertip tasks, distinct frames; at most nv task rows in all.
        dt: Control period, s.
        ipl: True for the inner position loop (eq. 12) on every fingertip, False for
            nominal control (eq. 9), which does not use the tasks' G_p and G_v.
        singular_threshold, damping_max: The damping of the generalised inverse, m/rad
            (:class:`DampedInverse`).
        nullspace_frequency: omega_ns of the posture loop, rad/s (>= 0), scalar or (nv,);
            used when nv > sum m_i.
        nullspace_damping_ratio: zeta_ns (>= 0), scalar or (nv,).
        stability_margin: The sampled closed loop of this controller on its own model,
            linearised at the reset pose, must have a spectral radius at most
            ``1 - stability_margin`` (checked at :meth:`reset`).

    Raises:
        ParameterError: an unknown or repeated frame, more task rows than joints, a
            deformation model the period dt cannot integrate, bad gains, a tracked
            fingertip without the IPL.
        FrameNotFoundError: a task's frame is not in the model.
    """

    def __init__(
        self,
        model: pin.Model | RobotModel,
        tasks: Sequence[FingertipTask],
        dt: float = 1e-3,
        ipl: bool = True,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        nullspace_frequency=10.0,
        nullspace_damping_ratio=1.0,
        stability_margin: float = 1e-6,
    ) -> None:
        source = "pinocchio model"
        if isinstance(model, RobotModel):
            model, source = model.model, model.source
        if not isinstance(model, pin.Model):
            raise ParameterError(
                "model", type(model).__name__, "must be a pinocchio.Model or a RobotModel"
            )
        if isinstance(tasks, FingertipTask):
            raise ParameterError("tasks", tasks, "must be a sequence of FingertipTask: [task]")
        tasks = tuple(tasks)
        if not tasks or not all(isinstance(t, FingertipTask) for t in tasks):
            raise ParameterError("tasks", tasks, "must be a non-empty sequence of FingertipTask")
        frames = [t.frame for t in tasks]
        repeated = sorted({f for f in frames if frames.count(f) > 1})
        if repeated:
            raise ParameterError("tasks", frames, f"frames {repeated} appear more than once")
        self.tasks = tasks
        self.frames: tuple[str, ...] = tuple(frames)
        self._index = {f: i for i, f in enumerate(frames)}
        self.task_dim = sum(t.dim for t in tasks)
        if self.task_dim > model.nv:
            raise ParameterError(
                "tasks",
                frames,
                f"{self.task_dim} task rows in all need at least as many joints; nv={model.nv}",
            )
        #: One RobotModel per fingertip, all on copies of the same Pinocchio model.
        self.robots = tuple(RobotModel(model, t.frame, t.rows, source=source) for t in tasks)
        by_id: dict[int, list[str]] = {}
        for r in self.robots:
            by_id.setdefault(r.frame_id, []).append(r.ee_frame)
        aliases = [names for names in by_id.values() if len(names) > 1]
        if aliases:
            raise ParameterError(
                "tasks", frames, f"{aliases[0]} name the same frame: one task per frame"
            )
        self.model = self.robots[0].model
        self._frame_ids = tuple(r.frame_id for r in self.robots)  # the same on every copy
        self.nq, self.nv = self.model.nq, self.model.nv
        ends = np.cumsum([0] + [t.dim for t in tasks])
        self._slices = tuple(
            slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True)
        )
        self._dt = as_positive_scalar("dt", dt)
        self._ipl = as_flag("ipl", ipl)
        for t in tasks:
            if t.tracked:
                _check_tracked(t, self.ipl, self.dt)
                continue
            check_rk4_stability(t.deformation, self.dt)
            check_velocity_loop(t.deformation, t.G_v if self.ipl else None, self.dt)
        self._blocks = _StackedBlocks.of(tasks, self.dt)
        self.inverse = DampedInverse(singular_threshold, damping_max)
        self.redundant = self.nv > self.task_dim
        #: null-space posture gains as accelerations: K_ns (1/s^2) and D_ns (1/s), (nv,)
        self.nullspace_stiffness, self.nullspace_damping = posture_gains(
            nullspace_frequency, nullspace_damping_ratio, self.nv
        )
        self.stability_margin = as_stability_margin(stability_margin)
        self._nullspace_args = (nullspace_frequency, nullspace_damping_ratio)
        #: Spectral radius of the sampled loop at the last reset (NaN before one).
        self.loop_spectral_radius = math.nan
        self._q_posture = pin.neutral(self.model)
        self._placements: tuple[pin.SE3, ...] | None = None
        self._references = _initial_references(tasks)
        self._phis = tuple(np.zeros(3) for _ in tasks)
        self._last: HandStepOutcome | None = None

    def __setstate__(self, state: dict) -> None:
        """Unpickled or deep-copied, arrays come back writable: read-only again
        (the stacked blocks, the last step's record and the references it
        shares arrays with)."""
        vars(self).update(state)
        freeze_arrays((self._blocks, self._last, self._references))

    @property
    def dt(self) -> float:
        """The control period, s (read-only: the tasks' models and gains were checked
        against it; build a new controller for another)."""
        return self._dt

    @property
    def ipl(self) -> bool:
        """True with the inner position loop (eq. 12) on every fingertip, False nominal
        (read-only, as ``dt``). Without it the tasks' ``G_p`` and ``G_v`` are not used."""
        return self._ipl

    # -- state ------------------------------------------------------------------------
    def reset(self, q) -> None:
        """Set every fingertip's equilibrium point at the pose q (rad, (nq,)), zero the
        references, take q as the null-space posture, and check the sampled loop.

        Raises:
            ParameterError: q is not a finite (nq,) vector, or the sampled loop's spectral
                radius exceeds ``1 - stability_margin`` (the message says what to change:
                the IPL gains, or nominal the models; the null-space frequency or dt);
                then the controller is left not
                reset and ``step`` refuses to run. Inside the singularity damping zone the
                loop of the whole hand is not checked (``loop_spectral_radius`` is NaN), as
                in :func:`maxwell_control.loop_stability.check_sampled_loop`; the loop of
                the fingertips outside it (their own task Jacobian's sigma_min above the
                threshold) is checked without the others, and an unstable one raises.

        Warns:
            ModelWarning: q is outside the hand's position limits (each joint named), or
                inside the singularity damping zone (naming the fingertips there, and
                whether the others' loop was checked).
        """
        q = as_finite_vector("q", q, self.nq)
        warn_outside_position_limits(self.model, q, "q at reset")
        self._placements = tuple(r.frame_placement_world(q) for r in self.robots)
        self._q_posture = q.copy()
        self._references = _initial_references(self.tasks)
        self._phis = tuple(np.zeros(3) for _ in self.tasks)
        self._last = None
        pairs = zip(self.robots, self._placements, strict=True)
        Js = [r.kinematic_task_coordinates(q, p)[1] for r, p in pairs]
        thr = self.inverse.singular_threshold
        bound = 1.0 - self.stability_margin
        if smallest_singular_value(np.vstack(Js)) < thr:
            self.loop_spectral_radius = math.nan  # inside the damping zone: not checked,
            self._check_outside_the_zone(q, Js, bound)  # as the single controller
            return
        rho = self.sampled_loop_radius(q)
        if rho > bound:
            self._placements = None  # not reset: step refuses to run until a reset passes
            raise ParameterError(
                "tasks",
                list(self.frames),
                f"the sampled loop at dt = {self.dt} s is unstable (spectral radius "
                f"{rho:.4g} > {bound:.6g}); {self._loop_advice()}",
            )
        self.loop_spectral_radius = rho

    def _loop_advice(self) -> str:
        """What can make an unstable sampled loop stable, for this controller's errors."""
        if self.ipl:
            return "lower the IPL gains G_p, G_v or the null-space frequency, or shorten dt"
        return (
            "nominal control has no position loop: choose better damped deformation models "
            "(more C_d or M_d), lower the null-space frequency, or shorten dt"
        )

    def _check_outside_the_zone(self, q: np.ndarray, Js: list[np.ndarray], bound: float) -> None:
        """At a reset pose inside the damping zone: the loop of the fingertips outside it
        (alone), a ParameterError when it is unstable; a ModelWarning naming the others."""
        thr = self.inverse.singular_threshold
        inside = [t.frame for t, J in zip(self.tasks, Js, strict=True)
                  if smallest_singular_value(J) < thr]  # fmt: skip
        outside = [t for t in self.tasks if t.frame not in inside]
        checked = "the sampled loop is not checked"
        if (
            outside
            and smallest_singular_value(
                np.vstack([J for t, J in zip(self.tasks, Js, strict=True) if t in outside])
            )
            >= thr
        ):
            others = MultiFingertipController(
                self.model, outside, self.dt, self.ipl, thr, self.inverse.damping_max,
                *self._nullspace_args, stability_margin=self.stability_margin,
            )  # fmt: skip
            rho = others.sampled_loop_radius(q)
            names = [t.frame for t in outside]
            if rho > bound:
                self._placements = None  # not reset, as for an unstable loop
                raise ParameterError(
                    "tasks",
                    names,
                    f"the sampled loop of the fingertips outside the damping zone at dt = "
                    f"{self.dt} s is unstable (spectral radius {rho:.4g} > {bound:.6g}; "
                    f"{inside} left out, inside the zone); {self._loop_advice()}",
                )
            checked = f"the sampled loop was checked on {names} alone (spectral radius {rho:.4g})"
        weak = [J for t, J in zip(self.tasks, Js, strict=True) if t.frame in inside]
        if weak:
            where = f"the Jacobian of fingertips {inside}"
            sigma = min(smallest_singular_value(J) for J in weak)
        else:  # each alone is outside the zone, not together (shared joints)
            where = "the fingertips' stacked Jacobian"
            sigma = smallest_singular_value(np.vstack(Js))
        warnings.warn(singular_reset_warning(where, sigma, thr, checked), stacklevel=3)

    def sampled_loop_radius(self, q0) -> float:
        """Spectral radius of this law on its own model over one period, linearised at
        q0 (rad) with dq = 0, zero forces and the references at rest
        (:func:`maxwell_control.loop_stability.closed_loop_matrix`; neutral modes aside)."""
        q0 = as_finite_vector("q0", q0, self.nq)
        placements = tuple(r.frame_placement_world(q0) for r in self.robots)
        refs = _initial_references(self.tasks)
        forces = tuple(np.zeros(t.dim) for t in self.tasks)
        phis = tuple(np.zeros(3) for _ in self.tasks)

        def torque(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
            return self._law(q, dq, forces, refs, phis, placements).tau

        return radius_of(closed_loop_matrix(self.model, q0, self.dt, torque))

    def _task(self, frame: str) -> int:
        if frame not in self._index:
            raise ParameterError(
                "frame", frame, f"not a fingertip of this hand: {list(self.frames)}"
            )
        return self._index[frame]

    def reference(self, frame: str) -> ReferenceState | TrackedReference:
        """Copy of fingertip ``frame``'s reference state (r_c m, dr_c m/s, internal, ∫F dt
        N s; world axes, task rows) at the next step's time; a
        :class:`TrackedReference` for a tracked fingertip."""
        return self._references[self._task(frame)].copy()

    def set_reference(self, frame: str, r_c, dr_c=None, ddr_c=None) -> None:
        """Set tracked fingertip ``frame``'s reference for the next step.

        Args:
            frame: A tracked fingertip (its task built with ``deformation=None``).
            r_c: Displacement from the fingertip's placement at reset, m (rad for
                rotation rows), task rows in world axes (m_i,).
            dr_c: Its velocity, m/s (zero when None). ddr_c: its acceleration, m/s^2
                (zero when None).

        Raises:
            ParameterError: an unknown frame, a fingertip with a deformation model, a
                vector of the wrong size or not finite. Nothing changes then.
        """
        i = self._task(frame)
        task = self.tasks[i]
        if not task.tracked:
            raise ParameterError(
                "frame", frame, "has a deformation model: its reference is not the caller's"
            )
        m = task.dim
        x = as_finite_vector("r_c", r_c, m)
        dx = np.zeros(m) if dr_c is None else as_finite_vector("dr_c", dr_c, m)
        ddx = np.zeros(m) if ddr_c is None else as_finite_vector("ddr_c", ddr_c, m)
        refs = list(self._references)
        refs[i] = TrackedReference(x, dx, ddx, refs[i].impulse.copy())
        self._references = tuple(refs)

    def predicted_rest_world(self, frame: str) -> np.ndarray:
        """Where fingertip ``frame`` rests once its force is gone, displacement from its
        start, m (Maxwell: C_d^-1 ∫F dt), task rows.

        Raises:
            ParameterError: ``frame`` is a tracked fingertip (its rest is the caller's).
        """
        i = self._task(frame)
        if self.tasks[i].tracked:
            raise ParameterError("frame", frame, "is tracked: its rest is set by the caller")
        return self.tasks[i].deformation.rest_position(self._references[i])

    def r_e_world(self, frame: str) -> np.ndarray:
        """Fingertip ``frame``'s displacement from its start at the last step, m and rad
        (zero before one), task rows, the controller's model kinematics."""
        i = self._task(frame)
        if self._last is None:
            return np.zeros(self.tasks[i].dim)
        return self._last.r_e[i].copy()

    def placement_0(self, frame: str) -> pin.SE3:
        """Fingertip ``frame``'s placement at reset (the controller's model kinematics)."""
        i = self._task(frame)
        if self._placements is None:
            raise ParameterError("reset", None, "call reset(q) first")
        return pin.SE3(self._placements[i])

    @property
    def terms(self) -> HandTerms:
        """The terms of the last step, per fingertip and shared (zeros before one)."""
        if self._last is None:
            z = TorqueTerms.zeros(self.nv)
            return HandTerms({f: TorqueTerms.zeros(self.nv) for f in self.frames}, z)
        return self._last.terms

    @property
    def last_step(self) -> HandStepOutcome | None:
        """The last step's outcome, or None before the first step."""
        return self._last

    # -- the law ----------------------------------------------------------------------
    def step(self, q, dq, forces_world: Mapping[str, object]) -> np.ndarray:
        """One control period: joint torque (N m, (nv,), a new array).

        Args:
            q: Joint positions, rad (nq,). dq: joint velocities, rad/s (nv,).
            forces_world: Measured force per fingertip frame name, its task rows in world
                axes (m_i,), N (N m for rotation rows). A fingertip not in the mapping
                has zero force.

        Raises:
            ParameterError: a frame that is not a fingertip task (named), a force of the
                wrong size or not finite, bad q or dq, or no :meth:`reset` yet.
            NumericalError: a non-finite torque from finite inputs.
            Either way nothing of the controller changes.
        """
        if self._placements is None:
            raise ParameterError("reset", None, "call reset(q) before the first step")
        q = as_finite_vector("q", q, self.nq)
        dq = as_finite_vector("dq", dq, self.nv)
        forces = as_force_map(
            "forces_world", forces_world, self.frames, [t.dim for t in self.tasks]
        )
        out = self._law(q, dq, forces, self._references, self._phis, self._placements)
        self._last = out
        # the state: new reference objects on the record's read-only arrays (rebinding a
        # field of the record does not reach it)
        self._references = tuple(
            type(r)(r.x, r.dx, _internal(r), r.impulse) for r in out.next_references
        )
        self._phis = out.phi
        return out.tau.copy()

    def evaluate(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        forces: Sequence[np.ndarray],
        references: Sequence[ReferenceState | TrackedReference],
        phis_near: Sequence[np.ndarray],
        placements: Sequence[pin.SE3],
    ) -> HandStepOutcome:
        """The stacked law at one state, without changing the controller (module docstring).

        Args:
            q: Joint positions, rad (nq,). dq: joint velocities, rad/s (nv,).
            forces: Per fingertip, in the order of :attr:`frames`, its force (m_i,), N
                (N m on rotation rows), world axes.
            references: Per fingertip its reference at t_k: a :class:`ReferenceState`
                of its model, a :class:`TrackedReference` for a tracked fingertip.
            phis_near: Per fingertip the rotation vector (rad, (3,)) its own is
                unwrapped near.
            placements: Per fingertip its start placement (``pin.SE3``).

        Every array of the outcome is read-only.

        Raises:
            ParameterError: an argument of the wrong kind, size or not finite (named).
        """
        q = as_finite_vector("q", q, self.nq)
        dq = as_finite_vector("dq", dq, self.nv)
        parts = {"forces": forces, "references": references, "phis_near": phis_near,
                 "placements": placements}  # fmt: skip
        for name, seq in parts.items():
            if isinstance(seq, str | Mapping) or len(seq) != len(self.tasks):
                raise ParameterError(
                    name, seq, f"must hold one item per fingertip, {list(self.frames)}"
                )
        forces = tuple(
            as_finite_vector(f"forces[{i}]", f, t.dim)
            for i, (t, f) in enumerate(zip(self.tasks, forces, strict=True))
        )
        for i, (t, r) in enumerate(zip(self.tasks, references, strict=True)):
            kind = TrackedReference if t.tracked else ReferenceState
            if not isinstance(r, kind):
                raise ParameterError(
                    f"references[{i}]", r, f"fingertip {t.frame!r} needs a {kind.__name__}"
                )
            for part in (r.x, r.dx, _internal(r), r.impulse):
                as_finite_vector(f"references[{i}]", part, t.dim)
        phis_near = tuple(
            as_finite_vector(f"phis_near[{i}]", p, 3) for i, p in enumerate(phis_near)
        )
        for i, p in enumerate(placements):
            if not isinstance(p, pin.SE3):
                raise ParameterError(f"placements[{i}]", p, "must be a pinocchio.SE3")
        return self._law(q, dq, forces, tuple(references), phis_near, tuple(placements))

    def _law(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        forces: Sequence[np.ndarray],
        references: Sequence[ReferenceState | TrackedReference],
        phis_near: Sequence[np.ndarray],
        placements: Sequence[pin.SE3],
    ) -> HandStepOutcome:
        """:meth:`evaluate` on arguments known to be valid (the controller's own state)."""
        states = self.robots[0].update_frames(q, dq, self._frame_ids)  # one computeAllTerms
        coords = [
            robot.task_coordinates(s, placement, phi)
            for robot, s, placement, phi in zip(
                self.robots, states, placements, phis_near, strict=True
            )
        ]
        state, b, m = states[0], self._blocks, self.task_dim
        # the stacked task (sum m_i rows, fingertips in order)
        J = np.vstack([c.J for c in coords])
        J_w = np.vstack([c.J_wrench for c in coords])  # J on position rows
        dJdq = np.concatenate([c.dJdq for c in coords])
        r_e = np.concatenate([c.r for c in coords])
        dr_e = J @ dq
        # the stacked references at t_k and the forces: s = [x_c; dx_c; w; ∫F dt; F]
        s = np.concatenate(
            [*(r.x for r in references), *(r.dx for r in references),
             *(_internal(r) for r in references), *(r.impulse for r in references), *forces]
        )  # fmt: skip
        x_c, dx_c, w, F = s[:m], s[m : 2 * m], s[2 * m : 3 * m], s[4 * m :]
        inv = self.inverse.solve(J, W_inv=state.M_q_inv)  # W = M_q
        MJp = J.T @ inv.Lambda  # M_q J^+ (nv, sum m_i)
        a_fb = b.G_v @ (dx_c - dr_e) + b.G_p @ (x_c - r_e) if self.ipl else np.zeros(m)
        # the task accelerations of the law by term, stacked: M_d^-1 (F + f_ve + f_pl) of
        # every modelled fingertip (M_d^-1 and the force maps are zero on tracked rows),
        # and a tracked fingertip's ddr_c (its w) with the feedback
        u = np.stack(
            (
                a_fb - dJdq + b.tracked * w,  # nc
                b.M_d_inv @ (b.F_x @ r_e + b.F_dx @ dr_e),  # ve: f_ve(r_e, dr_e)
                b.M_d_inv @ F,  # in_ (with -J_w^T F below)
                b.M_d_inv @ (b.F_w @ w),  # pl: f_pl(w)
            )
        )
        # term k (nc, ve, in_, pl, ns) of fingertip i: M_q J^+_i u_k,i (the columns of
        # fingertip i, S selecting its rows); then the shared part (h, ns)
        n = len(self.tasks)
        parts = np.zeros((n + 1, 5, self.nv))
        parts[:n, :4] = (MJp @ (u[:, :, None] * b.S)).transpose(2, 0, 1)
        parts[:n, 2] -= (J_w.T @ (F[:, None] * b.S)).T  # J_w,i^T F_i
        parts[n, 0] = state.h
        if self.redundant and (self.nullspace_stiffness.any() or self.nullspace_damping.any()):
            parts[n, 4] = nullspace_torque(
                self.model, q, dq, self._q_posture,
                self.nullspace_stiffness, self.nullspace_damping, state.M_q, MJp, J,
            )  # fmt: skip
        tau = parts.sum(axis=(0, 1))  # every term of every fingertip and the shared part
        if not all_finite(tau):
            raise NumericalError(f"non-finite torque {tau} at q={q}, dq={dq}, forces={forces}")
        s_next = b.step_map @ s  # every reference at t_{k+1}: [x_c; dx_c; w; ∫F dt]
        phis = np.array([c.phi for c in coords])
        for a in (tau, J, r_e, dr_e, parts, s_next, phis):
            a.setflags(write=False)  # a record (and the next references the state): the
            # views below inherit it
        terms = HandTerms(
            {t.frame: TorqueTerms(*parts[i]) for i, t in enumerate(self.tasks)},
            TorqueTerms(*parts[n]),
        )
        next_refs = []
        for task, sl in zip(self.tasks, self._slices, strict=True):
            x, dx, w_next, impulse = (s_next[k * m :][sl] for k in range(4))
            kind = TrackedReference if task.tracked else ReferenceState
            next_refs.append(kind(x, dx, w_next, impulse))
        return HandStepOutcome(
            tau=tau,
            terms=terms,
            r_e=tuple(r_e[sl] for sl in self._slices),
            dr_e=tuple(dr_e[sl] for sl in self._slices),
            phi=tuple(phis),
            J=J,
            M_q=state.M_q,
            sigma_min=inv.sigma_min,
            lambda2=inv.lambda2,
            next_references=tuple(next_refs),
        )


@dataclass(frozen=True, eq=False)
class _StackedBlocks:
    """The fingertips' constant matrices stacked block-diagonally (sum m_i rows), for
    :meth:`MultiFingertipController.evaluate`.

    Attributes:
        S: (sum m_i, n) selector, ``S[r, i] = 1`` when row r is fingertip i's.
        M_d_inv: The models' M_d^-1, 1/kg (zero blocks for tracked fingertips).
        F_x, F_dx, F_w: The models' force maps (:meth:`DeformationModel.force_maps`;
            zero blocks for tracked fingertips).
        tracked: (sum m_i,) 1 on a tracked fingertip's rows, else 0.
        G_p, G_v: The IPL gains, 1/s^2 and 1/s.
        step_map: (4 sum m_i, 5 sum m_i) every reference's step over dt:
            ``[x+; dx+; w+; I+] = step_map [x; dx; w; I; F]``, each part stacked over the
            fingertips (:meth:`DeformationModel.step_map` for a modelled fingertip; a
            tracked one's moves on with its acceleration ``w = ddr_c`` held).
    """

    S: np.ndarray
    M_d_inv: np.ndarray
    F_x: np.ndarray
    F_dx: np.ndarray
    F_w: np.ndarray
    tracked: np.ndarray
    G_p: np.ndarray
    G_v: np.ndarray
    step_map: np.ndarray

    @classmethod
    def of(cls, tasks: Sequence[FingertipTask], dt: float) -> _StackedBlocks:
        m, n = sum(t.dim for t in tasks), len(tasks)
        S = np.zeros((m, n))
        M_d_inv, F_x, F_dx, F_w, G_p, G_v = (np.zeros((m, m)) for _ in range(6))
        tracked = np.zeros(m)
        step_map = np.zeros((4 * m, 5 * m))
        o = 0
        for i, t in enumerate(tasks):
            k = t.dim
            sl = slice(o, o + k)
            S[sl, i] = 1.0
            G_p[sl, sl], G_v[sl, sl] = t.G_p, t.G_v
            if t.tracked:
                tracked[sl] = 1.0
                own = _tracked_step_map(k, dt)
            else:
                d = t.deformation
                M_d_inv[sl, sl] = d.M_d_inv
                F_x[sl, sl], F_dx[sl, sl], F_w[sl, sl] = d.force_maps()
                own = d.step_map(dt)
            for a in range(4):  # block (a, c) of the fingertip's own map: part c to part a
                for c in range(5):
                    step_map[a * m + o : a * m + o + k, c * m + o : c * m + o + k] = own[
                        a * k : (a + 1) * k, c * k : (c + 1) * k
                    ]
            o += k
        out = cls(S, M_d_inv, F_x, F_dx, F_w, tracked, G_p, G_v, step_map)
        freeze_arrays(out)
        return out


def _tracked_step_map(m: int, dt: float) -> np.ndarray:
    """A tracked fingertip's reference over dt with its acceleration held, (4m, 5m):
    ``x+ = x + dt dx + dt^2 ddx / 2``, ``dx+ = dx + dt ddx``, ``ddx+ = ddx``,
    ``I+ = I + dt F`` (its state ``[x; dx; ddx; I]``, input F)."""
    eye, zero = np.eye(m), np.zeros((m, m))
    return np.block(
        [
            [eye, dt * eye, 0.5 * dt * dt * eye, zero, zero],
            [zero, eye, dt * eye, zero, zero],
            [zero, zero, eye, zero, zero],
            [zero, zero, zero, eye, dt * eye],
        ]
    )


def _internal(ref: ReferenceState | TrackedReference) -> np.ndarray:
    """A reference's third part: a model's internal state w, a tracked fingertip's ddr_c."""
    return ref.ddx if isinstance(ref, TrackedReference) else ref.internal


def _initial_references(
    tasks: Sequence[FingertipTask],
) -> tuple[ReferenceState | TrackedReference, ...]:
    """Every fingertip's reference at its reset placement (at rest, zero)."""
    return tuple(
        TrackedReference.zeros(t.dim) if t.tracked else t.deformation.initial_state() for t in tasks
    )


def _check_tracked(task: FingertipTask, ipl: bool, dt: float) -> None:
    """A tracked fingertip needs the IPL, and its sampled velocity feedback
    ``dv = -G_v v`` (explicit Euler over dt) must be stable: ``dt rho(G_v) < 2``."""
    if not ipl:
        raise ParameterError(
            "ipl", ipl, f"fingertip {task.frame!r} is tracked (no deformation model): it needs "
            "the IPL (ipl=True)",
        )  # fmt: skip
    rho = float(np.max(np.abs(np.linalg.eigvals(task.G_v))))
    if not dt * rho < VELOCITY_LOOP_LIMIT:
        raise ParameterError(
            "G_v", task.G_v.tolist(), f"fingertip {task.frame!r}: dt * rho(G_v) = {dt * rho:.4g} "
            f">= {VELOCITY_LOOP_LIMIT:g}; lower G_v or shorten dt",
        )  # fmt: skip


__all__ = [
    "FingertipTask",
    "HandStepOutcome",
    "HandTerms",
    "MultiFingertipController",
    "TrackedReference",
]
