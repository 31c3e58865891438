"""A held object that yields as one plastic body: an object-level Maxwell model and a grip.

One Maxwell model per fingertip cannot hold an object: the grip force is itself a
sustained force, so every fingertip yields to it and the grasp opens (the naive baseline
of ``sim.studies.grasp``). Here the *object* is the plastic body. With N fingertips in
contact, each with its measured force F_i (N, on the fingertip, world axes, d task rows:
d = 2 in the plane, 3 in space; translations only) and its contact normal nu_i (unit,
from the fingertip into the object, fixed at the grasp):

- **Wrench estimate.** In quasi-static equilibrium the object's external force is what
  the fingertips feel,

      w_hat = sum_i F_i - w_g - w_tare                                        (N, (d,))

  with ``w_g`` the object's known weight in the task rows (``object_weight_world``) and
  ``w_tare`` the estimate at :meth:`ObjectHoldController.reset` when ``tare=True``
  (whatever the sensors read then: the weight, a bias, the gain mismatch of the
  sensors under the grip). The object's own inertia enters as ``-m_o a_o``; its
  impulse vanishes over a push that starts and ends at rest.
- **The object's Maxwell model.** ``w_hat`` drives one Maxwell model
  (:class:`maxwell_control.deformation.MaxwellModel`, M_o kg, K_o N/m, C_o N s/m),

      M_o ddx_c + K_o C_o^-1 M_o dx_c + K_o x_c = w_hat + K_o C_o^-1 ∫w_hat dt,

  advanced by its RK4 map under the held sample, so the object rests at
  ``x_c(inf) = C_o^-1 ∫w_hat dt`` (:meth:`~ObjectHoldController.predicted_object_rest_world`).
- **The grip: every internal force.** Stack the measured forces ``F = [F_1; ...; F_N]``
  (dN,). The object feels their sum only, ``G F = sum_i F_i`` with ``G = [I ... I]``
  (d, dN). So ``F = G^T (G G^T)^-1 G F + V V^T F``, the external part (``sum_i F_i / N``
  on every fingertip) and the *internal* part in null(G), ``V`` an orthonormal basis of null(G)
  (dN, d(N-1)). The internal part holds the squeeze along the normals and also any
  shear (opposite tangential forces, which a translating object cannot release; the
  fingertips' tracking errors build it up). The desired internal force is the squeeze
  alone,

      F_des,i = -g_des g_dir,i nu_i,    s_des = V^T F_des,    s_F = V^T F       (N),

  with ``g_dir`` the squeeze shape: the projection of (1, ..., 1) on the null space of
  the normals ``[nu_1 ... nu_N]`` (d, N), scaled so that its smallest entry is 1; it must
  be positive (every fingertip squeezes): (1, 1) for two opposed fingertips, (1, 1, 1)
  for three at 120 deg. A damped admittance moves the internal coordinate ``sigma`` (m,
  (d(N-1),)) so that the fingertips yield to the internal force's error,

      C_s dsigma/dt = s_F - s_des                                    (C_s N s/m),

  sampled by explicit Euler, ``sigma_{k+1} = sigma_k + dt dsigma_k``: a grip below the
  target moves the fingertips in along their normals, a shear moves them apart along
  it until it is gone. For a contact stiffness k_c (N/m) the loop's gain is
  ``k_c / C_s`` (1/s); the sampled loop is monotone for ``k_c dt / C_s < 1``
  (:meth:`GripRegulator.max_contact_stiffness`).
- **The grip adapts to the load.** Once the internal force is the squeeze, fingertip i
  carries ``w_hat / N`` of the load: normal force ``g_des g_dir,i - nu_i^T L / N`` and
  tangential ``|P_i L| / N`` (``L = sum_i F_i`` the measured load, weight included;
  ``P_i = I - nu_i nu_i^T``). The grip is the smallest that keeps every contact at least
  ``grip_floor`` (N) deep and inside the friction cone of the estimated coefficient
  ``mu_hat`` with the margin ``safety``,

      g_des = clip(max_i (g_req,i + nu_i^T L / N) / g_dir,i, grip_n, grip_max)
      g_req,i = max(grip_floor, safety |P_i L| / (N mu_hat)).

- **Fingertip references.** Each fingertip tracks

      r_c,i = x_c + (V sigma)_i,   dr_c,i = dx_c + (V dsigma)_i,   ddr_c,i = ddx_c

  (m, displacement from its placement at reset), through the project's law: a tracked
  fingertip task of :class:`maxwell_control.hand.MultiFingertipController` (eq. 10's IPL
  about a given reference, the measured force cancelled; the stacked eq. 12).

Timing as in the single controller: the torque at t_k uses x_c(t_k), sigma(t_k) and
ddx_c evaluated under the force sample at t_k; then x_c is advanced by RK4 to t_{k+1}
under ``w_hat(t_k)`` and sigma by one Euler step.

Limits (see docs/hand.md): translation only (no object rotation, no moments); the normals
are those of the grasp at reset (a translating object keeps them); the estimate
``w_hat`` is the sum of the sensors, so a gain mismatch between them under the grip is a
bias (a 2% mismatch of one of two sensors under 0.5 N reads 0.01 N, which the object's
Maxwell model integrates as a creep of 0.01 N / C_o) unless tared; a tare at reset does
not follow a later change of the grip. The contact stiffness k_c is not checked: it is the
contact's (the simulator's ``ContactParameters``, or the real fingertips' and object's),
and no argument of this module sets it, so the squeeze loop's bound
``k_c <= GripRegulator.max_contact_stiffness(dt)`` (2e5 N/m for the defaults at 1 ms) is
the caller's to check. tests/test_grasp.py holds the object (within 0.5 mm of
C_o^-1 ∫w_hat dt, no contact lost) for k_c from 1e3 to 1e5 N/m with 2 fingertips and from
1e4 to 1e5 N/m with 3.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .deformation import MaxwellModel, ReferenceState
from .exceptions import ParameterError
from .hand import FingertipTask, MultiFingertipController
from .model_checks import check_rk4_stability
from .robot_model import RobotModel, parse_task_rows
from .validation import (
    as_finite_vector,
    as_flag,
    as_force_map,
    as_nonnegative_scalar,
    as_positive_scalar,
)


@dataclass(frozen=True)
class GripRegulator:
    """The grip-force regulator's settings (see the module for the law).

    Attributes:
        grip_n: The grip at rest, N (normal force per unit of the grip shape; for a
            symmetric grasp, each fingertip's squeeze).
        damping_n_s_per_m: C_s of the admittance, N s/m.
        grip_floor_n: Smallest normal force the regulator keeps on every contact, N
            (< grip_n; the grip rises when the external load unloads a contact below it).
        grip_max_n: Largest grip the regulator asks for, N (>= grip_n).
        mu_estimate: The controller's estimate of the contacts' friction coefficient
            (> 0), or None: no friction-cone adaptation.
        safety: Margin on the friction cone (>= 1): the grip keeps
            ``|F_t| <= mu_estimate g / safety``.
    """

    grip_n: float = 0.5
    damping_n_s_per_m: float = 200.0
    grip_floor_n: float = 0.25
    grip_max_n: float = 1.5
    mu_estimate: float | None = 0.4
    safety: float = 1.5

    def __post_init__(self) -> None:
        as_positive_scalar("grip_n", self.grip_n)
        as_positive_scalar("damping_n_s_per_m", self.damping_n_s_per_m)
        as_nonnegative_scalar("grip_floor_n", self.grip_floor_n, "N")
        as_positive_scalar("grip_max_n", self.grip_max_n)
        if not self.grip_floor_n < self.grip_n:
            raise ParameterError("grip_floor_n", self.grip_floor_n, "must be below grip_n")
        if not self.grip_max_n >= self.grip_n:
            raise ParameterError("grip_max_n", self.grip_max_n, "must be at least grip_n")
        if self.mu_estimate is not None:
            as_positive_scalar("mu_estimate", self.mu_estimate)
        if not as_positive_scalar("safety", self.safety) >= 1.0:
            raise ParameterError("safety", self.safety, "must be >= 1")

    def max_contact_stiffness(self, dt: float) -> float:
        """The contact stiffness (N/m) up to which the sampled squeeze loop is monotone:
        ``C_s / dt`` (``k_c dt / C_s < 1``)."""
        return self.damping_n_s_per_m / as_positive_scalar("dt", dt)


@dataclass(frozen=True)
class GripState:
    """The grip at one step (before the step's update).

    Attributes:
        normal_forces_n: g_i = -nu_i^T F_i per fingertip, N (N,).
        tangential_forces_n: |P_i F_i| per fingertip, N (N,).
        internal_force_n: s_F = V^T F, N (d(N-1),).
        internal_error_n: s_F - s_des, N (d(N-1),).
        grip_target_n: g_des, N.
        sigma_m: The internal coordinate, m (d(N-1),). dsigma_m_s: its rate, m/s.
        grip_required_n: The grip the floor and the friction cone ask for, N, before
            the clip to ``[grip_n, grip_max_n]``.
        saturated: True when that is above ``grip_max_n``: the grip held is less than
            the cone needs, and the object may slip.
    """

    normal_forces_n: np.ndarray
    tangential_forces_n: np.ndarray
    internal_force_n: np.ndarray
    internal_error_n: np.ndarray
    grip_target_n: float
    sigma_m: np.ndarray
    dsigma_m_s: np.ndarray
    grip_required_n: float
    saturated: bool


def internal_basis(n_contacts: int, dim: int) -> np.ndarray:
    """V: an orthonormal basis (dN, d(N-1)) of the internal forces, the null space of
    G = [I_d ... I_d] (their sum is zero)."""
    G = np.tile(np.eye(dim), (1, n_contacts))
    _, _, vt = np.linalg.svd(G)
    return vt[dim:].T


def squeeze_shape(normals: np.ndarray) -> np.ndarray:
    """g_dir for contact normals nu_i (rows of ``normals``, (N, d), unit): the projection
    of (1, ..., 1) on the null space of [nu_1 ... nu_N], its smallest entry 1 (N,).

    Raises:
        ParameterError: no internal force exists (null space empty) or it does not
            squeeze every contact (an entry of g_dir <= 0).
    """
    G = normals.T
    _, s, vt = np.linalg.svd(G)
    rank = int(np.sum(s > 1e-9 * max(1.0, s.max(initial=0.0))))
    U = vt[rank:].T
    if U.shape[1] == 0:
        raise ParameterError(
            "normals_world", normals.tolist(), "no internal (squeeze) force: the normals are "
            "independent; a grasp needs them to balance",
        )  # fmt: skip
    g = U @ (U.T @ np.ones(len(normals)))
    if not np.all(g > 1e-9 * np.abs(g).max(initial=1.0)):
        raise ParameterError(
            "normals_world", normals.tolist(), f"the squeeze does not press every contact "
            f"(its shape {np.round(g, 6).tolist()})",
        )  # fmt: skip
    return g / g.min()


class ObjectHoldController:
    """Hold an object in N fingertips so that it yields as one Maxwell body (the module).

    Args:
        model: The controller's model of the hand (``pinocchio.Model`` or
            :class:`RobotModel`).
        frames: The fingertip frames in contact, N >= 2.
        normals_world: Per fingertip, its contact normal, from the fingertip into the
            object, world axes, the task rows (N, d); normalised here.
        object_model: The object's Maxwell model (d rows: M_o kg, K_o N/m, C_o N s/m).
        grip: The grip regulator's settings.
        task_rows: The fingertips' translational task rows, ``("x", "y")`` in the plane or
            ``"position"``.
        dt: Control period, s.
        G_p: IPL position gain of every fingertip, 1/s^2. G_v: velocity gain, 1/s.
        object_weight_world: The object's weight in the task rows, N (d,): ``m_o g``
            with g the gravity vector, so it points down (``(0, -m_o 9.81)`` with gravity
            along -y); subtracted from the estimate (zero when None).

    Raises:
        ParameterError: fewer than two fingertips, normals of the wrong shape, zero or
            without a squeeze, rotation rows, a model of another dimension, bad gains.
    """

    def __init__(
        self,
        model: pin.Model | RobotModel,
        frames: Sequence[str],
        normals_world,
        object_model: MaxwellModel,
        grip: GripRegulator | None = None,
        task_rows: str | Sequence[str | int] = ("x", "y"),
        dt: float = 1e-3,
        G_p: float = 10000.0,
        G_v: float = 1000.0,
        object_weight_world=None,
    ) -> None:
        frames = (frames,) if isinstance(frames, str) else tuple(frames)
        if len(frames) < 2 or not all(isinstance(f, str) for f in frames):
            raise ParameterError("frames", frames, "must be at least two frame names")
        repeated = sorted({f for f in frames if frames.count(f) > 1})
        if repeated:
            raise ParameterError("frames", frames, f"frames {repeated} appear more than once")
        rows = parse_task_rows(task_rows)
        if np.any(rows >= 3):
            raise ParameterError("task_rows", task_rows, "translations only (x, y, z)")
        d = len(rows)
        if not isinstance(object_model, MaxwellModel) or object_model.dim != d:
            raise ParameterError(
                "object_model", object_model, f"must be a MaxwellModel of dimension {d}"
            )
        try:
            normals = np.asarray(normals_world, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ParameterError("normals_world", normals_world, "must be numbers") from exc
        if normals.shape != (len(frames), d) or not np.all(np.isfinite(normals)):
            raise ParameterError(
                "normals_world", normals_world, f"must be finite, shape ({len(frames)}, {d})"
            )
        lengths = np.linalg.norm(normals, axis=1)
        if np.any(lengths < 1e-12):
            raise ParameterError("normals_world", normals_world, "a normal is zero")
        self.normals_world = normals / lengths[:, None]
        self.grip_shape = squeeze_shape(self.normals_world)
        self.V = internal_basis(len(frames), d)
        #: The desired internal force per unit grip, F_des / g_des (dN,).
        self._squeeze_unit = -(self.grip_shape[:, None] * self.normals_world).ravel()
        self.grip = grip if grip is not None else GripRegulator()
        if not isinstance(self.grip, GripRegulator):
            raise ParameterError("grip", grip, "must be a GripRegulator")
        self.object_model = object_model
        self.frames = frames
        self.dim = d
        tasks = [FingertipTask(f, None, rows, G_p, G_v) for f in frames]
        #: The fingertips' law (tracked tasks; its references are set here each step).
        self.hand = MultiFingertipController(model, tasks, dt=dt, ipl=True)
        self.dt = self.hand.dt
        try:  # the object's reference is integrated by RK4 at dt
            check_rk4_stability(object_model, self.dt)
        except ParameterError as exc:
            raise ParameterError("object_model", object_model, exc.reason) from exc
        self.object_weight_world = (
            np.zeros(d)
            if object_weight_world is None
            else as_finite_vector("object_weight_world", object_weight_world, d)
        )
        self.tare_world = np.zeros(d)
        self._object = object_model.initial_state()
        self._sigma = np.zeros(self.V.shape[1])
        self._w_hat = np.zeros(d)
        self._grip_state: GripState | None = None
        self._reset = False

    # -- state ------------------------------------------------------------------------
    def reset(self, q, forces_world: Mapping[str, object] | None = None, tare=False) -> None:
        """Take the fingertips' placements at q (rad) as the grasp, zero the object's
        model and the squeeze, and (``tare=True``) store the estimate under
        ``forces_world`` (N per frame, as :meth:`step` takes them) as the tare.

        Raises:
            ParameterError: bad q or forces, ``tare`` without forces, the hand's sampled
                loop unstable (:meth:`MultiFingertipController.reset`).
        """
        tare = as_flag("tare", tare)
        tare_world = np.zeros(self.dim)
        if tare:
            if forces_world is None:
                raise ParameterError("forces_world", None, "a tare needs the forces at reset")
            forces = self._forces(forces_world)
            tare_world = forces.sum(axis=0) - self.object_weight_world
        elif forces_world is not None:
            self._forces(forces_world)  # validated; without a tare they are not used
        self.hand.reset(q)
        self.tare_world = tare_world
        self._object = self.object_model.initial_state()
        self._sigma = np.zeros(self.V.shape[1])
        self._w_hat = np.zeros(self.dim)
        self._grip_state = None
        self._reset = True

    def _forces(self, forces_world: Mapping[str, object]) -> np.ndarray:
        return np.array(
            as_force_map("forces_world", forces_world, self.frames, [self.dim] * len(self.frames))
        )

    @property
    def object_reference(self) -> ReferenceState:
        """Copy of the object's Maxwell state (x_c m, dx_c m/s, ∫w_hat dt N s) at the next
        step's time, displacement from the grasp at reset, task rows, world axes."""
        return self._object.copy()

    def predicted_object_rest_world(self) -> np.ndarray:
        """Where the object rests once the external force is gone: C_o^-1 ∫w_hat dt, m."""
        return self.object_model.rest_position(self._object)

    @property
    def wrench_estimate_world(self) -> np.ndarray:
        """w_hat of the last step, N (d,) (zero before one)."""
        return self._w_hat.copy()

    @property
    def grip_state(self) -> GripState | None:
        """The grip at the last step, or None before one."""
        return self._grip_state

    @property
    def sigma_m(self) -> np.ndarray:
        """The internal coordinate at the next step, m (d(N-1),)."""
        return self._sigma.copy()

    # -- the law ----------------------------------------------------------------------
    def grip_target(self, forces: np.ndarray) -> GripState:
        """The grip's measured quantities and g_des (N) for forces (N, d) (the module);
        sigma and its rate are the controller's now and zero."""
        nu = self.normals_world
        n = len(self.frames)
        g = -np.einsum("ij,ij->i", nu, forces)
        ft = np.linalg.norm(forces + g[:, None] * nu, axis=1)
        load = forces.sum(axis=0) / n
        load_n = nu @ load  # nu_i^T L / N
        load_t = np.linalg.norm(load[None, :] - load_n[:, None] * nu, axis=1)
        p = self.grip
        need = np.full(n, p.grip_floor_n)
        if p.mu_estimate is not None:
            need = np.maximum(need, p.safety * load_t / p.mu_estimate)
        required = float(np.max((need + load_n) / self.grip_shape))
        target = float(np.clip(required, p.grip_n, p.grip_max_n))
        internal = self.V.T @ forces.ravel()
        error = internal - self.V.T @ (target * self._squeeze_unit)
        zero = np.zeros(len(internal))
        saturated = required > p.grip_max_n
        return GripState(
            g, ft, internal, error, target, self._sigma.copy(), zero, required, saturated
        )

    def step(self, q, dq, forces_world: Mapping[str, object]) -> np.ndarray:
        """One control period: joint torque, N m (nv,).

        Args:
            q: rad (nq,). dq: rad/s (nv,).
            forces_world: Measured force on each fingertip, N, task rows in world axes
                (d,); a fingertip not in the mapping has zero force.

        Raises:
            ParameterError: no reset yet, an unknown frame, a bad force, q or dq.
        """
        if not self._reset:
            raise ParameterError("reset", None, "call reset(q) before the first step")
        forces = self._forces(forces_world)
        hand = self.hand
        q, dq = as_finite_vector("q", q, hand.nq), as_finite_vector("dq", dq, hand.nv)
        w_hat = forces.sum(axis=0) - self.object_weight_world - self.tare_world
        state = self.grip_target(forces)
        ds = state.internal_error_n / self.grip.damping_n_s_per_m
        obj = self._object
        ddx_c = self.object_model.acceleration(obj.x, obj.dx, obj.internal, w_hat)
        d = self.dim
        squeeze = (self.V @ self._sigma).reshape(-1, d)
        dsqueeze = (self.V @ ds).reshape(-1, d)
        for i, f in enumerate(self.frames):
            self.hand.set_reference(f, obj.x + squeeze[i], obj.dx + dsqueeze[i], ddx_c)
        tau = self.hand.step(q, dq, dict(zip(self.frames, forces, strict=True)))
        self._object = self.object_model.step(obj, w_hat, self.dt)
        self._grip_state = GripState(
            state.normal_forces_n,
            state.tangential_forces_n,
            state.internal_force_n,
            state.internal_error_n,
            state.grip_target_n,
            self._sigma.copy(),
            ds,
            state.grip_required_n,
            state.saturated,
        )
        self._sigma = self._sigma + self.dt * ds
        self._w_hat = w_hat
        return tau


__all__ = [
    "GripRegulator",
    "GripState",
    "ObjectHoldController",
    "internal_basis",
    "squeeze_shape",
]
