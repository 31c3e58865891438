"""The hand's speed: one control step of the Allegro hand, and its closed loop.

``python -m benchmarks.hand [--calls N] [--duration S] [--profile] [--json PATH]``

- ``step``: one :meth:`maxwell_control.hand.MultiFingertipController.step` of the Allegro
  hand (:func:`sim.physics.hands.load_hand_by_name`, 16 joints) with 4 fingertip tasks of
  3 position rows each, IPL, at a state near the initial posture, moving, with a force on
  every fingertip: median and 99th percentile over ``--calls`` calls (default 5000) after
  a warm-up, µs. Targets (issue 15): median <= 100 µs, p99 <= 300 µs.
- ``closed_loop``: :func:`sim.studies.hand.simulate_hand` on the same hand (the
  trapezoidal 1 ms plant, logging included, one fingertip pushed with 0.1 N for 0.2 s)
  for ``--duration`` simulated seconds (default 2 s): the real-time factor, simulated
  time over wall time (target >= 2).
- ``--profile``: the step's parts timed alone (the four ``RobotModel.update`` calls, the
  task coordinates, the generalised inverse, the input checks), then
  cProfile over 2000 steps: the functions with the largest own time, µs per step.

Method as :mod:`benchmarks.run` (``time.perf_counter_ns`` around each call, the garbage
collector on, the load average printed before and after: the machine is shared).
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from pathlib import Path

import numpy as np

from benchmarks.run import Report, load_average, stats_us, time_calls

STEP_TARGET_MEDIAN_US = 100.0
STEP_TARGET_P99_US = 300.0
RTF_TARGET = 2.0


def allegro_case():
    """(hand, controller after reset, q, dq, forces) of the step benchmark."""
    from sim.physics.hands import load_hand_by_name

    hand = load_hand_by_name("allegro")
    ctrl = hand.controller(ipl=True)
    ctrl.reset(hand.q0)
    rng = np.random.default_rng(0)
    q = hand.q0 + rng.normal(scale=0.05, size=hand.model.nq)
    dq = rng.normal(scale=0.2, size=hand.model.nv)
    forces = {t: rng.normal(scale=0.1, size=3) for t in hand.tips}
    return hand, ctrl, q, dq, forces


def bench_step(rep: Report, calls: int) -> None:
    _, ctrl, q, dq, forces = allegro_case()
    st = stats_us(time_calls(ctrl.step, (q, dq, forces), calls, max(calls // 10, 10)))
    rep.timing("hand_step_allegro_4x3", "step, Allegro 4 tips x 3 rows, IPL", st)
    ok = st["median_us"] <= STEP_TARGET_MEDIAN_US and st["p99_us"] <= STEP_TARGET_P99_US
    rep.line(
        f"{'':44s} target median <= {STEP_TARGET_MEDIAN_US:.0f} µs, p99 <= "
        f"{STEP_TARGET_P99_US:.0f} µs: {'met' if ok else 'MISSED'}"
    )


def bench_closed_loop(rep: Report, duration: float) -> None:
    from sim.physics.hands import load_hand_by_name
    from sim.studies.hand import simulate_hand
    from sim.world.forces import ConstantForce

    hand = load_hand_by_name("allegro")
    push = {hand.tips[0]: ConstantForce([0.0, 0.0, 0.1], 0.0, 0.2)}
    simulate_hand(hand.controller(), hand.plant(), push, 0.05, hand.q0)  # warm-up
    ctrl, plant = hand.controller(), hand.plant()
    t0 = time.perf_counter_ns()
    simulate_hand(ctrl, plant, push, duration, hand.q0)
    wall = (time.perf_counter_ns() - t0) / 1e9
    rtf = duration / wall
    rep.data["hand_closed_loop_allegro"] = {"duration_s": duration, "wall_s": wall, "rtf": rtf}
    rep.line(
        f"{'closed loop, Allegro (simulate_hand)':<44s} real-time factor {rtf:6.2f}x   "
        f"({duration:g} s simulated in {wall:.2f} s; target >= {RTF_TARGET:g}x: "
        f"{'met' if rtf >= RTF_TARGET else 'MISSED'})"
    )


def profile_step(rep: Report, steps: int = 2000, top: int = 18) -> None:
    _, ctrl, q, dq, forces = allegro_case()
    for _ in range(200):
        ctrl.step(q, dq, forces)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(steps):
        ctrl.step(q, dq, forces)
    prof.disable()
    stats = pstats.Stats(prof)
    rows = []
    for (file, line, func), (_cc, ncalls, tottime, cumtime, _callers) in stats.stats.items():
        rows.append((tottime, cumtime, ncalls, f"{Path(file).name}:{line}({func})"))
    rows.sort(reverse=True)
    rep.line(f"profile over {steps} steps (cProfile adds its own overhead): own / cumulative")
    rep.line(f"{'µs/step own':>12s} {'µs/step cum':>12s} {'calls/step':>10s}  function")
    out = []
    for tottime, cumtime, ncalls, name in rows[:top]:
        own, cum, per = 1e6 * tottime / steps, 1e6 * cumtime / steps, ncalls / steps
        out.append({"function": name, "own_us": own, "cum_us": cum, "calls_per_step": per})
        rep.line(f"{own:12.2f} {cum:12.2f} {per:10.1f}  {name}")
    rep.data["hand_step_profile"] = out
    profile_loop(rep)


def profile_loop(rep: Report, duration: float = 1.0) -> None:
    """cProfile of the closed loop: the shares of the controller's step and the plant."""
    from sim.physics.hands import load_hand_by_name
    from sim.studies.hand import simulate_hand
    from sim.world.forces import ConstantForce

    hand = load_hand_by_name("allegro")
    push = {hand.tips[0]: ConstantForce([0.0, 0.0, 0.1], 0.0, 0.2)}
    ctrl, plant = hand.controller(), hand.plant()
    prof = cProfile.Profile()
    prof.enable()
    simulate_hand(ctrl, plant, push, duration, hand.q0)
    prof.disable()
    cum = {}
    for (file, _line, func), (_cc, _n, _tt, ct, _callers) in pstats.Stats(prof).stats.items():
        key = ("/".join(Path(file).parts[-2:]), func)
        cum[key] = cum.get(key, 0.0) + ct
    total = cum[("studies/hand.py", "simulate_hand")]
    step = cum[("maxwell_control/hand.py", "step")]
    plant_s = cum[("physics/plant.py", "step")]
    share = {"controller_step": step / total, "plant_step": plant_s / total}
    rep.data["hand_loop_profile_share"] = share
    rep.line(
        f"closed loop under cProfile ({duration:g} s simulated): controller step "
        f"{100 * share['controller_step']:.0f}%, plant step {100 * share['plant_step']:.0f}%, "
        "the rest the loop's own logging and bookkeeping"
    )


def bench_parts(rep: Report, calls: int) -> None:
    """The step's parts timed alone, through the controller's public members (µs)."""
    import pinocchio as pin

    from maxwell_control.validation import as_finite_vector

    hand, ctrl, q, dq, forces = allegro_case()
    ctrl.step(q, dq, forces)
    robots, n = ctrl.robots, len(ctrl.robots)
    ids = [r.frame_id for r in robots]
    placements = [ctrl.placement_0(t) for t in hand.tips]
    states = robots[0].update_frames(q, dq, ids)
    coords = [r.task_coordinates(s, p) for r, s, p in zip(robots, states, placements, strict=True)]
    J = np.vstack([c.J for c in coords])
    M_inv = states[0].M_q_inv
    model, data = hand.model, hand.model.createData()
    pin.computeAllTerms(model, data, q, dq)
    F = [np.asarray(forces[t]) for t in hand.tips]

    def task_coords():
        for r, s, p in zip(robots, states, placements, strict=True):
            r.task_coordinates(s, p)

    def checks():
        as_finite_vector("q", q, model.nq)
        as_finite_vector("dq", dq, model.nv)
        for f in F:
            as_finite_vector("force", f, 3)

    def cholesky():
        pin.cholesky.decompose(model, data)
        pin.cholesky.computeMinv(model, data)

    parts = (
        (f"RobotModel.update_frames ({n} frames)", lambda: robots[0].update_frames(q, dq, ids)),
        ("  of which pin.computeAllTerms", lambda: pin.computeAllTerms(model, data, q, dq)),
        ("  of which pin.cholesky (M_q^-1)", cholesky),
        (f"{n} x RobotModel.task_coordinates", task_coords),
        ("DampedInverse.solve(J 12x16, W_inv=M_q^-1)", lambda: ctrl.inverse.solve(J, W_inv=M_inv)),
        ("  of which np.linalg.svd(J, compute_uv=False)", lambda: np.linalg.svd(J, False, False)),
        ("input checks (q, dq, 4 forces)", checks),
        ("the whole step", lambda: ctrl.step(q, dq, forces)),
    )  # fmt: skip
    rep.line("the step's parts timed alone (median, µs):")
    out = {}
    for label, fn in parts:
        st = stats_us(time_calls(fn, (), calls, max(calls // 10, 10)))
        out[label] = st["median_us"]
        rep.line(f"  {label:<50s} {st['median_us']:8.2f}")
    rep.data["hand_step_parts_median_us"] = out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.hand", description=__doc__.split("\n")[0]
    )
    p.add_argument("--calls", type=int, default=5000, help="timed step calls (>= 1)")
    p.add_argument("--duration", type=float, default=2.0, help="closed loop, simulated s")
    p.add_argument("--profile", action="store_true", help="cProfile the step")
    p.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.calls < 1 or not args.duration > 0.0:
        raise SystemExit("--calls must be >= 1 and --duration > 0")
    rep = Report()
    rep.machine()
    rep.line(f"load average at start (1, 5, 15 min): {rep.data['load_average_start']}")
    bench_step(rep, args.calls)
    bench_closed_loop(rep, args.duration)
    if args.profile:
        bench_parts(rep, min(args.calls, 2000))
        profile_step(rep)
    rep.data["load_average_end"] = load_average()
    rep.line(f"load average at end: {rep.data['load_average_end']}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rep.data, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
