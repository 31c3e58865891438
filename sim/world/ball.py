"""A free ball against a hand's fingertips: sphere-sphere spring-damper contacts, and the
lockstep integration of ball and hand.

The ball is a point mass ``m`` (kg) with radius ``R`` (m), position ``p`` and velocity
``v`` (world axes, m and m/s), under a constant acceleration ``g`` (m/s^2, world; zero by
default: the studies run with gravity off, see :mod:`sim.studies.catching`). Each
fingertip is a sphere of radius ``r`` (m) about the fingertip frame's origin ``c_i``
moving with the frame's linear velocity ``dc_i``. Contact with fingertip i, frictionless
(along the normal only):

    n_i = (p - c_i) / |p - c_i|               (normal, from the tip to the ball)
    delta_i = R + r - |p - c_i|               (penetration, m; contact while > 0)
    ddelta_i = -n_i . (v - dc_i)              (penetration rate, m/s)
    f_i = k delta_i + c ddelta_i              (normal force, N; k N/m, c N s/m)
    F_ball,i = n_i max(f_i, 0)                (on the ball; with ``tension=True`` n_i f_i)
    F_tip,i = -F_ball,i                       (on the fingertip: Newton's third law)

``max(f, 0)``: a contact pushes, never pulls; near the end of a bounce ``c ddelta``
outweighs ``k delta`` and the ball leaves before ``delta`` reaches 0. ``tension=True``
keeps the textbook linear spring-damper (Kelvin-Voigt) whose coefficient of restitution
against a fixed wall is ``exp(-zeta pi / sqrt(1 - zeta^2))``, ``zeta = c / (2 sqrt(k m))``
(:func:`wall_restitution`); the clipped law's is :func:`wall_restitution_clipped`.

The ball is advanced by semi-implicit Euler, ``v <- v + h (F / m + g)``, ``p <- p + h v``,
at the hand plant's sub-step h, in lockstep with it (:class:`BallHandWorld`): per
sub-step both read the contact force at the sub-step's start, the hand gets
``sum_i J_i(q)^T F_tip,i`` as joint torque (J_i: rows x, y, z of fingertip i's Jacobian,
world axes), the ball ``sum_i F_ball,i`` plus an optional held external force (a
person's push, N), and each is advanced by h.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError
from maxwell_control.validation import (
    as_nonnegative_scalar,
    as_positive_scalar,
)
from sim.physics.plant import Plant
from sim.world.contact import as_vec3

_LWA = pin.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class SphereContact:
    """The spring-damper contact between the ball and a fingertip sphere.

    Attributes:
        stiffness: k, N/m (> 0).
        damping: c, N s/m (>= 0).
        tip_radius: r, the fingertip sphere's radius, m (> 0).
        tension: False (default): the force never pulls (``max(f, 0)``); True: the linear
            spring-damper, which pulls slightly at the end of a bounce.
    """

    stiffness: float = 2000.0
    damping: float = 1.0
    tip_radius: float = 0.007
    tension: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", as_positive_scalar("stiffness", self.stiffness))
        object.__setattr__(self, "damping", as_nonnegative_scalar("damping", self.damping, "N s/m"))
        object.__setattr__(self, "tip_radius", as_positive_scalar("tip_radius", self.tip_radius))
        if not isinstance(self.tension, bool):
            raise ParameterError("tension", self.tension, "must be True or False")

    def damping_ratio(self, mass: float) -> float:
        """zeta = c / (2 sqrt(k m)) for a mass m (kg) on this contact."""
        return self.damping / (2.0 * math.sqrt(self.stiffness * as_positive_scalar("mass", mass)))


def wall_restitution(zeta: float) -> float:
    """Coefficient of restitution of a mass on a linear spring-damper against a fixed wall
    (the contact ends when the penetration returns to 0): exp(-zeta pi / sqrt(1 - zeta^2)),
    0 <= zeta < 1."""
    zeta = as_nonnegative_scalar("zeta", zeta)
    if not zeta < 1.0:
        raise ParameterError("zeta", zeta, "must be below 1 (an underdamped contact)")
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def wall_restitution_clipped(zeta: float) -> float:
    """The same for the force ``max(k delta + c ddelta, 0)``: the mass leaves when the force
    reaches 0, at omega_d t_s = pi - atan2(2 zeta sqrt(1 - zeta^2), 1 - 2 zeta^2), with the
    speed |ddelta(t_s)| / v_0 = e^{-zeta omega t_s} |cos(omega_d t_s) - zeta / sqrt(1 - zeta^2)
    sin(omega_d t_s)| (the linear solution up to t_s); 0 <= zeta < 1."""
    zeta = as_nonnegative_scalar("zeta", zeta)
    if not zeta < 1.0:
        raise ParameterError("zeta", zeta, "must be below 1 (an underdamped contact)")
    s = math.sqrt(1.0 - zeta * zeta)
    phase = math.pi - math.atan2(2.0 * zeta * s, 1.0 - 2.0 * zeta * zeta)  # omega_d t_s
    decay = math.exp(-zeta * phase / s)  # e^{-zeta omega t_s}
    return decay * abs(math.cos(phase) - zeta / s * math.sin(phase))


class Ball:
    """A free ball: point mass with a radius, under an optional constant acceleration.

    Args:
        mass: kg (> 0). radius: m (> 0).
        position: Initial centre, m, world (2,) or (3,) (z = 0 for 2 entries).
        velocity: Initial velocity, m/s, world (2,) or (3,).
        gravity: Constant acceleration, m/s^2, world (3,); zero by default.
    """

    def __init__(self, mass: float, radius: float, position, velocity, gravity=(0.0, 0.0, 0.0)):
        self.mass = as_positive_scalar("mass", mass)
        self.radius = as_positive_scalar("radius", radius)
        self.position0 = as_vec3("position", position)
        self.velocity0 = as_vec3("velocity", velocity)
        self.gravity = as_vec3("gravity", gravity)
        self.reset()

    def reset(self) -> None:
        """Back to the initial position and velocity."""
        self.p = self.position0.copy()
        self.v = self.velocity0.copy()

    def contact_forces(
        self, centres_world: np.ndarray, velocities_world: np.ndarray, contact: SphereContact
    ) -> np.ndarray:
        """Force on the ball from each fingertip sphere, N (n, 3), world (the module's law).

        Args:
            centres_world: Fingertip sphere centres, m (n, 3).
            velocities_world: Their linear velocities, m/s (n, 3).
            contact: The contact law.
        """
        d = self.p - centres_world
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        delta = self.radius + contact.tip_radius - dist
        out = np.zeros_like(centres_world)
        for i in np.flatnonzero(delta > 0.0):
            if dist[i] == 0.0:
                raise ParameterError(
                    "position", self.p.tolist(), "the ball's centre is at a fingertip's centre"
                )
            n = d[i] / dist[i]
            rate = -float(n @ (self.v - velocities_world[i]))
            f = contact.stiffness * delta[i] + contact.damping * rate
            out[i] = n * (f if contact.tension else max(f, 0.0))
        return out

    def advance(self, h: float, force_world: np.ndarray) -> None:
        """Semi-implicit Euler over h seconds under the force on the ball (N, (3,))."""
        self.v = self.v + h * (force_world / self.mass + self.gravity)
        self.p = self.p + h * self.v

    def free_flight(self, n: int, h: float) -> None:
        """n steps of :meth:`advance` without force, at once (the same numbers up to
        round-off): v_n = v + n h g, p_n = p + n h v + h^2 g n (n + 1) / 2."""
        self.p = self.p + n * h * self.v + h * h * self.gravity * (n * (n + 1) / 2.0)
        self.v = self.v + n * h * self.gravity

    def state(self) -> np.ndarray:
        """(p, v), m and m/s, (6,)."""
        return np.concatenate((self.p, self.v))


@dataclass
class PeriodContact:
    """What the contact did over one control period.

    Attributes:
        mean_force_tip_world: Per fingertip, the mean force on it over the period, N (n, 3)
            (its impulse over the period divided by the period).
        impulse_ball_world: ∫F_ball dt over the period, N s (3,).
        peak_force: Largest |sum_i F_ball,i| at a sub-step's start, N.
        in_contact: Per fingertip, whether it touched the ball in the period (n,).
        contact_time: Time with a non-zero contact force in the period, s.
    """

    mean_force_tip_world: np.ndarray
    impulse_ball_world: np.ndarray
    peak_force: float
    in_contact: np.ndarray
    contact_time: float


class BallHandWorld:
    """A ball and a hand plant, integrated in lockstep at the plant's sub-step.

    Args:
        plant: The hand (a :class:`Plant`, ``saturate=False``, with no force of its own:
            the fingertip forces enter as joint torques). Its ``dt_sub`` is the lockstep
            sub-step h.
        ball: The ball.
        tip_frames: The fingertip frame names; each carries a sphere of
            ``contact.tip_radius``.
        contact: The contact law.
        skip_free_flight: Take a control period in one plant call (and the ball's free
            flight at once) when no fingertip can reach the ball within it: the gap to
            every sphere exceeds ``2 (|v| + |dc_i|) dt + 2 mm``. The same sub-steps run
            either way (a test checks that both give the same run).
    """

    def __init__(
        self,
        plant: Plant,
        ball: Ball,
        tip_frames: Sequence[str],
        contact: SphereContact,
        skip_free_flight: bool = True,
    ) -> None:
        if not isinstance(plant, Plant):
            raise ParameterError("plant", plant, "must be a sim.physics.plant.Plant")
        if plant.saturate:
            raise ParameterError(
                "plant", plant, "must be built with saturate=False (the runner clips)"
            )
        if not isinstance(ball, Ball):
            raise ParameterError("ball", ball, "must be a Ball")
        if not isinstance(contact, SphereContact):
            raise ParameterError("contact", contact, "must be a SphereContact")
        model = plant.model
        self.tip_frames = tuple(tip_frames)
        if not self.tip_frames:
            raise ParameterError("tip_frames", tip_frames, "must name at least one frame")
        missing = [f for f in self.tip_frames if not model.existFrame(f)]
        if missing:
            raise ParameterError("tip_frames", missing, "not frames of the plant's model")
        self.plant, self.ball, self.contact = plant, ball, contact
        self.skip_free_flight = bool(skip_free_flight)
        self._fids = [model.getFrameId(f) for f in self.tip_frames]
        self._data = model.createData()
        self._zero3 = np.zeros(3)

    def __getstate__(self) -> dict:
        """Pickling leaves out the Pinocchio workspaces (``pin.Data``: an unpickled one of
        Pinocchio 4.1 lacks its Cholesky structure and crashes the process); unpickling
        makes them anew from the model."""
        return {**self.__dict__, "_data": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._data = self.plant.model.createData()

    def tips_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Fingertip sphere centres (m) and velocities (m/s) now, world, each (n, 3)."""
        model, data, plant = self.plant.model, self._data, self.plant
        pin.forwardKinematics(model, data, plant.q, plant.dq)
        c = np.empty((len(self._fids), 3))
        dc = np.empty((len(self._fids), 3))
        for i, fid in enumerate(self._fids):
            c[i] = pin.updateFramePlacement(model, data, fid).translation
            dc[i] = pin.getFrameVelocity(model, data, fid, _LWA).linear
        return c, dc

    def step(self, tau_world_joint: np.ndarray, dt: float, push_world=None) -> PeriodContact:
        """Advance ball and hand by one control period dt (s) under the held joint torque
        (N m, (nv,), already clipped by the caller) and, on the ball, the held external
        force ``push_world`` (N, (3,) or (2,), world; none when None: a person's push)."""
        plant, ball, contact = self.plant, self.ball, self.contact
        push = self._zero3 if push_world is None else as_vec3("push_world", push_world)
        h = plant.dt_sub
        n = int(round(dt / h))
        if n < 1 or abs(n * h - dt) > 1e-9 * dt:
            raise ParameterError("dt", dt, f"must be a whole multiple of dt_sub={h}")
        k = len(self._fids)
        impulse_tip = np.zeros((k, 3))
        impulse_ball = np.zeros(3)
        touched = np.zeros(k, dtype=bool)
        peak = 0.0
        busy = 0
        c, dc = self.tips_world()
        if self.skip_free_flight:
            gap = np.linalg.norm(ball.p - c, axis=1) - ball.radius - contact.tip_radius
            reach = 2.0 * (np.linalg.norm(ball.v) + np.linalg.norm(dc, axis=1)) * dt + 2e-3
            if np.all(gap > reach) and not np.any(push):
                plant.step(tau_world_joint, self._zero3, dt)
                ball.free_flight(n, h)
                return PeriodContact(impulse_tip, impulse_ball, 0.0, touched, 0.0)
        model, data = plant.model, self._data
        for s in range(n):
            if s:
                c, dc = self.tips_world()
            F_ball = ball.contact_forces(c, dc, contact)
            active = np.flatnonzero(np.any(F_ball != 0.0, axis=1))
            tau = tau_world_joint
            if active.size:
                tau = tau_world_joint.copy()
                for i in active:
                    J = pin.computeFrameJacobian(model, data, plant.q, self._fids[i], _LWA)[:3]
                    tau += J.T @ (-F_ball[i])
                touched[active] = True
                busy += 1
            total = F_ball.sum(axis=0)
            peak = max(peak, float(np.linalg.norm(total)))
            impulse_tip -= h * F_ball
            impulse_ball += h * total
            plant.step(tau, self._zero3, h)
            ball.advance(h, total + push)
        return PeriodContact(impulse_tip / dt, impulse_ball, peak, touched, busy * h)


__all__ = [
    "Ball",
    "BallHandWorld",
    "PeriodContact",
    "SphereContact",
    "wall_restitution",
    "wall_restitution_clipped",
]
