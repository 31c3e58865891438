"""Closed-loop scenarios for the safety guard (used by the tests and ``docs/safety.md``).

Each builds the paper's finger (true plant = controller model, so that only the effect
under study remains), the paper's Maxwell model (M_d = 0.5 kg, K_d = 100 N/m,
C_d = 2 N s/m per axis) with the IPL (G_p = 1e4 1/s^2, G_v = 1e3 1/s) at 1 kHz, a
:class:`SafetyGuard` and runs :func:`sim.loop.runner.run_guarded`.

``python -m sim.studies.safety_scenarios`` prints the numbers quoted in ``docs/safety.md``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from maxwell_control import MaxwellModel
from maxwell_control.fast_planar import PlanarTwoJointController
from maxwell_control.safety import GuardSettings, SafetyGuard
from sim.loop.runner import GuardedRun, run_guarded
from sim.physics.finger import Q_INITIAL, finger_model
from sim.physics.plant import Plant
from sim.world.forces import ConstantForce
from sim.world.sensor_faults import FaultySensor

M_D, K_D, C_D = (0.5, 0.5), (100.0, 100.0), (2.0, 2.0)


def build(settings: GuardSettings | None = None, dt_sub: float = 5e-4) -> tuple[SafetyGuard, Plant]:
    """The guarded paper controller on the nominal finger, and the plant."""
    ctrl = PlanarTwoJointController(
        finger_model(), MaxwellModel(M_D, K_D, C_D), dt=1e-3, ipl=True, G_p=1e4, G_v=1e3
    )
    return SafetyGuard(ctrl, settings), Plant(finger_model(), dt_sub=dt_sub)


def no_force(t: float) -> np.ndarray:
    return np.zeros(3)


def bias_creep(
    settings: GuardSettings, duration: float = 60.0, bias: float = 0.01, drift: float = 0.001
) -> GuardedRun:
    """No real force; the sensor reads ``bias + drift t`` (N, N/s) on both axes."""
    guard, plant = build(settings)
    sensor = FaultySensor(2, bias=bias, drift=drift)
    return run_guarded(guard, plant, no_force, duration, Q_INITIAL, sensor, record_every=100)


def creep_mm(run: GuardedRun) -> float:
    """Largest distance of the true tip from where it started, mm."""
    d = run.tip_world - run.tip_world[0]
    return float(np.max(np.linalg.norm(d, axis=1)) * 1e3)


def noisy_rest(
    duration: float,
    seed: int,
    noise_std: float = 0.005,
    bias: float = 0.01,
    drift: float = 0.001,
    record_every: int = 1000,
    dt_sub: float = 1e-3,
    events=None,
) -> tuple[GuardedRun, SafetyGuard]:
    """At rest, no real force, the guard's defaults; the sensor has white noise
    (noise_std N per axis, from ``default_rng(seed)``), a bias (N) and a drift (N/s).
    One plant sub-step per period (``dt_sub`` = 1 ms: nothing moves, so the 0.5 ms
    accuracy of the Section 4 runs is not needed, and it halves the plant's cost)."""
    guard, plant = build(GuardSettings(), dt_sub=dt_sub)
    rng = np.random.default_rng(seed)
    sensor = FaultySensor(2, bias=bias, drift=drift, noise_std=noise_std, rng=rng)
    run = run_guarded(guard, plant, no_force, duration, Q_INITIAL, sensor, record_every, events)
    return run, guard


def windup_push(
    leash: float | None, force_n: float = 8.0, t_push: float = 0.015, duration: float = 1.5
) -> tuple[GuardedRun, int]:
    """A hit of (force_n, force_n) N for t_push s at t = 0.1 s that saturates the joints.

    Returns the run (every step recorded) and the step index of the release.
    """
    settings = GuardSettings(tare_time=None, windup_leash=leash)
    guard, plant = build(settings)
    f = ConstantForce([force_n, force_n], 0.1, 0.1 + t_push)
    run = run_guarded(guard, plant, f, duration, Q_INITIAL, record_every=1)
    return run, int(round((0.1 + t_push) / guard.dt))


def tracking_error(run: GuardedRun) -> np.ndarray:
    """|r_c - r_e| per recorded row, m (true tip, the plant is the controller's model)."""
    tip = run.tip_world[:, :2] - run.tip_world[0, :2]
    return np.linalg.norm(run.r_c_world - tip, axis=1)


def main() -> None:
    t0 = time.perf_counter()
    on = GuardSettings()
    variants = {
        "all protections (defaults)": on,
        "off (no tare, deadband, tracking)": GuardSettings.off(),
        "tare only": replace(GuardSettings.off(), tare_time=0.2),
        "tare + deadband 0.02 N, no tracking": replace(
            GuardSettings.off(), tare_time=0.2, deadband=0.02
        ),
        "tare + leak 1 s": replace(GuardSettings.off(), tare_time=0.2, leak_time=1.0),
    }
    print("bias 0.01 N + drift 0.001 N/s for 60 s, no real force: largest tip creep")
    for name, s in variants.items():
        print(f"  {name:40s} {creep_mm(bias_creep(s)):10.3f} mm")
    for leash in (5e-4, None):
        run, k = windup_push(leash)
        e = tracking_error(run)
        end = run.tip_world[-1, :2] - run.tip_world[0, :2]
        print(
            f"windup push 8 N x 15 ms, leash={leash}: max |r_c - r_e| {e.max() * 1e3:.3f} mm,"
            f" after release {e[k:].max() * 1e3:.3f} mm, final {e[-1] * 1e3:.4f} mm,"
            f" tip moved ({end[0]:.4f}, {end[1]:.4f}) m"
        )
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
