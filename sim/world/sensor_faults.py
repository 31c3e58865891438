"""A force sensor with the faults a real one has: bias, drift, noise, dropouts, bad values.

The reading at time t (s) of the true force's task rows ``F`` (N, world axes) is

    reading = F + bias + drift * t + noise,   noise ~ N(0, noise_std^2) per axis,

drawn from an explicit :class:`numpy.random.Generator`. ``dropouts`` are time intervals
in which no new sample arrives (the sensor returns None); ``corrupt`` maps a step index to
a value written into the reading at that step (NaN, Inf, ...), for fault-injection tests.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from maxwell_control import ParameterError
from maxwell_control.validation import as_finite_vector


class FaultySensor:
    """Force sensor model used by :func:`sim.loop.runner.run_guarded`.

    Args:
        dim: Number of task rows measured.
        bias: Constant bias, N, scalar or (dim,).
        drift: Bias drift rate, N/s, scalar or (dim,).
        noise_std: Standard deviation of white noise per axis, N (>= 0).
        rng: Generator for the noise (required when noise_std > 0).
        dropouts: (t_start, t_end) intervals, s, with no new sample.
        corrupt: {step index: value} written into every element of that step's reading.
    """

    def __init__(
        self,
        dim: int = 2,
        bias=0.0,
        drift=0.0,
        noise_std: float = 0.0,
        rng: np.random.Generator | None = None,
        dropouts: Sequence[tuple[float, float]] = (),
        corrupt: dict[int, float] | None = None,
    ) -> None:
        self.dim = int(dim)
        self.bias = as_finite_vector("bias", np.broadcast_to(bias, (self.dim,)), self.dim)
        self.drift = as_finite_vector("drift", np.broadcast_to(drift, (self.dim,)), self.dim)
        if not np.isfinite(noise_std) or noise_std < 0.0:
            raise ParameterError("noise_std", noise_std, "must be finite and >= 0")
        if noise_std > 0.0 and not isinstance(rng, np.random.Generator):
            raise ParameterError("rng", rng, "a numpy.random.Generator is needed for noise")
        self.noise_std = float(noise_std)
        self.rng = rng
        self.dropouts = [(float(a), float(b)) for a, b in dropouts]
        self.corrupt = dict(corrupt or {})
        self._seq = 0

    def read(self, k: int, t: float, force_task: np.ndarray) -> tuple[np.ndarray | None, int]:
        """The sample at step k, time t (s), for the true force rows (N): (reading, seq)."""
        for a, b in self.dropouts:
            if a <= t < b:
                return None, self._seq
        reading = force_task + self.bias + self.drift * t
        if self.noise_std > 0.0:
            reading = reading + self.rng.normal(0.0, self.noise_std, self.dim)
        if k in self.corrupt:
            reading = np.full(self.dim, self.corrupt[k])
        self._seq += 1
        return reading, self._seq
