"""Sweeps: grids and seeded samples, any executor (local pool, dask.distributed), failures
kept in the table, CSV round trip, the CLI, and the robustness figure."""

import dataclasses
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest

from maxwell_control import ParameterError
from sim import cli
from sim.loop.metrics import deviation_metrics
from sim.paper.section4 import get_scenario
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import FingerParameters
from sim.studies.robustness import curves, robustness_figure, robustness_specs
from sim.studies.sweep import (
    COLUMNS,
    RunSpec,
    build_scenario,
    grid,
    injected_errors,
    read_csv,
    run_spec,
    sample,
    sweep,
    write_csv,
)

SHORT = 0.15  # s simulated: enough to differ between error sizes, fast


def test_grid_is_the_full_product_in_order():
    specs = grid(["fig5", "fig10/mass"], ["mass", "length"], [-0.1, 0.2], seeds=(0, 1))
    assert len(specs) == 2 * 2 * 2 * 2 * 2
    assert specs[0] == RunSpec("fig5", "mass", -0.1, "nominal", 0)
    assert specs[1] == RunSpec("fig5", "mass", -0.1, "nominal", 1)
    assert specs[2] == RunSpec("fig5", "mass", -0.1, "ipl", 0)
    assert specs[-1] == RunSpec("fig10/mass", "length", 0.2, "ipl", 1)
    assert len(set(specs)) == len(specs)


def test_bad_sweep_input_is_a_clear_error():
    with pytest.raises(ParameterError, match="scenario"):
        grid(["fig99"], ["mass"], [0.1])
    with pytest.raises(ParameterError, match="sizes"):
        grid(["fig5"], ["mass"], [])
    with pytest.raises(ParameterError, match="error_kind"):
        RunSpec("fig5", "colour", 0.1, "ipl")
    with pytest.raises(ParameterError, match="controller"):
        RunSpec("fig5", "mass", 0.1, "pid")
    with pytest.raises(ParameterError, match="duration"):
        RunSpec("fig5", "mass", 0.1, "ipl", duration=-1.0)
    with pytest.raises(ParameterError, match="rng"):
        sample(3, 42, ["fig5"], ["mass"])
    with pytest.raises(ParameterError, match="specs"):
        sweep([("fig5", "mass", 0.1, "ipl")], progress=False)


def test_sample_is_seeded_and_within_range():
    a = sample(50, np.random.default_rng(7), ["fig5", "fig9"], ["mass", "friction"], (-0.3, 0.1))
    b = sample(50, np.random.default_rng(7), ["fig5", "fig9"], ["mass", "friction"], (-0.3, 0.1))
    c = sample(50, np.random.default_rng(8), ["fig5", "fig9"], ["mass", "friction"], (-0.3, 0.1))
    assert a == b and a != c
    sizes = np.array([s.error_size for s in a])
    assert sizes.min() >= -0.3 and sizes.max() <= 0.1
    assert {s.scenario for s in a} == {"fig5", "fig9"}
    assert {s.controller for s in a} == {"nominal", "ipl"}
    assert len({s.seed for s in a}) == 50


def test_injected_errors_follow_the_documented_conventions():
    true = FingerParameters()
    fr = injected_errors("friction", -0.2, true)  # the paper's -0.01 N m s/rad
    assert [e.value for e in fr] == pytest.approx([-0.01, -0.01])
    model = apply_errors(true, fr)
    assert [link.viscous_friction for link in model.links] == pytest.approx([0.04, 0.04])
    assert injected_errors("length", 0.3, true) == (InjectedError("length", 0.3),)
    assert injected_errors("none", 0.3, true) == ()
    assert injected_errors("scenario", 0.3, true) is None
    r1, r2 = injected_errors("random", 0.2, true, 5), injected_errors("random", 0.2, true, 6)
    assert r1 == injected_errors("random", 0.2, true, 5) and r1 != r2
    rel = [e.value for e in r1 if e.kind != "friction"]
    assert len(r1) == 10 and max(abs(v) for v in rel) <= 0.2


def test_build_scenario_uses_the_scenario_machinery():
    base = get_scenario("fig10/friction")
    s = build_scenario(RunSpec("fig10/friction", "mass", 0.3, "ipl", duration=1.0))
    assert s.errors == (InjectedError("mass", 0.3),) and s.duration == 1.0
    same = ("key", "M_d", "K_d", "C_d", "G_p", "G_v", "q0", "dt", "dt_sub", "true_params")
    assert all(getattr(s, f) == getattr(base, f) for f in same)
    assert s.force(0.1).tolist() == base.force(0.1).tolist()
    kept = build_scenario(RunSpec("fig10/length", "scenario", 0.0, "ipl"))
    assert kept.errors == get_scenario("fig10/length").errors == (InjectedError("length", 0.2),)
    assert kept.duration == get_scenario("fig10/length").duration


def test_a_row_equals_a_direct_run_of_the_same_scenario():
    spec = RunSpec("fig5/friction", "length", 0.2, "nominal", duration=SHORT)
    row = run_spec(spec, index=3)
    s = dataclasses.replace(
        get_scenario("fig5/friction"), errors=(InjectedError("length", 0.2),), duration=SHORT
    )
    direct = deviation_metrics(s.run("nominal"), np.diag(s.C_d))
    assert row["error"] == "" and row["index"] == 3
    assert row["max_dev_mm"] == direct["max_dev_mm"]
    assert row["final_true_y_m"] == direct["final_true_m"][1]
    assert set(COLUMNS) <= set(row)


def _mixed_specs():
    ok = grid(["fig10/friction"], ["mass", "friction"], [-0.3, 0.3], ["ipl"], duration=SHORT)
    bad = [
        RunSpec("fig10/friction", "mass", -1.5, "ipl", duration=SHORT),  # mass x (1 - 1.5)
        RunSpec("fig10/friction", "friction", -1.5, "nominal", duration=SHORT),  # < 0 friction
    ]
    return [ok[0], bad[0], ok[1], ok[2], bad[1], ok[3]]


@pytest.fixture(scope="module")
def local_rows():
    with ProcessPoolExecutor(max_workers=2) as pool:
        return sweep(_mixed_specs(), pool, progress=False)


def test_local_pool_sweep_keeps_order_and_reports_failures(local_rows):
    specs = _mixed_specs()
    assert [r["index"] for r in local_rows] == list(range(len(specs)))
    assert [(r["error_kind"], r["error_size"]) for r in local_rows] == [
        (s.error_kind, s.error_size) for s in specs
    ]
    failed = [r for r in local_rows if r["error"]]
    assert [r["index"] for r in failed] == [1, 4]
    assert "ParameterError" in failed[0]["error"] and "> -1" in failed[0]["error"]
    assert "negative" in failed[1]["error"]
    assert all(r["max_dev_mm"] is None for r in failed)
    good = [r for r in local_rows if not r["error"]]
    assert all(np.isfinite(r["max_dev_mm"]) and r["max_dev_mm"] > 0 for r in good)
    # different error sizes give different deviations (the errors reached the model)
    assert len({r["max_dev_mm"] for r in good}) == len(good)


def test_default_executor_is_a_local_pool_with_the_same_results(local_rows):
    specs = _mixed_specs()[:2]
    rows = sweep(specs, progress=False)
    assert [r["max_dev_mm"] for r in rows] == [r["max_dev_mm"] for r in local_rows[:2]]
    assert rows[1]["error"] == local_rows[1]["error"]


class _DyingExecutor(Executor):
    """Every second run's worker 'dies'; the others run in-process."""

    def __init__(self):
        self.n = 0

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        self.n += 1
        if self.n % 2 == 0:
            fut.set_exception(BrokenProcessPool("a worker died"))
        else:
            fut.set_result(fn(*args, **kwargs))
        return fut


def test_a_lost_worker_is_a_row_with_an_error_not_a_lost_run():
    specs = grid(["fig10/friction"], ["mass"], [0.1, 0.2, 0.3, 0.4], ["ipl"], duration=0.05)
    rows = sweep(specs, _DyingExecutor(), progress=False)
    assert len(rows) == 4
    assert [bool(r["error"]) for r in rows] == [False, True, False, True]
    assert "BrokenProcessPool: a worker died" in rows[1]["error"]
    assert rows[3]["error_size"] == 0.4 and rows[3]["max_dev_mm"] is None


def test_dask_distributed_in_process_cluster_gives_the_same_table(local_rows):
    distributed = pytest.importorskip("distributed")  # in the test extra: never skipped in CI
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        rows = sweep(_mixed_specs(), client.get_executor(), progress=False)
    for a, b in zip(rows, local_rows, strict=True):
        assert a["max_dev_mm"] == b["max_dev_mm"] and a["error"] == b["error"]


def test_dask_distributed_worker_processes_over_tcp(local_rows):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1")
        rows = sweep(_mixed_specs()[:3], client.get_executor(), progress=False)
    assert [r["max_dev_mm"] for r in rows] == [r["max_dev_mm"] for r in local_rows[:3]]
    assert rows[1]["error"].startswith("ParameterError")


def test_csv_round_trip_keeps_failures(local_rows, tmp_path):
    path = write_csv(local_rows, tmp_path / "a" / "sweep.csv")
    back = read_csv(path)
    assert len(back) == len(local_rows)
    for a, b in zip(back, local_rows, strict=True):
        assert a["index"] == b["index"] and a["error"] == b["error"]
        assert a["max_dev_mm"] == b["max_dev_mm"]  # repr round-trips floats exactly
    header = path.read_text().splitlines()[0].split(",")
    assert header[: len(COLUMNS)] == list(COLUMNS)


def test_sweep_draws_its_progress_only_when_asked_or_on_a_terminal(capsys):
    specs = grid(["fig5"], ["mass"], [0.1, 0.2], ["ipl"], duration=0.05)
    sweep(specs, _DyingExecutor())  # None: stdout/stderr are captured, not terminals
    assert capsys.readouterr().err == ""
    sweep(specs, _DyingExecutor(), progress=True)
    err = capsys.readouterr().err
    assert "2/2 runs" in err and "1 failed" in err and err.endswith("\n")


def test_progress_callable_gets_done_and_failed():
    calls = []
    specs = grid(["fig5"], ["mass"], [0.1, 0.2], ["ipl"], duration=0.05)
    sweep(specs, _DyingExecutor(), lambda done, failed: calls.append((done, failed)))
    assert [d for d, _ in calls] == [1, 2] and calls[-1] == (2, 1)


def test_cli_sweep_writes_csv_and_figure_and_flags_failures(tmp_path, capsys):
    out = tmp_path / "sw"
    argv = ["sweep", "--kinds", "mass", "--sizes", "-0.2", "0.2", "--duration", "0.05"]
    assert cli.main([*argv, "--jobs", "1", "--out", str(out)]) == 0
    rows = read_csv(out / "sweep.csv")
    assert [(r["error_size"], r["controller"]) for r in rows] == [
        (-0.2, "nominal"), (-0.2, "ipl"), (0.2, "nominal"), (0.2, "ipl"),
    ]  # fmt: skip
    assert (out / "robustness.png").stat().st_size > 10_000
    assert "4 runs" in capsys.readouterr().out
    bad = tmp_path / "bad"
    code = cli.main([*argv[:4], "-1.5", "--duration", "0.05", "--quiet", "--out", str(bad)])
    assert code == 1
    assert capsys.readouterr().out == ""
    assert sum(bool(r["error"]) for r in read_csv(bad / "sweep.csv")) == 2
    sampled = tmp_path / "sampled"
    args = [*argv, "--sample", "3", "--seed", "4", "--no-figure", "--quiet", "--out", str(sampled)]
    assert cli.main(args) == 0
    assert len(read_csv(sampled / "sweep.csv")) == 3
    assert not (sampled / "robustness.png").exists()


def test_robustness_grid_and_curves():
    specs = robustness_specs()
    assert len(specs) == 5 * 9 * 2
    sizes = sorted({s.error_size for s in specs})
    assert sizes[0] == -0.4 and sizes[-1] == 0.4 and 0.0 in sizes and len(sizes) == 9
    rows = [
        {"error_kind": "mass", "controller": "ipl", "error_size": 0.2, "max_dev_mm": 2.0,
         "error": ""},
        {"error_kind": "mass", "controller": "ipl", "error_size": -0.2, "max_dev_mm": 1.0,
         "error": ""},
        {"error_kind": "mass", "controller": "ipl", "error_size": 0.0, "max_dev_mm": None,
         "error": "ParameterError: x"},
    ]  # fmt: skip
    x, y = curves(rows)[("mass", "ipl")]
    assert x.tolist() == [-0.2, 0.0, 0.2]
    assert y[0] == 1.0 and np.isnan(y[1]) and y[2] == 2.0


def test_robustness_figure_uses_the_shared_style():
    from sim.view.plots import STYLE

    rows = []
    for kind in ("mass", "friction"):
        for c, scale in (("nominal", 10.0), ("ipl", 1.0)):
            for e in (-0.4, 0.0, 0.4):
                rows.append(
                    {"error_kind": kind, "controller": c, "error_size": e,
                     "max_dev_mm": scale * (1 + abs(e)), "error": ""}
                )  # fmt: skip
    fig = robustness_figure(rows)
    axes = fig.axes
    assert len(axes) == 2
    lines = [ln for ln in axes[0].get_lines() if ln.get_label() in ("nominal", "proposed (IPL)")]
    colours = {ln.get_label(): ln.get_color() for ln in lines}
    assert colours == {
        STYLE["nominal"]["label"]: STYLE["nominal"]["color"],
        STYLE["ipl"]["label"]: STYLE["ipl"]["color"],
    }
    nominal = next(ln for ln in lines if ln.get_label() == "nominal")
    assert nominal.get_xdata().tolist() == [-40.0, 0.0, 40.0]  # percent
