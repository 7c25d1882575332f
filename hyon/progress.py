"""A progress line on stderr for long runs and sweeps.

On a terminal it is one bar redrawn in place (``\\r``); anywhere else (a
log file, a pipe, CI) it is a plain line every ``every_s`` seconds of wall
time and one at the end, so a log gets a readable history instead of one
line holding every redraw.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 30
EVERY_S = 5.0  # wall seconds between plain lines when not on a terminal


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (OSError, ValueError):  # a closed or detached stream
        return False


class Progress:
    """Progress towards ``total`` (any unit): ``update(done, text)`` shows
    the bar (terminal) or, every ``every_s`` seconds, a plain line with
    ``text``; ``close()`` ends it. Shows nothing when ``show`` is false."""

    def __init__(self, total: float, show: bool = True, stream: TextIO | None = None,
                 every_s: float = EVERY_S, terminal: bool | None = None):
        self.total = total
        self.show = show
        self.stream = sys.stderr if stream is None else stream
        self.terminal = _is_terminal(self.stream) if terminal is None else terminal
        self.every_s = every_s
        self.start = time.perf_counter()
        self._last_line = -float("inf")  # wall time of the last plain line
        self._pending = ""  # the newest text not yet printed as a plain line
        self._drawn = False  # a bar is on the terminal's current line

    def elapsed(self) -> float:
        """Wall seconds since the progress began."""
        return time.perf_counter() - self.start

    def update(self, done: float, text: str) -> None:
        if not self.show:
            return
        if self.terminal:
            fraction = min(max(done / self.total, 0.0), 1.0) if self.total > 0 else 1.0
            filled = int(BAR_WIDTH * fraction)
            self._write(f"\r  [{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {text}   ")
            self._drawn = True
            return
        now = time.perf_counter()
        if now - self._last_line >= self.every_s:
            self._write(f"  {text}\n")
            self._last_line, self._pending = now, ""
        else:
            self._pending = text

    def close(self) -> None:
        """Ends the bar's line, or prints the last update not yet printed."""
        if not self.show:
            return
        if self._drawn:
            self._write("\n")
            self._drawn = False
        elif self._pending:
            self._write(f"  {self._pending}\n")
            self._pending = ""

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # stderr gone: progress is not worth failing for
            self.show = False


def say_wall_time(duration: float, wall_per_sim_s: float,
                  stream: TextIO | None = None) -> None:
    """One line: a run's wall time at the pace of its first part."""
    wall = duration * wall_per_sim_s
    when = f"{wall / 3600:.1f} h" if wall >= 3600 else f"{wall / 60:.0f} min"
    stream = sys.stderr if stream is None else stream
    stream.write(f"hyon: {duration:g} s simulated will take about {when} of wall time "
                 f"({wall_per_sim_s:.2f} s per simulated second so far)\n")
    stream.flush()
