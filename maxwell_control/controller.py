"""Plastic deformation control (eq. 9) and its inner position loop (eq. 10-12).

The robot ``M_q ddq + h = tau + J_w^T F`` is made to follow the target deformation model
``M_d ddr = F + f_ve(r, dr) + f_pl(w)`` (:mod:`maxwell_control.deformation`) at its end
effector. With ``J`` the Jacobian of the task coordinates ``r_e``, ``J_w`` the rows of the
frame Jacobian through which the measured force ``F`` acts (equal to J on position rows),
``J^+`` the generalised inverse (:mod:`maxwell_control.inverse`) and
``E = M_q J^+ M_d^-1``:

    tau_NC = h + M_q J^+ (a_fb - dJ dq)
    tau_VE = E f_ve(r_e, dr_e)         (Maxwell: -E (K_d C_d^-1 M_d dr_e + K_d r_e))
    tau_IN = E F - J_w^T F
    tau_PL = E f_pl(w)                 (Maxwell: E K_d C_d^-1 ∫F dt)
    tau_NS = N^T M_q a_0               (redundant robots only)
    tau    = tau_NC + tau_VE + tau_IN + tau_PL + tau_NS

Then ``J ddq + dJ dq = M_d^-1 (F + f_ve + f_pl) + a_fb``: the endpoint moves as the model.
Nominal control (eq. 9) has ``a_fb = 0``. With the inner position loop (eq. 12)
``a_fb = G_v (dr_c - dr_e) + G_p (r_c - r_e)``, where ``r_c`` is the deformation model
integrated by RK4 from the measured force (eq. 10; :meth:`DeformationModel.transition`).
The paper's printed tau_NC of eq. 9 drops ``dJ``; the derivation from eq. 4 gives
``-M_q J^+ dJ dq``, which is used here.

``r_e`` is measured from ``r_0``, the pose at :meth:`~PlasticDeformationController.reset`,
with the controller's own model kinematics, in world axes: ``p - p_0`` (m) for position
rows and the unwrapped world rotation vector ``phi``, ``exp([phi]x) = R R_0^T`` (rad), for
rotation rows, whose Jacobian is ``J_l(phi)^-1 J_omega`` (:mod:`maxwell_control.rotation`).
The rotation rows of a pose task are a rotational deformation model on ``phi``: the
lower-right 3x3 blocks of M_d (kg m^2), K_d (N m/rad), C_d (N m s/rad), driven by the
measured torque (N m), so a torque impulse leaves ``phi = C_d,rot^-1 ∫tau dt``.

The generalised inverse is dynamically consistent, ``J^+ = M_q^-1 J^T Lambda``: for a
square J it is ``J^-1``; for a redundant robot (nv > m) the task torques cause no
null-space acceleration, and

    N^T = I - J^T Lambda J M_q^-1,    a_0 = K_ns (q_p - q) - D_ns dq,
    K_ns = omega_ns^2,  D_ns = 2 zeta_ns omega_ns     (1/s^2, 1/s, per joint)

damps the self-motion and holds the posture ``q_p`` (the configuration at reset;
``q_p - q`` is Pinocchio's ``difference``, so continuous joints work) as an acceleration,
scaled by the joint-space inertia: the same gains suit heavy and light links.

Timing: at step k the torque uses the reference state at t_k; then the reference is
advanced to t_{k+1} under the force sample held over the step.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .deformation import DeformationModel, ReferenceState
from .exceptions import ModelWarning, NumericalError, ParameterError
from .inverse import DampedInverse, smallest_singular_value
from .loop_stability import check_sampled_loop
from .model_checks import check_rk4_stability, check_velocity_loop
from .robot_model import TASK_AXES, RobotModel
from .validation import (
    all_finite,
    as_finite_vector,
    as_flag,
    as_joint_gain,
    as_matrix,
    as_positive_scalar,
    as_stability_margin,
    freeze_arrays,
)


@dataclass(frozen=True)
class TorqueTerms:
    """The terms of eq. 9 / eq. 12 of one step, N m, each (nv,) (read-only in a step's record).

    ``ns`` is the null-space term (zero unless the robot is redundant for its task).
    """

    nc: np.ndarray
    ve: np.ndarray
    in_: np.ndarray
    pl: np.ndarray
    ns: np.ndarray

    @classmethod
    def zeros(cls, nv: int) -> TorqueTerms:
        return cls(*(np.zeros(nv) for _ in range(5)))

    @property
    def total(self) -> np.ndarray:
        """The commanded torque, the sum of the terms, N m (nv,)."""
        return self.nc + self.ve + self.in_ + self.pl + self.ns


@dataclass(frozen=True)
class StepOutcome:
    """Everything one evaluation of the law gives (nothing of the controller changes).

    Attributes:
        tau: Commanded torque, N m (nv,). terms: its terms.
        r_e, dr_e: Endpoint displacement (m, rad) and velocity (m/s, rad/s) from r_0.
        phi: The unwrapped rotation vector of the endpoint, rad (3,).
        sigma_min: Smallest singular value of the task Jacobian, m/rad.
        lambda2: Damping of the generalised inverse, m^2/rad^2.
        next_reference: The reference state at t_{k+1}.
    """

    tau: np.ndarray
    terms: TorqueTerms
    r_e: np.ndarray
    dr_e: np.ndarray
    phi: np.ndarray
    sigma_min: float
    lambda2: float
    next_reference: ReferenceState


def _freeze(out: StepOutcome) -> None:
    """Make every array of a step's outcome read-only (the outcome is a record)."""
    t, r = out.terms, out.next_reference
    arrays = (out.tau, out.r_e, out.dr_e, out.phi, t.nc, t.ve, t.in_, t.pl, t.ns)
    for a in (*arrays, r.x, r.dx, r.internal, r.impulse):
        a.setflags(False)  # write=False, passed by position (numpy parses keywords slowly)


def posture_gains(frequency, damping_ratio, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """The null-space posture loop's gains as accelerations, per joint (nv,):
    ``K_ns = omega^2`` (1/s^2) and ``D_ns = 2 zeta omega`` (1/s), from ``frequency`` omega
    (rad/s, >= 0) and ``damping_ratio`` zeta (>= 0), each a scalar or (nv,).

    Raises:
        ParameterError: named ``nullspace_frequency`` or ``nullspace_damping_ratio``.
    """
    omega = as_joint_gain("nullspace_frequency", frequency, nv, "rad/s")
    zeta = as_joint_gain("nullspace_damping_ratio", damping_ratio, nv, "")
    return omega**2, 2.0 * zeta * omega


def nullspace_torque(
    model: pin.Model,
    q: np.ndarray,
    dq: np.ndarray,
    q_posture: np.ndarray,
    K_ns: np.ndarray,
    D_ns: np.ndarray,
    M: np.ndarray,
    MJp: np.ndarray,
    J: np.ndarray,
) -> np.ndarray:
    """``tau_NS = N^T M_q a_0``, N m (nv,), with ``a_0 = K_ns (q_p ⊖ q) - D_ns dq`` and
    ``N^T tau_0 = tau_0 - J^T Lambda J M_q^-1 tau_0 = tau_0 - (M_q J^+) J a_0``.

    ``q_p ⊖ q`` is Pinocchio's ``difference`` (continuous joints work); M is M_q, MJp is
    ``M_q J^+`` and J the task Jacobian of the same step.
    """
    a_0 = K_ns * pin.difference(model, q, q_posture) - D_ns * dq
    return M @ a_0 - MJp @ (J @ a_0)


def warn_outside_position_limits(model: pin.Model, q: np.ndarray, what: str) -> None:
    """A :class:`ModelWarning` naming every joint whose position in ``q`` (rad or m, (nq,))
    is outside the model's position limits (the URDF's), with its value and limits.

    A configuration a robot reports is where it is, so this warns instead of raising:
    limits in a robot file are often conservative, but a pose far outside them is more
    often a wrong ``q`` (units, joint order) than a real one. ``what`` words the message.
    """
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    outside = []
    for joint, name in zip(model.joints[1:], model.names[1:], strict=True):
        i, n = joint.idx_q, joint.nq
        if n != joint.nv:  # a continuous joint's (cos, sin): no position limit
            continue
        for k in range(i, i + n):
            if not lower[k] <= q[k] <= upper[k]:
                outside.append(f"{name} = {q[k]:.6g} (limits [{lower[k]:.6g}, {upper[k]:.6g}])")
    if outside:
        warnings.warn(
            ModelWarning(f"{what} is outside the position limits: " + "; ".join(outside)),
            stacklevel=3,
        )


def warn_singular_reset(J: np.ndarray, task_rows: np.ndarray, threshold: float) -> None:
    """A :class:`ModelWarning` for a reset pose inside the singularity damping zone:
    ``sigma_min`` of the task Jacobian J (m/rad) below ``threshold``. There the law damps
    the task along the weak direction and the sampled loop is not checked. With
    ``sigma_min = 0`` (to round-off) the message names the rows whose Jacobian row is zero
    at this pose (a row no joint moves at any pose is refused earlier, by
    :class:`~maxwell_control.robot_model.RobotModel`)."""
    sigma = smallest_singular_value(J)
    scale = max(1.0, float(np.abs(J).max()))
    hint = ""
    if sigma <= 1e-9 * scale:
        names = ["x", "y", "z", "rx", "ry", "rz"]
        still = [names[int(r)] for r, row in zip(task_rows, J, strict=True)
                 if np.abs(row).max() <= 1e-9 * scale]  # fmt: skip
        hint = (
            f"; the task rows {still} cannot move at all there: choose task_rows the "
            "robot can move along"
            if still
            else "; the task rows are dependent there: choose task_rows the robot can move "
            "along, or reset away from the singularity"
        )
    warnings.warn(
        singular_reset_warning("the task Jacobian", sigma, threshold, hint=hint), stacklevel=3
    )


def singular_reset_warning(
    where: str,
    sigma: float,
    threshold: float,
    loop: str = "the sampled loop is not checked",
    hint: str = "",
) -> ModelWarning:
    """The one wording of the warning for a reset pose inside the singularity damping
    zone, the single controller's (:func:`warn_singular_reset`) and the hand's: ``where``
    names the Jacobian ("the task Jacobian", "the Jacobian of fingertips [...]"),
    ``sigma`` is its sigma_min (m/rad) below ``threshold`` (m/rad), ``loop`` says what of
    the sampled loop was checked, ``hint`` (from "; ") what to do."""
    return ModelWarning(
        f"q at reset is inside the singularity damping zone: sigma_min of {where} is "
        f"{sigma:.3g} m/rad < singular_threshold {threshold:g}; the task is damped there "
        f"and {loop}{hint}"
    )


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
        nullspace_frequency: omega_ns, natural frequency of the null-space posture loop,
            rad/s (>= 0): scalar or per joint (nv,). 0 leaves the self-motion free and
            undamped. Redundant robots only.
        nullspace_damping_ratio: zeta_ns of that loop (>= 0): scalar or (nv,).
        stability_margin: The sampled closed loop (this controller on its own model,
            linearised over one period at the reset pose) must have a spectral radius
            at most ``1 - stability_margin``; checked at :meth:`reset` (0 <= margin < 1).
            The default only rejects loops that do not decay: a joint whose viscous
            friction is far faster than dt is sluggish (an eigenvalue near 1), not unstable.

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
        nullspace_frequency=10.0,
        nullspace_damping_ratio=1.0,
        stability_margin: float = 1e-6,
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", type(robot).__name__, "must be a RobotModel")
        self.robot = robot
        m, nv = robot.task_dim, robot.nv
        self._dt = as_positive_scalar("dt", dt)
        self._ipl = as_flag("ipl", ipl)
        self._G_p = as_matrix("G_p", G_p, m, spd=False, allow_zero=True)
        self._G_v = as_matrix("G_v", G_v, m, spd=False, allow_zero=True)
        self.inverse = DampedInverse(singular_threshold, damping_max)
        self.redundant = nv > m
        #: null-space posture gains as accelerations: K_ns (1/s^2) and D_ns (1/s), (nv,)
        self.nullspace_stiffness, self.nullspace_damping = posture_gains(
            nullspace_frequency, nullspace_damping_ratio, nv
        )
        self.stability_margin = as_stability_margin(stability_margin)
        self._q_posture = robot.neutral()
        self.placement_0: pin.SE3 | None = None
        self._reference = ReferenceState(*(np.zeros(m) for _ in range(4)))
        self._phi = np.zeros(3)
        self._last: StepOutcome | None = None
        self.tau = np.zeros(nv)
        self._deformation = self._checked_deformation(deformation, self._G_v, self._ipl)

    # -- parameters -------------------------------------------------------------------
    @property
    def singular_threshold(self) -> float:
        """sigma_min below which the generalised inverse is damped, m/rad."""
        return self.inverse.singular_threshold

    @property
    def damping_max(self) -> float:
        """lambda at a singularity, m/rad."""
        return self.inverse.damping_max

    @property
    def dt(self) -> float:
        """The control period, s (read-only: the model, the gains and the sampled loop are
        checked against it; build a new controller for another)."""
        return self._dt

    @property
    def deformation(self) -> DeformationModel:
        """The target deformation model."""
        return self._deformation

    @deformation.setter
    def deformation(self, model: DeformationModel) -> None:
        self._deformation = self._checked_deformation(model, self._G_v, self._ipl)

    @property
    def ipl(self) -> bool:
        """True with the inner position loop (eq. 12)."""
        return self._ipl

    @ipl.setter
    def ipl(self, value: bool) -> None:
        ipl = as_flag("ipl", value)
        self._checked_deformation(self._deformation, self._G_v, ipl)
        self._ipl = ipl

    @property
    def G_p(self) -> np.ndarray:
        """IPL position gain (m, m), 1/s^2."""
        return self._G_p.copy()

    @G_p.setter
    def G_p(self, value) -> None:
        self._G_p = as_matrix("G_p", value, self.robot.task_dim, spd=False, allow_zero=True)

    @property
    def G_v(self) -> np.ndarray:
        """IPL velocity gain (m, m), 1/s."""
        return self._G_v.copy()

    @G_v.setter
    def G_v(self, value) -> None:
        G_v = as_matrix("G_v", value, self.robot.task_dim, spd=False, allow_zero=True)
        self._checked_deformation(self._deformation, G_v, self._ipl)
        self._G_v = G_v

    def _checked_deformation(
        self, model: DeformationModel, G_v: np.ndarray, ipl: bool
    ) -> DeformationModel:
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
        check_rk4_stability(model, self.dt)
        check_velocity_loop(model, G_v if ipl else None, self.dt)
        return model

    # -- state ------------------------------------------------------------------------
    def __setstate__(self, state: dict) -> None:
        """Unpickled or deep-copied, arrays come back writable: read-only again
        (the last step's record and the reference it shares arrays with)."""
        vars(self).update(state)
        freeze_arrays((self._last, self._reference))

    def reset(self, q) -> None:
        """Set the deformation equilibrium point r_0 at the pose q (rad); zero the reference.

        q is also the null-space posture ``q_p`` of a redundant robot. Then the sampled
        closed loop is checked (:func:`maxwell_control.loop_stability.check_sampled_loop`).

        Inside the singularity damping zone (``sigma_min`` of J below
        ``singular_threshold``) the loop is not checked, as the linearisation there does
        not hold (:mod:`maxwell_control.loop_stability`).

        Warns:
            ModelWarning: q is outside the robot's position limits (each joint named), or
                inside the singularity damping zone (:func:`warn_singular_reset`).

        Raises:
            ParameterError: q is not a finite (nq,) vector, or the sampled loop is not
                stable with the margin (the error names the gain to change); then the
                controller is left not reset, and ``step`` refuses to run. The check runs
                here only: after changing a gain or the model, call ``reset`` again.
        """
        q, _ = self.robot.check_configuration("q", q)
        warn_outside_position_limits(self.robot.model, q, "q at reset")
        self.placement_0 = self.robot.frame_placement_world(q)
        self._q_posture = q.copy()
        self._reference = self._deformation.initial_state()
        self._phi = np.zeros(3)
        self._last = None
        self.tau = np.zeros(self.robot.nv)
        try:
            rho = check_sampled_loop(self, q)
        except ParameterError:
            self.placement_0 = None  # not reset: step refuses to run until a reset passes
            raise
        if math.isnan(rho):
            J = self.robot.kinematic_task_coordinates(q, self.placement_0)[1]
            warn_singular_reset(J, self.robot.task_rows, self.singular_threshold)

    @property
    def r_0_world(self) -> np.ndarray:
        """The equilibrium point r_0: the frame's position at reset, m (zero before one)."""
        if self.placement_0 is None:
            return np.zeros(3)
        return self.placement_0.translation.copy()

    @property
    def reference(self) -> ReferenceState:
        """Copy of the reference state (r_c, dr_c, internal, ∫F dt) at the next step's time."""
        return self._reference.copy()

    def set_reference(self, state: ReferenceState) -> None:
        """Overwrite the reference state (r_c m, dr_c m/s, internal, ∫F dt N s; world axes).

        The next :meth:`step` uses it as the state at t_k. For bumpless activation,
        anti-windup and online parameter changes (:mod:`maxwell_control.safety`).
        """
        if not isinstance(state, ReferenceState):
            raise ParameterError(
                "state", state, "must be a ReferenceState (as `reference` gives it)"
            )
        m = self.robot.task_dim
        parts = [
            as_finite_vector(f"state.{k}", getattr(state, k), m)
            for k in ("x", "dx", "internal", "impulse")
        ]
        self._reference = ReferenceState(*parts)

    @property
    def r_c_world(self) -> np.ndarray:
        """Reference displacement from r_0, m (rad for rotation rows), world axes."""
        return self._reference.x.copy()

    @property
    def dr_c_world(self) -> np.ndarray:
        """Reference velocity, m/s (rad/s for rotation rows), world axes."""
        return self._reference.dx.copy()

    @property
    def r_e_world(self) -> np.ndarray:
        """Endpoint displacement from r_0 at the last step, m and rad (zero before one)."""
        if self._last is None:
            return np.zeros(self.robot.task_dim)
        return self._last.r_e.copy()

    @property
    def dr_e_world(self) -> np.ndarray:
        """Endpoint velocity at the last step, m/s and rad/s (zero before one)."""
        if self._last is None:
            return np.zeros(self.robot.task_dim)
        return self._last.dr_e.copy()

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the task Jacobian at the last step, m/rad (NaN
        before the first step)."""
        return math.nan if self._last is None else self._last.sigma_min

    @property
    def terms(self) -> TorqueTerms:
        """The terms of the last accepted step (eq. 9/12 and the null-space term), N m."""
        if self._last is None:
            return TorqueTerms.zeros(self.robot.nv)
        return self._last.terms

    @property
    def last_step(self) -> StepOutcome | None:
        """The last accepted step's outcome, or None before the first step."""
        return self._last

    def predicted_rest_world(self) -> np.ndarray:
        """Rest displacement from r_0 once the force is gone (Maxwell: C_d^-1 ∫F dt), m
        (rad on rotation rows), world axes."""
        return self._deformation.rest_position(self._reference)

    def pseudo_inverse(self, J: np.ndarray) -> np.ndarray:
        """Damped least squares ``J^T (J J^T + lambda^2 I)^-1`` (the inverse with W = I)."""
        return self.inverse.solve(J).J_pinv

    # -- the control law --------------------------------------------------------------
    def step(self, q, dq, force_world) -> np.ndarray:
        """One control period: joint torque (N m) from the measured state and force.

        Args:
            q: Joint positions, rad (nq,).
            dq: Joint velocities, rad/s (nv,).
            force_world: Measured external force on the endpoint, task rows in world
                axes (m,): N for position rows; for rotation rows N m, the torque about
                the end-effector frame's origin (the frame Jacobian is Pinocchio's
                ``LOCAL_WORLD_ALIGNED`` one). A wrench measured elsewhere (a wrist sensor)
                is moved to that point first: ``tau_ee = tau_s + (p_s - p_ee) x f``.

        Returns:
            tau: Commanded joint torque, N m (nv,), a new array. The terms are in
            :attr:`terms`.

        Raises:
            ParameterError: an input has the wrong size, is complex or not finite, or
                :meth:`reset` was not called.
            NumericalError: the law gives a non-finite torque from finite inputs.
            Either way nothing of the controller changes: the reference, the terms and
            the last step's quantities stay those of the last accepted step.
        """
        if self.placement_0 is None:
            raise ParameterError("reset", None, "call reset(q) before the first step")
        q = as_finite_vector("q", q, self.robot.nq)
        dq = as_finite_vector("dq", dq, self.robot.nv)
        F = self._checked_force(force_world)
        out = self.evaluate(q, dq, F, self._reference, self._phi)
        _freeze(out)  # the record of the step: read-only, so it can be kept as the state
        self._last = out
        r = out.next_reference  # the state: a new object on the record's read-only arrays
        self._reference = ReferenceState(r.x, r.dx, r.internal, r.impulse)
        self._phi = out.phi
        self.tau = out.tau.copy()
        return out.tau.copy()

    def _checked_force(self, force_world) -> np.ndarray:
        """``force_world`` as a checked (m,) float array; a wrong size names the task rows."""
        robot = self.robot
        try:
            return as_finite_vector("force_world", force_world, robot.task_dim)
        except ParameterError as err:
            if "shape" not in err.reason:
                raise
            axis_of = {i: name for name, i in TASK_AXES.items()}
            rows = [axis_of[int(i)] for i in robot.task_rows]
            raise ParameterError(
                "force_world",
                force_world,
                f"{err.reason}: give the task rows {rows} of the measured force (in world "
                "axes), not the whole wrench",
            ) from None

    def evaluate(
        self,
        q: np.ndarray,
        dq: np.ndarray,
        force_world: np.ndarray,
        reference: ReferenceState,
        phi_near: np.ndarray,
    ) -> StepOutcome:
        """The law at one state, without changing the controller (see the module docstring).

        Args: ``q`` (rad, (nq,)), ``dq`` (rad/s, (nv,)), ``force_world`` (N, N m, (m,)),
        all float arrays; the reference state at t_k; the rotation vector (rad, (3,))
        the endpoint's is unwrapped near.
        """
        robot, model = self.robot, self._deformation
        nv = robot.nv
        F = force_world
        state = robot.update(q, dq)
        task = robot.task_coordinates(state, self.placement_0, phi_near)
        M, J = state.M_q, task.J
        inv = self.inverse.solve(J, W_inv=state.M_q_inv)  # W = M_q
        MJp = J.T @ inv.Lambda  # M_q J^+ = M_q M_q^-1 J^T Lambda
        E = MJp @ model.M_d_inv
        r_e, dr_e = task.r, J @ dq
        ref = reference
        F_model = F
        F_extra = self._extra_reference_force(q, ref)
        if F_extra is not None:
            F_model = F + F_extra
        a_fb = np.zeros(robot.task_dim)
        if self._ipl:
            a_fb = self._G_v @ (ref.dx - dr_e) + self._G_p @ (ref.x - r_e)
        nc = state.h + MJp @ (a_fb - task.dJdq)
        a_j = self._joint_feedback_acceleration(q, dq)
        if a_j is not None:
            nc = nc + M @ a_j
        ve = E @ model.elastic_force(r_e, dr_e)
        in_ = E @ F_model - task.J_wrench.T @ F
        pl = E @ model.plastic_force(ref.internal)
        ns = np.zeros(nv)
        if self.redundant and (self.nullspace_stiffness.any() or self.nullspace_damping.any()):
            ns = nullspace_torque(
                robot.model, q, dq, self._q_posture,
                self.nullspace_stiffness, self.nullspace_damping, M, MJp, J,
            )  # fmt: skip
        terms = TorqueTerms(nc, ve, in_, pl, ns)
        tau = terms.total
        if not all_finite(tau):
            raise NumericalError(f"non-finite torque {tau} at q={q}, dq={dq}, F={F}")
        next_ref = model.step(ref, F_model, self.dt)
        if F_extra is not None:  # the logged impulse is the measured force's
            next_ref.impulse = ref.impulse + self.dt * F
        return StepOutcome(tau, terms, r_e, dr_e, task.phi, inv.sigma_min, inv.lambda2, next_ref)

    # -- extension points for subclasses (joint-space IPL, reference walls) -------------
    def _extra_reference_force(self, q: np.ndarray, reference: ReferenceState) -> np.ndarray | None:
        """Force added to the measured one in the deformation model only, N (m,), or None.

        A subclass returns e.g. a virtual wall's force (:mod:`maxwell_control.reference_limits`)
        at the reference state at t_k: it drives the reference (eq. 8) and the ``E F`` part
        of tau_IN, while ``J_w^T F`` and the logged ``∫F dt`` keep the measured force.
        Called once per evaluation, before the torque.
        """
        return None

    def _joint_feedback_acceleration(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray | None:
        """Extra joint acceleration a_j (rad/s^2, (nv,)) fed back as ``M_q a_j`` in tau_NC.

        A subclass returns e.g. a joint-space IPL (:mod:`maxwell_control.joint_space`);
        None (the default) adds nothing.
        """
        return None
