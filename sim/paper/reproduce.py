"""Run the paper's Section 4 (and Section 5, sim.paper.section5) and write figures and metrics."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sim.loop.metrics import deviation_metrics
from sim.loop.runner import SimulationResult
from sim.paper.section4 import CONTROLLERS, Scenario, get_scenario, section4_scenarios
from sim.physics.errors import apply_errors
from sim.physics.finger import finger_model
from sim.view import plots

TABLE_COLUMNS = ("scenario", "case", "controller", "max_dev_mm", "rms_dev_mm", "max_dev_true_mm")


def progress_bar(total: int, quiet: bool = False, desc: str = "", stream=None) -> tqdm:
    """A tqdm bar on ``stream`` (stderr) when it is a terminal and not ``quiet``; else silent."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    show = (not quiet) and callable(isatty) and bool(isatty())
    return tqdm(total=total, desc=desc, unit="run", file=stream, disable=not show, leave=True)


def write_html(
    results: dict[tuple[str, str], SimulationResult],
    scenarios: list[Scenario],
    folder: Path,
    quiet: bool = False,
) -> list[Path]:
    """One meshcat HTML animation per scenario (see :func:`sim.view.viewer.write_scenario_html`)."""
    from sim.view.viewer import write_scenario_html

    titles = {s.key: s.title for s in scenarios}
    paths = []
    with progress_bar(len(scenarios), quiet=quiet, desc="html") as bar:
        for s in scenarios:
            sub = {k: r for k, r in results.items() if k[0] == s.key}
            paths += write_scenario_html(sub, titles, folder)
            bar.update(1)
    return paths


def _run_one(key: str, controller: str) -> SimulationResult:
    return get_scenario(key).run(controller)


def run_all(
    scenarios: Iterable[Scenario], jobs: int = 1, progress=None
) -> dict[tuple[str, str], SimulationResult]:
    """Run every (scenario, controller); ``jobs > 1`` uses a process pool."""
    tasks = [(s.key, c) for s in scenarios for c in CONTROLLERS]
    results: dict[tuple[str, str], SimulationResult] = {}
    if jobs <= 1:
        for i, t in enumerate(tasks):
            results[t] = _run_one(*t)
            if progress:
                progress(i + 1, len(tasks))
        return results
    pool: Executor
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {t: pool.submit(_run_one, *t) for t in tasks}
        for i, (t, fut) in enumerate(futures.items()):
            results[t] = fut.result()
            if progress:
                progress(i + 1, len(tasks))
    return results


def record(scenario: Scenario, controller: str, result: SimulationResult) -> dict[str, Any]:
    rec: dict[str, Any] = {
        "scenario": scenario.name,
        "case": scenario.case,
        "controller": controller,
    }
    rec.update(deviation_metrics(result, np.diag(scenario.C_d)))
    return rec


def add_joint_deviation(records, results, scenarios) -> None:
    """Fig. 6's measure: max |q - q_desired| per joint (deg), q_desired the IK of r_c."""
    for s in scenarios:
        if s.name != "fig5":
            continue
        model = finger_model(apply_errors(s.true_params, s.errors))
        q_des = plots.desired_joint_path(model, np.array(s.q0), results[(s.key, "ipl")].r_c_world)
        for rec in records:
            if rec["scenario"] == s.name and rec["case"] == s.case:
                dev = np.abs(results[(s.key, rec["controller"])].q - q_des).max(axis=0)
                rec["max_joint_dev_deg"] = np.degrees(dev).tolist()


def format_table(records: list[dict[str, Any]]) -> str:
    head = (*TABLE_COLUMNS, "final_true_m", "predicted_final_m")
    lines = [" | ".join(head), " | ".join("---" for _ in head)]
    for r in records:
        cells = [str(r[c]) if isinstance(r[c], str) else f"{r[c]:.3f}" for c in TABLE_COLUMNS]
        cells.append("[" + ", ".join(f"{v:.4f}" for v in r["final_true_m"]) + "]")
        cells.append("[" + ", ".join(f"{v:.4f}" for v in r["predicted_final_m"]) + "]")
        lines.append(" | ".join(cells))
    return "\n".join(lines)


def write_figures(
    results: dict[tuple[str, str], SimulationResult], scenarios: list[Scenario], out: Path
) -> list[Path]:
    by_key = {s.key: s for s in scenarios}

    def runs(key: str) -> dict[str, SimulationResult]:
        return {c: results[(key, c)] for c in CONTROLLERS if (key, c) in results}

    paths = []
    if "fig5/friction" in by_key:
        r = runs("fig5/friction")
        paths.append(
            plots.save(plots.trajectory_figure(r, "Fig. 5: friction error"), out / "fig5.png")
        )
        s = by_key["fig5/friction"]
        model = finger_model(apply_errors(s.true_params, s.errors))
        q_des = plots.desired_joint_path(model, np.array(s.q0), r["ipl"].r_c_world)
        np.save(out / "fig6_q_desired.npy", q_des)
        fig = plots.joint_figure(r, q_des, "Fig. 6: joint angles, friction error")
        paths.append(plots.save(fig, out / "fig6.png"))
        paths.append(plots.save(plots.overview_figure(r, q_des), out / "overview.png"))
    cases7 = [
        (k.split("/")[1], runs(k))
        for k in ("fig5/friction", "fig7/mdkd", "fig7/cd4")
        if k in by_key
    ]
    if len(cases7) > 1:
        names = {"friction": "Md=0.5, Kd=100, Cd=2", "mdkd": "Md=2, Kd=1000, Cd=2",
                 "cd4": "Md=2, Kd=1000, Cd=4"}  # fmt: skip
        cases7 = [(names[c], r) for c, r in cases7]
        fig = plots.cases_figure(cases7, "Fig. 7: varying M_d, K_d, C_d")
        paths.append(plots.save(fig, out / "fig7.png"))
    if "fig8/sequential" in by_key:
        extra = (
            ("desired SIMUL.", results[("fig8/simultaneous", "ipl")])
            if "fig8/simultaneous" in by_key
            else None
        )
        fig = plots.force_and_trajectory_figure(runs("fig8/sequential"), "Fig. 8: Y then X", extra)
        paths.append(plots.save(fig, out / "fig8.png"))
    if "fig9/circular" in by_key:
        fig = plots.force_and_trajectory_figure(runs("fig9/circular"), "Fig. 9: turning force")
        paths.append(plots.save(fig, out / "fig9.png"))
    cases10 = [(k.split("/")[1], runs(k)) for k in by_key if k.startswith("fig10/")]
    if cases10:
        fig = plots.cases_figure(cases10, "Fig. 10: 20% parameter errors", show_desired_each=False)
        paths.append(plots.save(fig, out / "fig10.png"))
    return paths


def reproduce(
    out: Path,
    only: list[str] | None = None,
    jobs: int | None = None,
    quiet: bool = False,
    save_results: bool = False,
    html: bool = False,
) -> list[dict[str, Any]]:
    """Run Section 4, write ``figN.png`` and ``metrics.json`` to ``out``, print the table.

    With ``html``, also one self-contained meshcat animation per scenario in ``out/html``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    scenarios = section4_scenarios()
    if only:
        scenarios = [s for s in scenarios if s.name in only or s.key in only]
    jobs = jobs or min(os.cpu_count() or 1, 4)
    t0 = time.perf_counter()
    n_runs = len(scenarios) * len(CONTROLLERS)
    with progress_bar(n_runs, quiet=quiet, desc="runs") as bar:

        def progress(i: int, n: int) -> None:
            bar.update(i - bar.n)

        results = run_all(scenarios, jobs=jobs, progress=progress)
    records = [record(s, c, results[(s.key, c)]) for s in scenarios for c in CONTROLLERS]
    add_joint_deviation(records, results, scenarios)
    write_figures(results, scenarios, out)
    if save_results:
        for (key, c), res in results.items():
            res.save(out / f"{key.replace('/', '_')}_{c}.npz")
    # Section 5 and the future work (sim/paper/section5.py): records appended to the same file
    from sim.paper.section5_report import format_summary, reproduce_section5

    records5, _ = reproduce_section5(out, only, jobs, save_results)
    (out / "metrics.json").write_text(json.dumps(records + records5, indent=2))
    if html:
        write_html(results, scenarios, out / "html", quiet=quiet)
    if not quiet:
        print(format_table(records))
        if records5:
            print(format_summary(records5))
        print(
            f"wrote {len(records) + len(records5)} records and figures to {out} in "
            f"{time.perf_counter() - t0:.1f} s"
        )
    return records + records5
