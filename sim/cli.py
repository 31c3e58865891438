"""Command line: ``maxwell-sim reproduce | run | list | sweep``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from maxwell_control import MaxwellControlError
from sim.paper.section4 import CONTROLLERS, get_scenario, section4_scenarios
from sim.studies.sweep import add_parser as add_sweep_parser


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="maxwell-sim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "reproduce", help="run the paper's Section 4; write figures and metrics.json"
    )
    r.add_argument("--out", type=Path, default=Path("out"), help="output folder (default: out)")
    r.add_argument("--only", nargs="*", help="scenario names or name/case keys to run")
    r.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores, <= 4)")
    r.add_argument("--quiet", action="store_true", help="print nothing")
    r.add_argument("--save-results", action="store_true", help="also write every run as .npz")
    r.add_argument(
        "--html", action="store_true", help="also write a meshcat HTML animation per scenario"
    )
    u = sub.add_parser("run", help="run one scenario with one or both controllers")
    u.add_argument(
        "--scenario",
        help="e.g. fig5 or fig7/cd4 (see `list`); with --robot: push|twist|planar (default push)",
    )
    u.add_argument("--controller", choices=(*CONTROLLERS, "both"), default="both")
    u.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    u.add_argument("--quiet", action="store_true")
    u.add_argument(
        "--robot",
        metavar="NAME|PATH.urdf",
        help="a robot by name (see `list --robots`) or any serial-arm URDF file: runs the arm "
        "scenario --scenario push|twist|planar (see sim.studies.arms)",
    )
    u.add_argument("--frame", help="with --robot: the end-effector frame (NAME or NAME:TYPE)")
    u.add_argument("--task", help="with --robot: position | pose | planar | rows such as x,z")
    u.add_argument(
        "--no-physics-checks",
        action="store_true",
        help="with --robot: load the robot file without the robot-file checks (the opt-out)",
    )
    u.add_argument(
        "--error",
        action="append",
        metavar="KIND=VALUE",
        help="with --robot: an error of the controller's model, e.g. mass=0.2 or "
        "friction=-1 (repeatable; default: mass=0.2 and friction -50%%)",
    )
    u.add_argument("--duration", type=float, help="with --robot: simulated time, s (default 3)")
    u.add_argument(
        "--html",
        action="store_true",
        help="also write a meshcat HTML animation (Section 4 scenarios and --robot runs)",
    )
    ls = sub.add_parser("list", help="list the scenarios (--robots: the robots)")
    ls.add_argument(
        "--robots", action="store_true", help="list every robot by name: DoF, frame, task"
    )
    add_sweep_parser(sub)
    return p


def _run_robot(args: argparse.Namespace) -> int:
    from sim.studies.arms import run_from_cli

    controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
    return run_from_cli(
        args.robot, args.scenario or "push", controllers, args.out, frame=args.frame,
        task=args.task, errors=args.error, duration=args.duration, html=args.html,
        check_physics=not args.no_physics_checks, quiet=args.quiet,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "list" and args.robots:
            from maxwell_control.robots import format_robot_list

            print(format_robot_list())
            return 0
        if args.command == "list":
            for s in section4_scenarios():
                print(f"{s.key:20s} {s.title}")
            from maxwell_control.robots import robot_names, robot_spec

            for name in robot_names():
                print(f"--robot {name:16s} --scenario push|twist  {robot_spec(name).description}")
            from sim.paper.section5 import SCENARIOS as SECTION5  # issue 3: reproduce --only NAME

            for name in SECTION5:
                print(f"{name:20s} Section 5 / future work (reproduce --only {name})")
            return 0
        if args.command == "reproduce":
            from sim.paper.reproduce import reproduce

            reproduce(args.out, args.only, args.jobs, args.quiet, args.save_results, args.html)
            return 0
        if args.command == "sweep":
            from sim.studies.sweep import main as sweep_main

            return sweep_main(args)
        if args.command == "run" and args.robot:
            return _run_robot(args)
        if args.command == "run":
            from sim.paper.reproduce import format_table, record, write_figures

            robot_only = {"--frame": args.frame, "--task": args.task,
                          "--no-physics-checks": args.no_physics_checks}  # fmt: skip
            given = [k for k, v in robot_only.items() if v]
            if given:
                print(f"maxwell-sim run: error: {', '.join(given)} needs --robot", file=sys.stderr)
                return 2
            if args.scenario is None:
                print(
                    "maxwell-sim run: error: --scenario (or --robot) is required", file=sys.stderr
                )
                return 2

            scenario = get_scenario(args.scenario)
            controllers = CONTROLLERS if args.controller == "both" else (args.controller,)
            args.out.mkdir(parents=True, exist_ok=True)
            results = {(scenario.key, c): scenario.run(c) for c in controllers}
            records = [record(scenario, c, results[(scenario.key, c)]) for c in controllers]
            for (key, c), res in results.items():
                res.save(args.out / f"{key.replace('/', '_')}_{c}.npz")
            (args.out / "metrics.json").write_text(json.dumps(records, indent=2))
            if len(controllers) == 2:
                write_figures(results, [scenario], args.out)
            if args.html:
                from sim.paper.reproduce import write_html

                paths = write_html(results, [scenario], args.out / "html", quiet=args.quiet)
                if not args.quiet:
                    print("\n".join(f"wrote {p}" for p in paths))
            if not args.quiet:
                print(format_table(records))
            return 0
    except MaxwellControlError as exc:
        print(f"maxwell-sim: error: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
