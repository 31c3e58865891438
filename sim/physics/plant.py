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

``integrator="rk4"`` (the arms' plant: viscous friction, joint stops and a held force or
wrench) integrates the whole state ``(q, dq)`` by the classical fourth-order Runge-Kutta
method on ``ddq = ABA(q, dq, tau - B dq + J^T F + tau_lim)``, every stage at its own
``(q, dq)`` (positions by ``pin.integrate``, so continuous joints work), the command held.
RK4 is stable for a friction decay rate ``lambda = lambda_max(M^-1 B)`` up to 2.78 / h;
the plant measures lambda at :meth:`reset` (generalised eigenvalues of (B, M_q(q0))) and,
where ``h lambda > RK4_STIFF_LIMIT`` (0.5: a margin of 5 for M_q shrinking over the run),
switches to the *stiff* scheme: semi-implicit Euler with the friction implicit (backward
Euler, L-stable at any B/M: decay 1 / (1 + h lambda) per step)

    (M + h B) (dq+ - dq) / h = tau - B dq + J^T F + tau_lim - h(q, dq)
    q+ = integrate(q, h dq+)

where ``(M + h B)^-1 (...)`` is ABA on a copy of the model with the armature raised by
``h B`` (as the trapezoidal scheme does with h B / 2). The stiff scheme is first order;
:attr:`Plant.scheme` says which one runs. The joint stops of
:meth:`sim.physics.friction.JointLimit.from_model` are tuned to each joint's inertia
(100 rad/s) and so are never stiff; they enter every stage explicitly.

Every scheme checks the state after each control period: a non-finite position or
velocity, or a speed above :data:`DIVERGED_SPEED`, raises
:class:`~maxwell_control.SimulationDivergedError` naming the time and the joint.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError, RobotModel, SimulationDivergedError
from maxwell_control.validation import as_finite_vector, as_positive_scalar
from sim.physics.friction import JointFriction, JointLimit

_F64 = np.dtype(float)
_LWA = pin.LOCAL_WORLD_ALIGNED
_WORLD = pin.Convention.WORLD
#: time-stepping schemes of :class:`Plant` (see the module docstring)
INTEGRATORS = ("euler", "trapezoidal", "rk4")
#: h lambda_max(M^-1 B) above which the "rk4" plant uses its stiff (implicit) scheme.
RK4_STIFF_LIMIT = 0.5
#: h lambda from which the explicit friction of the 'euler' scheme grows: its velocity
#: decays by 1 - h lambda per sub-step
EULER_FRICTION_LIMIT = 2.0
#: A joint speed above this (rad/s or m/s) means the simulation diverged.
DIVERGED_SPEED = 1e6


def _external_force(force_world) -> tuple[np.ndarray, bool, bool]:
    """(the force as a float array, whether it is a 6-D wrench, whether it is non-zero)."""
    F = force_world
    if not (type(F) is np.ndarray and F.dtype is _F64):
        F = np.asarray(force_world, dtype=float)
    apply_force = any(F.tolist()) if F.ndim == 1 else bool(np.any(F != 0.0))
    return F, F.shape == (6,), apply_force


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
            raise ParameterError("robot", type(robot).__name__, "must be a RobotModel")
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
        self._rk4 = integrator == "rk4"
        self._rk4_weights = self.dt_sub / 6.0 * np.array([1.0, 2.0, 2.0, 1.0])
        self._rk4_v = np.zeros((4, nv))
        self._rk4_a = np.zeros((4, nv))
        if self._rk4 and self.friction is not None:
            raise ParameterError(
                "integrator", integrator, "'rk4' covers viscous friction and stops; dry friction "
                "needs 'euler'",
            )  # fmt: skip
        #: The scheme that runs: "euler", "trapezoidal", "rk4" or "rk4-stiff" (see reset).
        self.scheme = integrator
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

    def __getstate__(self) -> dict:
        """Pickling leaves out the Pinocchio workspaces (``pin.Data``: an unpickled one of
        Pinocchio 4.1 lacks its Cholesky structure and crashes the process); unpickling
        makes them anew from the model."""
        state = {**self.__dict__, "data": None, "_oMf": None}
        if "_aba_data" in state:
            state["_aba_data"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.data = self.model.createData()
        self._oMf = self.data.oMf
        if "_aba_data" in state:
            self._aba_data = self._aba_model.createData()

    def reset(self, q, dq=None) -> None:
        """Set the state: q (rad, (nq,)), dq (rad/s, (nv,), zero by default).

        Raises:
            ParameterError: named ``integrator``, when the 'euler' scheme's explicit
                viscous friction is unstable at q: ``dt_sub lambda >= 2`` with ``lambda =
                lambda_max(M_q(q)^-1 B)`` (a robot file with friction and no armature);
                the message gives the largest stable dt_sub and names the 'rk4' plant.
        """
        self.q = as_finite_vector("q", q, self.model.nq).copy()
        self.dq = (
            np.zeros(self.model.nv) if dq is None else as_finite_vector("dq", dq, self.model.nv)
        ).copy()
        self.tau_dry[:] = 0.0
        self.tau_limit_peak[:] = 0.0
        self.t = 0.0
        if self.friction is not None:
            self.friction.unconverged_solves = 0
        if self.integrator == "euler":
            rate = friction_rate(self.model, self.q, self.damping)
            if self.dt_sub * rate >= EULER_FRICTION_LIMIT:
                raise ParameterError(
                    "integrator",
                    self.integrator,
                    f"explicit viscous friction at dt_sub = {self.dt_sub} s is unstable for "
                    f"this robot at q: dt_sub lambda = {self.dt_sub * rate:.3g} >= "
                    f"{EULER_FRICTION_LIMIT:g} (lambda = lambda_max(M_q^-1 B) = {rate:.4g} "
                    "1/s: friction without armature); use integrator='rk4' (implicit "
                    f"friction where stiff) or dt_sub < {1.0 / rate:.3g} s (dt_sub lambda < 1: "
                    "a margin of 2 for M_q changing over the run)",
                )
        if self._rk4:
            self._has_damping = bool(np.any(self.damping))
            self.friction_rate = friction_rate(self.model, self.q, self.damping)
            stiff = self.dt_sub * self.friction_rate > RK4_STIFF_LIMIT
            self.scheme = "rk4-stiff" if stiff else "rk4"
            if stiff:
                self._aba_model = pin.Model(self.model)
                self._aba_model.armature = self.model.armature + self.dt_sub * self.damping
                self._aba_data = self._aba_model.createData()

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
        if environment is None and not (
            type(force_world) is np.ndarray and force_world.shape in ((3,), (6,))
        ):
            shape = np.shape(force_world) if force_world is not None else None
            if shape not in ((3,), (6,)):
                raise ParameterError(
                    "force_world",
                    force_world,
                    f"must be the force (3,), N, or the wrench (6,) [N; N m] on the tip frame "
                    f"in world axes, not shape {shape} (a task's rows are the controller's)",
                )
        if self._rk4:
            if environment is not None:
                raise ParameterError(
                    "environment", environment, "the 'rk4' plant takes a held force only"
                )
            self._step_rk4(tau, force_world, n)
            self.t += dt
            self._check_diverged()
            return saturated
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
        self._check_diverged()
        return saturated

    def _check_diverged(self) -> None:
        """Raise SimulationDivergedError when the state is non-finite or too fast."""
        limit = DIVERGED_SPEED
        if math.isfinite(sum(self.q.tolist())) and all(
            -limit <= v <= limit for v in self.dq.tolist()
        ):
            return  # (a NaN speed fails the comparison)
        bad_v = ~np.isfinite(self.dq) | (np.abs(self.dq) > DIVERGED_SPEED)
        idx = int(np.flatnonzero(bad_v)[0]) if bad_v.any() else 0
        value = float(self.dq[idx]) if bad_v.any() else float("nan")
        joint = joint_of_velocity(self.model, idx)
        raise SimulationDivergedError(
            self.t,
            joint,
            value,
            f"integrator {self.scheme!r}, dt_sub = {self.dt_sub} s; a smaller dt_sub, or the "
            "'rk4' plant (implicit friction where stiff), may hold",
        )

    def _step_rk4(self, tau: np.ndarray, force_world, n: int) -> None:
        """RK4, or the stiff implicit-friction scheme (see the module docstring; hot path).

        ABA runs in Pinocchio's world convention (the same accelerations as the local one
        to 1e-15, and faster; it also places the joints, so the start's tip position
        costs one frame update). The stops enter a sub-step's stages only when some
        joint is within ``2 h (max|dq| + h max|ddq_1|)`` of a stop at the sub-step's
        start (farther, no stage reaches one); their torque is zero inside the limits.
        """
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        F, six, apply_force = _external_force(force_world)
        rows = slice(0, 6) if six else slice(0, 3)
        limits, B = self.limits, self.damping
        has_b = self._has_damping
        aba, integrate, jac = pin.aba, pin.integrate, pin.computeFrameJacobian
        peak = self.tau_limit_peak
        peak[:] = 0.0
        stops = False
        world = _WORLD

        def torque(q, v):
            tot = tau - B * v if has_b else tau
            if apply_force:
                tot = tot + jac(model, data, q, fid, _LWA)[rows].T @ F
            if stops and limits.engaged(q):
                tl = limits.torque(q, v)
                tot = tot + tl
                np.maximum(peak, np.abs(tl), out=peak)
            return tot

        q, v = self.q, self.dq
        if self.scheme == "rk4-stiff":
            self.tip_start_world[:] = self.tip_position_world()
            m2, d2 = self._aba_model, self._aba_data
            stops = limits is not None
            for _ in range(n):
                v = v + h * aba(m2, d2, q, v, torque(q, v))
                q = integrate(model, q, h * v)
            self.q, self.dq = q, v
            return
        hh = 0.5 * h
        w = self._rk4_weights
        V, A = self._rk4_v, self._rk4_a
        simple = not apply_force and limits is None
        lo = hi = None
        if limits is not None:
            lo, hi = limits.lower, limits.upper
        for i in range(n):
            if lo is not None:
                gap = float(np.minimum(q - lo, hi - q).min())
                stops = gap <= 0.0  # past a stop already
            a1 = aba(model, data, q, v, torque(q, v), world)
            if i == 0:  # world-convention ABA (or the Jacobian) placed the joints at q
                self.tip_start_world[:] = pin.updateFramePlacement(model, data, fid).translation
            if lo is not None and not stops:
                reach = 2.0 * h * (float(np.abs(v).max()) + h * float(np.abs(a1).max()))
                if gap <= reach:
                    stops = True
                    a1 = aba(model, data, q, v, torque(q, v), world)
            V[0] = v
            A[0] = a1
            v2 = v + hh * a1
            q2 = integrate(model, q, hh * v)
            V[1] = v2
            if simple:
                A[1] = a2 = aba(model, data, q2, v2, tau - B * v2, world)
                v3 = v + hh * a2
                q3 = integrate(model, q, hh * v2)
                V[2] = v3
                A[2] = a3 = aba(model, data, q3, v3, tau - B * v3, world)
                v4 = v + h * a3
                q4 = integrate(model, q, h * v3)
                V[3] = v4
                A[3] = aba(model, data, q4, v4, tau - B * v4, world)
            else:
                A[1] = a2 = aba(model, data, q2, v2, torque(q2, v2), world)
                v3 = v + hh * a2
                q3 = integrate(model, q, hh * v2)
                V[2] = v3
                A[2] = a3 = aba(model, data, q3, v3, torque(q3, v3), world)
                v4 = v + h * a3
                q4 = integrate(model, q, h * v3)
                V[3] = v4
                A[3] = aba(model, data, q4, v4, torque(q4, v4), world)
            q = integrate(model, q, w @ V)
            v = v + w @ A
        self.q, self.dq = q, v

    def _step_viscous(self, tau: np.ndarray, force_world, n: int) -> None:
        """The Section 4 sub-step: viscous friction and a held force only (hot path).

        Three Pinocchio calls per sub-step at most (the frame Jacobian only under a
        non-zero force, ABA, integrate); the torque is formed in a preallocated buffer.
        The first sub-step also leaves the true tip position at the step's start in
        :attr:`tip_start_world` (placed by the Jacobian's forward kinematics; without a
        force, ABA places no frame, so by one forward kinematics).
        """
        model, data, fid, h = self.model, self.data, self.robot.frame_id, self.dt_sub
        F, six, apply_force = _external_force(force_world)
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
        F, six, apply_force = _external_force(force_world)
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


def friction_rate(model: pin.Model, q: np.ndarray, damping: np.ndarray) -> float:
    """lambda_max(M_q(q)^-1 B), 1/s: the fastest decay rate of the viscous friction B
    (N m s/rad, diagonal) on the joint-space inertia at q (rad)."""
    if not np.any(damping):
        return 0.0
    M = pin.crba(model, model.createData(), q)
    M = np.triu(M) + np.triu(M, 1).T
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    S = Li @ np.diag(damping) @ Li.T
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1])


def joint_of_velocity(model: pin.Model, idx: int) -> str:
    """The name of the joint whose velocities include index ``idx`` (of dq, (nv,))."""
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.idx_v <= idx < jm.idx_v + jm.nv:
            return model.names[j]
    return f"velocity {idx}"
