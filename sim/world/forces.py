"""Force profiles: the external force on the fingertip over time, N, world frame.

Each profile is called with the time t (s) and returns the force as a (3,) world vector
(the planar finger uses x and y); :class:`WrenchPulse` returns a wrench (6,), force and
torque, for a pose task. ``end_time`` is when the force stops for good (s), so
that runners can size the settling time.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from maxwell_control import ParameterError
from maxwell_control.validation import as_finite_vector


def _as_world(name: str, force) -> np.ndarray:
    f = as_finite_vector(name, force)
    if f.shape[0] == 2:
        f = np.array([f[0], f[1], 0.0])
    if f.shape != (3,):
        raise ParameterError(name, force, "must have 2 (x, y) or 3 (x, y, z) entries, N")
    return f


class ForceProfile:
    """Base class: ``profile(t) -> force_world`` (3,), N."""

    end_time: float = 0.0

    def __call__(self, t: float) -> np.ndarray:
        raise NotImplementedError


class ConstantForce(ForceProfile):
    """A constant force on [t_start, t_end), zero elsewhere.

    Args:
        force_world: Force, N, (2,) or (3,) in world axes.
        t_start: Start, s. t_end: End, s (> t_start).
    """

    def __init__(self, force_world, t_start: float = 0.0, t_end: float = 0.5) -> None:
        self.force_world = _as_world("force_world", force_world)
        if not (np.isfinite(t_start) and np.isfinite(t_end) and t_end > t_start):
            raise ParameterError("t_end", t_end, f"must be finite and > t_start={t_start}")
        self.t_start, self.t_end = float(t_start), float(t_end)
        self.end_time = self.t_end
        self._zero = np.zeros(3)

    def __call__(self, t: float) -> np.ndarray:
        return self.force_world if self.t_start <= t < self.t_end else self._zero


class ForceSequence(ForceProfile):
    """Piecewise-constant forces one after the other (Fig. 8: along Y, then along X).

    Args:
        segments: (force_world (N, (2,) or (3,)), duration (s)) pairs, applied in order.
        t_start: When the first segment starts, s.
    """

    def __init__(self, segments: Sequence[tuple[Sequence[float], float]], t_start: float = 0.0):
        if len(segments) == 0:
            raise ParameterError("segments", segments, "must not be empty")
        self.forces, edges = [], [float(t_start)]
        for i, (f, d) in enumerate(segments):
            if not (np.isfinite(d) and d > 0.0):
                raise ParameterError(f"segments[{i}].duration", d, "must be finite and > 0")
            self.forces.append(_as_world(f"segments[{i}].force", f))
            edges.append(edges[-1] + float(d))
        self.edges = np.array(edges)
        self.end_time = float(self.edges[-1])
        self._zero = np.zeros(3)

    def __call__(self, t: float) -> np.ndarray:
        if t < self.edges[0] or t >= self.edges[-1]:
            return self._zero
        return self.forces[int(np.searchsorted(self.edges, t, side="right")) - 1]


class RotatingForce(ForceProfile):
    """A force of constant magnitude whose direction turns in the x-y plane (Fig. 9).

    ``F(t) = magnitude (cos(phase + omega (t - t_start)), sin(...), 0)`` on
    [t_start, t_end).

    Args:
        magnitude: N (> 0). omega: turn rate, rad/s. phase: direction at t_start, rad.
    """

    def __init__(
        self,
        magnitude: float = 0.2,
        omega: float = 2.0 * np.pi,
        phase: float = 0.0,
        t_start: float = 0.0,
        t_end: float = 0.5,
    ) -> None:
        if not (np.isfinite(magnitude) and magnitude > 0.0):
            raise ParameterError("magnitude", magnitude, "must be finite and > 0")
        if not (np.isfinite(omega) and np.isfinite(phase)):
            raise ParameterError("omega", (omega, phase), "omega and phase must be finite")
        if not (np.isfinite(t_end) and t_end > t_start):
            raise ParameterError("t_end", t_end, f"must be finite and > t_start={t_start}")
        self.magnitude, self.omega, self.phase = float(magnitude), float(omega), float(phase)
        self.t_start, self.t_end = float(t_start), float(t_end)
        self.end_time = self.t_end

    def __call__(self, t: float) -> np.ndarray:
        if not self.t_start <= t < self.t_end:
            return np.zeros(3)
        a = self.phase + self.omega * (t - self.t_start)
        return np.array([self.magnitude * np.cos(a), self.magnitude * np.sin(a), 0.0])


class CallableForce(ForceProfile):
    """Any callable ``t -> force`` ((2,) or (3,), N, world axes).

    Args:
        fn: The function. end_time: When the force is over for good, s.
    """

    def __init__(self, fn: Callable[[float], Sequence[float]], end_time: float) -> None:
        if not callable(fn):
            raise ParameterError("fn", fn, "must be callable")
        if not np.isfinite(end_time) or end_time < 0.0:
            raise ParameterError("end_time", end_time, "must be finite and >= 0")
        self.fn, self.end_time = fn, float(end_time)

    def __call__(self, t: float) -> np.ndarray:
        return _as_world("force_world", self.fn(t))


class WrenchPulse(ForceProfile):
    """A constant wrench ``[force N; torque N m]`` (world axes; the torque about the tip
    frame's origin, as :meth:`sim.physics.plant.Plant.step` applies it) on [t_start, t_end), s.
    """

    def __init__(self, wrench_world, t_start: float = 0.0, t_end: float = 0.5) -> None:
        w = as_finite_vector("wrench_world", wrench_world, 6)
        if not (np.isfinite(t_start) and np.isfinite(t_end) and t_end > t_start):
            raise ParameterError("t_end", t_end, f"must be finite and > t_start={t_start}")
        self.wrench_world, self.t_start, self.t_end = w, float(t_start), float(t_end)
        self.end_time = self.t_end
        self._zero = np.zeros(6)
        w.setflags(write=False)  # returned by every call: shared, so read-only
        self._zero.setflags(write=False)

    def __call__(self, t: float) -> np.ndarray:
        return self.wrench_world if self.t_start <= t < self.t_end else self._zero
