"""Joint friction of the true plant: viscous + Coulomb + static friction with a Stribeck curve.

Per joint i (SI units: N m, rad/s):

    slipping (dq_i != 0):  tau_f,i = -b_i dq_i - mu_i(|dq_i|) sign(dq_i)
    sticking (dq_i == 0):  |tau_f,i| <= F_s,i, whatever holds the joint at rest
    mu_i(v) = F_c,i + (F_s,i - F_c,i) exp(-(v / v_s,i)^2)          (Stribeck curve)

with b the viscous coefficient (N m s/rad), F_c the Coulomb level, F_s >= F_c the static
(breakaway) level and v_s the Stribeck velocity (rad/s).

Integration method (no regularisation, no chattering): the set-valued part is solved as
an impulse at every plant sub-step h, Moreau-Jean time-stepping. With the free velocity
``v* = dq + h M^-1 (tau - h_nle - b dq + tau_ext)`` and the Delassus matrix
``W = h M^-1``, the friction torque f solves the box-constrained complementarity problem

    v+ = v* + W f,    f_i = -mu_i sign(v+_i) if v+_i != 0,   |f_i| <= mu_i if v+_i == 0,

(maximal dissipation), with mu_i = mu_i(|dq_i|) from the start of the sub-step (F_s at
rest). Two closed-form candidates are tried first and kept when they satisfy these
conditions (every joint slips on in its direction; every joint sticks,
``f = -W^-1 v*`` within the bounds); otherwise (one joint sticks, one slips) it is
solved by projected Gauss-Seidel, ``f_i <- clip(f_i - v_i / W_ii, -mu_i, mu_i)``,
which converges because W is symmetric positive definite; iterations stop when
no |Delta f| exceeds ``1e-12 * max(mu)``. Error statement: in the stick phase the velocity is
exactly zero (to that tolerance; no creep from a smoothing velocity), so a joint held by
less than its static friction does not move at all; in the slip phase the friction
magnitude lags by one sub-step, a local error O(h^2) and a global error O(h), the same
order as the semi-implicit Euler step used for the rest of the dynamics. Coupled joints
(M not diagonal) are handled exactly by the complementarity problem; one joint may stick
while the other slips.

Viscous friction stays explicit (``- b dq`` in the torque), as in the viscous-only plant.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError
from maxwell_control.validation import as_finite_vector


def _nonneg(name: str, value, n: int | None) -> np.ndarray:
    v = as_finite_vector(name, value, n)
    if np.any(v < 0.0):
        raise ParameterError(name, value, "must be >= 0")
    return v


class JointFriction:
    """Per-joint viscous, Coulomb and static (Stribeck) friction.

    Args:
        viscous: b per joint, N m s/rad (nv,).
        coulomb: F_c per joint, N m (nv,), >= 0.
        static: F_s per joint, N m (nv,), >= coulomb.
        stribeck_velocity: v_s per joint, rad/s (nv,), > 0.

    Raises:
        ParameterError: sizes differ, a value is negative, F_s < F_c or v_s <= 0.
    """

    def __init__(
        self,
        viscous: Sequence[float],
        coulomb: Sequence[float],
        static: Sequence[float],
        stribeck_velocity: Sequence[float],
    ) -> None:
        self.viscous = _nonneg("viscous", viscous, None)
        n = self.viscous.shape[0]
        self.coulomb = _nonneg("coulomb", coulomb, n)
        self.static = _nonneg("static", static, n)
        self.stribeck_velocity = _nonneg("stribeck_velocity", stribeck_velocity, n)
        if np.any(self.static < self.coulomb):
            raise ParameterError("static", static, f"must be >= coulomb={self.coulomb.tolist()}")
        if np.any(self.stribeck_velocity <= 0.0):
            raise ParameterError("stribeck_velocity", stribeck_velocity, "must be > 0")
        self.nv = n
        self.has_dry = bool(np.any(self.static > 0.0))
        #: sub-steps whose stick/slip solve hit ``max_iter`` (reset with the plant)
        self.unconverged_solves = 0

    @classmethod
    def viscous_only(cls, viscous: Sequence[float]) -> JointFriction:
        """Viscous friction alone (the Section 4 plant)."""
        b = _nonneg("viscous", viscous, None)
        z = np.zeros_like(b)
        return cls(b, z, z, np.ones_like(b))

    def dry_level(self, dq: np.ndarray) -> np.ndarray:
        """mu(|dq|) = F_c + (F_s - F_c) exp(-(dq / v_s)^2), N m, per joint."""
        return self.coulomb + (self.static - self.coulomb) * np.exp(
            -((dq / self.stribeck_velocity) ** 2)
        )

    def steady_torque(self, dq: np.ndarray) -> np.ndarray:
        """Friction torque of a joint slipping at constant dq (rad/s), N m (the curve)."""
        dq = np.asarray(dq, dtype=float)
        return -self.viscous * dq - self.dry_level(np.abs(dq)) * np.sign(dq)

    def solve_impulse(
        self, v_free: np.ndarray, W: np.ndarray, mu: np.ndarray, max_iter: int = 100
    ) -> np.ndarray:
        """Dry-friction torque f (N m) of one sub-step: the box LCP above, by PGS.

        Args:
            v_free: Velocity after the sub-step without dry friction, rad/s (nv,).
            W: Delassus matrix h M^-1, rad/s per N m (nv, nv), SPD.
            mu: Friction bound per joint, N m (nv,).
        """
        n = v_free.shape[0]
        vf, m = v_free.tolist(), mu.tolist()
        Wl = W.tolist()
        dry = [x > 0.0 for x in m]
        # two closed-form candidates first (exact when they satisfy the conditions):
        # every dry joint slips on in its direction, or every dry joint sticks
        if all(vf[i] != 0.0 for i in range(n) if dry[i]):
            f = [-m[i] if vf[i] > 0.0 else (m[i] if vf[i] < 0.0 else 0.0) for i in range(n)]
            ok = True
            for i in range(n):
                if dry[i]:
                    vi = vf[i] + sum(Wl[i][k] * f[k] for k in range(n))
                    if (vi > 0.0) != (vf[i] > 0.0) or vi == 0.0:
                        ok = False
                        break
            if ok:
                return np.array(f)
        if all(dry):
            f = -np.linalg.solve(W, v_free)
            if (np.abs(f) <= mu).all():
                return f
        # mixed stick/slip: projected Gauss-Seidel
        f = [0.0] * n
        v = list(vf)
        tol = 1e-12 * max(max(m), 1e-300)
        for _ in range(max_iter):
            change = 0.0
            for i in range(n):
                if not dry[i]:
                    continue
                new = min(max(f[i] - v[i] / Wl[i][i], -m[i]), m[i])
                d = new - f[i]
                if d != 0.0:
                    for k in range(n):
                        v[k] += Wl[k][i] * d
                    f[i] = new
                    change = max(change, abs(d))
            if change <= tol:
                break
        else:
            self.unconverged_solves += 1  # counted, and reported in the run's meta
        return np.array(f)

    def __repr__(self) -> str:
        return (
            f"JointFriction(viscous={self.viscous.tolist()}, coulomb={self.coulomb.tolist()}, "
            f"static={self.static.tolist()}, stribeck_velocity={self.stribeck_velocity.tolist()})"
        )


#: Assumed friction of the paper's finger (see docs/section5.md for the reasons).
FINGER_STATIC = (0.090, 0.021)  # N m, 10% of the max torque (Table 2)
FINGER_COULOMB = (0.063, 0.0147)  # N m, 0.7 F_s
FINGER_STRIBECK = (0.05, 0.05)  # rad/s at the joint (2.5 rad/s at the motor, N = 50)
FINGER_VISCOUS = (0.05, 0.05)  # N m s/rad, the Section 4 true value


FINGER_MAX_TORQUE = (0.9, 0.21)  # N m, Table 2
FINGER_STATIC_FRACTION = 0.10  # F_s as a fraction of each joint's maximum torque


def finger_friction(static_fraction: float = FINGER_STATIC_FRACTION) -> JointFriction:
    """The assumed harmonic-drive friction of the two joints (Section 5 plant).

    Args:
        static_fraction: Static friction F_s as a fraction of each joint's maximum torque
            (Table 2: 0.9, 0.21 N m), dimensionless, in [0, 1). Coulomb friction is 0.7 F_s.
            The default 0.10 gives ``FINGER_STATIC``, ``FINGER_COULOMB``.
    """
    if not 0.0 <= float(static_fraction) < 1.0:
        raise ParameterError("static_fraction", static_fraction, "must be in [0, 1)")
    if static_fraction == FINGER_STATIC_FRACTION:
        return JointFriction(FINGER_VISCOUS, FINGER_COULOMB, FINGER_STATIC, FINGER_STRIBECK)
    f_s = static_fraction * np.array(FINGER_MAX_TORQUE)
    return JointFriction(FINGER_VISCOUS, 0.7 * f_s, f_s, FINGER_STRIBECK)


class JointLimit:
    """A stiff one-sided mechanical stop per joint: a spring-damper that only pushes.

    ``tau_lim,i = max(0, k_i (lower_i - q_i) - c_i dq_i)`` below ``lower_i`` and
    ``min(0, k_i (upper_i - q_i) - c_i dq_i)`` above ``upper_i``; zero in between.
    Use +-inf for a side without a stop.

    Args:
        lower, upper: Stop positions, rad (nv,).
        stiffness: k, N m/rad (nv,) or scalar.
        damping: c, N m s/rad (nv,) or scalar.
    """

    def __init__(self, lower, upper, stiffness=200.0, damping=0.08) -> None:
        lo = np.array(lower, dtype=float).reshape(-1)
        hi = np.array(upper, dtype=float).reshape(-1)
        if lo.shape != hi.shape or np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ParameterError("lower", (lower, upper), "lower and upper: same size, no NaN")
        if np.any(lo >= hi):
            raise ParameterError("lower", lower, f"must be below upper={hi.tolist()}")
        n = lo.shape[0]
        self.lower, self.upper = lo, hi
        self.stiffness = _nonneg("stiffness", np.broadcast_to(stiffness, (n,)), n)
        self.damping = _nonneg("damping", np.broadcast_to(damping, (n,)), n)
        self.nv = n

    @classmethod
    def from_model(
        cls, model, q, natural_frequency: float = 100.0, damping_ratio: float = 0.5
    ) -> JointLimit:
        """Stops at a Pinocchio model's (the URDF's) position limits, tuned per joint.

        Each stop is a spring-damper on the joint's own inertia I_i = M_q[i, i](q) (CRBA
        at the configuration q, rad): ``k_i = I_i w^2``, ``c_i = 2 zeta I_i w``, so every
        joint, heavy shoulder or light wrist, meets a stop with the same natural
        frequency w (rad/s) and damping ratio zeta, and the explicit sub-step stays
        stable (w dt_sub = 0.05 at 0.5 ms). Only for nq == nv (revolute and prismatic
        joints); a joint whose limits are not finite gets no stop. The defaults,
        100 rad/s and 0.5, are an *assumption*: a hard stop ten times faster than the
        slow pole (10 rad/s) of the arms' IPL loop s^2 + G_v s + G_p (G_p = 1e4 1/s^2,
        G_v = 1e3 1/s), damped so that it does not bounce.
        """
        if model.nq != model.nv:
            raise ParameterError("model", model.name, "joint stops need nq == nv")
        inertia = np.diag(pin.crba(model, model.createData(), np.asarray(q, dtype=float)))
        w, zeta = float(natural_frequency), float(damping_ratio)
        lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.inf)
        hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.inf)
        return cls(lo, hi, inertia * w * w, 2.0 * zeta * inertia * w)

    def engaged(self, q: np.ndarray) -> bool:
        """True when any joint is past its stop (the torque may be non-zero)."""
        return bool((q < self.lower).any() or (q > self.upper).any())

    def torque(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Stop torque, N m (nv,), at q (rad) and dq (rad/s)."""
        below = q < self.lower
        above = q > self.upper
        out = np.zeros(self.nv)
        if below.any():
            t = self.stiffness * (self.lower - q) - self.damping * dq
            out = np.where(below, np.maximum(t, 0.0), out)
        if above.any():
            t = self.stiffness * (self.upper - q) - self.damping * dq
            out = np.where(above, np.minimum(t, 0.0), out)
        return out
