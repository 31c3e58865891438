"""Environments: what touches the fingertip, with its force computed from the plant state.

An :class:`Environment` gives the force on the fingertip (N, world axes) from the time
and the true fingertip position (m) and velocity (m/s) at every plant sub-step, then
advances its own state by the sub-step under that force (Newton's third law: the
environment feels ``-F``). All contacts are one-sided (they push, never pull) and
frictionless (force along the contact normal only).

- :class:`ProfileEnvironment`: a force profile of time only (Section 4).
- :class:`HumanFinger`: a human fingertip, modelled as a flat pad whose surface moves
  along a normal ``n`` (+x for the paper's push) on a smooth (minimum-jerk) path: push
  ``travel`` metres, hold, withdraw. Pad force
  ``F = n max(0, k d + c dd)``, ``d = n . (s(t) - r_tip)`` the pad compression (only when
  d > 0), with stiffness k (N/m) and damping c (N s/m) of a finger pad.
- :class:`FreeBody`: a point mass moving freely (no gravity in the horizontal plane) that
  hits the fingertip through a one-sided spring-damper of a soft surface (catching).
"""

from __future__ import annotations

import numpy as np

from maxwell_control import ParameterError
from maxwell_control.validation import (
    as_finite_vector,
    as_nonnegative_scalar,
    as_positive_scalar,
)
from sim.world.forces import ForceProfile


class Environment:
    """Base class; see the module docstring."""

    end_time: float = 0.0
    state_names: tuple[str, ...] = ()

    def reset(self) -> None:
        """Back to the initial state."""

    def force_world(self, t: float, r_tip_world: np.ndarray, v_tip_world: np.ndarray):
        """Force on the fingertip, N (3,), world axes. Must not change the state."""
        raise NotImplementedError

    def advance(self, t: float, h: float, force_on_tip_world: np.ndarray) -> None:
        """Move the environment's own state from t to t + h (s) under ``-force``."""

    def state(self) -> np.ndarray:
        """The logged state (``state_names``)."""
        return np.zeros(0)


class ProfileEnvironment(Environment):
    """A force of time only (wraps a :class:`~sim.world.forces.ForceProfile`)."""

    def __init__(self, profile: ForceProfile) -> None:
        if not isinstance(profile, ForceProfile):
            raise ParameterError("profile", profile, "must be a ForceProfile")
        self.profile = profile
        self.end_time = profile.end_time

    def force_world(self, t, r_tip_world, v_tip_world):
        return self.profile(t)


def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """The minimum-jerk profile ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` on tau in [0, 1] and
    its derivatives: ``(s, ds/dtau, d2s/dtau2)`` (held at 0 before, at 1 after)."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (
        t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - tau) ** 2,
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
    )


class HumanFinger(Environment):
    """A human fingertip pushing along ``normal``: approach, push, hold, withdraw.

    The pad surface is the plane through ``s(t)`` with normal ``normal``;
    ``s(t) = surface_start + normal (travel m_1(t) - travel m_2(t))`` with two
    minimum-jerk moves m_1 (push, from ``t_start`` over ``t_push``) and m_2 (withdraw,
    after ``t_hold`` more seconds, over ``t_withdraw``). The peak surface speed is
    1.875 travel / t_push.

    Args:
        surface_start: Pad surface point at t = 0, m, world (2,) or (3,).
        normal: Push direction (unit after normalising), world (2,) or (3,).
        travel: Push distance of the pad surface, m (> 0).
        t_start, t_push, t_hold, t_withdraw: Timing, s (t_start >= 0, the others > 0).
        stiffness: Pad stiffness k, N/m (> 0). damping: Pad damping c, N s/m (>= 0).
    """

    state_names = ("surface_x", "surface_y", "surface_z")

    def __init__(
        self,
        surface_start,
        normal=(1.0, 0.0, 0.0),
        travel: float = 0.03,
        t_start: float = 0.1,
        t_push: float = 1.0,
        t_hold: float = 0.5,
        t_withdraw: float = 0.5,
        stiffness: float = 800.0,
        damping: float = 2.0,
    ) -> None:
        self.surface_start = as_vec3("surface_start", surface_start)
        self.normal = _unit3("normal", normal)
        self.travel = as_positive_scalar("travel", travel)
        self.t_start = as_nonnegative_scalar("t_start", t_start, "s")
        self.t_push = as_positive_scalar("t_push", t_push)
        self.t_hold = as_positive_scalar("t_hold", t_hold)
        self.t_withdraw = as_positive_scalar("t_withdraw", t_withdraw)
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        self.damping = as_nonnegative_scalar("damping", damping, "N s/m")
        self.t_release = self.t_start + self.t_push + self.t_hold
        self.end_time = self.t_release + self.t_withdraw
        self._t = 0.0

    def surface(self, t: float) -> tuple[np.ndarray, float]:
        """Pad surface point (m, world) and its speed along the normal (m/s) at t (s)."""
        m1, d1, _ = minimum_jerk((t - self.t_start) / self.t_push)
        m2, d2, _ = minimum_jerk((t - self.t_release) / self.t_withdraw)
        s = self.travel * (m1 - m2)
        v = self.travel * (d1 / self.t_push - d2 / self.t_withdraw)
        return self.surface_start + s * self.normal, v

    def force_world(self, t, r_tip_world, v_tip_world):
        p, v = self.surface(t)
        n = self.normal
        d = float(n @ (p - r_tip_world))
        if d <= 0.0:
            return np.zeros(3)
        f = self.stiffness * d + self.damping * (v - float(n @ v_tip_world))
        return n * max(f, 0.0)

    def advance(self, t, h, force_on_tip_world):
        self._t = t + h

    def reset(self) -> None:
        self._t = 0.0

    def state(self) -> np.ndarray:
        return self.surface(self._t)[0]


class HumanGrip(Environment):
    """A person grips the fingertip, moves it, holds it still, and lets go.

    A two-sided (pinch) spring-damper between a grip point ``g(t)`` and the tip:
    ``F = k (g - r_tip) + c (dg - v_tip)`` on the tip (N, world) while gripped, zero
    from ``t_release`` on. ``g(t) = grip_start + direction travel m(t)`` with a
    minimum-jerk move m from ``t_start`` over ``t_move``, then held for ``t_hold`` s.
    During the hold the grip is a held obstacle: the force it feels is the tip's
    reaction (a stress-relaxation test). Peak grip speed 1.875 travel / t_move.

    Args:
        grip_start: Grip point at t = 0, m, world (2,) or (3,): usually the tip.
        direction: Move direction (unit after normalising), world (2,) or (3,).
        travel: Move distance, m (> 0).
        t_start, t_move, t_hold: Timing, s (t_start >= 0, the others > 0).
        stiffness: Grip stiffness k, N/m (> 0). damping: Grip damping c, N s/m (>= 0).
    """

    state_names = ("grip_x", "grip_y", "grip_z")

    def __init__(
        self,
        grip_start,
        direction=(1.0, 0.0, 0.0),
        travel: float = 0.02,
        t_start: float = 0.1,
        t_move: float = 0.5,
        t_hold: float = 1.0,
        stiffness: float = 500.0,
        damping: float = 2.0,
    ) -> None:
        self.grip_start = as_vec3("grip_start", grip_start)
        self.direction = _unit3("direction", direction)
        self.travel = as_positive_scalar("travel", travel)
        self.t_start = as_nonnegative_scalar("t_start", t_start, "s")
        self.t_move = as_positive_scalar("t_move", t_move)
        self.t_hold = as_positive_scalar("t_hold", t_hold)
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        self.damping = as_nonnegative_scalar("damping", damping, "N s/m")
        self.t_hold_start = self.t_start + self.t_move
        self.t_release = self.t_hold_start + self.t_hold
        self.end_time = self.t_release
        self._t = 0.0

    def grip(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Grip point (m, world) and its velocity (m/s, world) at t (s)."""
        m, d, _ = minimum_jerk((t - self.t_start) / self.t_move)
        u = self.direction * self.travel
        return self.grip_start + m * u, (d / self.t_move) * u

    def force_world(self, t, r_tip_world, v_tip_world):
        if t >= self.t_release:
            return np.zeros(3)
        g, dg = self.grip(t)
        return self.stiffness * (g - r_tip_world) + self.damping * (dg - v_tip_world)

    def advance(self, t, h, force_on_tip_world):
        self._t = t + h

    def reset(self) -> None:
        self._t = 0.0

    def state(self) -> np.ndarray:
        return self.grip(self._t)[0]


class FreeBody(Environment):
    """A free point mass that hits the fingertip through a soft one-sided contact.

    The body starts at ``position`` with ``velocity``; contact acts along ``normal`` (the
    direction the body pushes the tip), with compression ``d = normal . (p - r_tip)`` and
    force on the tip ``F = normal max(0, k d + c normal . (v_body - v_tip))`` for d > 0.
    The body is advanced by semi-implicit Euler at the plant's sub-step.

    Args:
        mass: kg (> 0). position: m, world. velocity: m/s, world.
        normal: Contact normal (pushing direction on the tip), world.
        stiffness: Contact stiffness, N/m (> 0). damping: Contact damping, N s/m (>= 0).
    """

    state_names = ("body_x", "body_y", "body_z", "body_vx", "body_vy", "body_vz")

    def __init__(
        self,
        mass: float,
        position,
        velocity,
        normal,
        stiffness: float = 2000.0,
        damping: float = 1.0,
    ) -> None:
        self.mass = as_positive_scalar("mass", mass)
        self.position0 = as_vec3("position", position)
        self.velocity0 = as_vec3("velocity", velocity)
        self.normal = _unit3("normal", normal)
        self.stiffness = as_positive_scalar("stiffness", stiffness)
        self.damping = as_nonnegative_scalar("damping", damping, "N s/m")
        self.end_time = 0.0
        self.reset()

    def reset(self) -> None:
        self.p = self.position0.copy()
        self.v = self.velocity0.copy()

    def force_world(self, t, r_tip_world, v_tip_world):
        n = self.normal
        d = float(n @ (self.p - r_tip_world))
        if d <= 0.0:
            return np.zeros(3)
        f = self.stiffness * d + self.damping * float(n @ (self.v - v_tip_world))
        return n * max(f, 0.0)

    def advance(self, t, h, force_on_tip_world):
        self.v = self.v - (h / self.mass) * force_on_tip_world
        self.p = self.p + h * self.v

    def state(self) -> np.ndarray:
        return np.concatenate((self.p, self.v))


def _unit3(name: str, value) -> np.ndarray:
    """A direction (2,) or (3,), world, as a unit 3-vector; zero is an error naming it."""
    n = as_vec3(name, value)
    length = float(np.linalg.norm(n))
    if length == 0.0:
        raise ParameterError(name, value, "must not be zero")
    return n / length


def as_vec3(name: str, value) -> np.ndarray:
    """``value`` as a new finite 3-vector, m or N, world axes; a 2-vector gets z = 0."""
    v = as_finite_vector(name, value)
    if v.shape == (2,):
        v = np.array([v[0], v[1], 0.0])
    if v.shape != (3,):
        raise ParameterError(name, value, "must have 2 or 3 entries")
    return v
