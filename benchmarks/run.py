"""What is measured, how, and where it is written.

``python -m benchmarks [--json PATH] [--quick] [--only GROUP ...] [--repeats N]``

Groups (all by default):

- ``control``: one :meth:`PlasticDeformationController.step` (median and 99th percentile,
  µs) for the finger, nominal and with IPL (the Fig. 5 controller), for a UR5 with a 3-D
  position task and a Panda (fingers locked, 7 DoF) with a 6-D task. A case the library
  cannot build yet is printed as ``not available yet: <reason>``.
- ``floor``: where a control step's time goes, for the finger (IPL), the Panda (6-D) and
  the Allegro hand (4 x 3 rows): the step's median; the median of the Pinocchio calls the
  step makes, timed alone (``computeAllTerms``, the Cholesky factorisation and M_q^-1,
  each frame's Jacobian, classical acceleration and placement); of those plus the two
  LAPACK calls of the generalised inverse (the SVD of J and the inverse of
  ``J M_q^-1 J^T``; the finger's 2x2 law has none); and the function calls one step
  makes as cProfile counts them (Python functions and numpy's built-in functions and
  methods; operators such as ``@`` and Pinocchio's calls are not counted). The rest of the
  step is the own overhead of those calls and of the operators. For the Panda and the
  Allegro also the law alone (:mod:`benchmarks.lean`: the same torque, tested, with no
  input check, no record and no reference step): how fast eq. 12 can be in numpy here.
- ``rk4``: one reference step: the textbook :func:`maxwell_control.deformation.rk4_step`
  and the cached linear map ``Phi s + Gamma F`` the controller uses (µs).
- ``plant``: one plant sub-step (:meth:`sim.physics.plant.Plant.step` over one sub-step, with
  and without the external force), µs: 0.5 ms semi-implicit Euler (the default, Section
  5's plant) and 1 ms trapezoidal (Section 4's plant, one sub-step per control period).
- ``closed_loop``: the Fig. 5 case (8 s simulated, nominal and IPL, as ``maxwell-sim run``
  does it, logging included), ms of wall time per simulated second.
- ``reproduce``: wall time of ``maxwell-sim reproduce``, s, in a subprocess: the Section 4
  set (``--only fig5 fig7 fig8 fig9 fig10``: its 22 runs and figures) and the default
  command (Section 4, Section 5 and the hand together).
- ``sweep``: throughput of :func:`sim.studies.sweep.sweep` on a local process pool with 1 and 2
  workers (runs/s, from the best of the repeats) and their ratio, repeated and interleaved
  (1, 2, 1, 2, ...), each repeat with the CPU share other processes took meanwhile.
- ``hand``: one step of the Allegro hand's controller (4 fingertips x 3 rows, IPL) and
  its closed loop's real-time factor (:mod:`benchmarks.hand`, which also profiles it).

Method: ``time.perf_counter_ns`` around each call (the timer's own cost is printed),
a warm-up before timing, many repetitions, the garbage collector left on (as in a real
loop). The machine's load average is printed before and after: numbers from a loaded
machine are slower and the sweep ratio lower.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

GROUPS = ("control", "floor", "rk4", "plant", "closed_loop", "reproduce", "sweep", "hand")
ROOT = Path(__file__).resolve().parent.parent


# -- machine ----------------------------------------------------------------------------
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "maxwell_control": importlib.metadata.version("maxwell-control"),
    }


def cpu_idle_fraction(seconds: float = 2.0) -> float | None:
    """Fraction of all cores' time that was idle over the next ``seconds`` (/proc/stat)."""

    def sample() -> tuple[int, int] | None:
        try:
            fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
        except OSError:
            return None
        ticks = [int(v) for v in fields]
        return sum(ticks), ticks[3] + ticks[4]  # idle + iowait

    a = sample()
    time.sleep(seconds)
    b = sample()
    if a is None or b is None or b[0] == a[0]:
        return None
    return (b[1] - a[1]) / (b[0] - a[0])


def load_average() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()] if hasattr(os, "getloadavg") else []


# -- timing -----------------------------------------------------------------------------
def time_calls(fn: Callable, args: tuple, n: int, warmup: int) -> np.ndarray:
    """Wall time of ``n`` calls of ``fn(*args)``, ns each, after ``warmup`` untimed calls."""
    now = time.perf_counter_ns
    for _ in range(warmup):
        fn(*args)
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        t0 = now()
        fn(*args)
        out[i] = now() - t0
    return out


def timer_overhead_ns(n: int = 20000) -> float:
    now = time.perf_counter_ns
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        t0 = now()
        out[i] = now() - t0
    return float(np.median(out))


def stats_us(ns: np.ndarray) -> dict[str, float]:
    us = ns / 1e3
    return {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(np.mean(us)),
        "min_us": float(np.min(us)),
        "n": int(len(us)),
    }


class Report:
    """Prints each line as it is measured and keeps everything for the JSON file."""

    def __init__(self) -> None:
        self.data: dict[str, Any] = {}

    def line(self, text: str) -> None:
        print(text, flush=True)

    def timing(self, key: str, label: str, st: dict[str, float]) -> None:
        self.data[key] = st
        self.line(
            f"{label:<44s} median {st['median_us']:9.2f} µs   p99 {st['p99_us']:9.2f} µs"
            f"   (n={st['n']})"
        )

    def machine(self) -> None:
        """Record and print the machine (:func:`machine_info`) and the load at the start."""
        info = machine_info()
        self.data["machine"] = info
        self.line(
            f"machine: {info['cpu']}, {info['cores']} cores ({info['usable_cores']} usable), "
            f"{info['platform']}; Python {info['python']}, numpy {info['numpy']}, "
            f"pinocchio {info['pinocchio']}"
        )
        self.data["load_average_start"] = load_average()

    def unavailable(self, key: str, label: str, reason: str) -> None:
        self.data[key] = {"available": False, "reason": reason}
        self.line(f"{label:<44s} not available yet: {reason}")


# -- robots -----------------------------------------------------------------------------
def example_robot_urdf(relative: str) -> Path:
    """A URDF shipped by the example-robot-data distribution (found via its metadata)."""
    dist = importlib.metadata.distribution("example-robot-data")
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}"))
    if not path.is_file():
        raise FileNotFoundError(f"{relative} not in example-robot-data {dist.version}")
    return path


def ur5_case():
    """UR5, 3-D position task at ``tool0``, IPL; returns (controller, q, dq, F)."""
    from maxwell_control import MaxwellModel, PlasticDeformationController, RobotModel

    model = pin.buildModelFromUrdf(str(example_robot_urdf("ur_description/urdf/ur5_robot.urdf")))
    robot = RobotModel(model, "tool0", ("x", "y", "z"), source="ur5_robot.urdf")
    deformation = MaxwellModel([0.5] * 3, [100.0] * 3, [2.0] * 3, dim=3)
    ctrl = PlasticDeformationController(robot, deformation, dt=1e-3, ipl=True)
    q = np.array([0.0, -1.0, 1.2, -1.7, -1.57, 0.0])
    return ctrl, q, np.full(6, 0.05), np.array([0.2, 0.2, 0.1])


def panda_case():
    """Panda (finger joints locked, 7 DoF), 6-D task at ``panda_hand_tcp``, IPL."""
    from maxwell_control import MaxwellModel, PlasticDeformationController, RobotModel

    full = pin.buildModelFromUrdf(str(example_robot_urdf("panda_description/urdf/panda.urdf")))
    lock = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, lock, pin.neutral(full))
    rows = ("x", "y", "z", "rx", "ry", "rz")
    robot = RobotModel(model, "panda_hand_tcp", rows, source="panda.urdf")
    deformation = MaxwellModel([0.5] * 6, [100.0] * 6, [2.0] * 6, dim=6)
    ctrl = PlasticDeformationController(robot, deformation, dt=1e-3, ipl=True)
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    return ctrl, q, np.full(7, 0.05), np.array([0.2, 0.2, 0.1, 0.01, 0.0, 0.0])


def finger_case(controller: str):
    from sim.paper.section4 import get_scenario

    ctrl, _ = get_scenario("fig5/friction").build(controller)
    q = np.array(get_scenario("fig5/friction").q0) + np.array([0.05, -0.08])
    return ctrl, q, np.array([0.1, -0.2]), np.array([0.2, 0.2])


def finger_nominal_case():
    """The Fig. 5 finger controller, nominal (eq. 9), at a pose near q0, moving."""
    return finger_case("nominal")


def finger_ipl_case():
    """The Fig. 5 finger controller with IPL (eq. 12)."""
    return finger_case("ipl")


# -- groups -----------------------------------------------------------------------------
def bench_control(rep: Report, n: int, warmup: int) -> None:
    cases = [
        ("control_finger_nominal", "control step, finger nominal (2-D)", finger_nominal_case),
        ("control_finger_ipl", "control step, finger IPL (2-D)", finger_ipl_case),
        ("control_ur5_3d", "control step, UR5 IPL (3-D)", ur5_case),
        ("control_panda_6d", "control step, Panda IPL (6-D)", panda_case),
    ]
    for key, label, make in cases:
        try:
            ctrl, q, dq, F = make()
            ctrl.reset(q)
            ctrl.step(q, dq, F)
        except Exception as exc:  # the API does not support this case (yet)
            rep.unavailable(key, label, f"{type(exc).__name__}: {exc}")
            continue
        rep.timing(key, label, stats_us(time_calls(ctrl.step, (q, dq, F), n, warmup)))


def _pinocchio_calls(robot, frame_ids, q, dq, cholesky: bool) -> Callable[[], None]:
    """The Pinocchio calls of one step of a controller on ``robot`` (a RobotModel)."""
    model, data = robot.model, robot.model.createData()
    lwa = pin.LOCAL_WORLD_ALIGNED

    def calls() -> None:
        pin.computeAllTerms(model, data, q, dq)
        if cholesky:
            pin.cholesky.decompose(model, data)
            pin.cholesky.computeMinv(model, data)
        for fid in frame_ids:
            pin.getFrameJacobian(model, data, fid, lwa)
            pin.getFrameClassicalAcceleration(model, data, fid, lwa)
            data.oMf[fid].translation  # noqa: B018 (the placement read, as the step does)

    return calls


def _with_lapack(pin_calls: Callable[[], None], J: np.ndarray, A: np.ndarray) -> None:
    pin_calls()
    np.linalg.svd(J, compute_uv=False)
    np.linalg.inv(A)


def _calls_per_step(step: Callable, args: tuple, steps: int = 500) -> float:
    import cProfile
    import pstats

    prof = cProfile.Profile()
    prof.enable()
    for _ in range(steps):
        step(*args)
    prof.disable()
    return pstats.Stats(prof).total_calls / steps


def bench_floor(rep: Report, n: int, warmup: int) -> None:
    from benchmarks.hand import allegro_case
    from benchmarks.lean import lean_hand_law, lean_single_law

    ctrl, q, dq, F = finger_ipl_case()
    ctrl.reset(q)
    cases = [("finger", "finger IPL (2x2 law)", ctrl, (q, dq, F), [ctrl.robot.frame_id], None)]
    ctrl, q, dq, F = panda_case()
    ctrl.reset(q)
    z6 = np.zeros(6)  # the reference at rest, as after the reset
    lean = (lean_single_law(ctrl, q), (q, dq, F, z6, z6, z6, np.zeros(3)))
    cases.append(("panda", "Panda IPL (6-D)", ctrl, (q, dq, F), [ctrl.robot.frame_id], lean))
    hand, ctrl, q, dq, forces = allegro_case()
    z12, F = np.zeros(12), np.concatenate([forces[f] for f in ctrl.frames])
    lean = (lean_hand_law(ctrl, hand.q0), (q, dq, F, z12, z12, z12))
    cases.append(
        ("allegro", "Allegro 4 x 3", ctrl, (q, dq, forces), [r.frame_id for r in ctrl.robots], lean)
    )
    for key, label, ctrl, args, fids, lean in cases:
        general = lean is not None
        robot = ctrl.robot if hasattr(ctrl, "robot") else ctrl.robots[0]
        pin_calls = _pinocchio_calls(robot, fids, args[0], args[1], general)
        step = stats_us(time_calls(ctrl.step, args, n, warmup))
        alone = stats_us(time_calls(pin_calls, (), n, warmup))
        entry = {
            "step": step,
            "pinocchio": alone,
            "calls_per_step": _calls_per_step(ctrl.step, args),
        }
        text = f"pinocchio {alone['median_us']:6.2f} µs"
        if general:
            ctrl.step(*args)
            if hasattr(ctrl, "robots"):  # the hand keeps its stacked Jacobian
                J = ctrl.last_step.J
            else:
                state = robot.update(args[0], args[1])
                J = robot.task_coordinates(state, ctrl.placement_0).J
            A = J @ J.T  # the size of J M_q^-1 J^T (the inverse's cost does not depend on M_q)

            lapack = stats_us(time_calls(_with_lapack, (pin_calls, J, A), n, warmup))
            entry["pinocchio_and_lapack"] = lapack
            text += f", + SVD and inverse {lapack['median_us']:6.2f} µs"
            entry["lean_law"] = stats_us(time_calls(lean[0], lean[1], n, warmup))
            text += f"; the law alone (benchmarks.lean) {entry['lean_law']['median_us']:6.2f} µs"
        rep.data[f"floor_{key}"] = entry
        rep.line(
            f"{'floor, ' + label:<44s} step {step['median_us']:7.2f} µs; {text}; "
            f"{entry['calls_per_step']:.0f} function calls per step"
        )


def bench_rk4(rep: Report, n: int, warmup: int) -> None:
    from maxwell_control.deformation import rk4_step
    from sim.paper.section4 import get_scenario

    model = get_scenario("fig5/friction").deformation()
    s = np.array([0.01, 0.02, 0.1, 0.05, 0.02, 0.03])
    F = np.array([0.2, 0.2])
    rep.timing(
        "rk4_textbook",
        "reference RK4 step (textbook rk4_step)",
        stats_us(time_calls(rk4_step, (model.derivative, s, F, 1e-3), n, warmup)),
    )
    phi, gamma = model.transition(1e-3)

    def linear_map(s, F):
        return phi @ s + gamma @ F

    rep.timing(
        "rk4_cached_map",
        "reference RK4 step (cached Phi s + Gamma F)",
        stats_us(time_calls(linear_map, (s, F), n, warmup)),
    )


def bench_plant(rep: Report, n: int, warmup: int) -> None:
    from sim.physics.finger import Q_INITIAL, finger_model
    from sim.physics.plant import Plant

    tau = np.array([0.001, -0.001])
    force, zero = np.array([0.2, 0.2, 0.0]), np.zeros(3)
    euler = Plant(finger_model(), dt_sub=5e-4)  # the default (Section 5's scheme)
    trap = Plant(finger_model(), dt_sub=1e-3, integrator="trapezoidal")  # Section 4's
    for key, label, plant, F in (
        ("plant_substep_force", "plant sub-step 0.5 ms Euler, with force", euler, force),
        ("plant_substep_noforce", "plant sub-step 0.5 ms Euler, no force", euler, zero),
        ("plant_substep_trap_force", "plant sub-step 1 ms trapezoidal, with force", trap, force),
        ("plant_substep_trap_noforce", "plant sub-step 1 ms trapezoidal, no force", trap, zero),
    ):
        chunks = []
        h = plant.dt_sub
        plant.reset(Q_INITIAL)
        time_calls(plant.step, (tau, F, h), warmup, 0)
        for _ in range(max(n // 1000, 1)):  # restart now and then so the finger stays near q0
            plant.reset(Q_INITIAL)
            chunks.append(time_calls(plant.step, (tau, F, h), 1000, 0))
        rep.timing(key, label, stats_us(np.concatenate(chunks)))


def bench_closed_loop(rep: Report, repeats: int, duration: float | None) -> None:
    import dataclasses

    from sim.paper.section4 import get_scenario

    s = get_scenario("fig5/friction")
    if duration is not None:
        s = dataclasses.replace(s, duration=duration)
    for c in ("nominal", "ipl"):
        dataclasses.replace(s, duration=0.2).run(c)  # warm-up (imports, caches)
        per_s = []
        for _ in range(repeats):
            t0 = time.perf_counter_ns()
            s.run(c)
            per_s.append((time.perf_counter_ns() - t0) / 1e6 / s.duration)
        st = {
            "median_ms_per_sim_s": float(np.median(per_s)),
            "min_ms_per_sim_s": float(np.min(per_s)),
            "all_ms_per_sim_s": [float(v) for v in per_s],
            "duration_s": s.duration,
        }
        rep.data[f"closed_loop_fig5_{c}"] = st
        rep.line(
            f"{'closed loop Fig. 5, ' + c:<44s} median {st['median_ms_per_sim_s']:9.1f} ms per "
            f"simulated s   min {st['min_ms_per_sim_s']:.1f}   ({repeats} x {s.duration:g} s)"
        )


#: ``maxwell-sim reproduce --only`` these: the Section 4 set (all its scenarios, no Section 5)
SECTION4_NAMES = ("fig5", "fig7", "fig8", "fig9", "fig10")


def bench_reproduce(rep: Report) -> None:
    """Wall time of ``maxwell-sim reproduce``: the Section 4 set, then everything (Sections
    4 and 5, as the command runs by default), each in a fresh subprocess."""
    jobs = min(os.cpu_count() or 1, 4)
    for key, label, extra in (
        ("reproduce_section4", "maxwell-sim reproduce --only fig5..fig10", SECTION4_NAMES),
        ("reproduce", "maxwell-sim reproduce (Sections 4, 5, hand)", ()),
    ):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "sim.cli", "reproduce", "--out", tmp, "--quiet"]
            if extra:
                cmd += ["--only", *extra]
            t0 = time.perf_counter_ns()
            proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
            wall = (time.perf_counter_ns() - t0) / 1e9
        if proc.returncode != 0:
            rep.unavailable(key, label, proc.stderr.strip()[-300:])
            continue
        rep.data[key] = {"wall_s": wall, "jobs": jobs}
        rep.line(f"{label:<44s} wall {wall:9.2f} s  ({jobs} workers)")


class OthersCpu:
    """Share of the machine's CPU that *other* processes used while a block ran.

    ``(busy jiffies of all cores from /proc/stat - this process's and its reaped
    children's CPU time) / (wall time x cores)``; None where /proc/stat is missing.
    """

    def __enter__(self) -> OthersCpu:
        self._t = time.perf_counter()
        self._busy = _busy_seconds()
        self._ours = _our_cpu_seconds()
        self.share: float | None = None
        return self

    def __exit__(self, *exc) -> None:
        wall = time.perf_counter() - self._t
        busy = _busy_seconds()
        if busy is None or self._busy is None or wall <= 0.0:
            return
        ours = _our_cpu_seconds() - self._ours
        others = max(0.0, busy - self._busy - ours)
        self.share = min(1.0, others / (wall * (os.cpu_count() or 1)))


def _busy_seconds() -> float | None:
    try:
        ticks = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    except OSError:
        return None
    idle = ticks[3] + ticks[4]
    return (sum(ticks[:8]) - idle) / os.sysconf("SC_CLK_TCK")


def _our_cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def bench_sweep(rep: Report, repeats: int, runs: int, duration: float) -> None:
    """Interleaved repeats of the same sweep with 1 and 2 workers.

    Each repeat also records the CPU share other processes took meanwhile; the speedup is
    given as the median over all repeats, as best-time ratio (min over min: the usual
    estimate of the uncontended time) and over the quiet pairs (others < 10% in both).
    """
    from sim.studies.sweep import grid, sweep

    sizes = np.linspace(-0.3, 0.3, runs)
    specs = grid(["fig10/friction"], ["friction"], sizes, ["ipl"], (0,), duration)
    times: dict[int, list[float]] = {1: [], 2: []}
    others: dict[int, list[float | None]] = {1: [], 2: []}
    for _ in range(repeats):
        for workers in (1, 2):
            with OthersCpu() as load:
                t0 = time.perf_counter_ns()
                with ProcessPoolExecutor(max_workers=workers) as pool:
                    rows = sweep(specs, pool, progress=False)
                times[workers].append((time.perf_counter_ns() - t0) / 1e9)
            others[workers].append(load.share)
            failed = [r for r in rows if r["error"]]
            if failed:
                raise RuntimeError(f"sweep benchmark run failed: {failed[0]['error']}")
    ratios = [a / b for a, b in zip(times[1], times[2], strict=True)]
    quiet = [
        r
        for r, o1, o2 in zip(ratios, others[1], others[2], strict=True)
        if o1 is not None and o2 is not None and max(o1, o2) < 0.10
    ]
    out = {
        "runs": len(specs),
        "duration_s": duration,
        "wall_s_1_worker": times[1],
        "wall_s_2_workers": times[2],
        "others_cpu_share_1_worker": others[1],
        "others_cpu_share_2_workers": others[2],
        "runs_per_s_1_worker": float(len(specs) / np.min(times[1])),
        "runs_per_s_2_workers": float(len(specs) / np.min(times[2])),
        "speedup_each": ratios,
        "speedup_median": float(np.median(ratios)),
        "speedup_best_times": float(np.min(times[1]) / np.min(times[2])),
        "speedup_quiet_pairs": quiet,
    }
    rep.data["sweep"] = out

    def each(w: int) -> str:
        return ", ".join(
            f"{t:.2f}" + ("" if o is None else f" [{100 * o:.0f}%]")
            for t, o in zip(times[w], others[w], strict=True)
        )

    rep.line(
        f"{'sweep, 1 worker':<44s} {out['runs_per_s_1_worker']:9.2f} runs/s   "
        f"({len(specs)} runs of {duration:g} s simulated; wall s [others' CPU share]: {each(1)})"
    )
    rep.line(
        f"{'sweep, 2 workers':<44s} {out['runs_per_s_2_workers']:9.2f} runs/s   "
        f"(wall s [others' CPU share]: {each(2)})"
    )
    quiet_text = ", ".join(f"{r:.2f}" for r in quiet) if quiet else "none"
    rep.line(
        f"{'sweep speedup 2 vs 1 workers':<44s} best times {out['speedup_best_times']:.2f}x, "
        f"median {out['speedup_median']:.2f}x (each: "
        + ", ".join(f"{r:.2f}" for r in ratios)
        + f"); quiet pairs (others < 10%): {quiet_text}"
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    p.add_argument(
        "--json", type=Path, default=Path("out/benchmarks.json"), help="where to write results"
    )
    p.add_argument("--only", nargs="+", choices=GROUPS, default=list(GROUPS), help="groups to run")
    p.add_argument("--quick", action="store_true", help="few repetitions (a smoke run)")
    p.add_argument("--repeats", type=int, default=3, help="repeats of closed loop and sweep")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    rep = Report()
    rep.machine()
    idle = cpu_idle_fraction()
    rep.data["cpu_idle_before_start"] = idle
    overhead = timer_overhead_ns()
    rep.data["timer_overhead_ns"] = overhead
    idle_text = "unknown" if idle is None else f"{100 * idle:.0f}%"
    rep.line(
        f"load average at start (1, 5, 15 min): {rep.data['load_average_start']}; "
        f"CPU idle over the 2 s before: {idle_text}; "
        f"perf_counter_ns overhead {overhead:.0f} ns (included in every µs below)"
    )
    n, warmup = (2000, 200) if args.quick else (20000, 2000)
    repeats = 1 if args.quick else max(args.repeats, 1)
    t0 = time.perf_counter()
    if "control" in args.only:
        bench_control(rep, n, warmup)
    if "floor" in args.only:
        bench_floor(rep, n, warmup)
    if "rk4" in args.only:
        bench_rk4(rep, n, warmup)
    if "plant" in args.only:
        bench_plant(rep, n, warmup)
    if "closed_loop" in args.only:
        bench_closed_loop(rep, repeats, 0.5 if args.quick else None)
    if "reproduce" in args.only:
        bench_reproduce(rep)
    if "sweep" in args.only:
        if args.quick:
            bench_sweep(rep, 1, 4, 0.2)
        else:
            bench_sweep(rep, max(repeats, 5), 16, 1.0)
    if "hand" in args.only:
        from benchmarks.hand import bench_closed_loop as bench_hand_loop
        from benchmarks.hand import bench_step as bench_hand_step

        bench_hand_step(rep, 500 if args.quick else 5000)
        bench_hand_loop(rep, 0.2 if args.quick else 2.0)
    rep.data["load_average_end"] = load_average()
    idle_end = cpu_idle_fraction()
    rep.data["cpu_idle_after_end"] = idle_end
    rep.data["benchmark_wall_s"] = time.perf_counter() - t0
    rep.line(
        f"load average at end: {rep.data['load_average_end']}; CPU idle over the 2 s after: "
        f"{'unknown' if idle_end is None else f'{100 * idle_end:.0f}%'}; "
        f"benchmark took {rep.data['benchmark_wall_s']:.0f} s"
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(rep.data, indent=2))
    rep.line(f"wrote {args.json}")
    return 0
