"""The arm plant: accuracy against a converged reference, and speed, old and new.

``python -m benchmarks.arm_plant [--robots ur5 panda] [--repeats 3]``

For each robot: 1 s of open-loop torques with gravity, held per 1 ms control period,
``tau(t) = g(q0) + 0.05 tau_max,i sin(2 pi (0.5 + 0.25 i) t)``, with the true viscous
friction of :data:`sim.studies.arms.TRUE_FRICTION`, from the robot's posture q0 at rest.
The reference is :func:`reference_rk4` (classical RK4 on Pinocchio's ABA, written here
independently of the plant) at 10 µs; it moves by < 1e-12 rad between 100 µs, 20 µs and
10 µs (measured: UR5 1.9e-13, Panda 8.8e-13 rad), so it has converged. Printed:
``max |q - q_ref|`` over the run (rad) and wall time per simulated second (s/s, best of
the repeats), without joint stops (the reference has none), for

- ``euler 0.5 ms``: the plant the arm scenarios used before (semi-implicit Euler,
  explicit friction), two sub-steps per control period;
- ``rk4 1 ms``: the ``integrator="rk4"`` plant, one sub-step per control period.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError
from maxwell_control.robots import robot_spec
from sim.physics.plant import Plant

DT = 1e-3
DURATION = 1.0


def _robot(name: str):
    from sim.studies.arms import ArmScenario

    sc = ArmScenario(name)
    return sc.true_model(), sc.q0()


def torque_profile(robot, q0: np.ndarray, n: int) -> np.ndarray:
    """(n, nv) held torques, N m: gravity at q0 plus small sines (see the module)."""
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q0)
    eff = np.where(np.isfinite(robot.effort_limit), robot.effort_limit, 10.0)
    t = DT * np.arange(n)[:, None]
    f = 0.5 + 0.25 * np.arange(robot.nv)
    return g + 0.05 * eff * np.sin(2 * np.pi * f * t)


def reference_rk4(model, damping, q0, taus, h: float = 1e-5) -> np.ndarray:
    """Joint positions at each control period under ``taus`` by RK4 at step h (s)."""
    data = model.createData()
    k = int(round(DT / h))
    q, v = q0.copy(), np.zeros(model.nv)
    out = np.empty((len(taus), model.nq))

    def acc(qs, vs, tau):
        return pin.aba(model, data, qs, vs, tau - damping * vs)

    for i, tau in enumerate(taus):
        for _ in range(k):
            a1 = acc(q, v, tau)
            a2 = acc(pin.integrate(model, q, 0.5 * h * v), v + 0.5 * h * a1, tau)
            v2 = v + 0.5 * h * a1
            a3 = acc(pin.integrate(model, q, 0.5 * h * v2), v + 0.5 * h * a2, tau)
            v3 = v + 0.5 * h * a2
            a4 = acc(pin.integrate(model, q, h * v3), v + h * a3, tau)
            v4 = v + h * a3
            q = pin.integrate(model, q, h / 6 * (v + 2 * v2 + 2 * v3 + v4))
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        out[i] = q
    return out


def run_plant(plant: Plant, q0, taus) -> tuple[np.ndarray, float]:
    """Positions after each period, and wall seconds per simulated second."""
    plant.reset(q0)
    out = np.empty((len(taus), plant.model.nq))
    zero = np.zeros(3)
    t0 = time.perf_counter()
    for i, tau in enumerate(taus):
        plant.step(tau, zero, DT)
        out[i] = plant.q
    return out, (time.perf_counter() - t0) / (len(taus) * DT)


def plants(robot, q0):
    # no joint stops: the reference has none (the open-loop Panda reaches a limit)
    return {
        "euler 0.5 ms": Plant(robot, dt_sub=5e-4, saturate=False),
        "rk4 1 ms": Plant(robot, dt_sub=1e-3, saturate=False, integrator="rk4"),
    }


def measure(name: str, repeats: int = 3, h_ref: float = 1e-5) -> dict:
    robot, q0 = _robot(name)
    n = int(round(DURATION / DT))
    taus = torque_profile(robot, q0, n)
    ref = reference_rk4(robot.model, robot.viscous_friction, q0, taus, h_ref)
    out = {}
    for label, plant in plants(robot, q0).items():
        best = np.inf
        try:
            for _ in range(repeats):
                q, speed = run_plant(plant, q0, taus)
                best = min(best, speed)
        except ParameterError as exc:  # the 'euler' plant refuses stiff friction at reset
            out[label] = {"refused": str(exc), "scheme": plant.integrator}
            continue
        err = float(np.abs(np.array([pin.difference(robot.model, a, b)
                                     for a, b in zip(ref, q, strict=True)])).max())  # fmt: skip
        out[label] = {"max_error_rad": err, "s_per_sim_s": best, "scheme": plant.scheme}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.arm_plant")
    ap.add_argument("--robots", nargs="*", default=["ur5", "panda"])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"load average: {os.getloadavg()}")
    for name in args.robots:
        robot_spec(name)
        for label, r in measure(name, args.repeats).items():
            if "refused" in r:
                print(f"{name:8s} {label:14s} refused at reset: {r['refused']}")
                continue
            print(
                f"{name:8s} {label:14s} ({r['scheme']:9s}) max|q - q_ref| = "
                f"{r['max_error_rad']:.3g} rad   {r['s_per_sim_s']:.4f} s per simulated s"
            )
    print(f"load average: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
