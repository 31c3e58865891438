"""What the long commands print (one progress bar, only on a terminal) and write (--html)."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

from sim.cli import main
from sim.view.progress import Progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_draws_only_when_stdout_and_stderr_are_terminals(monkeypatch):
    for err, out, quiet, expect_bar in (
        (_Terminal(), _Terminal(), False, True),
        (_Terminal(), _Terminal(), True, False),
        (_Terminal(), io.StringIO(), False, False),  # stdout piped: silent
        (io.StringIO(), _Terminal(), False, False),
    ):
        monkeypatch.setattr(sys, "stdout", out)
        with Progress(2, stream=err, quiet=quiet) as bar:
            bar.set_stage("Section 4")
            bar.update(2)
            bar.add(1)
            bar.set_stage("Section 5")
            bar.update(1, failed=1)
        text = err.getvalue()
        assert ("3/3 runs" in text and "Section 5" in text and "1 failed" in text) is expect_bar
        if not expect_bar:
            assert text == ""


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        try:
            data = os.read(fd, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(fd)
    return b"".join(chunks)


def _pty() -> tuple[int, int]:
    leader, follower = pty.openpty()
    # a terminal 100 columns wide (a fresh pty reports 0)
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    return leader, follower


def test_reproduce_shows_one_bar_over_sections_4_and_5_on_a_terminal(tmp_path):
    """The real command on two pseudo-terminals: one bar counts Section 4's 2 runs and
    Section 5's one scenario (3/3); with stdout piped it draws nothing."""
    cmd = [sys.executable, "-m", "sim.cli", "reproduce", "--only", "fig7/cd4", "impact",
           "--jobs", "1", "--out", str(tmp_path)]  # fmt: skip
    err_leader, err_follower = _pty()
    out_leader, out_follower = _pty()
    proc = subprocess.run(cmd, stderr=err_follower, stdout=out_follower, timeout=180)
    os.close(err_follower)
    os.close(out_follower)
    err = _read_all(err_leader).decode(errors="replace")
    out = _read_all(out_leader).decode(errors="replace")
    assert proc.returncode == 0
    assert "3/3 runs" in err and "Section 4" in err and "Section 5" in err
    assert "3/3" not in out and "wrote" in out  # the table goes to stdout, the bar does not
    err_leader, err_follower = _pty()
    cmd = [c for c in cmd if c != "impact"]  # Section 4 alone is enough here
    proc = subprocess.run(cmd, stderr=err_follower, stdout=subprocess.PIPE, timeout=180)
    os.close(err_follower)
    assert proc.returncode == 0
    assert _read_all(err_leader) == b""  # stdout is not a terminal: silent


def test_run_html_writes_a_self_contained_page(tmp_path, capsys):
    assert main(["run", "--scenario", "fig7/cd4", "--html", "--out", str(tmp_path)]) == 0
    page = Path(tmp_path / "html" / "fig7_cd4.html")
    text = page.read_text()
    assert "MeshCat.Viewer" in text and "<script src" not in text
    assert "M_d=2, K_d=1000, C_d=4" in text  # the caption names the scenario
    assert 0.9e6 < page.stat().st_size < 2.5e6
    captured = capsys.readouterr()
    assert "wrote" in captured.out
    assert captured.err == ""  # stderr is not a terminal here: no progress bar
