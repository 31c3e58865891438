"""The fingertip force sensor: it measures in its own frame, which turns with the distal link.

The paper's sensor (TFSA12-10) sits in the distal link at the fingertip; its range is
20 N along its axis and 10 N across it. Here the sensor frame is the fingertip frame of
the true robot; its **axial** direction is the frame's x axis (along the distal link, the
sensor surface's normal), the two radial directions are y and z. A reading is

    f_sensor = clip(R^T F_world + bias + noise, -range, range)

with R the true rotation world <- sensor, ``noise`` drawn per sample from a zero-mean
normal distribution with the given standard deviation (seeded ``numpy.random.Generator``
only) and ``range`` = (axial, radial, radial). The controller turns the reading into
world axes with its *model's* kinematics
(:func:`maxwell_control.sensor_frame.sensor_force_to_world`), as a real controller must.

Virtual-force mode (the paper's first experiment "overwriting the sensor input in the
controller"): with ``virtual`` set, the controller is given ``virtual(t)`` (world axes)
in place of the converted reading; the physical reading is still computed and logged.
"""

from __future__ import annotations

import numpy as np

from maxwell_control import ParameterError
from maxwell_control.validation import as_finite_vector
from sim.world.forces import ForceProfile

AXIAL_RANGE_N = 20.0
RADIAL_RANGE_N = 10.0


class ForceSensor:
    """A 3-axis force reading in the sensor frame.

    Args:
        noise_std: Standard deviation of the noise per sensor axis, N ((3,) or scalar, >= 0).
        bias: Constant offset per sensor axis, N (3,).
        axial_range: |reading| limit along the sensor x axis, N (> 0).
        radial_range: |reading| limit along the sensor y, z axes, N (> 0).
        rng: Seeded generator for the noise; required when any noise_std > 0.
        virtual: A force profile (world axes) that overwrites the reading, or None.
    """

    def __init__(
        self,
        noise_std=0.0,
        bias=(0.0, 0.0, 0.0),
        axial_range: float = AXIAL_RANGE_N,
        radial_range: float = RADIAL_RANGE_N,
        rng: np.random.Generator | None = None,
        virtual: ForceProfile | None = None,
    ) -> None:
        self.noise_std = as_finite_vector("noise_std", np.broadcast_to(noise_std, (3,)), 3)
        if np.any(self.noise_std < 0.0):
            raise ParameterError("noise_std", noise_std, "must be >= 0")
        self.bias = as_finite_vector("bias", bias, 3)
        rng_ok = rng is None or isinstance(rng, np.random.Generator)
        if not rng_ok:
            raise ParameterError("rng", rng, "must be a numpy.random.Generator")
        if np.any(self.noise_std > 0.0) and rng is None:
            raise ParameterError("rng", rng, "noise needs a seeded numpy.random.Generator")
        ranges = []
        for name, v in (("axial_range", axial_range), ("radial_range", radial_range)):
            if not (np.isfinite(v) and v > 0.0):
                raise ParameterError(name, v, "must be finite and > 0, N")
            ranges.append(float(v))
        self.range = np.array([ranges[0], ranges[1], ranges[1]])
        self.rng = rng
        self._noisy = bool(np.any(self.noise_std > 0.0))
        if virtual is not None and not isinstance(virtual, ForceProfile):
            raise ParameterError("virtual", virtual, "must be a ForceProfile or None")
        self.virtual = virtual
        #: True when the last reading hit the range on any axis.
        self.clipped = False

    def measure(self, force_world: np.ndarray, R_world_sensor: np.ndarray) -> np.ndarray:
        """The reading, N, in sensor axes (3,), of a true force (world axes, N)."""
        f = R_world_sensor.T @ force_world + self.bias
        if self._noisy:
            f = f + self.noise_std * self.rng.standard_normal(3)
        out = np.clip(f, -self.range, self.range)
        self.clipped = bool((out != f).any())
        return out
