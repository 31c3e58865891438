"""Figures in one style: desired, nominal and proposed always look the same.

Desired (the RK4 reference r_c): black dashed, drawn on top so it shows where a run
follows it. Nominal (eq. 9): red. Proposed (IPL, eq. 12): blue. Several cases in one
panel (Figs. 7, 10) take their colours from ``CASE_COLORS``, which holds neither red nor
blue, and share one legend under the panels; forces are green (x) and purple (y).
Axes are labelled with units; displacements are shown in millimetres. Every figure is
drawn inside ``plt.rc_context(RC)``; other modules that plot (notebooks, later figures)
use ``STYLE`` and ``RC`` from here rather than their own. Legends sit outside the data
when a panel is dense (below the axes), and ``tests/test_plots.py`` checks that no legend
box covers a plotted point in the Section 4 figures.

No backend is chosen here: a notebook shows the figures inline, a script on a machine
without a display gets matplotlib's headless default (Agg), and ``maxwell-sim`` selects
Agg itself. PNGs are written at :data:`PNG_DPI`; :func:`save_all` adds SVG or PDF.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin
from matplotlib.lines import Line2D

from maxwell_control import ParameterError, RobotModel
from sim.loop.runner import SimulationResult

STYLE = {
    "desired": {"color": "black", "linestyle": "--", "linewidth": 1.6, "label": "desired",
                "zorder": 3},
    "nominal": {"color": "#d62728", "linestyle": "-", "linewidth": 1.8, "label": "nominal"},
    "ipl": {"color": "#1f77b4", "linestyle": "-", "linewidth": 1.8, "label": "proposed (IPL)"},
    "force_x": {"color": "#2ca02c", "linestyle": "-", "linewidth": 1.8, "label": "$F_x$"},
    "force_y": {"color": "#9467bd", "linestyle": "-.", "linewidth": 1.8, "label": "$F_y$"},
}  # fmt: skip
#: Colours for cases within one panel: no red and no blue (those mean nominal and IPL).
CASE_COLORS = ["#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#e377c2", "#7f7f7f"]
#: Resolution of every saved PNG, dots per inch (print quality).
PNG_DPI = 160
#: The vector formats :func:`save_all` writes besides PNG.
FORMATS = ("png", "svg", "pdf")
RC = {
    "figure.dpi": 100,
    "savefig.dpi": PNG_DPI,
    "savefig.bbox": "tight",
    "font.size": 10,
    "axes.titlesize": 11,
    "axes.labelsize": 10,
    "legend.fontsize": 9,
    "figure.titlesize": 12,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
}


def _xy(ax, xy_m: np.ndarray, **kw) -> None:
    ax.plot(1e3 * xy_m[:, 0], 1e3 * xy_m[:, 1], **kw)


def legend_below(ax, ncol: int = 3, **kw) -> None:
    """The axes' legend under its x label, off the data."""
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=ncol, **kw)


def xy_axes(ax, title: str) -> None:
    ax.set_xlabel("X displacement [mm]")
    ax.set_ylabel("Y displacement [mm]")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="box")


def trajectory_figure(runs: dict[str, SimulationResult], title: str):
    """XY trajectory: desired, nominal and proposed (Figs. 5, 8b, 9b)."""
    with plt.rc_context(RC):
        fig, ax = plt.subplots(figsize=(5.0, 4.6))
        ref = runs.get("ipl") or next(iter(runs.values()))
        _xy(ax, ref.r_c_world, **STYLE["desired"])
        for c in ("nominal", "ipl"):
            if c in runs:
                _xy(ax, runs[c].r_e_model_world, **STYLE[c])
        xy_axes(ax, title)
        ax.legend(loc="best")
        fig.tight_layout()
    return fig


def desired_joint_path(robot: RobotModel, q0: np.ndarray, r_c_world: np.ndarray) -> np.ndarray:
    """Joint angles that put the model's endpoint on r_0 + r_c (damped Newton IK), rad."""
    data = robot.model.createData()
    rows, fid = robot.task_rows, robot.frame_id
    pin.framesForwardKinematics(robot.model, data, q0)
    r0 = data.oMf[fid].translation[rows].copy()
    q = np.array(q0, dtype=float)
    out = np.empty((len(r_c_world), robot.nq))
    for k, target in enumerate(r_c_world):
        for _ in range(20):
            pin.framesForwardKinematics(robot.model, data, q)
            err = r0 + target - data.oMf[fid].translation[rows]
            if np.linalg.norm(err) < 1e-10:
                break
            J = pin.computeFrameJacobian(robot.model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            J = J[rows]
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(len(rows)), err)
            q = pin.integrate(robot.model, q, dq)
        out[k] = q
    return out


def joint_figure(runs: dict[str, SimulationResult], q_desired: np.ndarray, title: str):
    """Joint angles against time (Fig. 6): (a) joint 1, (b) joint 2, in degrees."""
    with plt.rc_context(RC):
        nq = q_desired.shape[1]
        fig, axes = plt.subplots(1, nq, figsize=(4.2 * nq, 3.6))
        t = next(iter(runs.values())).t
        for j, ax in enumerate(np.atleast_1d(axes)):
            ax.plot(t, np.degrees(q_desired[:, j]), **STYLE["desired"])
            for c in ("nominal", "ipl"):
                if c in runs:
                    ax.plot(runs[c].t, np.degrees(runs[c].q[:, j]), **STYLE[c])
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"joint {j + 1} angle [deg]")
            ax.set_title(f"({chr(97 + j)}) joint {j + 1}")
            ax.set_xlim(0, t[-1])  # the whole run: the convergence the paper stresses
        np.atleast_1d(axes)[0].legend(loc="best")
        fig.suptitle(title)
        fig.tight_layout()
    return fig


def cases_figure(
    cases: Sequence[tuple[str, dict[str, SimulationResult]]], title: str, show_desired_each=True
):
    """(a) nominal, (b) proposed; one colour per case, desired dashed (Figs. 7, 10).

    With ``show_desired_each`` every case's reference is drawn dashed in its colour
    (Fig. 7: the references differ); otherwise one black dashed reference (Fig. 10).
    One legend under both panels: a solid line per case, and the dashed style.
    """
    with plt.rc_context(RC):
        fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.6), sharex=True, sharey=True)
        for ax, c, label in zip(
            axes, ("nominal", "ipl"), ("(a) nominal", "(b) proposed (IPL)"), strict=True
        ):
            for i, (case, runs) in enumerate(cases):
                color = CASE_COLORS[i % len(CASE_COLORS)]
                if show_desired_each or i == 0:
                    _xy(ax, runs[c].r_c_world, color=color if show_desired_each else "black",
                        linestyle="--", linewidth=1.3, zorder=3)  # fmt: skip
                _xy(ax, runs[c].r_e_model_world, color=color, linewidth=1.8, label=case)
            xy_axes(ax, label)
        handles = [
            Line2D([], [], color=CASE_COLORS[i % len(CASE_COLORS)], linewidth=1.8, label=case)
            for i, (case, _) in enumerate(cases)
        ]
        dashed = "desired (dashed, each case's colour)" if show_desired_each else "desired"
        handles.append(Line2D([], [], color="black", linestyle="--", linewidth=1.3, label=dashed))
        fig.suptitle(title)
        fig.tight_layout(rect=(0, 0.1, 1, 1))
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4))
    return fig


def force_and_trajectory_figure(
    runs: dict[str, SimulationResult],
    title: str,
    extra: tuple[str, SimulationResult] | None = None,
):
    """(a) applied force against time, (b) trajectories (Figs. 8, 9)."""
    with plt.rc_context(RC):
        fig, (ax_f, ax_xy) = plt.subplots(1, 2, figsize=(9.6, 4.2))
        ref = runs["ipl"]
        end = min(ref.t[-1], 1.5)
        ax_f.plot(ref.t, ref.force_world[:, 0], **STYLE["force_x"])
        ax_f.plot(ref.t, ref.force_world[:, 1], **STYLE["force_y"])
        ax_f.set_xlim(0, end)
        ax_f.set_xlabel("time [s]")
        ax_f.set_ylabel("force [N]")
        ax_f.set_title("(a) applied force")
        legend_below(ax_f, ncol=2)
        _xy(ax_xy, ref.r_c_world, **STYLE["desired"])
        for c in ("nominal", "ipl"):
            _xy(ax_xy, runs[c].r_e_model_world, **STYLE[c])
        if extra is not None:
            label, res = extra
            _xy(ax_xy, res.r_c_world, color="grey", linestyle=":", linewidth=1.6, label=label)
        xy_axes(ax_xy, "(b) endpoint trajectory")
        legend_below(ax_xy, ncol=2, fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
    return fig


def overview_figure(runs: dict[str, SimulationResult], q_desired: np.ndarray):
    """The README's figure (Figs. 5 and 6b side by side, sized for a page's width).

    (a) the fingertip path through the controller's model, mm; (b) joint 2 against time,
    deg: nominal control lags (joint 2 is the lighter distal joint), IPL follows.
    """
    with plt.rc_context({**RC, "font.size": 11, "axes.titlesize": 12, "legend.fontsize": 10}):
        fig, (ax_xy, ax_q) = plt.subplots(
            1, 2, figsize=(10.0, 4.2), gridspec_kw={"width_ratios": [1.0, 1.35]}
        )
        ref = runs["ipl"]
        _xy(ax_xy, ref.r_c_world, **STYLE["desired"])
        for c in ("nominal", "ipl"):
            _xy(ax_xy, runs[c].r_e_model_world, **STYLE[c])
        xy_axes(ax_xy, "(a) fingertip path, 0.2 N in x and y for 0.5 s")
        legend_below(ax_xy, ncol=3)
        end = min(ref.t[-1], 2.0)
        ax_q.plot(ref.t, np.degrees(q_desired[:, 1]), **STYLE["desired"])
        for c in ("nominal", "ipl"):
            ax_q.plot(runs[c].t, np.degrees(runs[c].q[:, 1]), **STYLE[c])
        ax_q.axvspan(0.0, 0.5, color="#2ca02c", alpha=0.08, linewidth=0)
        ax_q.text(0.25, 0.04, "force on", transform=ax_q.get_xaxis_transform(), ha="center",
                  color="#2ca02c")  # fmt: skip
        ax_q.set_xlim(0, end)
        ax_q.set_xlabel("time [s]")
        ax_q.set_ylabel("joint 2 angle [deg]")
        ax_q.set_title("(b) joint 2: nominal lags, IPL follows")
        fig.suptitle("Friction error in the controller's model (-0.01 N m s/rad)")
        fig.tight_layout()
    return fig


def save(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` (its suffix names the format; PNG at :data:`PNG_DPI`), close it."""
    fig.savefig(path, dpi=PNG_DPI)
    plt.close(fig)
    return path


def save_all(fig, stem: Path, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and any of ``svg``, ``pdf``; close it. Returns the paths."""
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ParameterError("formats", list(formats), f"must be some of {FORMATS}")
    stem = Path(stem)
    paths = []
    for f in dict.fromkeys(formats):
        path = stem.with_name(f"{stem.name}.{f}")
        fig.savefig(path, dpi=PNG_DPI)
        paths.append(path)
    plt.close(fig)
    return paths
