"""The true robot: Pinocchio forward dynamics (ABA) with friction, stops and torque limits.

Per sub-step of ``dt_sub`` seconds, with the command torque held over the control period
(zero-order hold, as a motor driver holds it):

    tau = sat(tau_cmd) - B dq + J_tip^T F + tau_lim(q, dq)
                                               (B: the true robot's viscous friction;
                                                J_tip: rows x, y, z of the true fingertip
                                                Jacobian, world axes; F: world force, N;
                                                a 6-D F is the wrench [force N; torque
                                                N m] and J_tip the full 6-row Jacobian;
                                                tau_lim: optional stiff joint stops)
    ddq = ABA(q, dq, tau)                      (Pinocchio 4's ABA ignores model.damping,
                                                so friction is added here)
    dq <- dq + dt_sub ddq + dt_sub M^-1 f_dry  (f_dry: optional Coulomb/static friction,
                                                solved as an impulse, see sim.physics.friction)
    q <- integrate(q, dt_sub dq)               (semi-implicit Euler)

``sat`` clips each joint to the URDF's effort limit. The reflected rotor inertia
(armature) is part of the model, so ABA includes it. The default sub-step, 0.5 ms, is
justified by ``tests/test_plant.py``: halving it moves the Fig. 5 endpoint path by less
than 0.05 mm.

``integrator="trapezoidal"`` (viscous friction and a held force only; what Section 4's
scenarios use, one 1 ms sub-step per control period) treats the viscous friction with
the trapezoidal rule (Crank-Nicolson) and integrates the position with the mean velocity:

    M (dq+ - dq) / h = tau - h(q, dq) + J^T F - B (dq + dq+) / 2
      <=>  dq+ = dq + h (M + h B / 2)^-1 (tau - B dq + J^T F - h(q, dq))
    q+ = integrate(q, h (dq + dq+) / 2)

``(M + h B / 2)^-1 (...)`` is Pinocchio's ABA on a copy of the true model whose
armature is raised by ``h B / 2`` (B is diagonal, and the armature enters M's diagonal
only, not the nonlinear terms h(q, dq); a test checks this against CRBA). The sub-step
time constant of the friction, ``M / B``, is about 1.5 ms for joint 2 of the finger, so
explicit friction at 1 ms is poor (a velocity decay of 1 - h B / M = 0.34 per step
against the exact exp(-h B / M) = 0.52); the trapezoidal rule gives 0.50 and is
A-stable. ``tests/test_plant.py`` checks that its 1 ms path stays within 0.05 mm of an
explicit 1/16 ms reference for every Section 4 case, nominal and IPL, where the explicit
scheme at 1 ms does not.

The force F is either held over the control period (a force profile, ``force_world``) or,
with an ``environment`` (:mod:`sim.world.contact`), computed at every sub-step from the plant
state: ``F = environment.force_world(t, r_tip, dr_tip)``, after which the environment
advances its own state (a moving finger, a free body) by the sub-step under ``F``.
Without dry friction, stops or environment the sub-step is the viscous-only one of
Section 4, unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError, RobotModel
from maxwell_control.validation import as_finite_vector, as_positive_scalar
from sim.physics.friction import JointFriction, JointLimit

_F64 = np.dtype(float)
_LWA = pin.LOCAL_WORLD_ALIGNED
_WORLD = pin.Convention.WORLD
#: time-stepping schemes of :class:`Plant` (see the module docstring)
INTEGRATORS = ("euler", "trapezoidal")


class Plant:
    """Forward-dynamics simulation of the true robot.

    Args:
        robot: The true robot (a :class:`RobotModel`; its frame is where forces act).
        dt_sub: Integration sub-step, s; the control period must be a whole multiple.
        saturate: Clip commands at the model's effort limits (N m).
        friction: Joint friction; None = the model's viscous friction (``damping``) only.
        limits: Stiff one-sided joint stops; None = none.
        integrator: ``"euler"`` (semi-implicit Euler, friction explicit; any plant) or
            ``"trapezoidal"`` (trapezoidal viscous friction and mean-velocity position
            update; viscous friction and a held force only: no dry friction, stops or
            environment).
    """

    def __init__(
        self,
        robot: RobotModel,
        dt_sub: float = 5e-4,
        saturate: bool = True,
        friction: JointFriction | None = None,
        limits: JointLimit | None = None,
        integrator: str = "euler",
    ) -> None:
        if not isinstance(robot, RobotModel):
            raise ParameterError("robot", robot, "must be a RobotModel")
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.dt_sub = as_positive_scalar("dt_sub", dt_sub)
        self.saturate = bool(saturate)
        self.effort_limit = self.model.effortLimit.copy()
        nv = self.model.nv
        if friction is not None:
            if not isinstance(friction, JointFriction) or friction.nv != nv:
                raise ParameterError(
                    "friction", friction, f"must be a JointFriction of {nv} joints"
                )
            self.damping = friction.viscous.copy()
        else:
            self.damping = self.model.damping.copy()
        if limits is not None and (not isinstance(limits, JointLimit) or limits.nv != nv):
            raise ParameterError("limits", limits, f"must be a JointLimit of {nv} joints")
        self.friction = friction if friction is not None and friction.has_dry else None
        self.limits = limits
        if integrator not in INTEGRATORS:
            raise ParameterError("integrator", integrator, f"must be one of {INTEGRATORS}")
        self.integrator = integrator
        self._trapezoidal = integrator == "trapezoidal"
        if self._trapezoidal:
            if self.friction is not None or limits is not None:
                raise ParameterError(
                    "integrator",
                    integrator,
                    "'trapezoidal' covers viscous friction and a held force only; "
                    "use 'euler' with dry friction or joint stops",
                )
            # ABA on this copy gives (M + h B / 2)^-1 (tau' - h(q, dq)): see the docstring
            self._aba_model = pin.Model(self.model)
            self._aba_model.armature = self.model.armature + 0.5 * self.dt_sub * self.damping
            self._aba_data = self._aba_model.createData()
        self._oMf = self.data.oMf  # a view of data's placements (one attribute look-up saved)
        self._dt_checked = -1.0  # the last control period checked, s, and its sub-steps
        self._n_checked = 0
        self.q = pin.neutral(self.model)
        self.dq = np.zeros(nv)
        self.tau_applied = np.zeros(nv)
        #: Largest |stop torque| per joint over the last control period, N m.
        self.tau_limit_peak = np.zeros(nv)
        #: Dry-friction torque of the last sub-step, N m.
        self.tau_dry = np.zeros(nv)
        #: True fingertip position at the start of the last :meth:`step`, m, world frame.
        self.tip_start_world = np.zeros(3)
        self._lim = self.effort_limit.tolist()
        self._nv = nv
        self._total = np.zeros(nv)  # per sub-step torque buffer, N m
        self.t = 0.0

    def reset(self, q, dq=None) -> None:
        """Set the state: q (rad, (nq,)), dq (rad/s, (nv,), zero by default)."""
        self.q = as_finite_vector("q", q, self.model.nq).copy()
        self.dq = (
            np.zeros(self.model.nv) if dq is None else as_finite_vector("dq", dq, self.model.nv)
        ).copy()
        self.tau_dry[:] = 0.0
        self.tau_limit_peak[:] = 0.0
        self.t = 0.0
        if self.friction is not None:
            self.friction.unconverged_solves = 0

    def tip_position_world(self) -> np.ndarray:
        """The true fingertip position, m, world frame."""
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return self.data.oMf[self.robot.frame_id].translation.copy()

    def tip_state_world(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """True fingertip (position m, linear velocity m/s, rotation world<-tip) now."""
        J = pin.computeFrameJacobian(
            self.model, self.data, self.q, self.robot.frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        oMf = self.data.oMf[self.robot.frame_id]
        return oMf.translation.copy(), J[:3] @ self.dq, oMf.rotation.copy()

    def step(self, tau_cmd: np.ndarray, force_world, dt: float, environment=None) -> bool:
        """Advance by one control period dt (s) under a held command.

        Args:
            tau_cmd: Commanded joint torque, N m (nv,).
            force_world: External force on the tip frame, N, world axes (3,), or the
                wrench [force, N; torque, N m] at the frame origin, world axes (6,),
                held over the period; ignored (may be None) when ``environment`` is given.
            dt: Control period, s (a whole multiple of dt_sub).
            environment: A contact model (:class:`sim.world.contact.Environment`) whose force is
                computed from the plant state at every sub-step.

        Returns:
            True when any joint's command was clipped at its effort limit.
        """
        if dt == self._dt_checked:
            n = self._n_checked
        else:
            n = int(round(dt / self.dt_sub))
            if n < 1 or abs(n * self.dt_sub - dt) > 1e-9 * dt:
                raise ParameterError("dt", dt, f"must be a whole multiple of dt_sub={self.dt_sub}")
            self._dt_checked, self._n_checked = dt, n
        tau = tau_cmd
        if not (type(tau) is np.ndarray and tau.dtype is _F64 and tau.shape == (self._nv,)):
            tau = np.asarray(tau_cmd, dtype=float)
        tl = tau.tolist()
        # a sum that is not finite: a NaN or Inf (or an overflow, then the exact check)
        if tau.ndim != 1 or (not math.isfinite(sum(tl)) and not np.isfinite(tau).all()):
            if not np.isfinite(tau).all():
                raise ParameterError("tau_cmd", tau_cmd, "must be finite")
            tl = None
        saturated = False
        if self.saturate:
            if tl is not None and len(tl) == self._nv:
                # sat(tau) = clip(tau, -limit, limit), joint by joint in scalars
                for i, lim in enumerate(self._lim):
                    x = tl[i]
                    if x > lim:
                        tl[i] = lim
                        saturated = True
                    elif x < -lim:
                        tl[i] = -lim
                        saturated = True
                self.tau_applied[:] = tl
            else:
                clipped = np.clip(tau, -self.effort_limit, self.effort_limit)
                saturated = bool(np.any(clipped != tau))
                self.tau_applied[:] = clipped
        else:
            self.tau_applied[:] = tau
        tau = self.tau_applied
        if self._trapezoidal and environment is None:
            self._step_trapezoidal(tau, force_world, n)
        elif environment is None and self.friction is None and self.limits is None:
            self._step_viscous(tau, force_world, n)
        elif self._trapezoidal:
            raise ParameterError(
                "environment", environment, "the 'trapezoidal' plant takes a held force only"
            )
        else:
            self.tip_start_world[:] = self.tip_position_world()
            self._step_general(tau, force_world, n, environment)
        self.t += dt
        return saturated

    def _step_viscous(self, tau: np.ndarray, force_world, n: int) -> None:
        """The Section 4 sub-step: viscous friction and a held force only (hot path).

        Three Pinocchio calls per sub-step at most (the frame Jacobian only under a
        non-zero force, ABA, integrate); the torque is formed in a preallocated buffer.
        The first sub-step also leaves the true tip position at the step's start in
        :attr:`tip_start_world` (placed by the Jacobian's forward kinematics; without a
        force, ABA places no frame, so by one forward kinematics).
        """
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        F = force_world
        if not (type(F) is np.ndarray and F.dtype is _F64):
            F = np.asarray(force_world, dtype=float)
        six = F.shape == (6,)
        apply_force = any(F.tolist()) if F.ndim == 1 else bool(np.any(F != 0.0))
        q, dq, damping = self.q, self.dq, self.damping
        if not apply_force:  # ABA (local convention) places no frame: forward kinematics
            self.tip_start_world[:] = self.tip_position_world()
        total = self._total
        multiply, subtract = np.multiply, np.subtract
        aba, integrate = pin.aba, pin.integrate
        for i in range(n):
            multiply(damping, dq, out=total)
            subtract(tau, total, out=total)  # tau - B dq
            if apply_force:
                J = pin.computeFrameJacobian(model, data, q, fid, _LWA)
                total += (J if six else J[:3]).T @ F
                if i == 0:  # the Jacobian's forward kinematics placed the frame at q
                    self.tip_start_world[:] = data.oMf[fid].translation
            ddq = aba(model, data, q, dq, total)
            dq = dq + h * ddq
            q = integrate(model, q, h * dq)
        self.q, self.dq = q, dq

    def _step_trapezoidal(self, tau: np.ndarray, force_world, n: int) -> None:
        """Section 4's sub-step, trapezoidal (see the module docstring; hot path).

        Per sub-step: the frame Jacobian (only under a non-zero force), ABA on the
        raised-armature copy, integrate; the torque in a preallocated buffer. The first
        sub-step leaves the true tip position at the step's start in
        :attr:`tip_start_world`, as :meth:`_step_viscous` does; without a force, from ABA
        in Pinocchio's world convention (it places the joints: no separate forward
        kinematics; the accelerations agree with the local convention to 1e-15).
        """
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        F = force_world
        if not (type(F) is np.ndarray and F.dtype is _F64):
            F = np.asarray(force_world, dtype=float)
        six = F.shape == (6,)
        apply_force = any(F.tolist()) if F.ndim == 1 else bool(np.any(F != 0.0))
        q, dq, damping = self.q, self.dq, self.damping
        total = self._total
        multiply, subtract, dot = np.multiply, np.subtract, np.dot
        m2, d2, hh = self._aba_model, self._aba_data, 0.5 * h
        aba, integrate = pin.aba, pin.integrate
        for i in range(n):
            multiply(damping, dq, out=total)
            subtract(tau, total, out=total)  # tau - B dq
            if apply_force:
                J = pin.computeFrameJacobian(model, data, q, fid, _LWA)
                total += dot(F, J if six else J[:3])  # J^T F
                if i == 0:  # the Jacobian's forward kinematics placed the frame at q
                    self.tip_start_world[:] = self._oMf[fid].translation
                acc = aba(m2, d2, q, dq, total)  # (M + h B / 2)^-1 (total - h(q, dq))
            else:
                # the world convention also places the joints at q (same accelerations)
                acc = aba(m2, d2, q, dq, total, _WORLD)
                if i == 0:
                    self.tip_start_world[:] = pin.updateFramePlacement(m2, d2, fid).translation
            v = dq + h * acc
            q = integrate(model, q, hh * (dq + v))
            dq = v
        self.q, self.dq = q, dq

    def _step_general(self, tau: np.ndarray, force_world, n: int, environment) -> None:
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        friction, limits = self.friction, self.limits
        if environment is None:
            F_held = np.asarray(force_world, dtype=float)
            apply_force = bool(np.any(F_held != 0.0))
            held_rows = slice(0, 6) if F_held.shape == (6,) else slice(0, 3)  # wrench or force
        q, dq, damping = self.q, self.dq, self.damping
        self.tau_limit_peak[:] = 0.0
        t = self.t
        for _ in range(n):
            total = tau - damping * dq
            if environment is not None:
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                F = environment.force_world(t, data.oMf[fid].translation, J @ dq)
                total = total + J.T @ F
            elif apply_force:
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                total = total + J[held_rows].T @ F_held
            if limits is not None and limits.engaged(q):
                tl = limits.torque(q, dq)
                total = total + tl
                np.maximum(self.tau_limit_peak, np.abs(tl), out=self.tau_limit_peak)
            ddq = pin.aba(model, data, q, dq, total)
            v = dq + h * ddq
            if friction is not None:
                W = h * pin.computeMinverse(model, data, q)
                f = friction.solve_impulse(v, W, friction.dry_level(np.abs(dq)))
                v = v + W @ f
                self.tau_dry[:] = f
            dq = v
            q = pin.integrate(model, q, h * dq)
            if environment is not None:
                environment.advance(t, h, F)
            t += h
        self.q, self.dq = q, dq
