"""The report of ``maxwell-sim reproduce``: every claim of the paper, measured, holds or not.

Writes ``report.md`` and ``report.html`` (with the figures beside it) and
``provenance.json`` next to ``metrics.json``, all generated from the records
(:mod:`sim.paper.claims`). ``metrics.json`` stays a plain list of records; its keys are
documented in ``docs/metrics.md`` (:mod:`sim.paper.metrics_schema`).

``python -m sim.paper.report OUT`` rewrites the report from ``OUT/metrics.json``;
``--summary`` prints the README's results table; ``--update-docs`` rewrites the generated
blocks of README.md and docs/reproduction.md (between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``); ``tests/test_paper_claims.py`` checks they equal a fresh run's.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import html
import json
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sim.paper.claims import Verdict, evaluate

#: The figures the report shows, in order, when they exist in the output folder.
FIGURES = (
    "fig5", "fig6", "fig7", "fig8", "fig9", "fig10", "fig12", "fig14", "fig15", "fig16",
    "fig14_nominal", "singularity", "joint_limit", "voigt_vs_maxwell", "impact",
)  # fmt: skip


def _version(dist: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    """The source checkout's commit (with ``+dirty`` for uncommitted changes), or None."""
    root = Path(__file__).resolve().parent.parent.parent
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def provenance(command: str | None = None, wall_s: float | None = None) -> dict[str, Any]:
    """Where the records come from: versions, commit, command, date (UTC), machine."""
    import numpy
    import pinocchio

    import maxwell_control

    return {
        "package": "maxwell-control",
        "version": maxwell_control.__version__,
        "git_commit": _git_commit(),
        "command": command if command is not None else shlex.join(sys.argv),
        "date_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "wall_time_s": None if wall_s is None else round(wall_s, 2),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "pinocchio": pinocchio.__version__,
        "matplotlib": _version("matplotlib"),
        "platform": platform.platform(),
    }


def _yes_no(holds: bool | None) -> str:
    return {True: "yes", False: "no", None: "not run"}[holds]


def summary_table(verdicts: Iterable[Verdict]) -> str:
    """The Markdown table: figure | the paper | measured | holds? (runs that were run)."""
    lines = ["| figure | the paper | measured | holds? |", "| --- | --- | --- | --- |"]
    for v in verdicts:
        if v.holds is None:
            continue
        lines.append(f"| {v.claim.figure} | {v.claim.paper} | {v.measured} | {_yes_no(v.holds)} |")
    return "\n".join(lines)


def count_line(verdicts: list[Verdict]) -> str:
    run = [v for v in verdicts if v.holds is not None]
    held = sum(bool(v.holds) for v in run)
    return f"{held} of {len(run)} claims hold"


def section4_table(records: Iterable[dict[str, Any]]) -> str:
    """Section 4 per case: nominal and IPL deviations, IPL end points (docs/reproduction.md)."""
    by = {(r["scenario"], r["case"], r["controller"]): r for r in records}
    head = (
        "| figure | case | nominal max dev [mm] | IPL max dev [mm] | IPL max true dev [mm] "
        "| IPL true end point [m] | C_d⁻¹∫F dt [m] |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- |"]
    for (scenario, case, controller), ipl in by.items():
        nom = by.get((scenario, case, "nominal"))
        if controller != "ipl" or nom is None or "predicted_final_m" not in ipl:
            continue
        end = ", ".join(f"{v:.4f}" for v in ipl["final_true_m"])
        pred = ", ".join(f"{v:.4f}" for v in ipl["predicted_final_m"])
        lines.append(
            f"| {scenario} | {case} | {nom['max_dev_mm']:.2f} | {ipl['max_dev_mm']:.2f} | "
            f"{ipl['max_dev_true_mm']:.2f} | ({end}) | ({pred}) |"
        )
    return "\n".join(lines)


#: Generated blocks in the docs: (file relative to the repository, marker, generator).
DOC_BLOCKS = (
    ("README.md", "results", lambda recs: _readme_results(recs)),
    ("docs/reproduction.md", "section4-table", section4_table),
)


def _readme_results(records: list[dict[str, Any]]) -> str:
    verdicts = evaluate(records)
    return f"{count_line(verdicts)}:\n\n{summary_table(verdicts)}"


def replace_block(text: str, marker: str, content: str) -> str:
    """``text`` with the lines between ``<!-- marker:start -->`` and ``:end -->`` replaced."""
    start, end = f"<!-- {marker}:start -->", f"<!-- {marker}:end -->"
    i, j = text.index(start) + len(start), text.index(end)
    return text[:i] + "\n" + content + "\n" + text[j:]


def read_block(text: str, marker: str) -> str:
    start, end = f"<!-- {marker}:start -->", f"<!-- {marker}:end -->"
    return text[text.index(start) + len(start) : text.index(end)].strip("\n")


def update_docs(records: list[dict[str, Any]], root: Path) -> list[Path]:
    """Rewrite the generated blocks of README.md and docs/ from ``records``."""
    paths = []
    for rel, marker, make in DOC_BLOCKS:
        path = Path(root) / rel
        path.write_text(replace_block(path.read_text(), marker, make(records)))
        paths.append(path)
    return paths


def report_markdown(records: list[dict[str, Any]], prov: dict[str, Any], folder: Path) -> str:
    verdicts = evaluate(records)
    lines = [
        "# maxwell-control: the paper's claims, reproduced",
        "",
        f"{count_line(verdicts)} ({len(records)} records in `metrics.json`).",
        "",
        summary_table(verdicts),
        "",
    ]
    missing = [v for v in verdicts if v.holds is None]
    if missing:
        lines += ["Not run (`--only`): " + "; ".join(v.claim.paper for v in missing), ""]
    lines += ["## Provenance", ""]
    lines += [f"- {k}: `{v}`" for k, v in prov.items()]
    lines += ["", "## Figures", ""]
    lines += [f"![{n}]({n}.png)" for n in FIGURES if (folder / f"{n}.png").exists()]
    return "\n".join(lines) + "\n"


def report_html(records: list[dict[str, Any]], prov: dict[str, Any], folder: Path) -> str:
    verdicts = evaluate(records)
    esc = html.escape
    rows = "\n".join(
        f"<tr><td>{esc(v.claim.figure)}</td><td>{esc(v.claim.paper)}</td>"
        f"<td>{esc(v.measured)}</td><td class='{_yes_no(v.holds).replace(' ', '-')}'>"
        f"{_yes_no(v.holds)}</td></tr>"
        for v in verdicts
    )
    prov_rows = "\n".join(
        f"<tr><td>{esc(k)}</td><td><code>{esc(str(v))}</code></td></tr>" for k, v in prov.items()
    )
    figs = "\n".join(
        f"<figure><img src='{n}.png' alt='{n}'><figcaption>{n}</figcaption></figure>"
        for n in FIGURES
        if (folder / f"{n}.png").exists()
    )
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:4px;vertical-align:top}"
        ".yes{color:#060}.no{color:#a00;font-weight:bold}img{max-width:100%}"
    )
    return (
        "<!DOCTYPE html>\n<html><head><meta charset='utf-8'>"
        f"<title>maxwell-control report</title><style>{style}</style></head><body>\n"
        "<h1>maxwell-control: the paper's claims, reproduced</h1>\n"
        f"<p>{esc(count_line(verdicts))} ({len(records)} records in metrics.json).</p>\n"
        "<table><tr><th>figure</th><th>the paper</th><th>measured</th><th>holds?</th></tr>\n"
        f"{rows}\n</table>\n<h2>Provenance</h2>\n<table>{prov_rows}</table>\n"
        f"<h2>Figures</h2>\n{figs}\n</body></html>\n"
    )


def write_report(records: list[dict[str, Any]], out: Path, prov: dict[str, Any]) -> list[Path]:
    """Write ``report.md``, ``report.html`` and ``provenance.json`` into ``out``."""
    out = Path(out)
    paths = [out / "report.md", out / "report.html", out / "provenance.json"]
    paths[0].write_text(report_markdown(records, prov, out), encoding="utf-8")
    paths[1].write_text(report_html(records, prov, out), encoding="utf-8")
    paths[2].write_text(json.dumps(prov, indent=2) + "\n", encoding="utf-8")
    return paths


#: The source checkout's root, whose README.md and docs/ ``--update-docs`` rewrites (in an
#: installed package: the site-packages folder, which has neither).
SOURCE_ROOT = Path(__file__).resolve().parent.parent.parent


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m sim.paper.report",
        description="Rewrite report.md/.html from OUT/metrics.json, or print the summary table.",
    )
    p.add_argument("out", type=Path, help="a folder written by maxwell-sim reproduce")
    p.add_argument("--summary", action="store_true", help="print the README's results table")
    p.add_argument(
        "--update-docs", action="store_true",
        help="rewrite the generated tables in README.md and docs/reproduction.md",
    )  # fmt: skip
    args = p.parse_args(argv)
    if args.update_docs:
        missing = [rel for rel, _, _ in DOC_BLOCKS if not (SOURCE_ROOT / rel).is_file()]
        if missing:
            p.error(
                f"--update-docs rewrites {', '.join(rel for rel, _, _ in DOC_BLOCKS)} of a "
                f"source checkout; {SOURCE_ROOT} is not one (no {', '.join(missing)}: an "
                "installed package): run it from a git checkout of maxwell-control"
            )
    records = json.loads((args.out / "metrics.json").read_text())
    if args.summary:
        print(_readme_results(records))
        return 0
    if args.update_docs:
        for path in update_docs(records, SOURCE_ROOT):
            print(f"updated {path}")
        return 0
    prov_path = args.out / "provenance.json"
    prov = json.loads(prov_path.read_text()) if prov_path.exists() else provenance()
    for path in write_report(records, args.out, prov):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
