"""Progress of a sweep on stderr: a ``rich`` bar on a terminal, plain lines elsewhere.

``SweepProgress(total, name, enabled, console)`` is used as a context manager around the
sweep, with ``advance(failed)`` after every finished run. On a terminal it draws the live
``rich`` bar (runs done / total, failures, elapsed, time left). When the console is not a
terminal (output redirected to a file, a batch job, CI) a live bar shows nothing until the
end, so it writes one plain line instead, at a bounded rate:

    aidm run quick: 5/20 runs (25 %), 0 failed, elapsed 0:01:12, left ~0:03:36

a line when the count crosses the next ``LINE_EVERY_FRACTION`` of the total (every 5 %), and
at least every ``LINE_EVERY_S`` seconds while nothing finishes (the first runs of a sweep
compile for minutes), never more often than ``MIN_GAP_S`` apart except for the last line; a
start line and a final line always. The time left is the mean time per finished run so far
times the runs left (none before the first run).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, TextIO

LINE_EVERY_FRACTION = 0.05
LINE_EVERY_S = 30.0
MIN_GAP_S = 1.0


def _clock(seconds: float) -> str:
    s = int(round(max(0.0, seconds)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class LineProgress:
    """Plain progress lines on ``stream`` (module doc). ``clock`` and ``every_s`` are for tests."""

    def __init__(self, total: int, name: str, stream: TextIO, *, every_s: float | None = None,
                 every_fraction: float | None = None, min_gap_s: float | None = None,
                 clock: Callable[[], float] = time.monotonic):
        # the module constants are read here (not as default values) so that a test can change them
        self.total, self.name, self.stream = int(total), name, stream
        self.every_s = float(LINE_EVERY_S if every_s is None else every_s)
        self.min_gap_s = float(MIN_GAP_S if min_gap_s is None else min_gap_s)
        self.clock = clock
        self.step = max(1, int(round(self.total * (LINE_EVERY_FRACTION if every_fraction is None else every_fraction))))
        self.done = self.failed = 0
        self.next_mark = self.step
        self.t0 = self.last = clock()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None

    def line(self) -> str:
        elapsed = self.clock() - self.t0
        pct = 100.0 * self.done / self.total if self.total else 100.0
        left = "~" + _clock(elapsed / self.done * (self.total - self.done)) if self.done else "unknown"
        return (f"aidm run {self.name}: {self.done}/{self.total} runs ({pct:.0f} %), {self.failed} failed, "
                f"elapsed {_clock(elapsed)}, left {left}")

    def _emit(self) -> None:
        self.stream.write(self.line() + "\n")
        self.stream.flush()
        self.last = self.clock()

    def _tick(self) -> None:
        # a heartbeat while no run finishes: the first runs compile for minutes
        while not self._stop.wait(min(self.every_s, 5.0)):
            with self._lock:
                if self.clock() - self.last >= self.every_s:
                    self._emit()

    def __enter__(self) -> "LineProgress":
        with self._lock:
            self._emit()
        self._ticker = threading.Thread(target=self._tick, name="aidm-progress", daemon=True)
        self._ticker.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout=10)
        with self._lock:
            self._emit()

    def advance(self, failed: bool) -> None:
        with self._lock:
            self.done += 1
            self.failed += bool(failed)
            crossed = self.done >= self.next_mark
            while self.done >= self.next_mark:
                self.next_mark += self.step
            due = self.clock() - self.last >= self.every_s
            if self.done < self.total and (due or (crossed and self.clock() - self.last >= self.min_gap_s)):
                self._emit()
