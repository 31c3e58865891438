"""Parameter sweeps: many closed-loop runs, in parallel, as one table of metrics.

A sweep is a list of :class:`RunSpec` (scenario x error kind x error size x controller x
seed), made by :func:`grid` (the full Cartesian product) or :func:`sample` (a seeded
random sample of it). :func:`sweep` runs them on any :class:`concurrent.futures.Executor`
and returns one row (a ``dict``) per run, in the order of the specs; :func:`write_csv`
writes the rows.

- Default executor: a local :class:`~concurrent.futures.ProcessPoolExecutor` with one
  worker per core (``os.cpu_count()``).
- A cluster: pass ``distributed.Client(...).get_executor()`` (dask.distributed); the runs
  only need this package importable on the workers.
- A run that fails (bad parameters, a numerical error, a worker that died) is a row with
  its ``error`` column set (``"ParameterError: ..."``) and empty metrics; it is never lost.

Each run is built by the scenario machinery (:func:`sim.paper.section4.get_scenario`, then
``dataclasses.replace(scenario, errors=...)``) so a sweep row and ``maxwell-sim run``
simulate the same thing. The injected error *replaces* the scenario's own errors (the
paper's Fig. 10 reading: one error at a time).

Error sizes are relative fractions for every kind (0.2 = +20%):

- ``mass``, ``com``, ``length``, ``radius``: :class:`~sim.physics.errors.InjectedError` of that
  fraction on both links.
- ``friction``: a relative error of each link's true viscous friction coefficient
  (0.05 N m s/rad on the finger), passed on as the absolute offset
  ``size * 0.05`` N m s/rad; the paper's -0.01 is size -0.2.
- ``none``: the controller's model is exact (no size: run once, at size 0).
- ``scenario``: the scenario's own errors, unchanged (no size: run once, at size 0).
- ``random``: every kind above, uniform in ``[-size, size]`` per kind and link, drawn by
  :func:`sim.physics.errors.random_errors` from ``numpy.random.default_rng(seed)``.

For the deterministic kinds the seed only labels a repetition.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from maxwell_control import ParameterError
from sim.loop.metrics import deviation_metrics
from sim.paper.section4 import CONTROLLERS, Scenario, get_scenario
from sim.physics.errors import KINDS, InjectedError, random_errors
from sim.physics.finger import FingerParameters
from sim.view.progress import Progress

#: Error kinds a sweep understands (see the module docstring).
SWEEP_KINDS = (*KINDS, "none", "scenario", "random")
#: Scalar metric columns of a row, in CSV order (mm, fraction, s).
METRIC_COLUMNS = (
    "max_dev_mm",
    "rms_dev_mm",
    "max_dev_true_mm",
    "final_x_m",
    "final_y_m",
    "final_true_x_m",
    "final_true_y_m",
    "predicted_final_x_m",
    "predicted_final_y_m",
    "saturated_fraction",
    "duration_s",
)
SPEC_COLUMNS = ("index", "scenario", "error_kind", "error_size", "controller", "seed")
COLUMNS = (*SPEC_COLUMNS, *METRIC_COLUMNS, "errors", "wall_s", "error")


#: Error kinds whose size means nothing (see the module docstring).
SIZELESS_KINDS = ("none", "scenario")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes:
        scenario: Scenario key, e.g. ``"fig10/friction"`` (see ``maxwell-sim list``).
        error_kind: One of :data:`SWEEP_KINDS`.
        error_size: Relative error, fraction (0.2 = +20%); see the module docstring.
        controller: ``"nominal"`` or ``"ipl"``.
        seed: Seed of the run's random draws (``random`` kind); a label otherwise.
        duration: Simulated time, s; None keeps the scenario's.
    """

    scenario: str
    error_kind: str
    error_size: float
    controller: str
    seed: int = 0
    duration: float | None = None

    def __post_init__(self) -> None:
        if self.error_kind not in SWEEP_KINDS:
            raise ParameterError("error_kind", self.error_kind, f"must be one of {SWEEP_KINDS}")
        if self.controller not in CONTROLLERS:
            raise ParameterError("controller", self.controller, f"must be one of {CONTROLLERS}")
        if not math.isfinite(self.error_size):
            raise ParameterError("error_size", self.error_size, "must be finite")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ParameterError("duration", self.duration, "must be finite and > 0 s")


def injected_errors(
    kind: str, size: float, true_params: FingerParameters, seed: int = 0
) -> tuple[InjectedError, ...] | None:
    """The controller-model errors of one sweep point; None means "the scenario's own".

    Args:
        kind: One of :data:`SWEEP_KINDS`.
        size: Relative error, fraction (friction: of each link's true coefficient).
        true_params: The true finger, for the friction coefficients (N m s/rad).
        seed: Seed of the ``random`` kind's generator.
    """
    if kind == "scenario":
        return None
    if kind == "none":
        return ()
    if kind == "random":
        rng = np.random.default_rng(seed)
        n_links = len(true_params.links)
        draws = random_errors(rng, kinds=KINDS, max_fraction=abs(size), n_links=n_links)
        return tuple(draws)
    if kind == "friction":
        return tuple(
            InjectedError("friction", size * link.viscous_friction, (i,))
            for i, link in enumerate(true_params.links)
        )
    return (InjectedError(kind, size),)


def build_scenario(spec: RunSpec) -> Scenario:
    """The scenario of one run: ``get_scenario`` with the spec's errors and duration."""
    base = get_scenario(spec.scenario)
    changes: dict[str, Any] = {}
    errors = injected_errors(spec.error_kind, spec.error_size, base.true_params, spec.seed)
    if errors is not None:
        changes["errors"] = errors
    if spec.duration is not None:
        changes["duration"] = spec.duration
    return dataclasses.replace(base, **changes)


def _spec_row(index: int, spec: RunSpec) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(COLUMNS, None)
    row.update(
        index=index,
        scenario=spec.scenario,
        error_kind=spec.error_kind,
        error_size=spec.error_size,
        controller=spec.controller,
        seed=spec.seed,
        error="",
    )
    return row


def _flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    out = {k: metrics[k] for k in ("max_dev_mm", "rms_dev_mm", "max_dev_true_mm")}
    for name in ("final", "final_true", "predicted_final"):
        x, y = metrics[f"{name}_m"][:2]
        out[f"{name}_x_m"], out[f"{name}_y_m"] = x, y
    out["saturated_fraction"] = metrics["saturated_fraction"]
    out["duration_s"] = metrics["duration_s"]
    return out


def run_spec(spec: RunSpec, index: int = 0) -> dict[str, Any]:
    """Simulate one spec; a failure becomes the row's ``error`` column, never an exception."""
    row = _spec_row(index, spec)
    t0 = time.perf_counter()
    try:
        scenario = build_scenario(spec)
        row["errors"] = " ".join(
            f"{e.label()}@{'all' if e.links is None else ','.join(map(str, e.links))}"
            for e in scenario.errors
        )
        result = scenario.run(spec.controller)
        row.update(_flat_metrics(deviation_metrics(result, np.diag(scenario.C_d))))
    except Exception as exc:  # a failed run is data: report it in the table
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=4)
    row["wall_s"] = time.perf_counter() - t0
    return row


def _as_list(name: str, values) -> list:
    out = list(values)
    if not out:
        raise ParameterError(name, values, "must not be empty")
    return out


def grid(
    scenarios: Sequence[str],
    kinds: Sequence[str],
    sizes: Sequence[float],
    controllers: Sequence[str] = CONTROLLERS,
    seeds: Sequence[int] = (0,),
    duration: float | None = None,
) -> list[RunSpec]:
    """Every combination of scenario x kind x size x controller x seed (in that order);
    a kind that takes no size (:data:`SIZELESS_KINDS`) once, at size 0.

    Sizes are relative fractions (see the module docstring); duration in s (None: the
    scenario's). Unknown scenarios raise :class:`ParameterError` here, before any run.
    """
    scenarios = _as_list("scenarios", scenarios)
    for key in scenarios:
        get_scenario(key)
    sizes = [float(e) for e in _as_list("sizes", sizes)]
    controllers, seeds = _as_list("controllers", controllers), _as_list("seeds", seeds)
    return [
        RunSpec(s, k, e, c, int(seed), duration)
        for s in scenarios
        for k in _as_list("kinds", kinds)
        for e in ([0.0] if k in SIZELESS_KINDS else sizes)
        for c in controllers
        for seed in seeds
    ]


def sample(
    n: int,
    rng: np.random.Generator,
    scenarios: Sequence[str],
    kinds: Sequence[str],
    size_range: tuple[float, float] = (-0.4, 0.4),
    controllers: Sequence[str] = CONTROLLERS,
    duration: float | None = None,
) -> list[RunSpec]:
    """``n`` random specs: scenario, kind and controller uniform over the choices, size
    uniform in ``size_range`` (fractions), seed a fresh draw; ``rng`` seeded by the caller.
    """
    if not isinstance(rng, np.random.Generator):
        raise ParameterError("rng", rng, "must be a numpy.random.Generator")
    if not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError("n", n, "must be a positive integer")
    lo, hi = (float(v) for v in size_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParameterError("size_range", size_range, "must be finite with low <= high")
    scenarios = _as_list("scenarios", scenarios)
    for key in scenarios:
        get_scenario(key)
    kinds, controllers = _as_list("kinds", kinds), _as_list("controllers", controllers)
    out = []
    for _ in range(int(n)):
        out.append(
            RunSpec(
                scenarios[int(rng.integers(len(scenarios)))],
                kind := kinds[int(rng.integers(len(kinds)))],
                0.0 if kind in SIZELESS_KINDS else float(rng.uniform(lo, hi)),
                controllers[int(rng.integers(len(controllers)))],
                int(rng.integers(2**31 - 1)),
                duration,
            )
        )
    return out


class _BarReport:
    """``progress(done, failed)`` (cumulative counts) drawn on a :class:`Progress` bar."""

    def __init__(self, bar: Progress) -> None:
        self.bar = bar

    def __call__(self, done: int, failed: int) -> None:
        self.bar.update(done - self.bar.done, failed - self.bar.failed)


def sweep(
    specs: Iterable[RunSpec],
    executor: Executor | None = None,
    progress: bool | Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every spec and return one row per spec, in the order given.

    Args:
        specs: The runs (from :func:`grid` or :func:`sample`).
        executor: Where to run them. None: a local process pool with one worker per core,
            shut down at the end. Any other executor (e.g. dask.distributed's
            ``Client.get_executor()``) is used as given and left open.
        progress: True/False force the terminal progress bar on/off; None shows it when
            stdout and stderr are terminals (:class:`sim.view.progress.Progress`); a
            callable is called as ``progress(done, failed)``.

    Returns:
        Rows with the columns of :data:`COLUMNS`; a failed run has ``error`` set and its
        metrics None (a worker that died or a result that could not be sent back
        included).
    """
    specs = list(specs)
    for s in specs:
        if not isinstance(s, RunSpec):
            raise ParameterError("specs", s, "every item must be a RunSpec")
    bar = None if callable(progress) else Progress(len(specs), enabled=progress)
    report = progress if callable(progress) else _BarReport(bar)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
    rows: list[dict[str, Any] | None] = [None] * len(specs)
    try:
        futures: dict[Future, int] = {}
        for i, spec in enumerate(specs):
            try:
                futures[executor.submit(run_spec, spec, i)] = i
            except Exception as exc:  # e.g. a broken pool: record, go on
                rows[i] = _failed_row(i, spec, exc)
        done = sum(r is not None for r in rows)
        failed = done
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                rows[i] = fut.result()
            except Exception as exc:  # the worker died or the result was lost
                rows[i] = _failed_row(i, specs[i], exc)
            done += 1
            failed += bool(rows[i]["error"])
            report(done, failed)
    finally:
        if bar is not None:
            bar.close()
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    return [r for r in rows if r is not None]


def _failed_row(index: int, spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    row = _spec_row(index, spec)
    row["error"] = f"{type(exc).__name__}: {exc}"
    return row


def write_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write rows to CSV: the :data:`COLUMNS` first, then any other keys (sorted)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    extra = sorted({k for r in rows for k in r} - set(COLUMNS))
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[*COLUMNS, *extra])
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return path


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a CSV written by :func:`write_csv`; numeric columns back to float/int."""
    ints = {"index", "seed"}
    floats = {"error_size", "wall_s", *METRIC_COLUMNS}
    out = []
    with Path(path).open(newline="") as fh:
        for r in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in r.items():
                if k in ints:
                    row[k] = int(v)
                elif k in floats:
                    row[k] = float(v) if v != "" else None
                else:
                    row[k] = v
            out.append(row)
    return out


# -- command line: ``maxwell-sim sweep`` (registered by sim/cli.py) --------------------
def add_parser(sub) -> None:
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    from sim.cli import duration_seconds, positive_float, positive_int
    from sim.studies.robustness import ROBUSTNESS_KINDS, ROBUSTNESS_SCENARIO

    p = sub.add_parser(
        "sweep",
        help="run a grid or a random sample of error sizes; write sweep.csv (and a figure)",
        description="Run scenario x error kind x error size x controller x seed in parallel; "
        "write sweep.csv (one row per run) and robustness.png. Defaults: the robustness "
        "figure (Fig. 10 as curves), 90 runs. Error sizes are relative for every kind, "
        "friction included (-0.2 = -20% of the true 0.05 N m s/rad, the paper's -0.01).",
    )
    p.add_argument(
        "--scenario", nargs="+", default=[ROBUSTNESS_SCENARIO], metavar="KEY",
        help=f"Section 4 scenario keys (default: {ROBUSTNESS_SCENARIO})",
    )  # fmt: skip
    p.add_argument(
        "--kinds", nargs="+", default=list(ROBUSTNESS_KINDS), choices=SWEEP_KINDS,
        metavar="KIND",
        help=f"error kinds, of {', '.join(SWEEP_KINDS)} (default: {' '.join(ROBUSTNESS_KINDS)})",
    )  # fmt: skip
    p.add_argument(
        "--sizes", nargs="+", type=float, default=None, metavar="FRACTION",
        help="relative error sizes, fractions (default: -0.4 ... 0.4 in steps of 0.1; 0 when "
        "every kind is none or scenario, which take no size)",
    )  # fmt: skip
    p.add_argument(
        "--controllers", nargs="+", default=list(CONTROLLERS), choices=CONTROLLERS,
        help="controllers (default: nominal ipl)",
    )  # fmt: skip
    p.add_argument(
        "--seeds", nargs="+", type=int, default=None,
        help="seeds of the grid, labels of repetitions (a fixed error kind repeats "
        "exactly; default: 0); not with --sample",
    )  # fmt: skip
    p.add_argument(
        "--sample", type=positive_int, default=None, metavar="N",
        help="N random specs (sizes uniform between min and max of --sizes) instead of the "
        "grid (default: the grid)",
    )  # fmt: skip
    p.add_argument(
        "--seed", type=int, default=None,
        help="seed of --sample's generator (default: 0); only with --sample",
    )  # fmt: skip
    p.add_argument(
        "--duration", type=duration_seconds, default=None, metavar="SECONDS",
        help="simulated time per run, s, >= 0.001 (default: the scenario's, 8 s)",
    )  # fmt: skip
    p.add_argument(
        "--jobs", type=positive_int, default=None,
        help="local worker processes, >= 1 (default: the number of cores)",
    )  # fmt: skip
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="run on a dask.distributed scheduler (tcp://host:8786), not local processes "
        "(default: local processes)",
    )  # fmt: skip
    p.add_argument(
        "--scheduler-timeout", type=positive_float, default=None, metavar="SECONDS",
        help="how long to try to reach --scheduler, s (default: 10); only with --scheduler",
    )  # fmt: skip
    p.add_argument(
        "--out", type=Path, default=Path("out/sweep"),
        help="output folder, created if missing (default: out/sweep)",
    )  # fmt: skip
    p.add_argument("--no-figure", action="store_true", help="do not write robustness.png")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def _sizes(given: list[float] | None, kinds: list[str]) -> list[float]:
    """``--sizes``, or its default; ParameterError when every kind would ignore them."""
    from sim.studies.robustness import ROBUSTNESS_SIZES

    sizeless = all(k in SIZELESS_KINDS for k in kinds)
    if given is None:
        return [0.0] if sizeless else list(ROBUSTNESS_SIZES)
    if sizeless:
        raise ParameterError(
            "--sizes", " ".join(map(str, given)),
            f"--kinds {' '.join(kinds)}: none of them takes a size (each runs once, at size "
            "0), so --sizes would be ignored; leave it out",
        )  # fmt: skip
    return given


def _no_figure_reason(specs: Sequence[RunSpec]) -> str:
    """Why robustness.png cannot be drawn from ``specs`` ("" when it can)."""
    scenarios = sorted({s.scenario for s in specs})
    if len(scenarios) > 1:
        return (
            f"it shows one scenario, --scenario gave {len(scenarios)} ({' '.join(scenarios)}); "
            "sweep.csv has every run"
        )
    if all(s.error_kind in SIZELESS_KINDS for s in specs):
        kinds = " ".join(sorted({s.error_kind for s in specs}))
        return f"--kinds {kinds} take no error size: there is no curve; sweep.csv has the runs"
    if len({s.error_size for s in specs if s.error_kind not in SIZELESS_KINDS}) < 2:
        return "a curve needs at least two error sizes; this sweep has one (--sizes)"
    return ""


def main(args) -> int:
    """Run ``maxwell-sim sweep``; returns the exit code (1 when any run failed).

    Raises:
        ParameterError: a flag given without the one it qualifies (``--seed`` without
            ``--sample``, ``--seeds`` with it, ``--scheduler-timeout`` without
            ``--scheduler``): it would be ignored.
    """
    for flag, value, needs, ok in (
        ("--seed", args.seed, "--sample", args.sample is not None),
        ("--seeds", args.seeds, "no --sample (the grid)", args.sample is None),
        ("--scheduler-timeout", args.scheduler_timeout, "--scheduler", args.scheduler is not None),
    ):
        if value is not None and not ok:
            raise ParameterError(flag, value, f"applies only with {needs}; it would be ignored")
    sizes = _sizes(args.sizes, args.kinds)
    seeds = [0] if args.seeds is None else args.seeds
    timeout = 10.0 if args.scheduler_timeout is None else args.scheduler_timeout
    if args.sample is not None:
        specs = sample(
            args.sample, np.random.default_rng(0 if args.seed is None else args.seed),
            args.scenario, args.kinds,
            (min(sizes), max(sizes)), args.controllers, args.duration,
        )  # fmt: skip
    else:
        specs = grid(args.scenario, args.kinds, sizes, args.controllers, seeds, args.duration)
    if args.jobs is not None and args.jobs < 1:
        raise ParameterError("jobs", args.jobs, "must be >= 1")
    if args.scheduler and args.jobs is not None:
        raise ParameterError("jobs", args.jobs, "does not apply with --scheduler")
    t0 = time.perf_counter()
    progress = False if args.quiet else None
    if args.scheduler:
        from distributed import Client

        try:
            client = Client(args.scheduler, timeout=timeout)
        except (OSError, ValueError, TypeError) as exc:
            raise ParameterError(
                "scheduler", args.scheduler, f"cannot be reached ({type(exc).__name__}: {exc})"
            ) from None
        with client:
            rows = sweep(specs, client.get_executor(), progress)
    elif args.jobs is not None:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            rows = sweep(specs, pool, progress)
    else:
        rows = sweep(specs, None, progress)
    wall = time.perf_counter() - t0
    path = write_csv(rows, args.out / "sweep.csv")
    written = [path]
    no_figure = "--no-figure" if args.no_figure else _no_figure_reason(specs)
    if not no_figure:
        from sim.studies.robustness import robustness_figure
        from sim.view import plots

        written.append(plots.save(robustness_figure(rows), args.out / "robustness.png"))
    failed = [r for r in rows if r["error"]]
    if not args.quiet:
        print(f"{len(rows)} runs in {wall:.1f} s ({len(rows) / wall:.2f} runs/s), "
              f"{len(failed)} failed; wrote {', '.join(map(str, written))}")  # fmt: skip
        if no_figure and not args.no_figure:
            print(f"no figure (robustness.png): {no_figure}")
        for r in failed[:10]:
            print(f"  failed: {r['scenario']} {r['error_kind']}{r['error_size']:+g} "
                  f"{r['controller']}: {r['error']}")  # fmt: skip
    return 1 if failed else 0
