"""The CLI never surprises: one-line errors, no ignored flag, help with units and defaults."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import maxwell_control
from sim.cli import _parser, main
from sim.extra import SIM_EXTRA

ROOT = Path(__file__).resolve().parent.parent


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``maxwell-sim argv``, argparse's exits included."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def assert_one_line_error(code: int, err: str, *words: str) -> None:
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("maxwell-sim") and "error:" in lines[0], err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, err)


def _read_only_folder(tmp_path: Path) -> Path:
    """A folder nobody may write: chmod 555, or /proc where chmod does not bind (root)."""
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        (folder / "probe").write_text("")
    except OSError:
        return folder
    (folder / "probe").unlink()
    return Path("/proc")


@pytest.mark.parametrize(
    "command",
    [
        ["reproduce", "--only", "fig7/cd4"],
        ["run", "--scenario", "fig7/cd4", "--duration", "0.05"],
        ["sweep", "--sizes", "0.1", "--kinds", "mass", "--duration", "0.05"],
    ],
    ids=["reproduce", "run", "sweep"],
)
def test_a_bad_out_folder_is_one_line_and_names_the_folder(tmp_path, capsys, command):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me")
    for out in (a_file, a_file / "below", _read_only_folder(tmp_path)):
        code, _, err = run_cli([*command, "--out", str(out)], capsys)
        assert_one_line_error(code, err, "--out", str(out))
    assert a_file.read_text() == "keep me"


def test_the_real_command_prints_no_traceback(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    proc = subprocess.run(
        [sys.executable, "-m", "sim.cli", "reproduce", "--out", str(a_file / "x")],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert_one_line_error(proc.returncode, proc.stderr, "--out")


def _cli_without(modules: tuple[str, ...], argv: list[str], cwd: Path):
    """``maxwell-sim argv`` in a fresh interpreter where ``modules`` cannot be imported."""
    code = (
        f"import sys\nfor m in {modules!r}: sys.modules[m] = None\n"
        f"from sim.cli import main\nsys.exit(main({argv!r}))"
    )
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip


@pytest.mark.parametrize(
    "missing",
    [("matplotlib", "meshcat", "yourdfpy"), ("meshcat",), ("umsgpack",)],
    ids=["base-install", "meshcat", "umsgpack"],
)
def test_without_the_sim_extra_every_command_is_one_line_naming_it(tmp_path, missing):
    expected = [d for d, m in SIM_EXTRA.items() if m in missing]
    for argv in (["list", "--robots"], ["run", "--scenario", "fig5", "--out", "o"]):
        proc = _cli_without(missing, argv, tmp_path)
        assert_one_line_error(proc.returncode, proc.stderr, *expected, "'sim' extra")
        assert proc.stderr.strip().endswith('pip install "maxwell-control[sim]"'), proc.stderr
        named = proc.stderr.split("not installed: ")[1].split(";")[0].split(", ")
        assert named == expected and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []  # nothing written
    help_ = _cli_without(missing, ["run", "--help"], tmp_path)  # help needs no extra
    assert help_.returncode == 0 and "--scenario" in help_.stdout, help_.stderr


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys):
    for address in ("tcp://127.0.0.1:1", "no-port-here"):
        argv = ["sweep", "--scheduler", address, "--scheduler-timeout", "1", "--sizes", "0.1",
                "--kinds", "mass", "--duration", "0.05", "--out", str(tmp_path)]  # fmt: skip
        code, _, err = run_cli(argv, capsys)
        assert_one_line_error(code, err, "scheduler", address)


def test_unknown_only_name_is_an_error_and_leaves_metrics_json_alone(tmp_path, capsys):
    (tmp_path / "metrics.json").write_text("[1]")
    code, _, err = run_cli(["reproduce", "--only", "fig7", "fig99", "--out", str(tmp_path)], capsys)
    assert_one_line_error(code, err, "only", "fig99")
    assert (tmp_path / "metrics.json").read_text() == "[1]"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce", "--jobs", "0"],
        ["reproduce", "--jobs", "-2"],
        ["sweep", "--jobs", "0"],
        ["sweep", "--sample", "0"],
        ["sweep", "--duration", "0"],
        ["run", "--scenario", "fig5", "--duration", "0"],
        ["run", "--scenario", "fig5", "--duration", "-1"],
        ["run", "--scenario", "fig5", "--duration", "nan"],
        ["run", "--scenario", "fig5", "--duration", "inf"],
        ["run", "--scenario", "fig5", "--error", "mass"],
        ["run", "--scenario", "fig5", "--error", "stiffness=0.1"],
        ["run", "--scenario", "fig5", "--error", "mass=big"],
        ["run", "--scenario", "fig99"],
        ["run", "--scenario", "impact", "--duration", "1"],
        ["run", "--scenario", "fig14", "--error", "mass=0.2"],
        ["run", "--scenario", "fig12", "--controller", "ipl"],
        ["run", "--scenario", "fig12", "--html"],
        ["frobnicate"],
    ],
)
def test_bad_values_are_rejected_in_one_line(argv, tmp_path, capsys):
    code, out, err = run_cli([*argv, "--out", str(tmp_path)] if argv[0] != "frobnicate" else argv,
                             capsys)  # fmt: skip
    assert_one_line_error(code, err)
    assert not (tmp_path / "metrics.json").exists()


def test_run_honours_error_and_duration(tmp_path, capsys):
    """``run --scenario fig5 --error mass=0.2 --duration 0.3``: both flags change the run."""
    recs = {}
    for name, extra in (
        ("default", []),
        ("mass", ["--error", "mass=0.2", "--duration", "0.3"]),
        ("friction", ["--error", "friction=-0.01", "--duration", "0.3"]),
    ):
        out = tmp_path / name
        argv = [
            "run",
            "--scenario",
            "fig5",
            "--controller",
            "nominal",
            "--quiet",
            "--out",
            str(out),
        ]
        assert run_cli([*argv, *extra], capsys)[0] == 0
        recs[name] = json.loads((out / "metrics.json").read_text())[0]
    assert recs["default"]["duration_s"] == pytest.approx(8.0)
    assert recs["mass"]["duration_s"] == pytest.approx(0.3)
    assert recs["friction"]["duration_s"] == pytest.approx(0.3)
    # a mass error in a horizontal plane is far smaller than the friction error
    assert recs["mass"]["max_dev_mm"] < 0.5 * recs["friction"]["max_dev_mm"]


def test_run_a_whole_figure_writes_it(tmp_path, capsys):
    code, out, _ = run_cli(["run", "--scenario", "fig7", "--duration", "0.2", "--out",
                            str(tmp_path)], capsys)  # fmt: skip
    assert code == 0
    recs = json.loads((tmp_path / "metrics.json").read_text())
    assert {(r["case"], r["controller"]) for r in recs} == {
        (c, k) for c in ("mdkd", "cd4") for k in ("nominal", "ipl")
    }
    assert (tmp_path / "fig7.png").stat().st_size > 10_000
    assert "cd4" in out and "mdkd" in out


def test_version_matches_the_package_and_pyproject(capsys):
    code, out, _ = run_cli(["--version"], capsys)
    assert code == 0
    assert (
        out.strip() == f"maxwell-sim {maxwell_control.__version__}"
    )  # = pyproject's (test_package)


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def test_help_has_no_rst_and_every_option_states_its_default():
    top = _parser()
    parsers = {"": top, **_subparsers(top)}
    assert set(parsers) >= {"", "reproduce", "run", "list", "sweep"}
    for name, p in parsers.items():
        text = p.format_help()
        assert "``" not in text and ":class:" not in text, name
        for action in p._actions:
            if not action.option_strings or action.nargs == 0:
                continue  # positionals, flags (store_true, --help, --version)
            if action.required or action.dest == "robot":
                continue
            assert "default" in (action.help or ""), (name, action.option_strings)
    run_help = " ".join(parsers["run"].format_help().split())
    assert "friction=X is absolute, N m s/rad" in run_help
    assert "simulated time, s" in run_help
    sweep_help = " ".join(parsers["sweep"].format_help().split())
    assert "relative for every kind, friction included" in sweep_help


def test_run_a_section5_scenario_by_name_writes_its_records_and_figure(tmp_path, capsys):
    code, out, _ = run_cli(["run", "--scenario", "impact", "--out", str(tmp_path)], capsys)
    assert code == 0
    recs = json.loads((tmp_path / "metrics.json").read_text())
    assert {r["scenario"] for r in recs} == {"impact"} and len(recs) == 4
    assert (tmp_path / "impact.png").stat().st_size > 10_000
    assert "maxwell_ipl" in out


def test_help_prints_percent_signs_not_their_escapes():
    top = _parser()
    for name, p in {"": top, **_subparsers(top)}.items():
        assert "%%" not in p.format_help(), name
    sweep_help = " ".join(_subparsers(top)["sweep"].format_help().split())
    assert "(-0.2 = -20% of the true 0.05 N m s/rad" in sweep_help
    run_help = " ".join(_subparsers(top)["run"].format_help().split())
    assert "(0.2 = +20%)" in run_help  # option help: argparse's own %-formatting


def test_report_update_docs_outside_a_source_checkout_is_a_clear_error(
    tmp_path, capsys, monkeypatch
):
    from sim.paper import report

    (tmp_path / "metrics.json").write_text("[]")
    installed = tmp_path / "site-packages"  # what an installed package's root is
    installed.mkdir()
    monkeypatch.setattr(report, "SOURCE_ROOT", installed)
    with pytest.raises(SystemExit) as info:
        report.main([str(tmp_path), "--update-docs"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "source checkout" in err and str(installed) in err and "README.md" in err
    assert "Traceback" not in err and "FileNotFoundError" not in err
    assert not (installed / "README.md").exists()  # nothing written


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--robot", "xarm7", "--duration", "1e-4"],
        ["run", "--scenario", "fig7/cd4", "--duration", "0.0005"],
        ["sweep", "--duration", "1e-4"],
    ],
    ids=["robot", "scenario", "sweep"],
)
def test_a_duration_shorter_than_one_period_is_one_line(argv, capsys, tmp_path):
    """A run shorter than the 1 ms control period has no sample: it was an IndexError
    (a traceback, exit 1) after the checks; now argparse's one line, exit 2."""
    code, out, err = run_cli([*argv, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "control period" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("extra", "flag"),
    [
        (["--seed", "5"], "--seed:"),
        (["--sample", "2", "--seeds", "7", "8"], "--seeds:"),
        (["--scheduler-timeout", "3"], "--scheduler-timeout:"),
    ],
    ids=["seed-without-sample", "seeds-with-sample", "timeout-without-scheduler"],
)
def test_a_sweep_flag_that_would_be_ignored_is_one_line(extra, flag, capsys, tmp_path):
    """Each was accepted and did nothing (the sample's seeds are drawn, the grid has no
    generator, the local pool no scheduler): now an error naming the flag, exit 2."""
    code, _, err = run_cli(["sweep", *extra, "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert flag in err and "would be ignored" in err and len(err.strip().splitlines()) == 1


def test_list_offers_twist_only_where_run_takes_it(capsys, tmp_path):
    """``list`` offered ``--scenario push|twist`` for every robot; twist needs rotation
    rows (the UR5's default task is a position task: refused, one line)."""
    code, out, _ = run_cli(["list"], capsys)
    assert code == 0
    lines = {ln.split()[1]: ln for ln in out.splitlines() if ln.startswith("--robot ")}
    assert "twist" in lines["panda"] and "twist" not in lines["ur5"]
    assert "planar" in lines["ur5"] and "twist" not in lines["finger"]
    code, _, err = run_cli(
        ["run", "--robot", "ur5", "--scenario", "twist", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 2 and "rotation rows" in err and len(err.strip().splitlines()) == 1


def test_a_figure_format_for_one_case_is_refused_and_the_figure_takes_it(capsys, tmp_path):
    """``run --scenario fig7/cd4 --figure-format svg`` wrote no figure (one case has none)
    without a word: now one line naming the figure to run; the figure writes the SVG."""
    code, _, err = run_cli(
        ["run", "--scenario", "fig7/cd4", "--figure-format", "svg", "--out", str(tmp_path / "a")],
        capsys,
    )
    assert code == 2 and "--scenario fig7" in err and len(err.strip().splitlines()) == 1
    out = tmp_path / "b"
    argv = ["run", "--scenario", "fig7", "--figure-format", "svg", "--duration", "0.05"]
    code, _, _ = run_cli([*argv, "--quiet", "--out", str(out)], capsys)
    assert code == 0 and len(list(out.glob("*.svg"))) == 1


@pytest.mark.parametrize("robot", [[], ["--robot", "xarm7"]], ids=["finger", "arm"])
def test_an_error_kind_given_twice_is_refused(robot, capsys, tmp_path):
    """``--error mass=0.2 --error mass=0.3`` multiplied the masses by 1.56 without a word."""
    scenario = [] if robot else ["--scenario", "fig7/cd4"]
    argv = ["run", *robot, *scenario, "--error", "mass=0.2", "--error", "mass=0.3"]
    code, _, err = run_cli([*argv, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "mass given 2 times" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("only", "figures"),
    [(["fig7/cd4"], 0), (["impact"], 1), (["singularity"], 1), (["fig5"], 3), (["catch"], 1)],
    ids=["one-case", "impact", "section5-name", "fig5", "a-hand-group"],
)
def test_reproduce_says_how_many_figure_files_it_wrote(only, figures, tmp_path, capsys):
    """``reproduce --only fig7/cd4`` makes no figure (Fig. 7 needs two cases) yet said
    "wrote 2 records, figures and report.md": now the count of figure files, the ones in
    the folder, or "no figures"; a second run into the same folder counts them again."""
    for _ in range(2):
        code, out, _ = run_cli(["reproduce", "--only", *only, "--jobs", "1", "--out",
                                str(tmp_path)], capsys)  # fmt: skip
        assert code == 0
        files = sorted(p.name for p in tmp_path.glob("*.png"))
        assert len(files) == figures, files
        last = out.strip().splitlines()[-1]
        said = "no figures" if figures == 0 else f"{figures} figure file"
        assert said in last and "report.md" in last, last


SHORT_SWEEP = ["sweep", "--kinds", "mass", "--duration", "0.05", "--jobs", "1"]


@pytest.mark.parametrize(
    ("extra", "why"),
    [
        (["--sizes", "0.2"], "at least two error sizes"),
        (["--sizes", "0.2", "--sample", "2"], "at least two error sizes"),
        (["--sizes", "0.1", "0.2", "--scenario", "fig5", "fig10/mass"], "one scenario"),
    ],
    ids=["one-size", "sample-of-one-size", "two-scenarios"],
)
def test_a_sweep_that_draws_no_figure_says_why(extra, why, capsys, tmp_path):
    """One size drew no robustness.png without a word; two scenarios drew one whose curves
    mixed both (the figure is of one scenario). Now no figure, and the line says why."""
    code, out, _ = run_cli([*SHORT_SWEEP, *extra, "--out", str(tmp_path)], capsys)
    assert code == 0 and (tmp_path / "sweep.csv").is_file()
    assert not list(tmp_path.glob("*.png"))
    assert "no figure (robustness.png)" in out and why in out, out
    code, out, _ = run_cli([*SHORT_SWEEP, *extra, "--no-figure", "--out", str(tmp_path)], capsys)
    assert code == 0 and "no figure" not in out  # asked for: nothing to explain


def test_sizes_for_kinds_that_take_none_are_refused(capsys, tmp_path):
    """``--kinds none`` ran every default size (18 identical runs); ``--sizes`` given to
    such kinds is ignored: one line; without --sizes, one size (one run per controller)."""
    argv = ["sweep", "--kinds", "none", "scenario", "--duration", "0.05", "--jobs", "1"]
    code, _, err = run_cli([*argv, "--sizes", "0.1", "0.2", "--out", str(tmp_path)], capsys)
    assert_one_line_error(code, err, "--sizes", "would be ignored")
    code, _, _ = run_cli([*argv, "--quiet", "--out", str(tmp_path)], capsys)
    rows = (tmp_path / "sweep.csv").read_text().strip().splitlines()[1:]
    assert code == 0 and len(rows) == 2 * 2, rows


def _chain_with_limit(limit: str | None, joint_type: str = "revolute") -> str:
    """A 3-joint chain (tests/small_urdfs.py) whose every ``<limit .../>`` is ``limit``."""
    import re

    from small_urdfs import chain_urdf

    text = chain_urdf(types=(joint_type,) * 3)
    return re.sub(r"<limit [^>]*/>", limit or "", text)


@pytest.mark.parametrize(
    ("limit", "words"),
    [
        ('<limit lower="-2.9" upper="2.9" velocity="3"/>', ("has no effort",)),
        ('<limit lower="-2.9" upper="2.9" effort="5"/>', ("has no velocity",)),
        (None, ("revolute joint needs a <limit",)),
        ('<limit lower="-2.9" upper="2.9" effort="5 N m" velocity="3"/>', ("effort is '5 N m'",)),
        ('<limit lower="low" upper="2.9" effort="5" velocity="3"/>', ("lower is 'low'",)),
    ],
    ids=["no-effort", "no-velocity", "no-limit", "effort-not-a-number", "lower-not-a-number"],
)
def test_a_urdf_with_a_bad_limit_is_one_line_and_not_urdfdoms(limit, words, tmp_path, capfd):
    """``run --robot PATH`` on a file whose joint limit urdfdom rejects printed urdfdom's
    ``Error: joint [joint1]: limit has no effort / at line 176 in .../joint.cpp`` lines on
    the C++ stderr before our error: now only our line, naming the joint (fd 2 captured)."""
    path = tmp_path / "arm.urdf"
    path.write_text(_chain_with_limit(limit))
    capfd.readouterr()
    code = main(["run", "--robot", str(path), "--duration", "0.05", "--out", str(tmp_path / "o")])
    err = capfd.readouterr().err
    assert_one_line_error(code, err, "joint1", str(path), *words)
    assert not any(m in err for m in ("urdf_parser", "joint.cpp", "Error:")), err


def test_continuous_joints_without_limits_still_run_and_stay_quiet(tmp_path, capfd):
    """urdfdom accepts a continuous joint without <limit>: the check refuses nothing more."""
    path = tmp_path / "arm.urdf"
    path.write_text(_chain_with_limit(None, "continuous"))
    capfd.readouterr()
    argv = ["run", "--robot", str(path), "--duration", "0.05", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 0
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize(
    ("argv", "said", "pngs"),
    [
        (["--scenario", "fig7/cd4"], "no figure: fig7/cd4 alone makes none (--scenario fig7", 0),
        (["--scenario", "fig7", "--controller", "ipl"], "the figures compare both controllers", 0),
        (["--scenario", "fig7"], "wrote fig7.png", 1),
        (["--scenario", "fig5/friction"], "wrote fig5.png, fig6.png, overview.png", 3),
    ],
    ids=["one-case", "one-controller", "whole-figure", "the-case-fig5-draws"],
)
def test_run_says_which_figures_it_wrote_or_why_none(argv, said, pngs, capsys, tmp_path):
    """``run`` ("write ... the figure") wrote none for one case or one controller without
    a word: now its last line names the files, or says why there is none."""
    code, out, _ = run_cli(["run", *argv, "--duration", "0.05", "--out", str(tmp_path)], capsys)
    assert code == 0
    assert said in out.strip().splitlines()[-1], out
    assert len(list(tmp_path.glob("*.png"))) == pngs


def test_a_figure_format_for_a_case_that_draws_figures_is_honoured(capsys, tmp_path):
    """``run --scenario fig5/friction --figure-format svg`` was refused ("one case has no
    figure") though that case draws Figs. 5, 6 and the overview: now it writes the SVGs."""
    argv = ["run", "--scenario", "fig5/friction", "--figure-format", "svg", "--duration", "0.05"]
    code, _, err = run_cli([*argv, "--quiet", "--out", str(tmp_path)], capsys)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.glob("*.svg")) == [
        "fig5.svg",
        "fig6.svg",
        "overview.svg",
    ]


def test_a_kind_without_a_size_runs_once_and_says_why_it_draws_no_curve(tmp_path, capsys):
    """``none`` and ``scenario`` take no error size: in a grid they run once, at size 0,
    beside the sized kinds (they ran once per size, labelled with sizes that meant
    nothing); one ``--sizes`` value for them alone is refused as several are; alone they
    draw no curve, and the sweep says so (not "give two sizes", which it would refuse)."""
    from sim.studies.sweep import grid

    specs = grid(["fig5"], ["none", "mass"], [-0.2, 0.2], ["ipl"], [0, 1])
    assert [(s.error_kind, s.error_size) for s in specs] == [
        ("none", 0.0), ("none", 0.0), ("mass", -0.2), ("mass", -0.2), ("mass", 0.2), ("mass", 0.2)
    ]  # fmt: skip
    argv = ["sweep", "--kinds", "none", "--duration", "0.05", "--jobs", "1"]
    code, _, err = run_cli([*argv, "--sizes", "0.3", "--out", str(tmp_path)], capsys)
    assert_one_line_error(code, err, "--sizes", "would be ignored")
    code, out, _ = run_cli([*argv, "--out", str(tmp_path)], capsys)
    assert code == 0 and "take no error size" in out and "two error sizes" not in out
    assert not (tmp_path / "robustness.png").exists()
    mixed = ["sweep", "--kinds", "none", "mass", "--sizes", "0.2", "--duration", "0.05"]
    code, out, _ = run_cli([*mixed, "--jobs", "1", "--out", str(tmp_path / "m")], capsys)
    assert code == 0 and "two error sizes" in out  # none's size 0 is not a second size
