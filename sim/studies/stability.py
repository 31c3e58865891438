"""Stability map: virtual mass and stiffness against a stiff wall.

For each (M_d, K_d) (C_d fixed) the finger, 2 mm from a wall of stiffness k_w along +x,
is pushed towards it by 0.2 N for 0.5 s (the paper's push) and then left alone; the
force sensor measures the push plus the wall's reaction, so the wall closes the loop
through the Maxwell reference. Each run ends in one of

- ``rejected``: the controller's validation refuses the model (its RK4 reference would
  diverge at dt, :func:`maxwell_control.model_checks.check_rk4_stability`); not run;
- ``diverged``: a NaN/Inf or |x| > 1e10 m in r_c, q, dq or the torque (or the controller
  raised a NumericalError);
- ``chatter``: finite, but over the last 0.2 s the tip moves by more than 0.1 mm (peak
  to peak) and its x velocity changes sign at least 4 times (bouncing on the wall);
- ``moving``: finite, still moving more than 0.1 mm over the last 0.2 s, but without
  oscillating (a heavy, slowly settling model);
- ``settled``: at rest.

Runs the controller accepts are also checked against the guard's contact rule at the
wall's stiffness (:func:`maxwell_control.model_checks.check_contact_stability`,
``accepted`` False when it rejects them); they are run anyway, to show what the rule
keeps out. ``python -m sim.studies.stability`` prints the map (the numbers in ``docs/safety.md``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from maxwell_control import (
    MaxwellModel,
    NumericalError,
    ParameterError,
)
from maxwell_control.fast_planar import PlanarTwoJointController
from maxwell_control.model_checks import check_contact_stability, rk4_spectral_radius
from sim.physics.finger import Q_INITIAL, finger_model
from sim.world.wall import WallPlant

DIVERGENCE = 1e10


@dataclass(frozen=True)
class WallRun:
    """Outcome of one run (see the module). Lengths in m, forces in N."""

    M_d: float
    K_d: float
    C_d: float
    outcome: str
    accepted: bool
    rk4_radius: float
    max_penetration: float
    final_peak_to_peak: float
    max_abs_r_c: float


def wall_run(
    M_d: float,
    K_d: float,
    C_d: float = 2.0,
    wall_stiffness: float = 1e4,
    gap: float = 0.002,
    push: float = 0.2,
    duration: float = 3.0,
    saturate: bool = False,
    dt: float = 1e-3,
) -> WallRun:
    """One run of the map (the plant does not clip torques unless ``saturate``)."""
    model = MaxwellModel(M_d, K_d, C_d)
    radius = rk4_spectral_radius(model, dt)
    robot = finger_model()
    try:
        ctrl = PlanarTwoJointController(robot, model, dt=dt, ipl=True, G_p=1e4, G_v=1e3)
    except ParameterError:
        return WallRun(M_d, K_d, C_d, "rejected", False, radius, 0.0, np.nan, np.nan)
    try:
        check_contact_stability(model, dt, wall_stiffness)
        accepted = True
    except ParameterError:
        accepted = False
    tip0 = robot.tip_position_world(Q_INITIAL)
    plant = WallPlant(
        finger_model(), tip0 + np.array([gap, 0.0, 0.0]), [-1.0, 0.0, 0.0],
        stiffness=wall_stiffness, saturate=saturate,
    )  # fmt: skip
    plant.reset(Q_INITIAL)
    ctrl.reset(plant.q)
    n = int(round(duration / dt))
    tail = int(round(0.2 / dt))
    xs = np.empty(tail)
    max_rc = 0.0
    outcome = "settled"
    f_push = np.array([push, 0.0, 0.0])
    zero = np.zeros(3)
    for k in range(n):
        f_ext = f_push if k * dt < 0.5 else zero
        f_meas = (f_ext + plant.contact_force_world)[:2]
        try:
            tau = ctrl.step(plant.q, plant.dq, f_meas)
        except NumericalError:
            outcome = "diverged"
            break
        r_c = np.abs(ctrl.r_c_world).max()
        max_rc = max(max_rc, r_c)
        if not (np.isfinite(r_c) and r_c < DIVERGENCE and np.abs(tau).max() < DIVERGENCE):
            outcome = "diverged"
            break
        try:
            plant.step(tau, f_ext, dt)
        except ParameterError:
            outcome = "diverged"
            break
        state = np.concatenate((plant.q, plant.dq))
        if not (np.all(np.isfinite(state)) and np.abs(state).max() < DIVERGENCE):
            outcome = "diverged"
            break
        if k >= n - tail:
            xs[k - (n - tail)] = plant.tip_position_world()[0]
    ptp = float(np.ptp(xs)) if outcome != "diverged" else np.nan
    if outcome == "settled" and ptp > 1e-4:
        v = np.diff(xs)
        v = v[np.abs(v) > 1e-9]
        turns = int(np.sum(np.signbit(v[1:]) != np.signbit(v[:-1])))
        outcome = "chatter" if turns >= 4 else "moving"
    return WallRun(M_d, K_d, C_d, outcome, accepted, radius, plant.max_penetration, ptp, max_rc)


M_GRID = (0.001, 0.003, 0.01, 0.03, 0.1, 0.5, 2.0, 10.0)
K_GRID = (1.0, 10.0, 100.0, 1e3, 5e3, 1e4)


def stability_map(
    M_values=M_GRID, K_values=K_GRID, C_d: float = 2.0, wall_stiffness: float = 1e4
) -> list[WallRun]:
    """Every (M_d, K_d) pair of the grid (kg, N/m) at C_d (N s/m)."""
    return [wall_run(m, k, C_d, wall_stiffness) for m in M_values for k in K_values]


def format_map(runs: list[WallRun], M_values=M_GRID, K_values=K_GRID) -> str:
    by = {(r.M_d, r.K_d): r for r in runs}
    head = "M_d \\ K_d " + "".join(f"{k:>11g}" for k in K_values)
    lines = [head]
    for m in M_values:
        cells = []
        for k in K_values:
            r = by[(m, k)]
            mark = "" if r.accepted or r.outcome == "rejected" else "*"
            cells.append(f"{r.outcome + mark:>11s}")
        lines.append(f"{m:<10g}" + "".join(cells))
    lines.append("* rejected by the guard's contact rule (run anyway)")
    return "\n".join(lines)


def main() -> None:
    t0 = time.perf_counter()
    for kw in (1e4, 1e5):
        runs = stability_map(wall_stiffness=kw)
        print(f"wall stiffness {kw:g} N/m, C_d = 2 N s/m, no torque limits")
        print(format_map(runs))
    print(f"({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
