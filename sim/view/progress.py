"""One progress display for every long command (``reproduce``, ``run``, ``sweep``).

A single line on stderr, redrawn in place: ``[####      ] 12/30 runs  Section 5  (1.2 runs/s)``.
It draws only when both stdout and stderr are terminals, so a pipe, a log file or a test
sees nothing; ``quiet`` turns it off as well. Stages (Section 4, Section 5, figures) share
one bar: :meth:`Progress.add` grows the total when a stage becomes known.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


def _isatty(stream: object) -> bool:
    isatty = getattr(stream, "isatty", None)
    return bool(callable(isatty) and isatty())


class Progress:
    """A one-line progress bar.

    Args:
        total: Units of work (runs) known at the start; :meth:`add` adds more later.
        unit: What one unit is called (``"runs"``).
        quiet: Never draw.
        stream: Where to draw (default: stderr).
        enabled: Force drawing on (True) or off (False); None: draw only when ``stream``
            and stdout are terminals and not ``quiet``.
    """

    def __init__(
        self,
        total: int,
        unit: str = "runs",
        quiet: bool = False,
        stream: TextIO | None = None,
        enabled: bool | None = None,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = (not quiet) and _isatty(self.stream) and _isatty(sys.stdout)
        self.enabled = bool(enabled) and not quiet
        self.total = int(total)
        self.unit = unit
        self.done = 0
        self.failed = 0
        self.stage = ""
        self.t0 = time.perf_counter()
        self._closed = False

    def add(self, n: int) -> None:
        """Grow the total by ``n`` units (a stage whose size is now known)."""
        self.total += int(n)
        self._draw()

    def set_stage(self, stage: str) -> None:
        """Name what runs now (shown after the count)."""
        self.stage = stage
        self._draw()

    def update(self, n: int = 1, failed: int = 0) -> None:
        """``n`` more units done, ``failed`` of them failed."""
        self.done += int(n)
        self.failed += int(failed)
        self._draw()

    def _draw(self) -> None:
        if not self.enabled or self._closed:
            return
        total = max(self.total, 1)
        bar = "#" * int(30 * min(self.done, total) / total)
        rate = self.done / max(time.perf_counter() - self.t0, 1e-9)
        fail = f", {self.failed} failed" if self.failed else ""
        stage = f"  {self.stage}" if self.stage else ""
        line = f"\r[{bar:<30}] {self.done}/{self.total} {self.unit}{stage}  ({rate:.2f}/s{fail})"
        print(f"{line:<90}", end="", file=self.stream, flush=True)

    def close(self) -> None:
        """End the line (a newline) once; later updates draw nothing."""
        if self.enabled and not self._closed:
            self._draw()
            print(file=self.stream, flush=True)
        self._closed = True

    def __enter__(self) -> Progress:
        self._draw()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
