"""Inner position loop in joint space (the paper's future work, Section 5.1).

The task reference ``r_c`` (the deformation model integrated by RK4 from the measured
force, eq. 10) is mapped to joint space with the controller's model kinematics, and the
feedback acts per joint:

    q_ref:  FK(q_ref) = r_0 + r_c     (damped Newton, warm-started from the last q_ref)
    dq_ref = J(q_ref)^+ dr_c
    tau_NC = h + M_q (G_v,q (dq_ref - dq) + G_p,q (q_ref - q)) - M_q J^+ dJ dq

(``q_ref - q`` by Pinocchio's ``difference``; the task coordinates, rotation rows
included, are those of :meth:`RobotModel.task_coordinates`.)

The other terms (tau_VE, tau_IN, tau_PL of eq. 9) are those of
:class:`~maxwell_control.controller.PlasticDeformationController`, whose damped
pseudo-inverse is reused. ``G_p,q`` (1/s^2) and ``G_v,q`` (1/s) are joint-space gains,
one per joint (diagonal), so each joint's loop is set by its own gains instead of a
task-space gain shared by joints with different friction.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .controller import PlasticDeformationController
from .deformation import DeformationModel
from .exceptions import ParameterError
from .robot_model import RobotModel
from .validation import as_finite_vector, as_matrix, as_positive_scalar


class JointReference:
    """Joint angles whose task coordinates are the reference r_c (damped Newton IK).

    Args:
        controller: The controller whose model kinematics and damped pseudo-inverse are used.
        iterations: Newton iterations per control step (warm-started; >= 1).
        max_step: Largest joint change per iteration, rad (keeps the IK bounded where
            r_0 + r_c leaves the workspace).
    """

    def __init__(
        self, controller: PlasticDeformationController, iterations: int = 2, max_step=0.2
    ) -> None:
        if not isinstance(iterations, int) or iterations < 1:
            raise ParameterError("iterations", iterations, "must be an integer >= 1")
        self.ctrl = controller
        self.robot = controller.robot
        self.iterations = iterations
        self.max_step = as_positive_scalar("max_step", max_step)
        #: |r_c - r(q_ref)| after the last update, m (rad): the warm-started IK's lag
        #: inside the workspace (small), the distance the reference has left it by outside
        self.residual_m = 0.0
        self._phi = np.zeros(3)
        self.q_ref = self.robot.neutral()
        self.dq_ref = np.zeros(self.robot.nv)
        self.J_ref = np.zeros((self.robot.task_dim, self.robot.nv))

    def reset(self, q) -> None:
        """Put the joint reference at the configuration q (rad), at rest."""
        self.q_ref = np.array(q, dtype=float)
        self.dq_ref[:] = 0.0
        self._phi = np.zeros(3)

    def update(self, r_c_world: np.ndarray, dr_c_world: np.ndarray) -> None:
        """Solve for q_ref (rad) and dq_ref (rad/s) at the reference (task coordinates from r_0).

        ``r_c_world`` holds m for position rows and rad for rotation rows (the rotation
        vector of :mod:`maxwell_control.rotation`); ``dr_c_world`` their rates.
        """
        robot, model = self.robot, self.robot.model
        placement_0 = self.ctrl.placement_0
        q = self.q_ref
        for _ in range(self.iterations):
            r, J, _ = robot.kinematic_task_coordinates(q, placement_0, self._phi)
            step = self.ctrl.pseudo_inverse(J) @ (r_c_world - r)
            big = np.abs(step).max()
            if big > self.max_step:
                step *= self.max_step / big
            q = pin.integrate(model, q, step)
        r, J, self._phi = robot.kinematic_task_coordinates(q, placement_0, self._phi)
        self.residual_m = math.dist(r_c_world.tolist(), r.tolist())
        self.J_ref[:] = J
        self.dq_ref = self.ctrl.pseudo_inverse(J) @ dr_c_world
        self.q_ref = q


class JointReferenceMixin:
    """Keeps a :class:`JointReference` (``self.joint_reference``) on the task reference.

    Before each step it solves q_ref, dq_ref for the reference state at t_k; reset puts
    it at the pose. Mixed into controllers that need the reference in joint space.
    """

    joint_reference: JointReference

    @property
    def q_ref(self) -> np.ndarray:
        """Joint reference used at the last step, rad."""
        return self.joint_reference.q_ref

    def reset(self, q) -> None:
        self.joint_reference.reset(q)
        super().reset(q)

    def step(self, q, dq, force_world) -> np.ndarray:
        if self.placement_0 is not None:  # inputs checked first: a rejected sample changes nothing
            robot = self.robot
            q = as_finite_vector("q", q, robot.nq)
            dq = as_finite_vector("dq", dq, robot.nv)
            force_world = self._checked_force(force_world)
            ref = self.reference
            self.joint_reference.update(ref.x, ref.dx)
        return super().step(q, dq, force_world)


class JointSpacePlasticController(JointReferenceMixin, PlasticDeformationController):
    """Plastic deformation control with the inner position loop in joint space.

    Args:
        robot, deformation, dt, singular_threshold, damping_max: as
            :class:`PlasticDeformationController`.
        G_p_joint: Joint position gain, 1/s^2: scalar, per joint (nv,) or (nv, nv) PSD.
        G_v_joint: Joint velocity gain, 1/s: same forms.
        ik_iterations: Newton iterations per step for q_ref.
        nullspace_frequency, nullspace_damping_ratio, stability_margin: as
            :class:`PlasticDeformationController` (the null-space posture loop of a
            redundant robot, the sampled-loop check at reset).
    """

    def __init__(
        self,
        robot: RobotModel,
        deformation: DeformationModel,
        dt: float = 1e-3,
        G_p_joint=4000.0,
        G_v_joint=520.0,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        ik_iterations: int = 2,
        nullspace_frequency=10.0,
        nullspace_damping_ratio=1.0,
        stability_margin: float = 1e-6,
    ) -> None:
        super().__init__(
            robot, deformation, dt, ipl=True, G_p=0.0, G_v=0.0,
            singular_threshold=singular_threshold, damping_max=damping_max,
            nullspace_frequency=nullspace_frequency,
            nullspace_damping_ratio=nullspace_damping_ratio,
            stability_margin=stability_margin,
        )  # fmt: skip
        self.G_p_joint = as_matrix("G_p_joint", G_p_joint, robot.nv, spd=False)
        self.G_v_joint = as_matrix("G_v_joint", G_v_joint, robot.nv, spd=False)
        self.joint_reference = JointReference(self, ik_iterations)

    def _joint_feedback_acceleration(self, q, dq) -> np.ndarray:
        """Joint-space IPL: ``G_v,j (dq_ref - dq) + G_p,j (q_ref - q)``, rad/s^2.

        ``q_ref - q`` is Pinocchio's ``difference(q, q_ref)`` (continuous joints wrap).
        """
        jr = self.joint_reference
        e_q = pin.difference(self.robot.model, q, jr.q_ref)
        return self.G_v_joint @ (jr.dq_ref - dq) + self.G_p_joint @ e_q


def stiction_deadband_gains(
    robot: RobotModel,
    q,
    static_friction,
    tip_deadband: float = 1e-3,
    damping_ratio: float = 520.0 / (2.0 * np.sqrt(4000.0)),
    dt: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint IPL gains that bound each joint's stiction deadband at the tip.

    A joint held by static friction ``F_s,i`` (N m) moves once the joint-space IPL's
    torque ``M_ii G_p,i e_i`` exceeds it, i.e. after a joint error
    ``e_i = F_s,i / (M_ii G_p,i)`` (rad), which moves the task point by
    ``|J_:,i| e_i`` (m). Asking that to be at most ``tip_deadband`` gives

        G_p,i = F_s,i |J_:,i| / (M_ii tip_deadband)                  (1/s^2)
        G_v,i = min(2 zeta sqrt(G_p,i), 1 / dt)                       (1/s)

    with ``M_q`` and ``J`` of the model at ``q``. ``zeta`` defaults to the damping ratio
    of the paper's experimental task gains (G_v = 520 1/s, G_p = 4000 1/s^2: 4.11);
    ``G_v dt <= 1`` keeps the sampled velocity loop at ``dt`` free of overshoot (it is
    unstable from ``G_v dt = 2``). ``F_s`` is the breakaway torque of each joint, an
    identified value (a slow torque ramp until the joint moves), not the controller's
    model friction.

    Args:
        robot: The controller's model.
        q: Configuration the gains are set for, rad (nq,).
        static_friction: Breakaway torque per joint, N m (nv,), >= 0.
        tip_deadband: Largest task-point error a stuck joint may hold, m (> 0).
        damping_ratio: zeta (> 0), dimensionless.
        dt: Control period, s (> 0).

    Returns:
        ``(G_p_joint, G_v_joint)``: per-joint gains, 1/s^2 and 1/s, each (nv,).
    """
    q = as_finite_vector("q", q, robot.nq)
    f_s = as_finite_vector("static_friction", static_friction, robot.nv)
    if np.any(f_s < 0.0):
        raise ParameterError("static_friction", static_friction, "must be >= 0 N m")
    delta = as_positive_scalar("tip_deadband", tip_deadband)
    zeta = as_positive_scalar("damping_ratio", damping_ratio)
    dt = as_positive_scalar("dt", dt)
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    J = pin.computeFrameJacobian(robot.model, data, q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    lever = np.linalg.norm(J[robot.task_rows], axis=0)  # m/rad (or rad/rad) per joint
    G_p = f_s * lever / (np.diag(M) * delta)
    G_v = np.minimum(2.0 * zeta * np.sqrt(G_p), 1.0 / dt)
    return G_p, G_v
