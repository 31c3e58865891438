"""Joint limits in the reference model: a virtual wall, no windup (the paper's future work).

The deformation model knows nothing of the robot's joint range, so a Maxwell reference
pushed far enough leads the robot into a mechanical stop (the paper's Fig. 16) or out of
the workspace (full stretch), and then keeps running away from it (windup). Here the
reference ``r_c`` is mapped to joint space (``q_ref`` by the model's inverse kinematics,
see :class:`~maxwell_control.joint_space.JointReference`), and near a limit a virtual
wall acts on the *reference*:

    tau_w,i = max(0, k (q_lo,i + margin - q_ref,i) - c dq_ref,i)   inside the lower zone
    tau_w,i = min(0, k (q_hi,i - margin - q_ref,i) - c dq_ref,i)   inside the upper zone
    F_w = J(q_ref)^{+T} tau_w        (the task force whose J^T is tau_w)

and the deformation model is driven by ``F + F_w`` (eq. 8 with the wall's force added;
the feed-forward term tau_IN uses it too, the compensation ``J^T F`` uses the measured F
only). The wall force enters the Maxwell damper like any other force, so the reference
stops at the wall and stays there when the push ends: the reference and the robot agree
(no windup). The usable range shrinks only by ``margin`` plus the wall's give
``|tau| / k`` under the pushing torque; away from the walls nothing changes.

The edge of the workspace (full stretch, a singularity) is better walled in the task
space (:class:`WorkspaceWall`, a sphere of the arm's reach): a joint-space wall there
would be mapped to a task force through the near-singular ``J^{+T}``.

Sizing the wall. Under a push whose joint torque is ``tau_i = (J^T F)_i`` the reference
comes to rest ``|tau_i| / k`` inside the wall zone, so it stays within the joint limit
while ``k >= |tau_i| / margin``. The defaults (k = 20 N m/rad, c = 0.2 N m s/rad) are the
finger's (its torques are below 1 N m); on an arm a push of tens of newtons at a lever of
tenths of a metre puts several N m on a joint, and the reference goes tenths of a radian
past the limit. :func:`wall_for_arm` sizes the wall for every push the motors can hold
(``|tau_i| <= tau_max,i``): ``k = max_i tau_max,i / margin``; its damping
``c = 2 zeta sqrt(k / w)`` uses the reference's largest joint-space mobility
``w = max_i (J^+ M_d^-1 J^{+T})_ii`` (rad/s^2 per N m) at the start pose (with ``zeta``
0.5 by default: the wall damping acts on the previous step's ``dq_ref``, and
``c w dt`` of order 1 makes it unstable, so no heavier damping).

Sampled stability. The wall force is held over the control period like the measured
force, so a wall too stiff for a light reference model is unstable at 1 kHz: the wall
zone of joint i linearised, ``F_w = -J^{+T} e_i (k e_i^T J^+ x + c e_i^T J^+ dx)``, and
the reference's RK4 map ``s+ = Phi s + Gamma (F + F_w)`` give
``s+ = (Phi - Gamma K_w) s``, whose spectral radius (neutral modes aside) must stay below
1. :func:`wall_loop_radius` computes it at a pose, for each joint's wall alone and for
all at once; :func:`wall_for_arm` refuses a wall that fails at the start pose and names
the margin that passes. Near a stretched singularity ``J^+`` grows and so does the wall's
task-space stiffness: keep the reference off the stretch with a :class:`WorkspaceWall`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .controller import PlasticDeformationController
from .deformation import DeformationModel
from .exceptions import ParameterError
from .inverse import DampedInverse
from .joint_space import JointReference, JointReferenceMixin, JointSpacePlasticController
from .loop_stability import radius_of
from .robot_model import RobotModel
from .validation import as_finite_vector, as_positive_scalar, freeze_arrays

DEFAULT_MARGIN = float(np.radians(3.0))  # rad


class _Value:
    """A wall is a value, set once in ``__init__`` (its arrays read-only): the controller
    checks the wall it holds at reset, so an edit of it afterwards would run unchecked.
    For other settings build a new wall, and a new controller with it."""

    def __setattr__(self, name: str, value) -> None:
        if getattr(self, "_sealed", False):
            raise AttributeError(
                f"{type(self).__name__}.{name} is read-only: build a new "
                f"{type(self).__name__} (and a new controller with it, whose reset checks it)"
            )
        super().__setattr__(name, value)

    def __setstate__(self, state: dict) -> None:
        """Unpickled or deep-copied, arrays come back writable: read-only again."""
        vars(self).update(state)
        freeze_arrays(state)

    def _seal(self) -> None:
        freeze_arrays(vars(self))
        self._sealed = True


class ReferenceWall(_Value):
    """The virtual joint-space wall of the reference model.

    Args:
        lower, upper: Joint limits the reference must respect, rad (nv,); +-inf for none.
            The stretched singularity of an elbow is a lower limit of a few degrees on it.
        margin: Distance before a limit where the wall starts, rad (>= 0).
        stiffness: Wall stiffness k, N m/rad (> 0).
        damping: Wall damping c, N m s/rad (>= 0).

    A value: read-only once built (for other settings build a new wall and controller).
    """

    def __init__(self, lower, upper, margin=DEFAULT_MARGIN, stiffness=20.0, damping=0.2):
        self.lower = np.array(lower, dtype=float).reshape(-1)
        self.upper = np.array(upper, dtype=float).reshape(-1)
        if self.lower.shape != self.upper.shape or np.any(self.lower >= self.upper):
            raise ParameterError("lower", lower, f"must be below upper={upper} (same size)")
        self.margin = float(margin)
        if not (np.isfinite(self.margin) and self.margin >= 0.0):
            raise ParameterError("margin", margin, "must be finite and >= 0, rad")
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        self.damping = float(as_finite_vector("damping", [damping], 1)[0])
        if self.damping < 0.0:
            raise ParameterError("damping", damping, "must be >= 0, N m s/rad")
        self._seal()

    def torque(self, q_ref: np.ndarray, dq_ref: np.ndarray) -> np.ndarray:
        """Wall torque on the reference, N m (nv,)."""
        lo = self.lower + self.margin
        hi = self.upper - self.margin
        out = np.zeros_like(q_ref)
        below, above = q_ref < lo, q_ref > hi
        if below.any():
            t = self.stiffness * (lo[below] - q_ref[below]) - self.damping * dq_ref[below]
            out[below] = np.maximum(t, 0.0)
        if above.any():
            t = self.stiffness * (hi[above] - q_ref[above]) - self.damping * dq_ref[above]
            out[above] = np.minimum(t, 0.0)
        return out


class WorkspaceWall(_Value):
    """A task-space wall at the edge of the reachable workspace (full stretch).

    With ``R`` the reach (``L1 + L2`` for the finger) and ``p = r_0 + r_c - center``, the
    wall pushes the reference back inside once ``|p| > R - margin``:
    ``F_w = -max(0, k (|p| - R + margin) + c dp . u) u``, ``u = p / |p|``. It acts in the
    task space, so it stays well conditioned where a joint-space wall would need the
    near-singular ``J^{+T}``; ``margin`` of a few millimetres of reach keeps sigma_min(J)
    above the damping threshold.

    Args:
        center: Workspace centre (the first joint), m, world axes of the task's position rows.
        reach: R, m (> 0). margin: m (>= 0). stiffness: N/m (> 0). damping: N s/m (>= 0).

    A value: read-only once built, as :class:`ReferenceWall`.
    """

    def __init__(self, center, reach, margin=0.002, stiffness=2000.0, damping=40.0) -> None:
        self.center = as_finite_vector("center", center)
        self.reach = as_positive_scalar("reach", reach)
        self.margin = float(margin)
        if not (np.isfinite(self.margin) and 0.0 <= self.margin < self.reach):
            raise ParameterError("margin", margin, "must be finite, >= 0 and below reach, m")
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        self.damping = float(damping)
        if not (np.isfinite(self.damping) and self.damping >= 0.0):
            raise ParameterError("damping", damping, "must be finite and >= 0, N s/m")
        self._seal()

    def force(self, r_world: np.ndarray, dr_world: np.ndarray) -> np.ndarray:
        """Wall force on the reference, N (m,), at position r (m) and velocity dr (m/s)."""
        p = r_world - self.center
        dist = float(np.linalg.norm(p))
        over = dist - (self.reach - self.margin)
        if over <= 0.0:
            return np.zeros_like(p)
        u = p / dist
        return -max(self.stiffness * over + self.damping * float(dr_world @ u), 0.0) * u


class _WallMixin:
    _wall: ReferenceWall | None
    _workspace: WorkspaceWall | None
    joint_reference: JointReference
    wall_force_world: np.ndarray

    @property
    def wall(self) -> ReferenceWall | None:
        """The joint-space wall, read-only (as the controller's ``dt``): build a new
        controller for another. Its sampled stability is checked by :meth:`reset` at the
        reset pose, so a wall put in after the reset would run unchecked; and a setter
        that checked at once could not check it honestly either: the radius depends on
        the pose (through ``J^+``), and by then the reference has left the reset pose,
        perhaps into the new wall's zone (where the wall starts with a step force)."""
        return self._wall

    @property
    def workspace(self) -> WorkspaceWall | None:
        """The task-space wall, read-only (as :attr:`wall`): build a new controller for
        another."""
        return self._workspace

    def reset(self, q) -> None:
        """The controller's reset, then the joint wall's sampled stability at q
        (:func:`wall_loop_radius` with this controller's model, period and inverse).

        The walls are fixed at construction (:attr:`wall`), so the wall this checks is
        the one the controller runs. The radius depends on the deformation model too: a
        new ``deformation`` is checked against the wall at this pose when it is set.

        Raises:
            ParameterError: named ``wall``, when the reference cannot hold it at this
                period (the controller is then left not reset).
        """
        self._wall_pose = None
        super().reset(q)
        if self.wall is None:
            return
        rho = wall_loop_radius(self.robot, self.deformation, self.wall, q, self.dt, self.inverse)
        if not rho < 1.0:
            self.placement_0 = None  # not reset: step refuses to run until a reset passes
            raise ParameterError(
                "wall",
                f"k = {self.wall.stiffness:.4g} N m/rad, c = {self.wall.damping:.4g} N m s/rad",
                f"the wall is unstable with {self.deformation!r} at dt = {self.dt} s "
                f"(spectral radius {rho:.4g} at the reset pose); size it for this period: "
                f"wall_for_arm(robot, deformation, q0, dt={self.dt})",
            )
        self._wall_pose = as_finite_vector("q", q, self.robot.nq)

    @property
    def deformation(self) -> DeformationModel:
        """The target deformation model. A new one is checked as the controller checks it
        and, after a reset, against the joint wall at the reset pose (the wall's radius
        depends on the model, :func:`wall_loop_radius`): a ParameterError named
        ``deformation`` keeps the old model when the reference could not hold the wall
        with the new one."""
        return PlasticDeformationController.deformation.fget(self)

    @deformation.setter
    def deformation(self, model: DeformationModel) -> None:
        old = self.deformation
        PlasticDeformationController.deformation.fset(self, model)
        pose = getattr(self, "_wall_pose", None)
        if self.wall is None or pose is None:
            return
        rho = wall_loop_radius(self.robot, model, self.wall, pose, self.dt, self.inverse)
        if not rho < 1.0:
            PlasticDeformationController.deformation.fset(self, old)
            raise ParameterError(
                "deformation",
                model,
                f"the wall (k = {self.wall.stiffness:.4g} N m/rad, c = "
                f"{self.wall.damping:.4g} N m s/rad) is unstable with it at dt = {self.dt} s "
                f"(spectral radius {rho:.4g} at the reset pose); the old model is kept: "
                "build a new controller with a wall sized for this model "
                f"(wall_for_arm(robot, deformation, q0, dt={self.dt}))",
            )

    def _extra_reference_force(self, q, reference):
        F_w = np.zeros(self.robot.task_dim)
        if self.wall is not None:
            jr = self.joint_reference
            tau_w = self.wall.torque(jr.q_ref, jr.dq_ref)
            if tau_w.any():
                F_w = F_w + self.pseudo_inverse(jr.J_ref).T @ tau_w
        if self.workspace is not None:  # on the position rows of the task
            rows = self.robot.task_rows
            pos = np.flatnonzero(rows < 3)
            r = self.r_0_world[rows[pos]] + reference.x[pos]
            F_w[pos] += self.workspace.force(r, reference.dx[pos])
        self.wall_force_world = F_w
        return F_w if F_w.any() else None


def _check_walls(robot: RobotModel, wall, workspace) -> None:
    if wall is not None and (
        not isinstance(wall, ReferenceWall) or wall.lower.shape != (robot.nv,)
    ):
        raise ParameterError("wall", wall, f"must be a ReferenceWall of {robot.nv} joints or None")
    if workspace is not None and (
        not isinstance(workspace, WorkspaceWall)
        or workspace.center.shape != (len(robot.position_rows),)
    ):
        raise ParameterError(
            "workspace", workspace, "must be a WorkspaceWall of the task's position rows"
        )
    if wall is None and workspace is None:
        raise ParameterError("wall", wall, "give a ReferenceWall, a WorkspaceWall or both")


def wall_loop_radius(
    robot: RobotModel,
    deformation: DeformationModel,
    wall: ReferenceWall,
    q,
    dt: float = 1e-3,
    inverse: DampedInverse | None = None,
) -> float:
    """Spectral radius of the reference model with ``wall`` engaged, linearised at q (rad)
    over one period dt (s): the worst over each joint's wall alone and all of them at
    once, neutral modes (the Maxwell model's free drift, within 1e-5 of 1) aside. Below 1:
    stable (see the module). ``inverse``: the controller's damped inverse (the default
    :class:`DampedInverse`), which maps the wall torque to a task force.

    Raises:
        ParameterError: a wall or model that does not fit the robot, bad q or dt.
    """
    q = as_finite_vector("q", q, robot.nq)
    dt = as_positive_scalar("dt", dt)
    if not isinstance(wall, ReferenceWall) or wall.lower.shape != (robot.nv,):
        raise ParameterError("wall", wall, f"must be a ReferenceWall of {robot.nv} joints")
    if not isinstance(deformation, DeformationModel) or deformation.dim != robot.task_dim:
        raise ParameterError(
            "deformation", deformation, f"must have dimension {robot.task_dim} (the task's)"
        )
    inverse = DampedInverse() if inverse is None else inverse
    J6 = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    J_pinv = inverse.solve(J6[robot.task_rows]).J_pinv  # (nv, m): dq_ref = J^+ dr_c
    phi, gamma = deformation.transition(dt)
    m = robot.task_dim
    worst = 0.0
    for engaged in [[i] for i in range(robot.nv)] + [list(range(robot.nv))]:
        A = J_pinv[engaged]  # the engaged joints' rows of J^+
        K_w = np.zeros((m, 3 * m))
        K_w[:, :m] = wall.stiffness * A.T @ A
        K_w[:, m : 2 * m] = wall.damping * A.T @ A
        worst = max(worst, radius_of(phi - gamma @ K_w))
    return worst


def wall_for_arm(
    robot: RobotModel,
    deformation: DeformationModel,
    q,
    margin: float = DEFAULT_MARGIN,
    damping_ratio: float = 0.5,
    dt: float = 1e-3,
) -> ReferenceWall:
    """A :class:`ReferenceWall` at the robot's URDF joint limits sized for its motors.

    ``k = max_i tau_max,i / margin`` (N m/rad, ``tau_max`` the effort limits): the
    reference stays within the joint limit under any push whose joint torque the motors
    can hold. ``c = 2 damping_ratio sqrt(k / w)`` (N m s/rad) with
    ``w = max_i (J^+ M_d^-1 J^{+T})_ii`` at q (the reference model's largest
    joint-space mobility, 1/(kg m^2)). See the module for the reasoning.

    Args:
        robot: The robot (its limits and effort limits are used).
        deformation: The deformation model (its M_d, kg on position rows, kg m^2 on
            rotation rows).
        q: Pose at which the mobility is evaluated, rad (nq,): the start pose.
        margin: Distance before each limit where the wall starts, rad (> 0).
        damping_ratio: zeta (> 0).
        dt: Control period, s: the wall must be stable with the reference model at it
            (:func:`wall_loop_radius` below 1 at q).

    Raises:
        ParameterError: a bad argument, a model of another dimension, an effort limit
            that is not finite and positive, a continuous joint (no position limit), or
            a wall that the sampled reference cannot hold at q (named ``margin``, with
            the smallest margin, i.e. the stiffest wall, that is stable there).
    """
    model = robot.model
    unbounded = [n for j, n in zip(model.joints[1:], model.names[1:], strict=True) if j.nq != j.nv]
    if unbounded:
        raise ParameterError(
            "robot",
            robot.source,
            f"continuous joints {unbounded} have no position limits: a ReferenceWall needs "
            "one limit per joint (lock them, or keep the reference off them with a "
            "WorkspaceWall)",
        )
    q = as_finite_vector("q", q, robot.nq)
    margin = as_positive_scalar("margin", margin)
    zeta = as_positive_scalar("damping_ratio", damping_ratio)
    if deformation.dim != robot.task_dim:
        raise ParameterError(
            "deformation", deformation, f"must have dimension {robot.task_dim} (the task's)"
        )
    effort = robot.effort_limit
    if not np.all(np.isfinite(effort) & (effort > 0.0)):
        raise ParameterError("robot", effort.tolist(), "effort limits must be finite and > 0")
    dt = as_positive_scalar("dt", dt)
    J6 = pin.computeFrameJacobian(
        robot.model, robot.model.createData(), q, robot.frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    J_pinv = np.linalg.pinv(J6[robot.task_rows])
    mobility = float(np.max(np.diag(J_pinv @ deformation.M_d_inv @ J_pinv.T)))
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit

    def sized(margin_: float) -> ReferenceWall:
        k = float(effort.max()) / margin_
        c = 2.0 * zeta * float(np.sqrt(k / mobility))
        return ReferenceWall(lo, hi, margin_, stiffness=k, damping=c)

    wall = sized(margin)
    rho = wall_loop_radius(robot, deformation, wall, q, dt)
    if rho < 1.0:
        return wall
    stable = margin  # the smallest stable margin (stiffest wall), by doubling and bisection
    while stable < 1e3 and wall_loop_radius(robot, deformation, sized(stable), q, dt) >= 1.0:
        stable *= 2.0
    if wall_loop_radius(robot, deformation, sized(stable), q, dt) >= 1.0:
        raise ParameterError(
            "margin",
            margin,
            f"no joint wall is stable with {deformation!r} at dt = {dt} s (spectral radius "
            f"{rho:.4g} at q, still above 1 at a margin of {stable:.4g} rad): use a heavier "
            "M_d or a shorter dt",
        )
    lo_m = stable / 2.0
    for _ in range(30):
        mid = 0.5 * (lo_m + stable)
        if wall_loop_radius(robot, deformation, sized(mid), q, dt) < 1.0:
            stable = mid
        else:
            lo_m = mid
    raise ParameterError(
        "margin",
        margin,
        f"the wall sized for the motors (k = {wall.stiffness:.4g} N m/rad, c = "
        f"{wall.damping:.4g} N m s/rad) is unstable with {deformation!r} at dt = {dt} s "
        f"(spectral radius {rho:.4g} at q); margin >= {stable:.4g} rad (k <= "
        f"{effort.max() / stable:.4g} N m/rad) is stable there, or use a heavier M_d or "
        "a shorter dt",
    )


class LimitedPlasticController(_WallMixin, JointReferenceMixin, PlasticDeformationController):
    """Task-space IPL (eq. 12) with the reference kept inside the joint limits.

    Args: as :class:`PlasticDeformationController` (every one of its arguments, including
    the null-space posture's ``nullspace_frequency``, rad/s, and ``nullspace_damping_ratio``
    of a redundant arm, and ``stability_margin``), plus ``wall`` (a ReferenceWall, or
    None) and ``workspace`` (a WorkspaceWall, or None); at least one of them.
    """

    def __init__(
        self,
        robot: RobotModel,
        deformation: DeformationModel,
        wall: ReferenceWall | None,
        dt: float = 1e-3,
        ipl: bool = True,
        G_p=10000.0,
        G_v=1000.0,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        workspace: WorkspaceWall | None = None,
        nullspace_frequency=10.0,
        nullspace_damping_ratio=1.0,
        stability_margin: float = 1e-6,
    ) -> None:
        super().__init__(
            robot,
            deformation,
            dt,
            ipl,
            G_p,
            G_v,
            singular_threshold,
            damping_max,
            nullspace_frequency=nullspace_frequency,
            nullspace_damping_ratio=nullspace_damping_ratio,
            stability_margin=stability_margin,
        )
        _check_walls(robot, wall, workspace)
        self._wall = wall
        self._workspace = workspace
        self.joint_reference = JointReference(self)
        self.wall_force_world = np.zeros(robot.task_dim)


class LimitedJointSpaceController(_WallMixin, JointSpacePlasticController):
    """Joint-space IPL with the reference kept inside the joint limits.

    Args: as :class:`~maxwell_control.joint_space.JointSpacePlasticController` (including
    ``ik_iterations`` and the null-space and stability arguments), plus ``wall`` and
    ``workspace`` as :class:`LimitedPlasticController`.
    """

    def __init__(
        self,
        robot: RobotModel,
        deformation: DeformationModel,
        wall: ReferenceWall | None,
        dt: float = 1e-3,
        G_p_joint=4000.0,
        G_v_joint=520.0,
        singular_threshold: float = 0.01,
        damping_max: float = 0.005,
        workspace: WorkspaceWall | None = None,
        ik_iterations: int = 2,
        nullspace_frequency=10.0,
        nullspace_damping_ratio=1.0,
        stability_margin: float = 1e-6,
    ) -> None:
        super().__init__(
            robot,
            deformation,
            dt,
            G_p_joint,
            G_v_joint,
            singular_threshold,
            damping_max,
            ik_iterations=ik_iterations,
            nullspace_frequency=nullspace_frequency,
            nullspace_damping_ratio=nullspace_damping_ratio,
            stability_margin=stability_margin,
        )
        _check_walls(robot, wall, workspace)
        self._wall = wall
        self._workspace = workspace
        self.wall_force_world = np.zeros(robot.task_dim)
