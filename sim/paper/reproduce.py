"""Run the paper's Section 4 (and Section 5, sim.paper.section5) and write figures and metrics."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from maxwell_control import ParameterError
from sim.loop.metrics import deviation_metrics
from sim.loop.runner import SimulationResult
from sim.paper.hand_report import GROUPS as HAND_GROUPS
from sim.paper.hand_report import write_hand
from sim.paper.section4 import CONTROLLERS, Scenario, get_scenario, section4_scenarios
from sim.physics.errors import apply_errors
from sim.physics.finger import finger_model
from sim.view import plots
from sim.view.progress import Progress

TABLE_COLUMNS = ("scenario", "case", "controller", "max_dev_mm", "rms_dev_mm", "max_dev_true_mm")


def write_html(
    results: dict[tuple[str, str], SimulationResult],
    scenarios: list[Scenario],
    folder: Path,
    quiet: bool = False,
    progress: Progress | None = None,
) -> list[Path]:
    """One meshcat HTML animation per scenario (see :func:`sim.view.viewer.write_scenario_html`).

    ``progress``: a bar to report on (its stage becomes "html"); None: a bar of its own.
    """
    from sim.view.viewer import write_scenario_html

    titles = {s.key: s.title for s in scenarios}
    paths = []
    bar = progress if progress is not None else Progress(0, unit="steps", quiet=quiet)
    bar.add(len(scenarios))
    bar.set_stage("html pages")
    for s in scenarios:
        sub = {k: r for k, r in results.items() if k[0] == s.key}
        paths += write_scenario_html(sub, titles, folder)
        bar.update(1)
    if progress is None:
        bar.close()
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


def make_figures(
    results: dict[tuple[str, str], SimulationResult],
    scenarios: list[Scenario],
    data: dict[str, np.ndarray] | None = None,
) -> dict[str, Figure]:
    """The Section 4 figures the results allow, by name (``fig5`` ... ``fig10``, ``overview``).

    Live matplotlib figures (a notebook shows them inline); ``data``, when given, receives
    ``fig6_q_desired`` (rad, the IK of r_c). :func:`write_figures` saves them.
    """
    by_key = {s.key: s for s in scenarios}

    def runs(key: str) -> dict[str, SimulationResult]:
        return {c: results[(key, c)] for c in CONTROLLERS if (key, c) in results}

    figs: dict[str, Figure] = {}
    if "fig5/friction" in by_key:
        r = runs("fig5/friction")
        figs["fig5"] = plots.trajectory_figure(r, "Fig. 5: friction error")
        s = by_key["fig5/friction"]
        model = finger_model(apply_errors(s.true_params, s.errors))
        q_des = plots.desired_joint_path(model, np.array(s.q0), r["ipl"].r_c_world)
        if data is not None:
            data["fig6_q_desired"] = q_des
        figs["fig6"] = plots.joint_figure(r, q_des, "Fig. 6: joint angles, friction error")
        figs["overview"] = plots.overview_figure(r, q_des)
    cases7 = [
        (k.split("/")[1], runs(k))
        for k in ("fig5/friction", "fig7/mdkd", "fig7/cd4")
        if k in by_key
    ]
    if len(cases7) > 1:
        names = {"friction": "Md=0.5, Kd=100, Cd=2", "mdkd": "Md=2, Kd=1000, Cd=2",
                 "cd4": "Md=2, Kd=1000, Cd=4"}  # fmt: skip
        cases7 = [(names[c], r) for c, r in cases7]
        figs["fig7"] = plots.cases_figure(cases7, "Fig. 7: varying M_d, K_d, C_d")
    if "fig8/sequential" in by_key:
        extra = (
            ("desired SIMUL.", results[("fig8/simultaneous", "ipl")])
            if "fig8/simultaneous" in by_key
            else None
        )
        figs["fig8"] = plots.force_and_trajectory_figure(
            runs("fig8/sequential"), "Fig. 8: Y then X", extra
        )
    if "fig9/circular" in by_key:
        figs["fig9"] = plots.force_and_trajectory_figure(
            runs("fig9/circular"), "Fig. 9: turning force"
        )
    cases10 = [(k.split("/")[1], runs(k)) for k in by_key if k.startswith("fig10/")]
    if cases10:
        figs["fig10"] = plots.cases_figure(
            cases10,
            "Fig. 10: 20% parameter errors\n(endpoints through the controller's model: "
            "the length case in its own, 20% longer frame)",
            show_desired_each=False,
        )
    return figs


def write_figures(
    results: dict[tuple[str, str], SimulationResult],
    scenarios: list[Scenario],
    out: Path,
    formats: tuple[str, ...] = ("png",),
) -> list[Path]:
    """Save :func:`make_figures` into ``out`` as ``NAME.png`` (and ``.svg`` / ``.pdf``)."""
    data: dict[str, np.ndarray] = {}
    figs = make_figures(results, scenarios, data)
    if "fig6_q_desired" in data:
        np.save(out / "fig6_q_desired.npy", data["fig6_q_desired"])
    return [p for name, fig in figs.items() for p in plots.save_all(fig, out / name, formats)]


#: Section 4 figure names that ``--only`` accepts besides the scenarios' names and keys.
FIGURE_ALIASES = {"fig6": "fig5", "overview": "fig5"}


def known_names() -> list[str]:
    """Every name ``reproduce --only`` accepts: Section 4 and 5 scenarios and figures."""
    from sim.paper.section5 import SCENARIOS as SECTION5
    from sim.paper.section5_report import FIGURE_SCENARIO

    names = [s.name for s in section4_scenarios()] + [s.key for s in section4_scenarios()]
    names += [*FIGURE_ALIASES, *SECTION5, *FIGURE_SCENARIO, "hand", *HAND_GROUPS]
    return list(dict.fromkeys(names))


def select_hand(only: list[str] | None) -> list[str]:
    """The hand's groups ``--only`` asks for (all when None or empty; ``hand``: all)."""
    if not only or "hand" in only:
        return list(HAND_GROUPS)
    return [g for g in HAND_GROUPS if g in only]


def select_section4(only: list[str] | None) -> list[Scenario]:
    """The Section 4 scenarios ``--only`` asks for (all when None or empty).

    Raises:
        ParameterError: A name that is neither a Section 4 nor a Section 5 scenario or figure.
    """
    scenarios = section4_scenarios()
    if not only:
        return scenarios
    unknown = [o for o in only if o not in known_names()]
    if unknown:
        raise ParameterError(
            "only", " ".join(unknown), f"unknown; one of {', '.join(known_names())}"
        )
    wanted = {FIGURE_ALIASES.get(o, o) for o in only}
    return [s for s in scenarios if s.name in wanted or s.key in wanted]


def _figure_files(out: Path, formats: tuple[str, ...]) -> dict[Path, int]:
    """The figure files in ``out`` (``NAME.png`` ...), each with its modification time, ns."""
    return {p: p.stat().st_mtime_ns for f in dict.fromkeys(formats) for p in out.glob(f"*.{f}")}


def _figures_phrase(n: int) -> str:
    return "no figures" if n == 0 else f"{n} figure file{'s' if n > 1 else ''}"


def reproduce(
    out: Path,
    only: list[str] | None = None,
    jobs: int | None = None,
    quiet: bool = False,
    save_results: bool = False,
    html: bool = False,
    command: str | None = None,
    formats: tuple[str, ...] = ("png",),
) -> list[dict[str, Any]]:
    """Run Sections 4 and 5; write figures, ``metrics.json`` and the report to ``out``.

    ``only``: scenario or figure names (see :func:`known_names`); ``jobs``: worker
    processes (default: cores, at most 4); ``command``: the command line recorded in the
    provenance (default: this call); ``formats``: figure files, ``png`` and any of ``svg``,
    ``pdf``. With ``html``, also one self-contained meshcat animation per scenario in
    ``out/html``. One progress bar covers every stage.
    """
    from sim.paper.report import provenance, write_report
    from sim.paper.section5_report import format_summary, reproduce_section5, select

    out = Path(out)
    scenarios = select_section4(only)  # before anything is written: a bad name changes nothing
    names5 = select(only)
    hand_groups = select_hand(only)
    if jobs is not None and jobs < 1:
        raise ParameterError("jobs", jobs, "must be >= 1")
    jobs = jobs or min(os.cpu_count() or 1, 4)
    out.mkdir(parents=True, exist_ok=True)
    before = _figure_files(out, formats)  # the hand's figures are counted as files, too
    t0 = time.perf_counter()
    n_runs = len(scenarios) * len(CONTROLLERS) + len(names5) + len(hand_groups)
    with Progress(n_runs, quiet=quiet) as bar:
        bar.set_stage("Section 4")
        results = run_all(scenarios, jobs=jobs, progress=lambda i, n: bar.update(1))
        records = [record(s, c, results[(s.key, c)]) for s in scenarios for c in CONTROLLERS]
        add_joint_deviation(records, results, scenarios)
        bar.set_stage("Section 4 figures")
        write_figures(results, scenarios, out, formats)
        if save_results:
            for (key, c), res in results.items():
                res.save(out / f"{key.replace('/', '_')}_{c}.npz")
        bar.set_stage("Section 5")
        records5, _ = reproduce_section5(
            out, only, jobs, save_results, progress=lambda name: bar.update(1), formats=formats
        )
        bar.set_stage("hand")
        records_hand = write_hand(
            out, hand_groups, jobs, formats, progress=lambda name: bar.update(1)
        )
        all_records = records + records5 + records_hand
        (out / "metrics.json").write_text(json.dumps(all_records, indent=2))
        bar.set_stage("report")
        write_report(all_records, out, provenance(command, time.perf_counter() - t0))
        if html:
            write_html(results, scenarios, out / "html", quiet=quiet, progress=bar)
    if not quiet:
        written = [p for p, t in _figure_files(out, formats).items() if before.get(p) != t]
        print(format_table(records))
        if records5:
            print(format_summary(records5))
        print(
            f"wrote {len(all_records)} records, {_figures_phrase(len(written))} and report.md "
            f"to {out} in {time.perf_counter() - t0:.1f} s"
        )
    return all_records
