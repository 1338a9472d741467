"""One progress bar for long work (episodes, sweep runs): a single line on stderr."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``bar(done, total)`` shows ``label [####....] done/total unit  T s, eta E s``.

    On by default (``enabled=False`` turns it off). On a terminal the bar is redrawn in place at
    most every ``interval`` seconds; on a pipe or file (a log, CI) it writes a plain line at most
    every ``line_interval`` seconds (default 5) and one when ``done`` reaches ``total``, so piped
    output still shows progress without filling the log with carriage returns.
    """

    def __init__(self, label: str = "sweep", *, unit: str = "runs", enabled: bool | None = None,
                 stream: TextIO | None = None, width: int = 30, interval: float = 0.2,
                 line_interval: float = 5.0) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        try:
            self.tty = bool(isatty())
        except ValueError:  # a closed stream
            self.tty = False
        self.enabled = True if enabled is None else bool(enabled)
        self.label, self.unit, self.width = label, unit, width
        self.interval = interval if self.tty else line_interval
        self.t0 = time.perf_counter()
        self._last = None if self.tty else self.t0  # a pipe: the first line after line_interval

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if done < total and self._last is not None and now - self._last < self.interval:
            return
        self._last = now
        filled = int(self.width * done / max(total, 1))
        elapsed = now - self.t0
        eta = f", eta {elapsed / done * (total - done):.0f} s" if 0 < done < total else ""
        text = (f"{self.label} [{'#' * filled}{'.' * (self.width - filled)}] "
                f"{done}/{total} {self.unit} {elapsed:.0f} s{eta}")
        try:
            if self.tty:
                self.stream.write(f"\r{text}  " + ("\n" if done >= total else ""))
            else:
                self.stream.write(text + "\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe must not end the run
            self.enabled = False
