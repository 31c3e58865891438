"""The README and docs/ are true: every Python block runs from a temporary folder, every
example script runs to its end, links point at files, the README stays short."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
FENCE = re.compile(r"^( *)```python\n(.*?)^\1```", re.M | re.S)


def python_blocks(path: Path) -> list[str]:
    blocks = []
    for indent, body in FENCE.findall(path.read_text()):
        lines = [
            line[len(indent) :] if line.startswith(indent) else line for line in body.splitlines()
        ]
        blocks.append("\n".join(lines) + "\n")
    return blocks


BLOCKS = [(p, i, b) for p in PAGES for i, b in enumerate(python_blocks(p))]


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # no backend chosen: the headless default
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_pages_have_python_blocks():
    pages = {p.name for p, _, _ in BLOCKS}
    assert {"README.md", "equations.md", "robots.md", "safety.md", "reproduction.md"} <= pages
    assert sum(p.name == "README.md" for p, _, _ in BLOCKS) >= 3


@pytest.mark.parametrize("path,index,code", BLOCKS, ids=[f"{p.name}-{i}" for p, i, _ in BLOCKS])
def test_python_block_runs_from_a_temporary_folder(path, index, code, tmp_path):
    proc = _run([sys.executable, "-c", code], tmp_path)
    assert proc.returncode == 0, f"{path.name} block {index}:\n{code}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip(), f"{path.name} block {index} prints nothing to show"


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs_to_its_end(script, tmp_path):
    args = [sys.executable, str(script)]
    if "OUT_DIR" in script.read_text():
        args.append(str(tmp_path / "out"))
    proc = _run(args, tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip()


def test_there_are_examples():
    assert len(EXAMPLES) >= 2


def test_readme_is_read_in_five_minutes():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200
    assert sum(line.startswith("![") for line in lines) == 1  # one figure


def test_quickstart_has_two_commands_and_the_tests_run_in_parallel():
    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- quickstart:start -->")[1].split("<!-- quickstart:end -->")[0]
    commands = [line for line in block.splitlines() if line.strip() and not line.startswith("```")]
    assert len(commands) == 2
    assert "pip install" in commands[0] and "maxwell-sim reproduce" in commands[0]
    assert "pytest" in commands[1] and re.search(r"-n [2-9]", commands[1])


def test_relative_links_point_at_files():
    for page in [*PAGES, ROOT / "CHANGELOG.md"]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), (page.name, target)
