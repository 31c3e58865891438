"""Plastic deformation control (eq. 9) and its inner position loop (eq. 10-12).

With ``E = M_q J^+ M_d^-1`` and the deformation model written as
``M_d ddx = F + f_ve(x, dx) + f_pl(w)`` (see :mod:`maxwell_control.deformation`):

    tau_NC = h + M_q J^+ (a_fb - dJ dq)
    tau_VE = E f_ve(r_e, dr_e)         (Maxwell: -E (K_d C_d^-1 M_d dr_e + K_d r_e))
    tau_IN = (E - J^T) F
    tau_PL = E f_pl(w)                 (Maxwell: E K_d C_d^-1 ∫F dt)
    tau_NS = N^T tau_0                 (redundant robots only, see below)
    tau    = tau_NC + tau_VE + tau_IN + tau_PL + tau_NS

Nominal control (eq. 9) has ``a_fb = 0``. With the inner position loop (eq. 12)
``a_fb = G_v (dr_c - dr_e) + G_p (r_c - r_e)``, where ``r_c`` is the deformation model
integrated by RK4 from the measured force (eq. 10). The paper's printed tau_NC of eq. 9
drops ``dJ``; the derivation from eq. 4 gives ``-M_q J^+ dJ dq``, which is used here.

``r_e`` is the endpoint displacement from ``r_0`` (the pose at :meth:`reset`), computed
with the controller's own model kinematics, in world axes: ``p - p_0`` (m) for the
position rows and, for the rotation rows of a pose task, the world-frame rotation
vector ``log3(R R_0^T)`` (rad), whose rate is taken as the angular velocity (see
:mod:`maxwell_control.robot_model`). The rotational part of a 6-D task is a rotational
Maxwell model: the lower-right 3x3 blocks of M_d (kg m^2), K_d (N m/rad) and C_d
(N m s/rad) act on the rotation vector and the measured torque (N m), so a torque
impulse leaves the plastic rotation ``C_d,rot^-1 ∫tau dt`` (rad). The force is then the
6-D wrench ``[F; tau]`` at the frame origin, world axes, and ``J^T`` maps it to joints.

Generalised inverse. For a square Jacobian (as many task rows as joints, e.g. the
finger) ``J^+ = J^-1``. Every case but the 2x2 one (solved in closed form) applies
``M_q J^+ = J^T Lambda``, ``Lambda = (J M_q^-1 J^T)^-1``, through Pinocchio's constrained
forward dynamics (``forwardDynamics``: one Cholesky factorisation of M_q exploiting the
kinematic tree, one of ``Lambda^-1``): for a square J that is ``M_q J^-1``, and
for a redundant robot (nv > m) ``J^+`` is then the dynamically consistent inverse
``J^# = M_q^-1 J^T Lambda`` (Khatib): the task torques make no null-space acceleration, and

    tau_NS = N^T tau_0,  N^T = I - J^T Lambda J M_q^-1,
    tau_0  = -D_ns dq + K_ns (q_p - q)

damps the self-motion and holds the posture ``q_p`` (the configuration at :meth:`reset`)
in the dynamically consistent null space; ``J M_q^-1 N^T = 0``, so tau_NS changes no task
acceleration. Without it a redundant arm's self-motion is undamped and, with a model
error, drifts without bound.

Singularities. Where the smallest singular value ``sigma_min`` of J falls below
``singular_threshold`` (m per rad), a damping ``lambda^2 = (1 - (sigma_min /
threshold)^2) damping_max^2`` grows smoothly from zero (damped least squares, Nakamura-
Hanafusa / Maciejewski-Klein): ``J^+ = J^T (J J^T + lambda^2 I)^-1`` for a 2x2 J (and in
:meth:`pseudo_inverse`), otherwise ``Lambda = (J M_q^-1 J^T + lambda^2 s I)^-1`` with
``s = tr(J M_q^-1 J^T) / tr(J J^T)`` (the same relative damping); ``lambda = 0``
elsewhere. For a pose task sigma_min mixes m/rad and rad/rad rows. The test is
cheap: Weyl's inequality ``sigma_min(J) >= sigma_min(J_ref) - ||J - J_ref||_F`` against
the Jacobian of the last exact evaluation decides, and ``sigma_min`` is recomputed
exactly only when that bound no longer clears the threshold.

Timing: at step k the torque uses the reference state at t_k; then the reference is
advanced to t_{k+1} under the force sample held over the step.

Implementation: every per-step vector lives in one buffer
``z = [r_c, dr_c, w, ∫F dt, dr_e, F, r_e, dJ dq, dq, nle, q, 1]`` (written by one struct
pack per step); one matrix product ``y = [L; Phi Gamma; T_0; T; C] z`` gives the
right-hand sides of the four terms (the deformation model's linear maps read from
``elastic_force``/``plastic_force``, the IPL gains), minus their sum, the next reference
(RK4 under a held force is linear), ``tau_0``, ``nle + tau_0`` and
``nle + damping dq + tau_0``; ``J^+`` is applied once, to the sum (in the general case
``lambda = Lambda (sum - J M_q^-1 tau_0)`` is Pinocchio's contact force for the torque
``nle + tau_0`` and the drift ``-sum``, and ``tau = J^T (lambda - F) + nle + damping dq +
tau_0``); :attr:`terms` are formed from the stored ``y`` only when read. Inputs are used
as given when the step can read them (numpy arrays of the right sizes); a NaN or Inf is
caught by a sum before any state changes and then named by the full check, as is
anything the step cannot read (see :meth:`PlasticDeformationController.step`).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .deformation import DeformationModel, ReferenceState
from .exceptions import MaxwellControlError, NumericalError, ParameterError
from .model_checks import check_rk4_stability, check_velocity_loop
from .robot_model import RobotModel
from .validation import as_finite_vector, as_matrix, as_positive_scalar

_dot, _empty, _dist = np.dot, np.empty, math.dist
_LWA = pin.LOCAL_WORLD_ALIGNED
_all_terms = pin.computeAllTerms
_frame_jacobian = pin.getFrameJacobian
_frame_jacobian_dot = pin.getFrameJacobianTimeVariation
_constrained_fd = pin.forwardDynamics
#: what reading an input the step cannot use raises (a list has no tolist, a wrong size
#: fails Pinocchio's check or a struct pack, a wrong shape an unpacking or a sum)
_UNREADABLE = (AttributeError, TypeError, ValueError, struct.error)
#: writes 8 floats into a float64 buffer at a byte offset (cheaper than a slice from a tuple)
_PACK8 = struct.Struct("=8d").pack_into


@dataclass
class TorqueTerms:
    """The terms of eq. 9 / eq. 12 from the last step, N m, each (nv,).

    ``ns`` is the null-space term (zero unless the robot is redundant for its task).
    """

    nc: np.ndarray
    ve: np.ndarray
    in_: np.ndarray
    pl: np.ndarray
    ns: np.ndarray = field(default_factory=lambda: np.zeros(0))


class _LiveTorqueTerms(TorqueTerms):
    """The controller's terms: each attribute is brought up to date when read."""

    def __init__(self, owner: PlasticDeformationController, nv: int) -> None:
        self._owner = owner
        #: the five terms as views of one buffer [nc, ve, in, pl, ns] (one write fills all)
        self._flat = np.zeros(5 * nv)
        self._flat8 = self._flat[: 4 * nv]  # nc, ve, in, pl
        self._buf = TorqueTerms(*(self._flat[i * nv : (i + 1) * nv] for i in range(5)))

    def _get(self, name: str) -> np.ndarray:
        self._owner._refresh_terms()
        return getattr(self._buf, name)

    nc = property(lambda self: self._get("nc"), doc="tau_NC, N m (nv,)")
    ve = property(lambda self: self._get("ve"), doc="tau_VE, N m (nv,)")
    in_ = property(lambda self: self._get("in_"), doc="tau_IN, N m (nv,)")
    pl = property(lambda self: self._get("pl"), doc="tau_PL, N m (nv,)")
    ns = property(lambda self: self._get("ns"), doc="tau_NS, N m (nv,)")


def _as_joint_gain(name: str, value, nv: int) -> np.ndarray:
    arr = as_finite_vector(name, np.broadcast_to(np.asarray(value, dtype=float), (nv,)))
    if np.any(arr < 0.0):
        raise ParameterError(name, value, "must be >= 0")
    return arr.copy()


class PlasticDeformationController:
    """Task-space deformation control of one end-effector frame, nominal or with IPL.

    Args:
        robot: The controller's model of the robot (its kinematics and dynamics).
        deformation: Target deformation model (:class:`MaxwellModel` for plastic
            deformation control; Voigt gives impedance control, Zener the SLS); its
            dimension must be the robot's task dimension m (M_d, K_d, C_d are (m, m)).
        dt: Control period, s (1e-3 at 1 kHz).
        ipl: True for the inner position loop (eq. 12), False for nominal control (eq. 9).
        G_p: Position gain of the IPL, 1/s^2: scalar, diagonal (m,) or (m, m) PSD matrix.
        G_v: Velocity gain of the IPL, 1/s: same forms.
        singular_threshold: sigma_min of J below which damping starts, m/rad (>= 0; 0
            turns damping off).
        damping_max: Damping lambda at a singularity, m/rad (> 0).
        nullspace_damping: D_ns, joint damping in the null space, N m s/rad: scalar or
            (nv,) (redundant robots only).
        nullspace_stiffness: K_ns, posture stiffness in the null space, N m/rad: scalar
            or (nv,) (redundant robots only). Both enter the cached maps, which are
            rebuilt at :meth:`reset` and when the deformation, ``ipl``, ``G_p`` or ``G_v``
            is set; so is the model's viscous friction (``robot.model.damping``).

    Raises:
        ParameterError: bad sizes (the message names the parameter and the expected
            shape), non-positive dt, negative or asymmetric gains.
    """

    def __init__(
        self,
        robot: RobotModel,
        deformation: DeformationModel,
        dt: float = 1e-3,
        ipl: bool = True,
        G_p=10000.0,
        G_v=1000.0,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        nullspace_damping=5.0,
        nullspace_stiffness=20.0,
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", robot, "must be a RobotModel")
        self.robot = robot
        m, nv = robot.task_dim, robot.nv
        self.dt = as_positive_scalar("dt", dt)
        self._ipl = bool(ipl)
        self._G_p = as_matrix("G_p", G_p, m, spd=False, allow_zero=True)
        self._G_v = as_matrix("G_v", G_v, m, spd=False, allow_zero=True)
        try:
            thr = float(singular_threshold)
        except (TypeError, ValueError) as exc:
            raise ParameterError(
                "singular_threshold", singular_threshold, "must be a number"
            ) from exc
        if not np.isfinite(thr) or thr < 0.0:
            raise ParameterError(
                "singular_threshold", singular_threshold, "must be finite and >= 0"
            )
        self.singular_threshold = thr
        self.damping_max = as_positive_scalar("damping_max", damping_max)
        self.redundant = nv > m
        self.nullspace_damping = _as_joint_gain("nullspace_damping", nullspace_damping, nv)
        self.nullspace_stiffness = _as_joint_gain("nullspace_stiffness", nullspace_stiffness, nv)
        self._posture_on = bool(np.any(self.nullspace_stiffness > 0.0))
        # per-step buffers: z = [r_c, dr_c, w, ∫F, dr_e, F, r_e, dJdq, dq, nle, q, 1]
        # (the q slot for the null-space term needs nq == nv; see _build_maps). Every
        # slot from F to q is written by one struct pack per step (a view costs more).
        self._nz = 8 * m + 3 * nv + 1
        self._z = np.zeros(self._nz)
        self._z[-1] = 1.0
        self._s = self._z[: 3 * m]
        self._impulse = self._z[3 * m : 4 * m]
        self._zdre = self._z[4 * m : 5 * m]
        self._zF = self._z[5 * m : 6 * m]
        self._zre = self._z[6 * m : 7 * m]
        self._z16 = self._z[: 8 * m]  # what the 2x2 path's product reads (no dq, nle, q)
        self._off_F = 8 * 5 * m  # byte offset of the F slot
        self._n4 = 4 * m
        # y = [L; PG; T0; T; C] z: the terms' right-hand sides and their negated sum (5m),
        # the next reference (4m), tau_0 (nv), nle + tau_0 (nv) and
        # nle + damping * dq + tau_0 (nv)
        self._y = np.zeros(9 * m + 3 * nv)
        self._znext = self._y[5 * m : 9 * m]
        self._ytau0 = self._y[9 * m : 9 * m + nv]
        self._ytfd = self._y[9 * m + nv : 9 * m + 2 * nv]
        self._yc = self._y[9 * m + 2 * nv :]
        self._ysum = self._y[4 * m : 5 * m]  # minus the sum of the terms' right-hand sides
        self._y8 = self._y[: 4 * m]  # the four terms' right-hand sides (nc, ve, in, pl)
        self._mu = np.zeros(m)
        self._J_ref: list[float] | None = None
        self._sigma_ref = 0.0
        self._margin = -1.0  # sigma_ref - threshold
        self._sigma_last: float | None = None
        self._J_last = np.zeros((m, nv))
        self._q_posture = robot.neutral()[:nv] if robot.nq == nv else np.zeros(nv)
        self.tau = np.zeros(nv)
        self._terms = _LiveTorqueTerms(self, nv)
        self._terms_fresh = True
        self._last: tuple | None = None
        self.r_0_world = np.zeros(3)
        self.placement_0 = None
        self._p0 = np.zeros(len(robot.position_rows))
        self._R0T = np.eye(3)
        self._fast2 = m == 2 and nv == 2 and robot.nq == 2 and not robot.has_rotation
        #: the 2x2 path's constants: task rows i0, i1, p_0 at those rows (m), the model's
        #: viscous friction (N m s/rad) and the rows as an index (set in reset, _build_maps)
        self._c2: tuple = ()
        if robot.nq != robot.nv and self.redundant and self._posture_on:
            raise ParameterError(
                "nullspace_stiffness",
                nullspace_stiffness,
                "a posture term needs nq == nv (no continuous or free joints); set it to 0",
            )
        #: viscous friction of the model, read once here, N m s/rad
        self._damp2 = robot.model.damping.tolist()
        self._pose6 = robot.task_dim == 6 and robot.rows_sorted
        self._lin_only = not robot.has_rotation
        self._all6 = robot.task_rows.tolist() == [0, 1, 2, 3, 4, 5]  # J is the whole J6
        self._rows_list = robot.task_rows.tolist()
        self._p0_pairs: tuple = ()
        self._is_reset = False
        cls = type(self)
        #: a subclass overrides an extension point: step through _step_hooked
        self._hooked = (
            cls._extra_reference_force is not PlasticDeformationController._extra_reference_force
            or cls._joint_feedback_acceleration
            is not PlasticDeformationController._joint_feedback_acceleration
        )
        self._hook_corrections: tuple | None = None
        self.deformation = deformation  # validates and builds the linear maps

    # -- parameters (changing one rebuilds the cached maps) --------------------------
    @property
    def deformation(self) -> DeformationModel:
        """The target deformation model; setting it rebuilds the cached maps."""
        return self._deformation

    @deformation.setter
    def deformation(self, model: DeformationModel) -> None:
        if not isinstance(model, DeformationModel):
            raise ParameterError("deformation", model, "must be a DeformationModel")
        m = self.robot.task_dim
        if model.dim != m:
            raise ParameterError(
                "deformation",
                model,
                f"dimension {model.dim} does not match the robot's task dimension {m}: "
                f"M_d, K_d, C_d must have shape ({m}, {m}) for task rows "
                f"{self.robot.task_rows.tolist()}",
            )
        self._check_loops(model, self._G_v, self._ipl)
        self._deformation = model
        self._build_maps()

    @property
    def ipl(self) -> bool:
        """True with the inner position loop (eq. 12)."""
        return self._ipl

    @ipl.setter
    def ipl(self, value: bool) -> None:
        self._check_loops(self._deformation, self._G_v, bool(value))
        self._ipl = bool(value)
        self._build_maps()

    @property
    def G_p(self) -> np.ndarray:
        """IPL position gain (m, m), 1/s^2."""
        return self._G_p.copy()

    @G_p.setter
    def G_p(self, value) -> None:
        self._G_p = as_matrix("G_p", value, self.robot.task_dim, spd=False, allow_zero=True)
        self._build_maps()

    @property
    def G_v(self) -> np.ndarray:
        """IPL velocity gain (m, m), 1/s."""
        return self._G_v.copy()

    @G_v.setter
    def G_v(self, value) -> None:
        G_v = as_matrix("G_v", value, self.robot.task_dim, spd=False, allow_zero=True)
        self._check_loops(self._deformation, G_v, self._ipl)
        self._G_v = G_v
        self._build_maps()

    def _build_maps(self) -> None:
        """Cache the linear maps: Y = L z (terms' right-hand sides) and [Phi Gamma]."""
        model, m = self._deformation, self.robot.task_dim
        eye = np.eye(m)
        zero = np.zeros(m)
        # f_ve and f_pl are linear (every model of maxwell_control.deformation is a
        # linear network); read their matrices column by column and check linearity.
        fx = np.column_stack([model.elastic_force(e, zero) for e in eye])
        fdx = np.column_stack([model.elastic_force(zero, e) for e in eye])
        fw = np.column_stack([model.plastic_force(e) for e in eye])
        probe = np.linspace(0.3, 1.1, m)
        if not (
            np.allclose(model.elastic_force(probe, 2 * probe), fx @ probe + fdx @ (2 * probe))
            and np.allclose(model.plastic_force(probe), fw @ probe)
        ):
            raise ParameterError("deformation", model, "f_ve and f_pl must be linear")
        Mi = model.M_d_inv
        L = np.zeros((5 * m, 8 * m))
        b = {k: slice(k * m, (k + 1) * m) for k in range(8)}  # z blocks
        rc, drc, w, _, dre, F, re, dJ = (b[k] for k in range(8))
        if self._ipl:
            L[b[0], rc], L[b[0], re] = self._G_p, -self._G_p
            L[b[0], drc], L[b[0], dre] = self._G_v, -self._G_v
        L[b[0], dJ] = -eye
        L[b[1], re], L[b[1], dre] = Mi @ fx, Mi @ fdx
        L[b[2], F] = Mi
        L[b[3], w] = Mi @ fw
        # minus the sum: the constraint drift gamma of Pinocchio's forwardDynamics
        L[b[4]] = -(L[b[0]] + L[b[1]] + L[b[2]] + L[b[3]])
        phi, gamma = model.transition(self.dt)
        PG = np.zeros((4 * m, 5 * m))
        PG[: 3 * m, : 3 * m] = phi
        PG[: 3 * m, 4 * m :] = gamma
        PG[3 * m :, 3 * m : 4 * m] = eye
        PG[3 * m :, 4 * m :] = self.dt * eye
        nv = self.robot.nv
        LP = np.zeros((9 * m + 3 * nv, self._nz))
        LP[: 5 * m, : 8 * m] = L
        LP[5 * m : 9 * m, : 4 * m] = PG[:, : 4 * m]  # PG acts on [s, ∫F dt, F]
        LP[5 * m : 9 * m, F] = PG[:, 4 * m :]
        zdq = slice(8 * m, 8 * m + nv)
        znle = slice(8 * m + nv, 8 * m + 2 * nv)
        zq = slice(8 * m + 2 * nv, 8 * m + 3 * nv)
        t0 = slice(9 * m, 9 * m + nv)
        tfd = slice(9 * m + nv, 9 * m + 2 * nv)
        tc = slice(9 * m + 2 * nv, 9 * m + 3 * nv)
        self._posture_on = bool(np.any(self.nullspace_stiffness > 0.0))
        self._pack_q = self.redundant and self._posture_on and self.robot.nq == nv
        #: writes (F, r_e, dJdq, dq, nle[, q]) into z from the F slot on
        self._pack_general = struct.Struct(f"={3 * m + (3 if self._pack_q else 2) * nv}d").pack_into
        self._damp2 = self.robot.model.damping.tolist()
        if self._fast2:
            i0, i1 = self.robot.task_rows.tolist()
            p0 = self._p0.tolist() if len(self._p0) == 2 else [0.0, 0.0]
            rows2 = slice(i0, i1 + 1, i1 - i0) if i1 > i0 else [i0, i1]
            self._c2 = (i0, i1, *p0, *self._damp2, rows2)
        if self.redundant:  # tau_0 = -D_ns dq - K_ns q + K_ns q_p
            LP[t0, zdq] = -np.diag(self.nullspace_damping)
            LP[t0, zq] = -np.diag(self.nullspace_stiffness)
            LP[t0, -1] = self.nullspace_stiffness * self._q_posture
        LP[tfd] = LP[t0]  # nle + tau_0
        LP[tfd, znle] = np.eye(nv)
        LP[tc] = LP[tfd]  # nle + damping * dq + tau_0
        LP[tc, zdq] += np.diag(self.robot.model.damping)
        self._LPG = LP
        # the 2x2 path reads rows :9m (terms, sum, next reference) from columns :8m only
        y = self._y
        self._views2 = (  # what the 2x2 path's product reads and writes
            np.ascontiguousarray(LP[: 9 * m, : 8 * m]),
            self._z16,
            y[: 9 * m],
            self._ysum,
            self._z[: 4 * m],
            self._znext,
        )

    # -- state --------------------------------------------------------------------
    def reset(self, q) -> None:
        """Set the deformation equilibrium point r_0 at the pose q (rad); zero the reference.

        q is also the null-space posture ``q_p`` of a redundant robot.
        """
        q, _ = self.robot.check_configuration("q", q)
        robot = self.robot
        self.placement_0 = robot.frame_placement_world(q)
        self.r_0_world = self.placement_0.translation.copy()
        self._p0 = self.r_0_world[robot._pos].copy()
        #: (index into r_tip_world, p_0 there) for each position row, in task order
        self._p0_pairs = tuple(zip(robot.position_rows.tolist(), self._p0.tolist(), strict=True))
        self._R0T = self.placement_0.rotation.T.copy()
        self._q_posture = q.copy()
        self._build_maps()  # the posture enters the constant column
        self._z[:] = 0.0
        self._z[-1] = 1.0
        self._J_ref = None
        self._last = None
        b = self._terms._buf
        for a in (b.nc, b.ve, b.in_, b.pl, b.ns):
            a[:] = 0.0
        self._terms_fresh = True
        self._is_reset = True

    @property
    def r_e_world(self) -> np.ndarray:
        """Endpoint displacement from r_0 at the last step, m and rad (world axes)."""
        return self._zre.copy()

    @property
    def dr_e_world(self) -> np.ndarray:
        """Endpoint velocity at the last step, m/s and rad/s (world axes)."""
        return self._zdre.copy()

    @property
    def reference(self) -> ReferenceState:
        """Copy of the reference state (r_c, dr_c, internal, ∫F dt) at the next step's time."""
        m = self.robot.task_dim
        s = self._s
        return ReferenceState(
            s[:m].copy(), s[m : 2 * m].copy(), s[2 * m :].copy(), self._impulse.copy()
        )

    @property
    def r_c_world(self) -> np.ndarray:
        """Reference displacement from r_0, m (rad for rotation rows), world axes."""
        return self._s[: self.robot.task_dim].copy()

    @property
    def dr_c_world(self) -> np.ndarray:
        """Reference velocity, m/s (rad/s for rotation rows), world axes."""
        m = self.robot.task_dim
        return self._s[m : 2 * m].copy()

    def predicted_rest_world(self) -> np.ndarray:
        """Rest displacement from r_0 once the force is gone (Maxwell: C_d^-1 ∫F dt), m."""
        return self._deformation.rest_position(self.reference)

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the task Jacobian at the last step, m/rad."""
        if self._sigma_last is None:
            J = self._J_last
            self._sigma_last = float(np.sqrt(max(np.linalg.eigvalsh(J @ J.T)[0], 0.0)))
        return self._sigma_last

    # -- the control law ------------------------------------------------------------
    def _damping_lambda2(self, sigma_min: float) -> float:
        thr = self.singular_threshold
        if sigma_min >= thr:
            return 0.0
        return (1.0 - (sigma_min / thr) ** 2) * self.damping_max**2

    def pseudo_inverse(self, J: np.ndarray) -> np.ndarray:
        """Damped right pseudo-inverse ``J^T (J J^T + lambda^2 I)^-1`` of J; sets sigma_min."""
        JJt = J @ J.T
        sigma_min = float(np.sqrt(max(np.linalg.eigvalsh(JJt)[0], 0.0)))
        self._sigma_last = sigma_min
        lam2 = self._damping_lambda2(sigma_min)
        if lam2 > 0.0:
            JJt = JJt + lam2 * np.eye(JJt.shape[0])
        try:
            return J.T @ np.linalg.inv(JJt)
        except np.linalg.LinAlgError:
            raise NumericalError(
                f"singular Jacobian {J.tolist()} and no damping (singular_threshold = 0)"
            ) from None

    def _check_inputs(self, q, dq, force_world):
        """Full validation (slow path): converted arrays or a ParameterError naming one."""
        robot = self.robot
        q = as_finite_vector("q", q, robot.nq)
        dq = as_finite_vector("dq", dq, robot.nv)
        F = as_finite_vector("force_world", force_world, robot.task_dim)
        return q, dq, F

    def step(self, q, dq, force_world) -> np.ndarray:
        """One control period: joint torque (N m) from the measured state and force.

        Args:
            q: Joint positions, rad (nq,).
            dq: Joint velocities, rad/s (nv,).
            force_world: Measured external force on the endpoint, task rows in world
                axes (m,): N for position rows, N m for rotation rows.

        Returns:
            tau: Commanded joint torque, N m (nv,), a new array. The terms are in
            :attr:`terms`.

        Raises:
            ParameterError: an input has the wrong size or a non-finite entry, or
                :meth:`reset` was not called. The reference state (r_c, dr_c, ∫F dt) is
                then unchanged; the robot model's cached kinematics, ``r_e_world`` and
                ``sigma_min`` may already reflect the rejected sample.

        Inputs are used as given first: numpy arrays of the right sizes (any real dtype;
        Pinocchio and the step read them as float64); a NaN or Inf is caught by a sum over
        them before any state changes. Anything the step cannot read as such (a list, a
        wrong size or shape) raises inside it before any state changes (a size, type or
        unpacking error); then the full check either names the bad input or converts the
        inputs, and the step runs on the converted arrays.
        """
        if not self._is_reset:
            raise ParameterError("reset", None, "call reset(q) before the first step")
        if self._hooked:  # checks its inputs in full first
            return self._step_hooked(q, dq, force_world)
        try:
            if self._fast2:
                return self._step_2x2(q, dq, force_world)
            return self._step_plain(q, dq, force_world)
        except _UNREADABLE as exc:
            if isinstance(exc, MaxwellControlError):  # e.g. a ParameterError naming a NaN
                raise
            q, dq, F = self._check_inputs(q, dq, force_world)  # names a bad input
        if self._fast2:
            return self._step_2x2(q, dq, F)
        return self._step_plain(q, dq, F)

    def _step_plain(self, q: np.ndarray, dq: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The general step (any m <= nv; see the module docstring).

        ``tau = J^T (lambda - F) + nle + damping dq + tau_0``, where Pinocchio's constrained
        forward dynamics (``forwardDynamics``: one Cholesky factorisation of M_q exploiting
        the tree, one of ``J M_q^-1 J^T`` with the singularity damping on its diagonal) gives
        ``lambda = Lambda (sum - J M_q^-1 tau_0)`` for the torque ``nle + tau_0`` and the
        drift ``-sum``. A non-finite input is named by the full check before any state
        changes (Pinocchio's calls run on it, numpy's arithmetic does not).
        """
        ql, dql, fl = q.tolist(), dq.tolist(), F.tolist()
        robot = self.robot
        robot.update(q, dq)  # a wrong size raises here
        J = robot._J6 if self._all6 else robot._J6[robot._rows]
        # r_e: position rows p - p_0; rotation rows log3(R R_0^T) (world rotation vector)
        if self._lin_only:
            pl = robot.r_tip_world.tolist()
            re = [pl[i] - p for i, p in self._p0_pairs]
        elif self._pose6:
            pl = robot.r_tip_world.tolist()
            re = [pl[i] - p for i, p in self._p0_pairs]
            re += _log3(_dot(robot.R_tip_world, self._R0T)).tolist()
        else:
            re = robot.task_displacement_world(
                robot.r_tip_world, robot.R_tip_world, self.placement_0
            ).tolist()
        al = robot._acc6.tolist()
        dl = al if self._all6 else [al[i] for i in self._rows_list]
        if self._pack_q:
            zs = (*fl, *re, *dl, *dql, *robot.nle.tolist(), *ql)
        else:
            zs = (*fl, *re, *dl, *dql, *robot.nle.tolist())
        # a NaN or Inf (or a sum that overflows) among the inputs or what Pinocchio made
        # of them: the full check names the input; finite inputs, a numerical failure
        if not math.isfinite(sum(zs) + sum(ql)):
            self._check_inputs(q, dq, F)
            raise NumericalError(f"non-finite kinematics or dynamics at q={q}, dq={dq}")
        z = self._z
        self._pack_general(z, self._off_F, *zs)
        np.dot(J, dq, out=self._zdre)
        np.dot(self._LPG, z, out=self._y)
        self._sigma_last = None
        self._J_last = J
        # singularity test (Weyl): sigma_min(J) >= sigma_ref - ||J - J_ref||_F
        damp = 0.0
        if self.singular_threshold > 0.0:
            J_ref = self._J_ref
            if J_ref is None or not _dist(J.ravel("K").tolist(), J_ref) <= self._margin:
                sigma = self._exact_sigma(J)
                self._sigma_last = sigma
                lam2 = self._damping_lambda2(sigma)
                if lam2 > 0.0:  # lambda^2 s, s = tr(J M^-1 J^T) / tr(J J^T)
                    Linv = J @ np.linalg.solve(robot.M_q, J.T)
                    damp = lam2 * float(np.trace(Linv) / np.trace(J @ J.T))
        data = robot.data
        _constrained_fd(robot.model, data, self._ytfd, J, self._ysum, damp)
        mu = self._mu
        np.subtract(data.lambda_c, F, out=mu)
        tau = _dot(mu, J)  # J^T (lambda - F)
        tau += self._yc  # nle + damping * dq + tau_0
        if not math.isfinite(sum(tau.tolist())) and not np.all(np.isfinite(tau)):
            raise NumericalError(f"non-finite torque {tau} at q={q}, dq={dq}, F={F}")
        self.tau = tau
        self._last = ("general", J, damp)
        self._terms_fresh = False
        # advance the reference to t_{k+1} under the held force sample (RK4, see
        # deformation): computed above as rows 5m..9m of y
        z[: self._n4] = self._znext
        return tau

    # -- extension points for subclasses (joint-space IPL, reference walls) -------------
    def _extra_reference_force(self, q: np.ndarray) -> np.ndarray | None:
        """Force added to the measured one in the deformation model only, N (m,), or None.

        A subclass returns e.g. a virtual wall's force (:mod:`maxwell_control.reference_limits`):
        it drives the reference (eq. 8) and the ``E F`` part of tau_IN, while ``J^T F``
        and the logged ``∫F dt`` keep the measured force. Read the reference state at
        t_k from ``self._s``. Called once per step, before the torque.
        """
        return None

    def _joint_feedback_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray | None:
        """Extra joint acceleration a_j (rad/s^2, (nv,)) fed back as ``M_q a_j`` in tau_NC.

        A subclass returns e.g. a joint-space IPL (:mod:`maxwell_control.joint_space`);
        None (the default) adds nothing.
        """
        return None

    def _step_hooked(self, q: np.ndarray, dq: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The step of a subclass that overrides an extension point.

        The normal step runs on ``F_model = F + F_extra``; then ``J^T F_extra`` is given
        back (so ``J^T`` sees the measured force only), ``M_q a_j`` is added, and the
        logged impulse keeps the measured force.
        """
        q, dq, F = self._check_inputs(q, dq, F)
        F_extra = self._extra_reference_force(q)
        F_model = F if F_extra is None else F + F_extra
        tau = self._step_2x2(q, dq, F_model) if self._fast2 else self._step_plain(q, dq, F_model)
        robot = self.robot
        if F_extra is not None:
            tau += robot.J_task_world.T @ F_extra
            self._impulse -= self.dt * F_extra
        a_j = self._joint_feedback_acceleration(q, dq)
        if a_j is not None:
            tau += robot.M_q @ a_j
        if not np.all(np.isfinite(tau)):
            raise NumericalError(f"non-finite torque {tau} at q={q}, dq={dq}, F={F}")
        self._hook_corrections = (F_extra, a_j)
        self.tau = tau
        return tau

    def _step_2x2(self, q: np.ndarray, dq: np.ndarray, F: np.ndarray) -> np.ndarray:
        """The step for a square 2x2 J (the finger), in scalars after Pinocchio's calls.

        The same law as the general path (a test compares them): closed-form J^-1 and
        sigma_min, three Pinocchio calls (as :meth:`RobotModel.update`), one matrix product
        for every right-hand side and the next reference.
        """
        q0, q1 = q.tolist()
        dq0, dq1 = dq.tolist()
        f0, f1 = F.tolist()
        if not math.isfinite(q0 + q1 + dq0 + dq1 + f0 + f1):
            q, dq, F = self._check_inputs(q, dq, F)  # raises for NaN/Inf (names it)
        robot = self.robot
        model, data, fid = robot.model, robot.data, robot.frame_id
        _all_terms(model, data, q, dq)
        # as RobotModel.update, with dJ dq from the Jacobian's time variation (computeAllTerms
        # fills it); the Jacobian also places the frame: r_tip_world is current
        robot._J6 = J6 = _frame_jacobian(model, data, fid, _LWA)
        robot._dJ6 = dJ6 = _frame_jacobian_dot(model, data, fid, _LWA)
        robot._acc6 = None
        robot._dq = dq
        i0, i1, p00, p01, b0, b1, rows2 = self._c2
        (a, b), (c, d) = J6[rows2].tolist()
        (e, f), (g, h) = dJ6[rows2].tolist()
        pl = robot.r_tip_world.tolist()
        _PACK8(  # z[8:16] = (dr_e, F, r_e, dJ dq)
            self._z,
            64,
            a * dq0 + b * dq1,
            c * dq0 + d * dq1,
            f0,
            f1,
            pl[i0] - p00,
            pl[i1] - p01,
            e * dq0 + f * dq1,
            g * dq0 + h * dq1,
        )
        # the terms' right-hand sides, minus their sum, and the next reference
        LPG2, z16, y18, ysum, ref, ref_next = self._views2
        _dot(LPG2, z16, out=y18)
        y0, y1 = ysum.tolist()  # minus the sum
        thr = self.singular_threshold
        # J J^T = [[pp, r], [r, s]] (r = a c + b d); its smallest eigenvalue is sigma_min^2
        pp, s = a * a + b * b, c * c + d * d
        half_tr = 0.5 * (pp + s)
        det = a * d - b * c
        disc = half_tr * half_tr - det * det
        lam_min = half_tr - math.sqrt(disc if disc > 0.0 else 0.0)
        sigma = math.sqrt(lam_min) if lam_min > 0.0 else 0.0
        self._sigma_last = sigma
        if sigma >= thr and det != 0.0:
            # J^-1 = [[d, -b], [-c, a]] / det
            j00, j01, j10, j11 = d / det, -b / det, -c / det, a / det
        else:
            lam2 = self._damping_lambda2(sigma)
            if lam2 == 0.0 and det == 0.0:
                raise NumericalError(f"singular Jacobian {[[a, b], [c, d]]} and no damping")
            # J^T (J J^T + lam2 I)^-1
            r = a * c + b * d
            p2, s2 = pp + lam2, s + lam2
            dA = p2 * s2 - r * r
            i00, i01, i11 = s2 / dA, -r / dA, p2 / dA
            j00, j01 = a * i00 + c * i01, a * i01 + c * i11
            j10, j11 = b * i00 + d * i01, b * i01 + d * i11
        v0 = j00 * y0 + j01 * y1  # minus J^+ (sum)
        v1 = j10 * y0 + j11 * y1
        (m00, m01), (m10, m11) = robot.M_q.tolist()
        n0, n1 = robot.nle.tolist()  # a view of data.nle
        h0, h1 = n0 + b0 * dq0, n1 + b1 * dq1  # h = nle + damping dq
        jf0, jf1 = a * f0 + c * f1, b * f0 + d * f1  # J^T F
        t0 = h0 - m00 * v0 - m01 * v1 - jf0
        t1 = h1 - m10 * v0 - m11 * v1 - jf1
        if not math.isfinite(t0 + t1):
            raise NumericalError(f"non-finite torque {(t0, t1)} at q={q}, dq={dq}, F={F}")
        self.tau = tau = _empty(2)
        tau[0] = t0
        tau[1] = t1
        # what the terms need (see terms_2x2), so that reading them fetches nothing again
        self._last = ("2x2", (j00, j01, j10, j11, m00, m01, m10, m11, h0, h1, jf0, jf1), J6)
        self._terms_fresh = False
        ref[:] = ref_next  # the reference at t_{k+1}
        return tau

    def _exact_sigma(self, J: np.ndarray) -> float:
        A = J @ J.T
        if not np.all(np.isfinite(A)):
            return math.nan
        sigma = float(np.sqrt(max(np.linalg.eigvalsh(A)[0], 0.0)))
        self._J_ref = J.ravel("K").tolist()  # the Weyl test's reference, flat
        self._sigma_ref = sigma
        self._margin = sigma - self.singular_threshold  # negative: no test passes
        return sigma

    # -- the terms, formed when read ----------------------------------------------
    @property
    def terms(self) -> TorqueTerms:
        """The terms of the last step (eq. 9/12 and the null-space term), N m, (nv,) each.

        The same object every step; each attribute is formed from the stored right-hand
        sides when read (the step itself does not spend time on them).
        """
        return self._terms

    def _refresh_terms(self) -> None:
        if self._terms_fresh or self._last is None:
            return
        if self._last[0] == "2x2":
            self._refresh_terms_2x2()
            return
        m = self.robot.task_dim
        Y = self._y[: 4 * m].reshape(4, m)  # rows: nc, ve, in, pl right-hand sides
        robot = self.robot
        F = self._zF
        _, J, damp = self._last
        # Lambda = (J M^-1 J^T + damp I)^-1 as in the step (M_q: the step's, a view)
        X = np.linalg.solve(robot.M_q, J.T)
        Lam = np.linalg.inv(J @ X + damp * np.eye(m))
        K = J.T @ Lam  # M J^# = J^T Lambda
        T = Y @ K.T
        if self.redundant:
            tau0 = self._ytau0
            ns = tau0 - K @ (X.T @ tau0)  # N^T tau_0 = tau_0 - J^T Lambda J M^-1 tau_0
        else:
            ns = np.zeros(robot.nv)
        t = self._terms._buf
        t.nc[:] = T[0] + robot.h
        t.ve[:] = T[1]
        t.in_[:] = T[2] - J.T @ F
        t.pl[:] = T[3]
        t.ns[:] = ns
        if self._hooked and self._hook_corrections is not None:
            F_extra, a_j = self._hook_corrections
            if F_extra is not None:
                t.in_ += J.T @ F_extra
            if a_j is not None:
                t.nc += robot.M_q @ a_j
        self._terms_fresh = True

    def _refresh_terms_2x2(self) -> None:
        """The terms of the 2x2 path in scalars: ``T = Y (M J^+)^T``, as the general one."""
        _, (j00, j01, j10, j11, m00, m01, m10, m11, h0, h1, jf0, jf1), J6 = self._last
        robot = self.robot
        y0, y1, y2, y3, y4, y5, y6, y7 = self._y8.tolist()  # nc, ve, in, pl rows
        k00, k01 = m00 * j00 + m01 * j10, m00 * j01 + m01 * j11  # K = M J^+
        k10, k11 = m10 * j00 + m11 * j10, m10 * j01 + m11 * j11
        self._terms._flat8[:] = (  # ns (the last two) stays zero
            y0 * k00 + y1 * k01 + h0,  # nc = K y_nc + h
            y0 * k10 + y1 * k11 + h1,
            y2 * k00 + y3 * k01,  # ve
            y2 * k10 + y3 * k11,
            y4 * k00 + y5 * k01 - jf0,  # in = K y_in - J^T F
            y4 * k10 + y5 * k11 - jf1,
            y6 * k00 + y7 * k01,  # pl
            y6 * k10 + y7 * k11,
        )
        t = self._terms._buf
        if self._hooked and self._hook_corrections is not None:
            F_extra, a_j = self._hook_corrections
            if F_extra is not None:
                t.in_ += J6[self._c2[6]].T @ F_extra  # the task rows of the step's J
            if a_j is not None:
                t.nc += robot.M_q @ a_j
        self._terms_fresh = True

    def set_reference(self, state: ReferenceState) -> None:
        """Overwrite the reference state (r_c m, dr_c m/s, internal, ∫F dt N s; world axes).

        The next :meth:`step` uses it as the state at t_k. For bumpless activation,
        anti-windup and online parameter changes (:mod:`maxwell_control.safety`).
        """
        m = self.robot.task_dim
        parts = [
            as_finite_vector(f"state.{k}", getattr(state, k), m)
            for k in ("x", "dx", "internal", "impulse")
        ]
        self._s[:] = np.concatenate(parts[:3])  # views into the step buffer: in place
        self._impulse[:] = parts[3]

    def _check_loops(self, model: DeformationModel, G_v: np.ndarray, ipl: bool) -> None:
        """Stability of the sampled loops (:mod:`maxwell_control.model_checks`)."""
        check_rk4_stability(model, self.dt)
        check_velocity_loop(model, G_v if ipl else None, self.dt)


_log3 = pin.log3


def terms_2x2(y_rows: np.ndarray, records: np.ndarray) -> np.ndarray:
    """The four terms of many 2x2 steps at once, N m: (n, 8) rows [nc, ve, in, pl].

    ``y_rows`` (n, 8): the terms' right-hand sides of each step (the controller's
    ``_y8`` after the step); ``records`` (n, 12): each step's
    ``(J^+ row-major, M_q row-major, h, J^T F)`` (the second item of ``_last``). The
    same operations in the same order as :meth:`PlasticDeformationController._refresh_terms_2x2`,
    so the values are bitwise those of reading :attr:`~PlasticDeformationController.terms`
    after each step (a test compares them).
    """
    j00, j01, j10, j11, m00, m01, m10, m11, h0, h1, jf0, jf1 = records.T
    y0, y1, y2, y3, y4, y5, y6, y7 = y_rows.T
    k00, k01 = m00 * j00 + m01 * j10, m00 * j01 + m01 * j11  # K = M J^+
    k10, k11 = m10 * j00 + m11 * j10, m10 * j01 + m11 * j11
    return np.column_stack(
        (
            y0 * k00 + y1 * k01 + h0,
            y0 * k10 + y1 * k11 + h1,
            y2 * k00 + y3 * k01,
            y2 * k10 + y3 * k11,
            y4 * k00 + y5 * k01 - jf0,
            y4 * k10 + y5 * k11 - jf1,
            y6 * k00 + y7 * k01,
            y6 * k10 + y7 * k11,
        )
    )
