"""The robustness figure: the paper's Fig. 10 as curves instead of five points.

Deviation (the paper's measure, max over the run of |r_e - r_c| through the controller's
model, mm) against the size of one model error, -40% ... +40%, for each parameter (mass,
COM position, link length, link radius of both links; viscous friction as a relative
error of the true 0.05 N m s/rad, so the paper's -0.01 is -20%), nominal control against
IPL, on the Fig. 5 / Fig. 10 case (0.2 N along x and y for 0.5 s, 8 s simulated).
Colours and line styles are :data:`sim.view.plots.STYLE`'s, as in every other figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sim.paper.section4 import CONTROLLERS
from sim.studies.sweep import RunSpec, grid

ROBUSTNESS_KINDS = ("mass", "com", "length", "radius", "friction")
ROBUSTNESS_SIZES = tuple(float(v) for v in np.round(np.linspace(-0.4, 0.4, 9), 10))
ROBUSTNESS_SCENARIO = "fig10/friction"
KIND_LABELS = {
    "mass": "link mass",
    "com": "COM position",
    "length": "link length",
    "radius": "link radius",
    "friction": "viscous friction",
}
#: Where the paper's Fig. 10 points sit (relative size of each error).
PAPER_POINTS = {"mass": 0.2, "com": 0.2, "length": 0.2, "radius": 0.2, "friction": -0.2}


def robustness_specs(
    sizes: Sequence[float] = ROBUSTNESS_SIZES,
    kinds: Sequence[str] = ROBUSTNESS_KINDS,
    scenario: str = ROBUSTNESS_SCENARIO,
    controllers: Sequence[str] = CONTROLLERS,
    duration: float | None = None,
) -> list[RunSpec]:
    """The sweep behind the figure: kinds x sizes (fractions) x controllers, one seed."""
    return grid([scenario], kinds, sizes, controllers, (0,), duration)


def curves(
    rows: Sequence[dict[str, Any]], metric: str = "max_dev_mm"
) -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]:
    """(kind, controller) -> (sizes, metric values) sorted by size; failed runs are NaN."""
    out: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for r in rows:
        v = r.get(metric)
        value = float(v) if (v is not None and v != "" and not r.get("error")) else np.nan
        out.setdefault((r["error_kind"], r["controller"]), []).append(
            (float(r["error_size"]), value)
        )
    result = {}
    for key, pts in out.items():
        pts.sort()
        result[key] = (np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
    return result


def robustness_figure(
    rows: Sequence[dict[str, Any]],
    metric: str = "max_dev_mm",
    title: str = "Deviation against model error (Fig. 10 as curves)",
    log: bool = True,
):
    """One panel per error kind: ``metric`` (mm) against error size (%), nominal vs IPL.

    Failed runs (an ``error`` in the row) are gaps in the curves and counted in the panel
    title. The dotted vertical line marks the paper's Fig. 10 point for that parameter.
    """
    import matplotlib.pyplot as plt

    from sim.view import plots  # sets the Agg backend

    data = curves(rows, metric)
    kinds = [k for k in ROBUSTNESS_KINDS if any(key[0] == k for key in data)]
    kinds += sorted({key[0] for key in data} - set(kinds))
    with plt.rc_context(plots.RC):
        fig, axes = plt.subplots(
            1, len(kinds), figsize=(3.0 * len(kinds) + 0.6, 3.4), sharey=log, squeeze=False
        )
        for ax, kind in zip(axes[0], kinds, strict=True):
            failed = 0
            for c in CONTROLLERS:
                if (kind, c) not in data:
                    continue
                x, y = data[(kind, c)]
                failed += int(np.isnan(y).sum())
                ax.plot(100.0 * x, y, marker="o", markersize=3, **plots.STYLE[c])
            if kind in PAPER_POINTS:
                ax.axvline(100.0 * PAPER_POINTS[kind], color="grey", linestyle=":", linewidth=1)
            ax.set_xlabel(f"{KIND_LABELS.get(kind, kind)} error [%]")
            ax.set_title(KIND_LABELS.get(kind, kind) + (f" ({failed} failed)" if failed else ""))
            if log:
                ax.set_yscale("log")
        axes[0][0].set_ylabel(
            "max deviation [mm]" if metric == "max_dev_mm" else metric.replace("_", " ")
        )
        axes[0][0].legend(loc="best", fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
    return fig
