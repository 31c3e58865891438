"""Command line: maxwell-sim reproduce | run | list | sweep.

Every error is one line on stderr (``maxwell-sim: error: ...``) and exit status 2; a
sweep in which some run failed exits 1. Units are SI: s, N, m; error sizes as below.
Every command needs the ``sim`` extra (``pip install "maxwell-control[sim]"``): without it
the one line names the missing packages and the install command (``--help`` works).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
from pathlib import Path
from typing import NoReturn

from maxwell_control import MaxwellControlError
from maxwell_control import __version__ as VERSION
from sim.extra import require_sim_extra
from sim.paper.section4 import CONTROLLERS, get_scenario, section4_scenarios
from sim.studies.sweep import add_parser as add_sweep_parser

ERROR_HELP = (
    "a model error of the controller, KIND=VALUE (repeatable): mass, com, length and radius "
    "(the finger) or inertia (--robot) "
    "are relative (0.2 = +20%%); friction=X is absolute, N m s/rad, added to the "
    "controller's viscous friction (the paper's Fig. 5: friction=-0.01). Replaces the "
    "scenario's own errors (default: the scenario's, friction=-0.01 in Section 4; with "
    "--robot mass=0.2 and friction -50%%)"
)


class CliError(Exception):
    """A usage error found after parsing (a flag that does not apply, a bad folder)."""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line: ``maxwell-sim: error: ... (see --help)``.

    (argparse %-formats an option's help, where a percent sign is written ``%%``, but a
    description only when it holds ``%(prog)``: descriptions write ``%``.)"""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


#: The control period of every scenario the CLI runs, s (a run is at least one period).
CONTROL_PERIOD = 1e-3


def duration_seconds(text: str) -> float:
    """A simulated duration, s: finite and at least one control period."""
    v = positive_float(text)
    if v < CONTROL_PERIOD:
        raise argparse.ArgumentTypeError(
            f"must be at least one control period ({CONTROL_PERIOD} s), got {text}"
        )
    return v


def _add_output_options(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument(
        "--out", type=Path, default=Path(default_out),
        help=f"output folder, created if missing (default: {default_out})",
    )  # fmt: skip
    p.add_argument(
        "--figure-format", nargs="+", choices=("png", "svg", "pdf"), default=["png"],
        metavar="FORMAT",
        help="figure files: png (160 dpi) and/or the vector formats svg, pdf (default: png)",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="print nothing (no table, no progress bar)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="maxwell-sim",
        description="Plastic deformation control (Maxwell model) with an inner position loop: "
        "the paper's simulations, arm scenarios and sweeps. A progress bar is drawn on "
        "stderr when stdout and stderr are terminals.",
    )
    p.add_argument("--version", action="version", version=f"maxwell-sim {VERSION}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser(
        "reproduce",
        help="run the paper's Sections 4 and 5; write figures, metrics.json and report.md",
        description="Run the paper's Sections 4 and 5 and the future work; write the "
        "figures (PNG), metrics.json (docs/metrics.md), provenance.json, report.md and "
        "report.html into --out.",
    )
    _add_output_options(r, "out")
    r.add_argument(
        "--only", nargs="+", metavar="NAME",
        help="run only these scenarios or figures (e.g. fig5 fig7/cd4 fig14 impact; see "
        "`maxwell-sim list`; default: all)",
    )  # fmt: skip
    r.add_argument(
        "--jobs", type=positive_int, default=None,
        help="worker processes, >= 1 (default: the number of cores, at most 4)",
    )  # fmt: skip
    r.add_argument(
        "--save-results",
        action="store_true",
        help="also write every Section 4 and 5 run as .npz (the hand's runs keep no file)",
    )
    r.add_argument(
        "--html", action="store_true",
        help="also write a meshcat HTML animation per Section 4 scenario (out/html)",
    )  # fmt: skip
    u = sub.add_parser(
        "run",
        help="run one scenario or one whole figure with one or both controllers",
        description="Run one Section 4 scenario (fig7/cd4), a whole figure (fig7), or a "
        "Section 5 scenario (fig12, fig14, singularity, ...); write metrics.json, the "
        "figure and each run as .npz into --out.",
    )
    u.add_argument(
        "--scenario",
        help="a scenario key (fig7/cd4), a figure (fig7) or a Section 5 name (fig14); see "
        "`maxwell-sim list`; with --robot: push|twist|planar (default: push with --robot, "
        "none without: then it is required)",
    )  # fmt: skip
    u.add_argument(
        "--controller", choices=(*CONTROLLERS, "both"), default="both",
        help="nominal (eq. 9), ipl (eq. 12) or both (default: both)",
    )  # fmt: skip
    _add_output_options(u, "out")
    u.add_argument(
        "--robot",
        metavar="NAME|PATH.urdf",
        help="a robot by name (see `list --robots`) or any serial-arm URDF file: runs the arm "
        "scenario --scenario push|twist|planar (see sim.studies.arms); a file Pinocchio's URDF "
        "parser (urdfdom) rejects for a reason not checked first (joint limits are) may get "
        "urdfdom's own Error: lines on stderr before the error",
    )
    u.add_argument(
        "--frame",
        help="with --robot: the end-effector frame, NAME or NAME:TYPE (default: the robot's "
        "rule, see docs/robots.md)",
    )
    u.add_argument(
        "--task",
        help="with --robot: position | pose | planar | rows such as x,z (default: the "
        "robot's rule)",
    )
    u.add_argument(
        "--no-physics-checks",
        action="store_true",
        help="with --robot: load the robot file without the robot-file checks (the opt-out)",
    )
    u.add_argument("--error", action="append", metavar="KIND=VALUE", help=ERROR_HELP)
    u.add_argument(
        "--duration", type=duration_seconds, metavar="SECONDS",
        help="simulated time, s, >= 0.001 (default: the scenario's, 8 s for most of Section 4; "
        "3 s with --robot)",
    )  # fmt: skip
    u.add_argument(
        "--html",
        action="store_true",
        help="also write a meshcat HTML animation (Section 4 scenarios and --robot runs)",
    )
    ls = sub.add_parser(
        "list", help="list the scenarios and robots", description="List scenarios and robots."
    )
    ls.add_argument(
        "--robots", action="store_true", help="list every robot by name: DoF, frame, task"
    )
    add_sweep_parser(sub)
    return p


def _check_out(out: Path) -> None:
    """Make ``out`` (a folder) and check it can be written; CliError naming it if not."""
    if out.exists() and not out.is_dir():
        raise CliError(f"--out {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".maxwell-sim-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise CliError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None


def _parse_finger_errors(texts: list[str]):
    from sim.physics.errors import parse_error

    return tuple(parse_error(t) for t in texts)


def _run_robot(args: argparse.Namespace) -> int:
    from maxwell_control import FrameNotFoundError
    from sim.studies.arms import run_from_cli

    controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
    try:
        return run_from_cli(
            args.robot, args.scenario or "push", controllers, args.out, frame=args.frame,
            task=args.task, errors=args.error, duration=args.duration, html=args.html,
            check_physics=not args.no_physics_checks, quiet=args.quiet,
        )  # fmt: skip
    except FrameNotFoundError as exc:
        if args.frame is None or exc.frame != args.frame:
            raise
        raise CliError(f"--frame {args.frame}: {_robot_file(args.robot)}: {exc.problem}") from None


def _robot_file(robot: str) -> str:
    """The file ``--robot`` names: the path given, or the named robot's file."""
    from maxwell_control.robots import robot_spec

    if robot.endswith(".urdf") or os.sep in robot:
        return robot
    try:
        return f"{robot} ({robot_spec(robot).urdf()})"
    except MaxwellControlError:
        return robot


def _run_section5(args: argparse.Namespace) -> int:
    from sim.paper.section5_report import format_summary, reproduce_section5

    for flag, value in (
        ("--controller", None if args.controller == "both" else args.controller),
        ("--error", args.error),
        ("--duration", args.duration), ("--html", args.html or None),
    ):  # fmt: skip
        if value is not None:
            raise CliError(
                f"{flag}: not available for the Section 5 scenario {args.scenario} "
                "(it runs its own set of controllers, errors and durations)"
            )
    from sim.view.progress import Progress

    with Progress(1, quiet=args.quiet) as bar:
        bar.set_stage(args.scenario)
        records, _ = reproduce_section5(
            args.out, [args.scenario], 1, progress=lambda name: bar.update(1),
            formats=tuple(args.figure_format),
        )  # fmt: skip
    (args.out / "metrics.json").write_text(json.dumps(records, indent=2))
    if not args.quiet:
        print(format_summary(records))
    return 0


def _run_section4(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from sim.paper.reproduce import format_table, record, write_figures, write_html
    from sim.view.progress import Progress

    by_name = [s for s in section4_scenarios() if s.name == args.scenario]
    scenarios = by_name or [get_scenario(args.scenario)]  # a whole figure, or one case
    if args.error is not None:
        errors = _parse_finger_errors(args.error)
        scenarios = [replace(s, errors=errors) for s in scenarios]
    if args.duration is not None:
        scenarios = [replace(s, duration=args.duration) for s in scenarios]
    controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
    if len(controllers) == 1 and args.figure_format != ["png"]:
        raise CliError(
            "--figure-format: the figures compare both controllers and this run has one "
            "(--controller both)"
        )
    results = {}
    with Progress(len(scenarios) * len(controllers), quiet=args.quiet) as bar:
        for s in scenarios:
            for c in controllers:
                results[(s.key, c)] = s.run(c)
                bar.update(1)
    figures = []
    if len(controllers) == 2:
        figures = write_figures(results, scenarios, args.out, tuple(args.figure_format))
    whole = args.scenario.partition("/")[0]
    if not figures and args.figure_format != ["png"]:  # checked before anything is written
        raise CliError(
            f"--figure-format: {args.scenario} alone makes no figure; run the whole figure "
            f"for it (--scenario {whole})"
        )
    records = [record(s, c, results[(s.key, c)]) for s in scenarios for c in controllers]
    for (key, c), res in results.items():
        res.save(args.out / f"{key.replace('/', '_')}_{c}.npz")
    (args.out / "metrics.json").write_text(json.dumps(records, indent=2))
    if args.html:
        paths = write_html(results, scenarios, args.out / "html", quiet=args.quiet)
        if not args.quiet:
            print("\n".join(f"wrote {p}" for p in paths))
    if not args.quiet:
        print(format_table(records))
        if figures:
            print(f"wrote {', '.join(p.name for p in figures)} to {args.out}")
        elif len(controllers) == 1:
            print("no figure: the figures compare both controllers and this run has one")
        else:
            print(f"no figure: {args.scenario} alone makes none (--scenario {whole} does)")
    return 0


def _run(args: argparse.Namespace) -> int:
    _check_out(args.out)
    kinds = [t.partition("=")[0].strip() for t in args.error or []]
    repeated = sorted({k for k in kinds if kinds.count(k) > 1})
    if repeated:
        raise CliError(
            f"--error {repeated[0]} given {kinds.count(repeated[0])} times: errors of one kind "
            "would compound (mass=0.2 then mass=0.3 is x1.56); give each kind once"
        )
    if args.robot:
        if args.figure_format != ["png"]:
            raise CliError("--figure-format: not available with --robot (PNG only)")
        return _run_robot(args)
    robot_only = {
        "--frame": args.frame, "--task": args.task, "--no-physics-checks": args.no_physics_checks
    }  # fmt: skip
    given = [k for k, v in robot_only.items() if v]
    if given:
        raise CliError(f"{', '.join(given)} needs --robot")
    if args.scenario is None:
        raise CliError("--scenario (or --robot) is required")
    from sim.paper.section5 import SCENARIOS as SECTION5
    from sim.paper.section5_report import FIGURE_SCENARIO

    if args.scenario in SECTION5 or args.scenario in FIGURE_SCENARIO:
        return _run_section5(args)
    return _run_section4(args)


def _list(args: argparse.Namespace) -> int:
    if args.robots:
        from maxwell_control.robots import format_robot_list

        print(format_robot_list())
        return 0
    for s in section4_scenarios():
        print(f"{s.key:20s} {s.title}")
    from maxwell_control.robot_model import parse_task_rows
    from maxwell_control.robots import robot_names, robot_spec

    for name in robot_names():
        spec = robot_spec(name)
        rotation = bool((parse_task_rows(spec.task_rows) >= 3).any())
        kinds = "push|twist|planar" if rotation else "push|planar      "
        print(f"--robot {name:16s} --scenario {kinds}  {spec.description}")
    from sim.paper.section5 import SCENARIOS as SECTION5

    for name in SECTION5:
        print(f"{name:20s} Section 5 / future work (run --scenario {name})")
    return 0


def _dispatch(args: argparse.Namespace, argv: list[str]) -> int:
    if args.command == "list":
        return _list(args)
    if args.command == "reproduce":
        from sim.paper.reproduce import reproduce, select_section4

        select_section4(args.only)  # an unknown name fails before the folder is touched
        _check_out(args.out)
        command = shlex.join(["maxwell-sim", *argv])
        reproduce(
            args.out, args.only, args.jobs, args.quiet, args.save_results, args.html, command,
            tuple(args.figure_format),
        )  # fmt: skip
        return 0
    if args.command == "sweep":
        from sim.studies.sweep import main as sweep_main

        _check_out(args.out)
        return sweep_main(args)
    return _run(args)


def main(argv: list[str] | None = None) -> int:
    """Run ``maxwell-sim``; returns the exit status (0 ok, 1 failed sweep runs, 2 an error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = _parser().parse_args(argv)  # --help and usage errors need no sim extra
    try:
        require_sim_extra("maxwell-sim")
        import matplotlib

        matplotlib.use("Agg")  # files only: never a window, also without a display
        return _dispatch(args, argv)
    except (MaxwellControlError, CliError) as exc:
        message = str(exc)
    except OSError as exc:  # a write that failed midway, an unreachable scheduler
        name = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        message = f"{type(exc).__name__}{name}: {exc.strerror or exc}"
    except KeyboardInterrupt:
        message = "interrupted"
    print(f"maxwell-sim: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
