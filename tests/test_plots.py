"""One style in every figure: desired/nominal/IPL look the same, axes carry units."""

from __future__ import annotations

import matplotlib.colors as mcolors
import numpy as np
import pytest

from sim.paper.section4 import Scenario
from sim.view import plots
from sim.world.forces import ConstantForce

LABELS = {"desired": "desired", "nominal": "nominal", "ipl": "proposed (IPL)"}


@pytest.fixture(scope="module")
def runs():
    s = Scenario("t", "t", "test", ConstantForce([0.2, 0.2], 0.0, 0.1), duration=0.3)
    return {c: s.run(c) for c in ("nominal", "ipl")}


def all_figures(runs):
    q_des = np.repeat(runs["ipl"].q[:1], len(runs["ipl"].t), axis=0)
    cases = [("a", runs), ("b", runs), ("c", runs)]
    return {
        "trajectory": plots.trajectory_figure(runs, "t"),
        "joints": plots.joint_figure(runs, q_des, "t"),
        "cases": plots.cases_figure(cases, "t"),
        "cases_one_desired": plots.cases_figure(cases, "t", show_desired_each=False),
        "force": plots.force_and_trajectory_figure(runs, "t"),
        "overview": plots.overview_figure(runs, q_des),
    }


def test_every_axis_is_labelled_with_a_unit(runs):
    for name, fig in all_figures(runs).items():
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                assert "[" in label and label.endswith("]"), (name, label)
        plots.plt.close(fig)


def test_desired_nominal_ipl_have_one_look_everywhere(runs):
    seen = set()
    for name, fig in all_figures(runs).items():
        for ax in fig.axes:
            for line in ax.get_lines():
                for key, label in LABELS.items():
                    if line.get_label() == label:
                        style = plots.STYLE[key]
                        assert mcolors.same_color(line.get_color(), style["color"]), name
                        assert line.get_linestyle() == {"-": "-", "--": "--"}[style["linestyle"]]
                        seen.add(key)
        plots.plt.close(fig)
    assert seen == set(LABELS)


def test_case_colours_never_look_like_nominal_or_ipl(runs):
    reserved = [plots.STYLE["nominal"]["color"], plots.STYLE["ipl"]["color"]]
    for c in plots.CASE_COLORS:
        assert not any(mcolors.same_color(c, r) for r in reserved)
    fig = plots.cases_figure([("a", runs), ("b", runs)], "t")
    for ax in fig.axes:
        for line in ax.get_lines():
            assert not any(mcolors.same_color(line.get_color(), r) for r in reserved)
    # one legend for the figure, none per panel (Fig. 7 had six entries in each panel)
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    plots.plt.close(fig)
