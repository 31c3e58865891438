"""The paper's Section 4, reproduced by `maxwell-sim reproduce` and checked record by record."""

import json

import numpy as np
import pytest

from sim.cli import main

FIGURES = ("fig5", "fig6", "fig7", "fig8", "fig9", "fig10")


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--out", str(out), "--quiet"]) == 0
    records = json.loads((out / "metrics.json").read_text())
    index = {(r["scenario"], r["case"], r["controller"]): r for r in records}
    return out, records, index


def test_every_figure_and_record_is_written(reproduced):
    out, records, index = reproduced
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 10_000
    expected = {
        ("fig5", "friction"), ("fig7", "mdkd"), ("fig7", "cd4"), ("fig8", "sequential"),
        ("fig8", "simultaneous"), ("fig9", "circular"), ("fig10", "friction"), ("fig10", "mass"),
        ("fig10", "com"), ("fig10", "length"), ("fig10", "radius"),
    }  # fmt: skip
    section4 = {r["scenario"] for r in records} & set(FIGURES)  # Section 5 records: issue 3
    assert {(r["scenario"], r["case"]) for r in records if r["scenario"] in section4} == expected
    keys = {"max_dev_mm", "rms_dev_mm", "max_dev_true_mm", "final_m", "final_true_m",
            "predicted_final_m", "duration_s", "controller"}  # fmt: skip
    for r in records:
        if r["scenario"] not in section4:
            continue
        assert keys <= r.keys()
        assert r["controller"] in ("nominal", "ipl")


def test_fig5_ipl_within_1mm_and_10x_better_than_nominal(reproduced):
    _, _, idx = reproduced
    ipl, nom = idx[("fig5", "friction", "ipl")], idx[("fig5", "friction", "nominal")]
    assert ipl["max_dev_mm"] <= 1.0
    assert nom["max_dev_mm"] >= 10.0 * ipl["max_dev_mm"]


def test_fig6_joint2_lags_most_under_nominal(reproduced):
    _, _, idx = reproduced
    nom = idx[("fig5", "friction", "nominal")]["max_joint_dev_deg"]
    ipl = idx[("fig5", "friction", "ipl")]["max_joint_dev_deg"]
    assert nom[1] > nom[0]  # joint 2 (the lighter distal joint) deviates more
    assert nom[1] > 5.0 * ipl[1]


@pytest.mark.parametrize(
    "key",
    [
        ("fig5", "friction"),
        ("fig7", "mdkd"),
        ("fig7", "cd4"),
        ("fig8", "sequential"),
        ("fig8", "simultaneous"),
    ],
)
def test_ipl_rest_position_is_Cinv_impulse(reproduced, key):
    _, _, idx = reproduced
    r = idx[(*key, "ipl")]
    err = np.linalg.norm(np.subtract(r["final_true_m"], r["predicted_final_m"]))
    assert err < 0.5e-3


def test_fig7_end_points(reproduced):
    _, _, idx = reproduced
    assert np.allclose(idx[("fig7", "cd4", "ipl")]["final_true_m"], [0.025, 0.025], atol=0.5e-3)
    assert np.allclose(idx[("fig7", "mdkd", "ipl")]["final_true_m"], [0.05, 0.05], atol=0.5e-3)
    assert np.allclose(idx[("fig7", "cd4", "nominal")]["final_true_m"], [0.025, 0.025], atol=0.5e-3)


def test_fig8_sequential_ends_where_simultaneous_does(reproduced):
    _, _, idx = reproduced
    seq = idx[("fig8", "sequential", "ipl")]["final_true_m"]
    sim = idx[("fig8", "simultaneous", "ipl")]["final_true_m"]
    assert np.linalg.norm(np.subtract(seq, sim)) < 0.5e-3


def test_fig9_ipl_follows_the_curved_path(reproduced):
    _, _, idx = reproduced
    ipl, nom = idx[("fig9", "circular", "ipl")], idx[("fig9", "circular", "nominal")]
    assert ipl["max_dev_mm"] <= 1.0 and nom["max_dev_mm"] > 5 * ipl["max_dev_mm"]


def test_fig10_ipl_within_1mm_and_friction_hurts_nominal_most(reproduced):
    _, records, idx = reproduced
    fig10 = [r for r in records if r["scenario"] == "fig10"]
    for r in fig10:
        if r["controller"] == "ipl":
            assert r["max_dev_mm"] <= 1.0, r["case"]
    nominal = {r["case"]: r["max_dev_mm"] for r in fig10 if r["controller"] == "nominal"}
    assert max(nominal, key=nominal.get) == "friction"
    # the paper: the second-largest nominal case is smaller than ... and is the link length
    assert sorted(nominal, key=nominal.get)[-2] == "length"


def test_length_error_shows_as_a_scaling_of_the_true_endpoint(reproduced):
    _, _, idx = reproduced
    r = idx[("fig10", "length", "ipl")]
    assert r["max_dev_mm"] < 1.0 < r["max_dev_true_mm"]
    ratio = np.divide(r["final_true_m"], r["final_m"])
    assert np.all((ratio > 0.75) & (ratio < 0.95))  # the model's links are 20% longer
