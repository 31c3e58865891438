"""What the long commands print (a progress bar only on a terminal) and write (--html)."""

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
from sim.paper.reproduce import progress_bar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_draws_on_a_terminal_only():
    for stream, quiet, expect_bar in (
        (_Terminal(), False, True),
        (_Terminal(), True, False),
        (io.StringIO(), False, False),
    ):
        with progress_bar(3, quiet=quiet, desc="runs", stream=stream) as bar:
            for _ in range(3):
                bar.update(1)
        text = stream.getvalue()
        assert ("3/3" in text) is expect_bar, (quiet, text)
        if not expect_bar:
            assert text == ""


def test_reproduce_shows_progress_on_a_tty_stderr(tmp_path):
    """The real command, its stderr on a pseudo-terminal: the bar reaches 2/2 runs."""
    leader, follower = pty.openpty()
    # a terminal 100 columns wide (a fresh pty reports 0, and tqdm then draws nothing)
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    cmd = [sys.executable, "-m", "sim.cli", "reproduce", "--only", "fig7/cd4", "--jobs", "1",
           "--out", str(tmp_path)]  # fmt: skip
    proc = subprocess.run(cmd, stderr=follower, stdout=subprocess.PIPE, timeout=120)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(leader)
    assert proc.returncode == 0
    err = b"".join(chunks).decode(errors="replace")
    assert "2/2" in err and "runs" in err
    assert b"2/2" not in proc.stdout  # the table goes to stdout, the bar does not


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
