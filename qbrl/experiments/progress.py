"""One progress bar for long work (episodes, sweep runs): a single line on stderr."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``bar(done, total)`` shows ``label [####....] done/total unit  T s, eta E s``.

    On by default (``enabled=False`` turns it off). On a terminal the bar is redrawn in place at
    most every ``interval`` seconds; on a pipe or file (a log, CI) it writes a plain line at most
    every ``line_interval`` seconds (default 5) and one when ``done`` reaches ``total``, so piped
    output still shows progress without filling the log with carriage returns.

    The ETA (:attr:`eta`) is the work left over the rate measured since the first unit this bar
    saw finish, and it is shown only once ``min_done`` units and ``min_fraction`` of the work left
    at the first call have finished since: the start-up before the first unit (a process pool
    importing Qiskit, the slowest configurations submitted first) and units already done at the
    first call (a resumed sweep) would otherwise make it absurd (40 000 s for a 4-minute sweep).
    ``clock`` is the time source (tests give a fake one).
    """

    def __init__(self, label: str = "sweep", *, unit: str = "runs", enabled: bool | None = None,
                 stream: TextIO | None = None, width: int = 30, interval: float = 0.2,
                 line_interval: float = 5.0, min_done: int = 3, min_fraction: float = 0.1,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        try:
            self.tty = bool(isatty())
        except ValueError:  # a closed stream
            self.tty = False
        self.enabled = True if enabled is None else bool(enabled)
        self.label, self.unit, self.width = label, unit, width
        self.interval = interval if self.tty else line_interval
        self.min_done, self.min_fraction = int(min_done), float(min_fraction)
        self.clock = clock
        self.t0 = clock()
        self._last = None if self.tty else self.t0  # a pipe: the first line after line_interval
        self._start: int | None = None  # done at the first call
        self._anchor: tuple[int, float] | None = None  # (done, time) when the first unit finished
        self.eta: float | None = None  # seconds left, None until enough is done

    def _update_eta(self, done: int, total: int, now: float) -> None:
        if self._start is None:
            self._start = done
        if self._anchor is None:
            if done > self._start:
                self._anchor = (done, now)
            self.eta = None
            return
        d0, t0 = self._anchor
        need = max(self.min_done, math.ceil(self.min_fraction * (total - self._start)))
        if done >= total or done - self._start < need or done <= d0 or now <= t0:
            self.eta = None
            return
        self.eta = (total - done) * (now - t0) / (done - d0)

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = self.clock()
        self._update_eta(done, total, now)
        if done < total and self._last is not None and now - self._last < self.interval:
            return
        self._last = now
        filled = int(self.width * done / max(total, 1))
        elapsed = now - self.t0
        eta = f", eta {self.eta:.0f} s" if self.eta is not None else ""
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
