"""Plastic deformation control (eq. 9) and its inner position loop (eq. 10-12).

With ``E = M_q J^+ M_d^-1`` and the deformation model written as
``M_d ddx = F + f_ve(x, dx) + f_pl(w)`` (see :mod:`maxwell_control.deformation`):

    tau_NC = h + M_q J^+ (a_fb - dJ dq)
    tau_VE = E f_ve(r_e, dr_e)         (Maxwell: -E (K_d C_d^-1 M_d dr_e + K_d r_e))
    tau_IN = (E - J^T) F
    tau_PL = E f_pl(w)                 (Maxwell: E K_d C_d^-1 ∫F dt)
    tau    = tau_NC + tau_VE + tau_IN + tau_PL

Nominal control (eq. 9) has ``a_fb = 0``. With the inner position loop (eq. 12)
``a_fb = G_v (dr_c - dr_e) + G_p (r_c - r_e)``, where ``r_c`` is the deformation model
integrated by RK4 from the measured force (eq. 10). The paper's printed tau_NC of eq. 9
drops ``dJ``; the derivation from eq. 4 gives ``-M_q J^+ dJ dq``, which is used here.

``r_e`` is the endpoint displacement from ``r_0`` (the pose at :meth:`reset`), computed
with the controller's own model kinematics, in world axes.

Pseudo-inverse: the right pseudo-inverse ``J^+ = J^T (J J^T + lambda^2 I)^-1``. Away from
singularities ``lambda = 0`` and this is the exact inverse of a square J (the finger) or
the minimum-norm inverse of a wide one. Near a singularity, where the smallest singular
value ``sigma_min`` of J falls below ``singular_threshold`` (m per rad), a damping
``lambda^2 = (1 - (sigma_min / threshold)^2) damping_max^2`` grows smoothly from zero
(damped least squares, Nakamura-Hanafusa / Maciejewski-Klein), so J^+ and the torque stay
finite at the stretched configuration instead of blowing up.

Timing: at step k the torque uses the reference state at t_k; then the reference is
advanced to t_{k+1} under the force sample held over the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._validation import as_finite_vector, as_matrix, as_positive_scalar
from .deformation import DeformationModel, ReferenceState
from .exceptions import NumericalError, ParameterError
from .robot_model import RobotModel


@dataclass
class TorqueTerms:
    """The four terms of eq. 9 / eq. 12 from the last step, N m, each (nv,)."""

    nc: np.ndarray
    ve: np.ndarray
    in_: np.ndarray
    pl: np.ndarray


class PlasticDeformationController:
    """Task-space deformation control of one end-effector frame, nominal or with IPL.

    Args:
        robot: The controller's model of the robot (its kinematics and dynamics).
        deformation: Target deformation model (:class:`MaxwellModel` for plastic
            deformation control; Voigt gives impedance control, Zener the SLS).
        dt: Control period, s (1e-3 at 1 kHz).
        ipl: True for the inner position loop (eq. 12), False for nominal control (eq. 9).
        G_p: Position gain of the IPL, 1/s^2: scalar, diagonal or (m, m) PSD matrix.
        G_v: Velocity gain of the IPL, 1/s: same forms.
        singular_threshold: sigma_min of J below which damping starts, m/rad (>= 0; 0
            turns damping off).
        damping_max: Damping lambda at a singularity, m/rad (> 0).

    Raises:
        ParameterError: bad sizes, non-positive dt, negative or asymmetric gains.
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
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", robot, "must be a RobotModel")
        if not isinstance(deformation, DeformationModel):
            raise ParameterError("deformation", deformation, "must be a DeformationModel")
        if deformation.dim != robot.task_dim:
            raise ParameterError(
                "deformation",
                deformation,
                f"dimension {deformation.dim} does not match the robot's task dimension "
                f"{robot.task_dim}",
            )
        self.robot = robot
        self.deformation = deformation
        self.dt = as_positive_scalar("dt", dt)
        self.ipl = bool(ipl)
        m = robot.task_dim
        self.G_p = as_matrix("G_p", G_p, m, spd=False, allow_zero=True)
        self.G_v = as_matrix("G_v", G_v, m, spd=False, allow_zero=True)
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
        self._phi, self._gamma = deformation.transition(self.dt)
        nv = robot.nv
        self.terms = TorqueTerms(np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv))
        self.tau = np.zeros(nv)
        self.r_0_world = np.zeros(3)
        self.r_e_world = np.zeros(m)
        self.dr_e_world = np.zeros(m)
        self.sigma_min = np.inf
        self._s = np.zeros(3 * m)
        self._impulse = np.zeros(m)
        self._is_reset = False

    # -- state --------------------------------------------------------------------
    def reset(self, q) -> None:
        """Set the deformation equilibrium point r_0 at the pose q (rad); zero the reference."""
        q, _ = self.robot.check_configuration("q", q)
        self.r_0_world = self.robot.tip_position_world(q)
        self._s[:] = 0.0
        self._impulse[:] = 0.0
        self.terms.nc[:] = self.terms.ve[:] = self.terms.in_[:] = self.terms.pl[:] = 0.0
        self._is_reset = True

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
        """Reference displacement from r_0, m (world axes)."""
        return self._s[: self.robot.task_dim].copy()

    @property
    def dr_c_world(self) -> np.ndarray:
        """Reference velocity, m/s (world axes)."""
        m = self.robot.task_dim
        return self._s[m : 2 * m].copy()

    def predicted_rest_world(self) -> np.ndarray:
        """Rest displacement from r_0 once the force is gone (Maxwell: C_d^-1 ∫F dt), m."""
        return self.deformation.rest_position(self.reference)

    # -- the control law ------------------------------------------------------------
    def pseudo_inverse(self, J: np.ndarray) -> np.ndarray:
        """Damped right pseudo-inverse of J (see the module docstring); sets sigma_min."""
        JJt = J @ J.T
        eig = np.linalg.eigvalsh(JJt)
        sigma_min = float(np.sqrt(max(eig[0], 0.0)))
        self.sigma_min = sigma_min
        thr = self.singular_threshold
        if sigma_min < thr:
            lam2 = (1.0 - (sigma_min / thr) ** 2) * self.damping_max**2
            JJt = JJt + lam2 * np.eye(JJt.shape[0])
        return J.T @ np.linalg.inv(JJt)

    def step(self, q, dq, force_world) -> np.ndarray:
        """One control period: joint torque (N m) from the measured state and force.

        Args:
            q: Joint positions, rad (nq,).
            dq: Joint velocities, rad/s (nv,).
            force_world: Measured external force on the endpoint, N, task rows in world
                axes (m,).

        Returns:
            tau: Commanded joint torque, N m (nv,). A copy; the terms are in ``terms``.

        Raises:
            ParameterError: an input has the wrong size or a non-finite entry, or
                :meth:`reset` was not called.
        """
        if not self._is_reset:
            raise ParameterError("reset", None, "call reset(q) before the first step")
        robot = self.robot
        q, dq = robot.check_configuration("q", q, dq)
        F = as_finite_vector("force_world", force_world, robot.task_dim)
        robot.update(q, dq)
        m = robot.task_dim
        J = robot.J_task_world
        r_e = robot.r_tip_world[robot.task_rows] - self.r_0_world[robot.task_rows]
        dr_e = robot.dr_task_world
        self.r_e_world[:] = r_e
        self.dr_e_world[:] = dr_e
        s = self._s
        model = self.deformation

        MJp = robot.M_q @ self.pseudo_inverse(J)  # nv x m
        E = MJp @ model.M_d_inv
        # hook: the force the reference model is driven by (measured F, plus e.g. a virtual wall)
        F_model = self._model_force(q, F)
        t = self.terms
        if self.ipl:
            t.nc[:] = robot.h + self._feedback_torque(q, dq, r_e, dr_e, MJp)
            t.nc -= MJp @ robot.dJdq_task_world
        else:
            t.nc[:] = robot.h - MJp @ robot.dJdq_task_world
        t.ve[:] = E @ model.elastic_force(r_e, dr_e)
        t.in_[:] = E @ F_model - J.T @ F
        t.pl[:] = E @ model.plastic_force(s[2 * m :])
        tau = t.nc + t.ve + t.in_ + t.pl
        if not np.all(np.isfinite(tau)):  # cannot happen with finite inputs; never emit it
            raise NumericalError(f"non-finite torque {tau} at q={q}, dq={dq}, F={F}")
        self.tau[:] = tau
        # advance the reference to t_{k+1} under the held force sample (RK4, see deformation)
        self._s = self._phi @ s + self._gamma @ F_model
        self._impulse += self.dt * F
        return tau

    # -- hooks for subclasses (joint-space IPL, reference limits) ------------------------
    def _feedback_torque(self, q, dq, r_e, dr_e, MJp) -> np.ndarray:
        """IPL feedback torque, N m: ``M_q J^+ (G_v (dr_c - dr_e) + G_p (r_c - r_e))`` (eq. 12)."""
        m = self.robot.task_dim
        s = self._s
        return MJp @ (self.G_v @ (s[m : 2 * m] - dr_e) + self.G_p @ (s[:m] - r_e))

    def _model_force(self, q, force_world: np.ndarray) -> np.ndarray:
        """Force driving the deformation model (eq. 8), N; the measured force here."""
        return force_world
