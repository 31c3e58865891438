"""The hand's part of ``maxwell-sim reproduce``: its records, figures and page (issue 15).

Groups, each one function that runs its scenarios and returns ``(records, figures)``:

- ``hand_two_tips`` (:mod:`sim.studies.hand`): two fingertips of the paper's hand pushed
  at different times, the third pushed by nobody, with the Section 4 friction error (IPL
  and nominal control), and on the hand with a wrist (a joint every fingertip shares)
  with the mass error (IPL); per run the pushed tips' end error against
  C_d^-1 ∫F dt and the unpushed tip's largest motion.
- ``hand_by_name`` (:mod:`sim.studies.hands`): every hand by name (the paper's, with a
  wrist, Allegro, finger_edu), one fingertip pushed, with the exact model and +20% mass.
- ``grasp`` (:mod:`sim.studies.grasp`): an object held by 2 or 3 fingertips that yields as
  one plastic body, and the naive per-fingertip baseline.
- ``catch`` (:mod:`sim.studies.catching`): a ball thrown into the hand, Voigt against
  Maxwell nominal and IPL.

The records go into ``metrics.json`` with the Section 4 and 5 ones (their keys are in
:mod:`sim.paper.metrics_schema`), the figures into ``out`` as ``hand_*.png`` and the
tables into ``out/hand.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sim.view import plots
from sim.view.markdown import markdown_table

Group = Callable[[], tuple[list[dict[str, Any]], dict[str, Figure]]]

#: The two-tip runs on the fixed palm: (error case, controller); 2 s simulated each. The
#: figure shows them (the friction error: the one the IPL is for); the mass error runs on
#: the hand with a wrist (see :func:`two_tips`).
TWO_TIP_RUNS = (("friction", "ipl"), ("friction", "nominal"))
TWO_TIP_DURATION_S = 2.0


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def two_tips() -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    """The ``hand_two_tips`` group (see the module)."""
    from sim.studies.hand import two_tip_push_logged

    records, runs = [], {}
    cases = [(c, k, False) for c, k in TWO_TIP_RUNS] + [("mass", "ipl", True)]
    for case, controller, wrist in cases:
        row, res = two_tip_push_logged(case, controller, TWO_TIP_DURATION_S, wrist=wrist)
        tips = list(res.frames)
        records.append(
            {
                "scenario": "hand_two_tips",
                "case": f"wrist/{case}" if wrist else case,
                "controller": controller,
                "pushed_end_error_mm": [row[t]["end_error_mm"] for t in tips[:2]],
                "unpushed_max_motion_mm": row[tips[2]]["max_motion_mm"],
                "saturated_fraction": row["saturated_fraction"],
                "duration_s": TWO_TIP_DURATION_S,
            }
        )
        if not wrist:
            runs[controller] = (res, tips)
    fig, axes = plt.subplots(1, 2, figsize=(9.2, 3.9), sharey=True)
    fig.suptitle("Two fingertips pushed (paper's hand, friction error in the controller's model)")
    for ax, (controller, (res, tips)) in zip(axes, runs.items(), strict=True):
        for i, f in enumerate(tips):
            d = 1e3 * res.displacement_world(f)
            ax.plot(res.t, d[:, 0], label=f"tip {i + 1} x")
            ax.plot(res.t, d[:, 1], "--", label=f"tip {i + 1} y")
        ax.set_title(controller)
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("true fingertip displacement (mm)")
    axes[0].legend(fontsize=7, ncol=2)
    return records, {"hand_two_tips": fig}


def by_name() -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    """The ``hand_by_name`` group (see the module)."""
    from sim.studies.hands import ERRORS, HAND_NAMES, push_run

    records = []
    fig, axes = plt.subplots(1, len(HAND_NAMES), figsize=(3.4 * len(HAND_NAMES), 3.6))
    fig.suptitle("One fingertip pushed, every hand by name (IPL)")
    for ax, name in zip(np.atleast_1d(axes), HAND_NAMES, strict=True):
        for error in ERRORS:
            row, res = push_run(name, error)
            records.append(
                {
                    "scenario": "hand_by_name",
                    "case": name,
                    "controller": "ipl" if error is None else "ipl_mass_error",
                    "tip_end_mm": row["end_mm"],
                    "tip_model_end_mm": row["model_end_mm"],
                    "tip_max_dev_mm": row["max_dev_mm"],
                    "tip_rest_mm": row["rest_mm"],
                    "others_max_motion_mm": _finite(row["others_mm"]),
                    "loop_spectral_radius": row["rho_ipl"],
                }
            )
            tip = res.frames[0]
            d = 1e3 * np.linalg.norm(res.displacement_world(tip), axis=1)
            ax.plot(res.t, d, label="exact model" if error is None else "+20% mass")
        ax.set_title(name)
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("pushed tip |displacement| (mm)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    return records, {"hand_by_name": fig}


def catch() -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    """The ``catch`` group (see the module)."""
    from sim.studies.catching import reproduce_records

    records = reproduce_records()
    cases = list(dict.fromkeys(r["case"] for r in records))
    controllers = list(dict.fromkeys(r["controller"] for r in records))
    fig, axes = plt.subplots(1, 2, figsize=(9.2, 3.6))
    fig.suptitle("A ball thrown into a fingertip (M_d = ball mass)")
    width = 0.8 / len(controllers)
    for j, c in enumerate(controllers):
        rows = [next(r for r in records if r["case"] == k and r["controller"] == c) for k in cases]
        x = np.arange(len(cases)) + j * width
        axes[0].bar(x, [r["rebound_ratio"] for r in rows], width, label=c)
        axes[1].bar(x, [r["tip_end_mm"] for r in rows], width, label=c)
    for ax, label in zip(axes, ("rebound / incoming speed", "fingertip end x (mm)"), strict=True):
        ax.set_xticks(np.arange(len(cases)) + 0.4 - width / 2, cases)
        ax.set_ylabel(label)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    return records, {"hand_catch": fig}


def grasp() -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    """The ``grasp`` group (see the module)."""
    from sim.studies.grasp import OBJECT_MODEL, reproduce_runs

    runs = reproduce_runs()
    records = [rec for rec, _ in runs]
    shown = {rec["case"]: run for rec, run in runs if rec["case"] in ("2f_along", "3f_across")}
    fig, axes = plt.subplots(1, 2, figsize=(9.2, 3.9))
    fig.suptitle("A held object yields as one plastic body (0.2 N for 0.5 s)")
    C_o = np.array(OBJECT_MODEL["C_d"])
    for case, run in shown.items():
        d = 1e3 * run.displacement_world()
        target = 1e3 * np.cumsum(run.wrench_estimate_world(), axis=0) * run.dt / C_o
        axis = 0 if "along" in case else 1
        (line,) = axes[0].plot(run.t, d[:, axis], label=f"{case}: object")
        axes[0].plot(run.t, target[:, axis], ":", color=line.get_color(), label="C_o^-1 ∫ŵ dt")
        axes[1].plot(run.t, run.normal_n.min(axis=1), color=line.get_color(), label=f"{case} min")
        axes[1].plot(run.t, run.normal_n.max(axis=1), "--", color=line.get_color(), label="max")
    axes[0].set_ylabel("object displacement along the push (mm)")
    axes[1].set_ylabel("contact normal force (N)")
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    return records, {"hand_grasp": fig}


#: The groups in the order they are written, by name.
GROUPS: dict[str, Group] = {
    "hand_two_tips": two_tips,
    "hand_by_name": by_name,
    "grasp": grasp,
    "catch": catch,
}


def _run(name: str) -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    return GROUPS[name]()


def run_groups(
    names: Sequence[str] | None = None, jobs: int = 1, progress: Callable[[str], None] | None = None
) -> tuple[list[dict[str, Any]], dict[str, Figure]]:
    """Run the groups (all by default) on ``jobs`` processes: their records and figures."""
    names = list(GROUPS) if names is None else list(names)
    records: list[dict[str, Any]] = []
    figures: dict[str, Figure] = {}
    if jobs > 1 and len(names) > 1:
        with ProcessPoolExecutor(min(jobs, len(names))) as pool:
            results = list(pool.map(_run, names))
    else:
        results = [_run(n) for n in names]
    for name, (recs, figs) in zip(names, results, strict=True):
        records += recs
        figures.update(figs)
        if progress is not None:
            progress(name)
    return records, figures


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_cell(x) for x in v)
    return str(v)


def records_table(records: Sequence[dict[str, Any]]) -> str:
    """One Markdown table per scenario: every key of its records."""
    out = []
    for scenario in dict.fromkeys(r["scenario"] for r in records):
        rows = [r for r in records if r["scenario"] == scenario]
        keys = list(dict.fromkeys(k for r in rows for k in r if k != "scenario"))
        out.append(f"### {scenario}\n")
        out.append(markdown_table(keys, ([_cell(r.get(k)) for k in keys] for r in rows)))
    return "\n".join(out)


def write_hand(
    out: Path,
    names: Sequence[str] | None = None,
    jobs: int = 1,
    formats: tuple[str, ...] = ("png",),
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the groups (all by default); write ``hand_*.png`` and ``hand.md`` into ``out``
    (nothing when no group is asked for); the records."""
    if names is not None and not names:
        return []
    records, figures = run_groups(names, jobs=jobs, progress=progress)
    for name, fig in figures.items():
        plots.save_all(fig, out / name, formats)
        plt.close(fig)
    page = [
        "# The hand (issue 15)\n",
        "Generated by `maxwell-sim reproduce`; see docs/hand.md for what each scenario is.\n",
        *(f"![{name}]({name}.{formats[0]})\n" for name in figures),
        records_table(records),
    ]
    (out / "hand.md").write_text("\n".join(page))
    return records
