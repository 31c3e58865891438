"""A stiff one-sided wall for the finger: the plant with a penalty contact.

The wall is the half-space behind a plane through ``position_world`` with unit normal
``normal_world`` (pointing out of the wall, into free space). With the penetration
``delta = -n . (p - c)`` of the tip p and its normal speed ``v_n = n . v``, the wall pushes
the tip with

    F_wall = n max(0, k delta - b v_n)      (delta > 0; zero outside: it never pulls),

evaluated at every plant sub-step (not held over the control period), added to the
external force in ``J^T F``. ``contact_force_world`` is the wall force at the end of the
last step, which the force sensor measures at the next control step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError, RobotModel
from maxwell_control.validation import as_finite_vector, as_positive_scalar
from sim.physics.plant import Plant


class WallPlant(Plant):
    """:class:`sim.physics.plant.Plant` with a one-sided penalty wall at the tip.

    Args:
        robot: The true robot. dt_sub: sub-step, s. saturate: clip at the effort limits.
        position_world: A point of the wall's surface, m (3,).
        normal_world: Outward normal (into free space), (3,), normalised here.
        stiffness: k, N/m (> 0). damping: b, N s/m (>= 0).
    """

    def __init__(
        self,
        robot: RobotModel,
        position_world,
        normal_world,
        stiffness: float = 1e4,
        damping: float = 0.0,
        dt_sub: float = 5e-4,
        saturate: bool = True,
    ) -> None:
        super().__init__(robot, dt_sub=dt_sub, saturate=saturate)
        self.position_world = as_finite_vector("position_world", position_world, 3)
        n = as_finite_vector("normal_world", normal_world, 3)
        if not np.linalg.norm(n) > 0.0:
            raise ParameterError("normal_world", normal_world, "must not be zero")
        self.normal_world = n / np.linalg.norm(n)
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        if not np.isfinite(damping) or damping < 0.0:
            raise ParameterError("damping", damping, "must be finite and >= 0")
        self.damping_wall = float(damping)
        self.contact_force_world = np.zeros(3)
        self.max_penetration = 0.0

    def wall_force(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """F_wall (N, world) at the state (q, dq); also returns nothing else."""
        model, data, fid = self.model, self.data, self.robot.frame_id
        pin.forwardKinematics(model, data, q, dq)
        pin.updateFramePlacement(model, data, fid)
        p = data.oMf[fid].translation
        delta = -float(self.normal_world @ (p - self.position_world))
        if delta <= 0.0:
            return np.zeros(3)
        self.max_penetration = max(self.max_penetration, delta)
        v = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        mag = self.stiffness * delta - self.damping_wall * float(self.normal_world @ v)
        return self.normal_world * max(0.0, mag)

    def step(self, tau_cmd: np.ndarray, force_world: np.ndarray, dt: float) -> bool:
        """As :meth:`Plant.step`, with the wall force added at every sub-step."""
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
        F_ext = np.asarray(force_world, dtype=float)
        q, dq = self.q, self.dq
        for _ in range(n):
            F = F_ext + self.wall_force(q, dq)
            total = tau - self.damping * dq
            if np.any(F != 0.0):
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                total = total + J[:3].T @ F
            ddq = pin.aba(model, data, q, dq, total)
            dq = dq + h * ddq
            q = pin.integrate(model, q, h * dq)
        self.q, self.dq = q, dq
        self.contact_force_world = self.wall_force(q, dq)
        self.t += dt
        return saturated
