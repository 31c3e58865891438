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


@pytest.fixture(scope="module")
def section4_figures():
    """Every Section 4 figure of ``maxwell-sim reproduce``, from the paper's scenarios."""
    from sim.paper.reproduce import make_figures, run_all
    from sim.paper.section4 import section4_scenarios

    scenarios = section4_scenarios()
    figs = make_figures(run_all(scenarios, jobs=2), scenarios)
    yield figs
    for fig in figs.values():
        plots.plt.close(fig)


def _legend_boxes(fig):
    fig.canvas.draw()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += list(fig.legends)
    return [lg.get_window_extent() for lg in legends]


def test_no_legend_box_covers_a_plotted_point_in_the_section4_figures(section4_figures):
    assert set(section4_figures) == {
        "fig5", "fig6", "overview", "fig7", "fig8", "fig9", "fig10"
    }  # fmt: skip
    covered = []
    for name, fig in section4_figures.items():
        boxes = _legend_boxes(fig)
        assert boxes, name
        for ax in fig.axes:
            for line in ax.get_lines():
                xy = line.get_xydata()
                if len(xy) == 0 or not line.get_visible():
                    continue
                pts = ax.transData.transform(xy)
                for box in boxes:
                    inside = (
                        (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1)
                        & (pts[:, 1] > box.y0) & (pts[:, 1] < box.y1)
                    )  # fmt: skip
                    if inside.any():
                        covered.append((name, ax.get_title(), line.get_label()))
    assert covered == [], covered


def test_the_overlap_check_sees_a_legend_on_the_data(runs):
    fig, ax = plots.plt.subplots()
    ax.plot([0, 1], [0, 1], label="a line")
    ax.plot([0, 1], [0.5, 0.5], label="another")
    ax.legend(loc="center")
    (box,) = _legend_boxes(fig)
    pts = ax.transData.transform(ax.get_lines()[1].get_xydata())
    mid = ax.transData.transform([[0.5, 0.5]])[0]
    assert box.x0 < mid[0] < box.x1 and box.y0 < mid[1] < box.y1  # the check's premise
    assert len(pts) == 2
    plots.plt.close(fig)


def test_every_text_of_the_section4_figures_fits_on_the_figure(section4_figures):
    for name, fig in section4_figures.items():
        fig.canvas.draw()
        width = fig.bbox.width
        for text in fig.texts + [t for ax in fig.axes for t in (ax.title, ax.xaxis.label)]:
            box = text.get_window_extent()
            assert box.x0 >= 0 and box.x1 <= width, (name, text.get_text())


def test_fig6_shows_the_whole_run(section4_figures):
    for ax in section4_figures["fig6"].axes:
        assert ax.get_xlim()[1] == pytest.approx(8.0, abs=0.01)


def test_fig10_says_the_length_case_is_in_the_controllers_frame(section4_figures):
    title = section4_figures["fig10"].texts[0].get_text()
    assert "controller's model" in title and "length" in title


def test_png_at_150_dpi_or_more_and_vector_formats_on_request(runs, tmp_path):
    from PIL import Image

    fig = plots.trajectory_figure(runs, "t")
    paths = plots.save_all(fig, tmp_path / "f", ("png", "svg", "pdf"))
    assert [p.name for p in paths] == ["f.png", "f.svg", "f.pdf"]
    dpi = Image.open(paths[0]).info["dpi"]
    assert min(dpi) >= 150
    assert paths[1].read_text().lstrip().startswith("<?xml") and "<svg" in paths[1].read_text()
    assert paths[2].read_bytes().startswith(b"%PDF")
    with pytest.raises(plots.ParameterError):
        plots.save_all(plots.trajectory_figure(runs, "t"), tmp_path / "g", ("jpg",))
