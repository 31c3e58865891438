"""Figures and metrics of the Section 5 scenarios, for ``maxwell-sim reproduce``.

Styles: desired (the reference r_c), nominal and proposed (task-space IPL) use
:data:`sim.view.plots.STYLE`, so they look as in the Section 4 figures; the new curves
(joint-space IPL, the baselines, the damped/plain pseudo-inverse) get their own colours.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from sim.loop.runner import SimulationResult
from sim.paper.section5 import (
    SCENARIOS,
    human_grip,
    human_push,
    joint2_limit_angle,
    push_of,
    run_scenario,
)
from sim.view import plots
from sim.view.plots import RC, STYLE, plt

EXTRA = {
    "joint": {
        "color": "#2ca02c", "linestyle": "-", "linewidth": 1.6,
        "label": "joint-space IPL, per-joint gains",
    },
    "joint_paper_gains": {
        "color": "#17becf", "linestyle": "-", "linewidth": 1.2,
        "label": "joint-space IPL, (4000, 520)",
    },
    "ipl_stiff": {
        "color": "#9467bd", "linestyle": "-.", "linewidth": 1.2, "label": "task IPL, same gains",
    },
    "ipl_wall_stiff": {
        "color": "#9467bd", "linestyle": "-", "linewidth": 1.4, "label": "IPL + wall, stiff",
    },
    "nominal_paper": {
        "color": "#d62728", "linestyle": "-", "linewidth": 1.0,
        "label": "nominal, no stop, plain inverse (as the paper)",
    },
    "nominal_paper_follow": {
        "color": "#8c564b", "linestyle": "-", "linewidth": 1.0,
        "label": "as the paper, human follows to the stretch",
    },
    "nominal_nostop": {
        "color": "#ff7f0e", "linestyle": ":", "linewidth": 1.6,
        "label": "nominal, no stop, damped inverse",
    },
    "voigt": {"color": "#9467bd", "linestyle": "-", "linewidth": 1.6, "label": "Voigt (impedance)"},
    "maxwell": {**STYLE["ipl"], "label": "Maxwell"},
    "zener": {"color": "#8c564b", "linestyle": "-", "linewidth": 1.6, "label": "Zener"},
    "damped": {**STYLE["ipl"], "label": "damped pseudo-inverse"},
    "plain": {**STYLE["nominal"], "label": "plain pseudo-inverse"},
    "damped_wall": {
        "color": "#2ca02c", "linestyle": "-", "linewidth": 1.4, "label": "damped + workspace wall",
    },
    "damped_guarded": {
        "color": "#9467bd", "linestyle": "--", "linewidth": 1.4,
        "label": "damped + safety guard (emitted)",
    },
    "ipl_wall": {"color": "#2ca02c", "linestyle": "-", "linewidth": 1.6, "label": "IPL + wall"},
    "ipl_wall_viscous": {
        "color": "#17becf", "linestyle": "-", "linewidth": 1.2, "label": "IPL + wall, no stiction",
    },
    "maxwell_nominal": {**STYLE["nominal"], "label": "Maxwell nominal"},
    "maxwell_ipl": {**STYLE["ipl"], "label": "Maxwell IPL"},
    "maxwell_ipl_light": {
        "color": "#2ca02c", "linestyle": "-", "linewidth": 1.4, "label": "Maxwell IPL, M_d = 50 g",
    },
}  # fmt: skip


def _style(key: str) -> dict[str, Any]:
    return dict(STYLE.get(key) or EXTRA[key])


def _fig(ncols: int, title: str, width: float = 4.6):
    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, 3.9))
    fig.suptitle(title)
    return fig, np.atleast_1d(axes)


def _no_stop_style(key: str) -> dict[str, Any]:
    st = _style(key)
    st.update(linestyle=":", linewidth=1.4, label=f"{st['label']}, no stop")
    return st


def fig12(runs: dict[str, SimulationResult]):
    with plt.rc_context(RC):
        fig, (a, b, c) = _fig(3, "Fig. 12: virtual F = (0.2, 0.2) N for 0.5 s, plant with stiction")
        ref = runs["ipl"]
        a.plot(1e3 * ref.r_c_world[:, 0], 1e3 * ref.r_c_world[:, 1], **STYLE["desired"])
        for k in ("nominal", "ipl", "joint", "joint_paper_gains", "ipl_stiff"):
            r = runs[k]
            a.plot(1e3 * r.r_e_model_world[:, 0], 1e3 * r.r_e_model_world[:, 1], **_style(k))
        for k in ("ipl", "joint"):  # the same controllers without joint 2's stop
            r, st = runs.get(f"{k}_no_stop"), _no_stop_style(k)
            if r is not None:
                a.plot(1e3 * r.r_e_model_world[:, 0], 1e3 * r.r_e_model_world[:, 1], **st)
        plots.xy_axes(a, "(a) endpoint displacement")
        plots.legend_below(a, ncol=2, fontsize=7)
        qd = runs["joint"].q_ref
        for j, ls in ((0, "-"), (1, "--")):
            b.plot(ref.t, np.degrees(qd[:, j]), color="black", linestyle=ls, linewidth=1.0,
                   label=f"desired q{j + 1}")  # fmt: skip
            for k in ("nominal", "ipl", "joint"):
                st = _style(k)
                st.update(linestyle=ls, label=f"{st['label']} q{j + 1}")
                b.plot(runs[k].t, np.degrees(runs[k].q[:, j]), **st)
        b.set_xlim(0, 2.0)
        b.set_xlabel("time [s]")
        b.set_ylabel("joint angle [deg]")
        b.set_title("(b) joint angles")
        b.legend(loc="best", fontsize=6, ncol=2)
        for k in ("ipl", "joint", "joint_paper_gains", "ipl_stiff"):
            r = runs[k]
            c.plot(r.t, 1e3 * np.linalg.norm(r.r_c_world - r.r_e_model_world, axis=1), **_style(k))
        for k in ("ipl", "joint"):
            r = runs.get(f"{k}_no_stop")
            if r is not None:
                dev = np.linalg.norm(r.r_c_world - r.r_e_model_world, axis=1)
                c.plot(r.t, 1e3 * dev, **_no_stop_style(k))
        hit = [t for t in (runs["joint"].tau_limit_peak[:, 1] > 0).nonzero()[0][:1]]
        for i in hit:
            c.axvline(runs["joint"].t[i], color="grey", linestyle=":", label="joint 2 stop reached")
        c.set_xlim(0, 2.0)
        c.set_xlabel("time [s]")
        c.set_ylabel("|r_c - r_e| [mm]")
        c.set_title("(c) deviation from the desired trajectory")
        c.legend(loc="best", fontsize=6)
        fig.tight_layout()
    return fig


def _pad(ax, r: SimulationResult) -> None:
    env = human_push()
    x0 = env.surface(0.0)[0][0] + env_gap()
    ax.plot(r.t, [1e3 * (env.surface(t)[0][0] - x0) for t in r.t], color="grey", linestyle=":",
            label="human pad surface")  # fmt: skip


def env_gap() -> float:
    from sim.paper.section5 import PUSH

    return PUSH["gap"]


def _xy_time(ax, r: SimulationResult, key: str, title: str) -> None:
    _pad(ax, r)
    for j, name in ((0, "x"), (1, "y")):
        ls = "-" if j == 0 else "-."
        # desired x dashed, desired y dash-dot-dot: both black, unlike the grey dotted pad
        desired = {"linestyle": "--" if j == 0 else (0, (6, 2, 1, 2, 1, 2)), "color": "black"}
        ax.plot(r.t, 1e3 * r.r_c_world[:, j], linewidth=1.2, label=f"desired {name}",
                **desired)  # fmt: skip
        st = _style(key)
        st.update(linestyle=ls, label=f"{st['label']} {name}")
        ax.plot(r.t, 1e3 * r.r_e_true_world[:, j], **st)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("displacement [mm]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)


def fig14(runs):
    with plt.rc_context(RC):
        fig, (a, b) = _fig(2, "Fig. 14: a human finger pushes the tip along +x")
        _xy_time(a, runs["nominal"], "nominal", "(a) nominal")
        _xy_time(b, runs["ipl"], "ipl", "(b) proposed (IPL)")
        hi = 1e3 * max(runs["ipl"].r_c_world.max(), runs["ipl"].r_e_true_world.max()) * 1.3
        for ax in (a, b):
            ax.set_ylim(-10, hi)
        fig.tight_layout()
    return fig


def fig15(runs):
    with plt.rc_context(RC):
        fig, (a,) = _fig(1, "Fig. 15: measured force on the fingertip (x)", width=6.0)
        for k in ("nominal", "ipl"):
            a.plot(runs[k].t, runs[k].force_world[:, 0], **_style(k))
        a.set_xlabel("time [s]")
        a.set_ylabel("measured $F_x$ [N]")
        a.legend(loc="best")
        fig.tight_layout()
    return fig


def fig16(runs):
    """Fig. 16 (b): joint angles under IPL. Its panel (a), the endpoint, is Fig. 14 (b)."""
    r = runs["ipl"]
    with plt.rc_context(RC):
        fig, (b,) = _fig(1, "Fig. 16: proposed control, joint 2 reaches its stop "
                         "(endpoint: Fig. 14 (b))", width=6.4)  # fmt: skip
        for j, ls in ((0, "-"), (1, "-.")):
            st = _style("ipl")
            st.update(linestyle=ls, label=f"joint {j + 1}")
            b.plot(r.t, np.degrees(r.q[:, j]), **st)
        b.axhline(np.degrees(joint2_limit_angle()), color="grey", linestyle=":",
                  label="joint 2 stop")  # fmt: skip
        b.set_xlabel("time [s]")
        b.set_ylabel("joint angle [deg]")
        b.set_title("(b) joint angles")
        plots.legend_below(b, ncol=3, fontsize=8)
        fig.tight_layout()
    return fig


def fig14_nominal(runs):
    """Nominal control without the stop: damped vs plain inverse of J, and the plain one
    under a human who follows the finger on to full stretch."""
    keys = [k for k in ("nominal_nostop", "nominal_paper", "nominal_paper_follow") if k in runs]
    with plt.rc_context(RC):
        fig, axes = _fig(4, "Nominal control pushed to the stretched configuration", width=3.6)
        a, b, c, d = axes
        for k in keys:
            r = runs[k]
            st = _style(k)
            a.plot(r.t, 1e3 * r.sigma_min, **st)
            b.plot(r.t, 1e3 * np.gradient(r.r_tip_true_world[:, 0], r.t), **st)
            c.semilogy(r.t, np.abs(r.tau).max(axis=1) + 1e-6, **st)
            d.plot(r.t, r.force_true_world[:, 0], **st)
        c.axhline(0.9, color="grey", linestyle=":", label="joint 1 limit 0.9 N m")
        a.set_ylabel(r"$\sigma_{min}(J)$ [mm/rad]")
        b.set_ylabel("tip velocity x [mm/s]")
        c.set_ylabel("max |computed torque| [N m]")
        d.set_ylabel("contact force x [N]")
        titles = ("(a) smallest singular value", "(b) tip velocity", "(c) command", "(d) force")
        for ax, t in zip(axes, titles, strict=True):
            for k in keys:  # dashed: when the human lets go
                ax.axvline(push_of(k).t_release, color=_style(k)["color"], linestyle="--",
                           linewidth=0.8)  # fmt: skip
            ax.set_xlabel("time [s] (dashed: the human lets go)")
            ax.set_title(t)
            ax.legend(loc="best", fontsize=6)
        fig.tight_layout()
    return fig


def singularity(runs):
    with plt.rc_context(RC):
        fig, (a, b, c) = _fig(3, "Singularity: push to full stretch and back", width=4.0)
        for k in ("plain", "damped", "damped_wall", "damped_guarded"):
            r = runs.get(k)
            if r is None:
                continue
            a.plot(r.t, 1e3 * r.sigma_min, **_style(k))
            b.semilogy(r.t, np.abs(r.tau).max(axis=1) + 1e-6, **_style(k))
            c.plot(r.t, np.degrees(r.q[:, 1]), **_style(k))
        a.set_ylabel(r"$\sigma_{min}(J)$ [mm/rad]")
        b.set_ylabel("max |commanded torque| [N m]")
        b.axhline(0.21, color="grey", linestyle=":", label="joint 2 limit 0.21 N m")
        c.set_ylabel("joint 2 angle [deg]")
        for ax, t in zip((a, b, c), ("(a) smallest singular value", "(b) command", "(c) q2"),
                         strict=True):  # fmt: skip
            ax.set_xlabel("time [s]")
            ax.set_title(t)
            ax.legend(loc="best", fontsize=7)
        fig.tight_layout()
    return fig


def joint_limit(runs, no_wall: SimulationResult | None):
    with plt.rc_context(RC):
        fig, (a, b) = _fig(2, "Joint limit in the reference: a virtual wall, no windup")
        cases = [("ipl", no_wall)] if no_wall is not None else []
        cases += [(k, runs[k]) for k in ("ipl_wall", "ipl_wall_viscous", "ipl_wall_stiff")]
        for k, r in cases:
            st = _style(k)
            a.plot(r.t, 1e3 * np.linalg.norm(r.r_c_world - r.r_e_model_world, axis=1), **st)
            b.plot(r.t, np.degrees(r.q[:, 1]), **st)
            if r.q_ref is not None:
                st2 = dict(st, linestyle="--", label=f"{st['label']} reference")
                b.plot(r.t, np.degrees(r.q_ref[:, 1]), **st2)
        b.axhline(np.degrees(joint2_limit_angle()), color="grey", linestyle=":",
                  label="joint 2 stop")  # fmt: skip
        a.set_ylabel("|r_c - r_e| [mm]")
        a.set_title("(a) reference vs robot")
        b.set_ylabel("joint 2 angle [deg]")
        b.set_title("(b) joint 2")
        for ax in (a, b):
            ax.set_xlabel("time [s]")
            ax.legend(loc="best", fontsize=7)
        fig.tight_layout()
    return fig


def voigt_vs_maxwell(runs):
    with plt.rc_context(RC):
        fig, (a, b) = _fig(2, "Grip, move, hold, let go: Voigt vs Maxwell vs Zener (IPL)")
        for k in ("voigt", "maxwell", "zener"):
            for key, extra in ((k, {}), (f"{k}_stiction", {"linewidth": 0.8, "alpha": 0.6})):
                r, st = runs.get(key), _style(k)
                if r is None:
                    continue
                st.update(extra)
                if extra:
                    st.update(linestyle=":", label=f"{st['label']}, with stiction")
                a.plot(r.t, 1e3 * r.r_e_true_world[:, 0], **st)
                b.plot(r.t, r.force_true_world[:, 0], **st)
        env = human_grip()
        t = runs["maxwell"].t
        g0 = env.grip(0.0)[0][0]
        a.plot(t, [1e3 * (env.grip(x)[0][0] - g0) for x in t], color="grey", linestyle=":",
               label="grip point (let go at the dashed line)")  # fmt: skip
        a.set_ylabel("tip x displacement [mm]")
        a.set_title("(a) tip")
        b.set_ylabel("force of the grip on the tip, x [N]")
        b.set_title("(b) reaction force on the held grip")
        for ax in (a, b):
            ax.axvline(env.t_hold_start, color="grey", linestyle=":", linewidth=0.8)
            ax.axvline(env.t_release, color="grey", linestyle="--", linewidth=0.8)
            ax.set_xlabel("time [s] (dotted: hold starts)")
            plots.legend_below(ax, ncol=2, fontsize=7)
        fig.tight_layout()
    return fig


def impact(runs):
    with plt.rc_context(RC):
        fig, (a, b, c) = _fig(3, "Impact: a 50 g body at 0.3 m/s hits the fingertip", width=4.0)
        for k in ("voigt", "maxwell_nominal", "maxwell_ipl", "maxwell_ipl_light"):
            r = runs[k]
            st = _style(k)
            a.plot(1e3 * r.t, np.linalg.norm(r.force_true_world, axis=1), **st)
            b.plot(r.t, r.env_state[:, 4], **st)
            c.plot(r.t, 1e3 * r.r_e_true_world[:, 1], **st)
        a.set_xlim(0, 60)
        a.set_xlabel("time [ms]")
        a.set_ylabel("contact force [N]")
        b.set_ylabel("body velocity y [m/s]")
        c.set_ylabel("tip y displacement [mm]")
        for ax, t in zip((a, b, c), ("(a) contact force", "(b) body", "(c) tip"), strict=True):
            if ax is not a:
                ax.set_xlabel("time [s]")
            ax.set_title(t)
            ax.legend(loc="best", fontsize=7)
        fig.tight_layout()
    return fig


#: Which scenarios each figure name needs (``--only fig15`` runs fig14).
FIGURE_SCENARIO = {
    "fig12": "fig12", "fig14": "fig14", "fig15": "fig14", "fig16": "fig14",
    "fig14_nominal": "fig14",
}  # fmt: skip


def select(only: list[str] | None) -> list[str]:
    """The Section 5 scenarios that ``--only`` asks for (all when None)."""
    if not only:
        return list(SCENARIOS)
    names = {FIGURE_SCENARIO.get(o, o) for o in only}
    return [n for n in SCENARIOS if n in names]


def run_section5(
    names: list[str], jobs: int = 1, progress: Callable[[str], None] | None = None
) -> dict[str, tuple[dict, list]]:
    """Run the named scenarios (in a process pool when jobs > 1).

    ``progress(name)`` is called as each scenario finishes.
    """
    done: dict[str, tuple[dict, list]] = {}
    if jobs <= 1 or len(names) <= 1:
        for n in names:
            done[n] = run_scenario(n)
            if progress:
                progress(n)
        return done
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(run_scenario, n): n for n in names}
        for f in as_completed(futures):
            done[futures[f]] = f.result()
            if progress:
                progress(futures[f])
    return {n: done[n] for n in names}


def make_figures(results: dict[str, tuple[dict, list]]) -> dict[str, Any]:
    """The Section 5 figures the results allow, by name, as live matplotlib figures."""
    figs: dict[str, Any] = {}
    if "fig12" in results:
        figs["fig12"] = fig12(results["fig12"][0])
    if "fig14" in results:
        runs = results["fig14"][0]
        for name, fn in (("fig14", fig14), ("fig15", fig15), ("fig16", fig16),
                         ("fig14_nominal", fig14_nominal)):  # fmt: skip
            figs[name] = fn(runs)
    if "singularity" in results:
        figs["singularity"] = singularity(results["singularity"][0])
    if "joint_limit" in results:
        no_wall = results["fig14"][0]["ipl"] if "fig14" in results else None
        figs["joint_limit"] = joint_limit(results["joint_limit"][0], no_wall)
    if "voigt_vs_maxwell" in results:
        figs["voigt_vs_maxwell"] = voigt_vs_maxwell(results["voigt_vs_maxwell"][0])
    if "impact" in results:
        figs["impact"] = impact(results["impact"][0])
    return figs


def write_figures(
    results: dict[str, tuple[dict, list]], out: Path, formats: tuple[str, ...] = ("png",)
) -> list[Path]:
    """Save :func:`make_figures` into ``out`` as ``NAME.png`` (and ``.svg`` / ``.pdf``)."""
    out = Path(out)
    figs = make_figures(results)
    return [p for name, fig in figs.items() for p in plots.save_all(fig, out / name, formats)]


SUMMARY_KEYS = (
    "travel_fraction", "max_dev_mm", "max_dev_before_limit_mm", "path_dev_mm",
    "velocity_reversals", "velocity_reversals_run", "peak_force_n",
    "min_sigma_m_per_rad", "peak_limit_torque_nm", "ref_robot_gap_release_mm",
    "reaction_force_end_n", "final_distance_m", "rebound_speed_mps", "tip_final_along_normal_m",
    "max_abs_tau_cmd_nm",
)  # fmt: skip


def format_summary(records: list[dict[str, Any]]) -> str:
    lines = []
    for r in records:
        cells = []
        for k in SUMMARY_KEYS:
            if k in r and r[k] is not None:
                v = r[k]
                v = "[" + ", ".join(f"{x:.3g}" for x in v) + "]" if isinstance(v, list) else v
                cells.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
        lines.append(f"{r['scenario']:17s} {r['controller']:17s} " + " ".join(cells))
    return "\n".join(lines)


def reproduce_section5(
    out: Path,
    only: list[str] | None,
    jobs: int,
    save_results: bool = False,
    progress: Callable[[str], None] | None = None,
    formats: tuple[str, ...] = ("png",),
) -> tuple[list[dict[str, Any]], float]:
    """Run Section 5 and the future-work scenarios; write their figures. (records, seconds).

    ``progress(name)`` is called as each scenario finishes.
    """
    t0 = time.perf_counter()
    names = select(only)
    results = run_section5(names, jobs, progress)
    records = [rec for n in names for rec in results[n][1]]
    write_figures(results, out, formats)
    if save_results:
        for n, (runs, _) in results.items():
            for c, res in runs.items():
                if isinstance(res, SimulationResult):  # a guarded run keeps no full log
                    res.save(Path(out) / f"{n}_{c}.npz")
    return records, time.perf_counter() - t0
