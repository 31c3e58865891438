"""The true robot: Pinocchio forward dynamics (ABA) with friction and torque limits.

Per sub-step of ``dt_sub`` seconds, with the command torque held over the control period
(zero-order hold, as a motor driver holds it):

    tau = sat(tau_cmd) - B dq + J_tip^T F      (B: the true robot's viscous friction;
                                                J_tip: rows x, y, z of the true fingertip
                                                Jacobian, world axes; F: world force, N;
                                                a 6-D F is the wrench [force N; torque
                                                N m] and J_tip the full 6-row Jacobian)
    ddq = ABA(q, dq, tau)                      (Pinocchio 4's ABA ignores model.damping,
                                                so friction is added here)
    dq <- dq + dt_sub ddq;  q <- integrate(q, dt_sub dq)   (semi-implicit Euler)

``sat`` clips each joint to the URDF's effort limit. The reflected rotor inertia
(armature) is part of the model, so ABA includes it. The default sub-step, 0.5 ms, is
justified by ``tests/test_plant.py``: halving it moves the Fig. 5 endpoint path by less
than 0.05 mm.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError, RobotModel
from maxwell_control._validation import as_finite_vector, as_positive_scalar


class Plant:
    """Forward-dynamics simulation of the true robot.

    Args:
        robot: The true robot (a :class:`RobotModel`; its frame is where forces act).
        dt_sub: Integration sub-step, s; the control period must be a whole multiple.
        saturate: Clip commands at the model's effort limits (N m).
    """

    def __init__(self, robot: RobotModel, dt_sub: float = 5e-4, saturate: bool = True) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", robot, "must be a RobotModel")
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.dt_sub = as_positive_scalar("dt_sub", dt_sub)
        self.saturate = bool(saturate)
        self.effort_limit = self.model.effortLimit.copy()
        self.damping = self.model.damping.copy()
        self.q = pin.neutral(self.model)
        self.dq = np.zeros(self.model.nv)
        self.tau_applied = np.zeros(self.model.nv)
        self.t = 0.0

    def reset(self, q, dq=None) -> None:
        """Set the state: q (rad, (nq,)), dq (rad/s, (nv,), zero by default)."""
        self.q = as_finite_vector("q", q, self.model.nq).copy()
        self.dq = (
            np.zeros(self.model.nv) if dq is None else as_finite_vector("dq", dq, self.model.nv)
        ).copy()
        self.t = 0.0

    def tip_position_world(self) -> np.ndarray:
        """The true fingertip position, m, world frame."""
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return self.data.oMf[self.robot.frame_id].translation.copy()

    def step(self, tau_cmd: np.ndarray, force_world: np.ndarray, dt: float) -> bool:
        """Advance by one control period dt (s) under a held command and force.

        Args:
            tau_cmd: Commanded joint torque, N m (nv,).
            force_world: External force on the tip frame, N, world axes (3,), or the
                wrench [force, N; torque, N m] at the frame origin, world axes (6,).
            dt: Control period, s (a whole multiple of dt_sub).

        Returns:
            True when any joint's command was clipped at its effort limit.
        """
        n = int(round(dt / self.dt_sub))
        if n < 1 or abs(n * self.dt_sub - dt) > 1e-9 * dt:
            raise ParameterError("dt", dt, f"must be a whole multiple of dt_sub={self.dt_sub}")
        tau = np.asarray(tau_cmd, dtype=float)
        if not np.all(np.isfinite(tau)):
            raise ParameterError("tau_cmd", tau_cmd, "must be finite")
        saturated = False
        if self.saturate:
            clipped = np.clip(tau, -self.effort_limit, self.effort_limit)
            saturated = bool(np.any(clipped != tau))
            tau = clipped
        self.tau_applied[:] = tau
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        F = np.asarray(force_world, dtype=float)
        rows = slice(0, 6) if F.shape == (6,) else slice(0, 3)
        apply_force = bool(np.any(F != 0.0))
        q, dq = self.q, self.dq
        for _ in range(n):
            total = tau - self.damping * dq
            if apply_force:
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                total = total + J[rows].T @ F
            ddq = pin.aba(model, data, q, dq, total)
            dq = dq + h * ddq
            q = pin.integrate(model, q, h * dq)
        self.q, self.dq = q, dq
        self.t += dt
        return saturated
