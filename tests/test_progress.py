"""Sweep progress where stderr is not a terminal (aidm.experiments.progress): plain lines at a
bounded rate while the sweep runs. No simulation: the runs fail at once (a patched worker)."""

from __future__ import annotations

import io
import re
import time
from pathlib import Path

from rich.console import Console

from aidm.experiments import progress as P
from aidm.experiments import run_sweep, worker

LINE = re.compile(r"^aidm run (\S+): (\d+)/(\d+) runs \((\d+) %\), (\d+) failed, elapsed \d+:\d\d:\d\d, left (~\d+:\d\d:\d\d|unknown)$")


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_lines_every_5_percent_and_never_closer_than_the_gap():
    clock, out = FakeClock(), io.StringIO()
    lp = P.LineProgress(200, "big", out, clock=clock, every_s=1e9)  # no heartbeat here
    with lp:
        for i in range(200):
            clock.t += 0.5 if i < 100 else 0.01  # the second half finishes faster than MIN_GAP_S per 5 %
            lp.advance(failed=i % 50 == 0)
    lines = out.getvalue().splitlines()
    assert all(LINE.match(line) for line in lines), lines
    done = [int(LINE.match(line).group(2)) for line in lines]
    assert done[0] == 0 and done[-1] == 200  # a start and a final line
    first_half = [d for d in done[1:-1] if d <= 100]
    assert first_half == list(range(10, 101, 10))  # every 5 % (10 of 200 runs)
    assert len(done) <= 2 + 20 and len(done) < 2 + 20 - 3  # the fast half is thinned by MIN_GAP_S
    assert LINE.match(lines[-1]).group(5) == "4" and "left ~0:00:00" in lines[-1]
    assert "left unknown" in lines[0]


def test_heartbeat_while_no_run_finishes():
    out = io.StringIO()
    with P.LineProgress(3, "slow", out, every_s=0.1):
        time.sleep(0.6)  # e.g. the first runs compiling
    lines = out.getvalue().splitlines()
    assert len(lines) >= 4 and all(LINE.match(line).group(2) == "0" for line in lines)


def test_sweep_writes_progress_lines_to_a_non_terminal_while_it_runs(tmp_path: Path, monkeypatch):
    def failing(run):
        time.sleep(0.02)
        raise RuntimeError("no simulation in this test")

    monkeypatch.setattr(worker, "simulate", failing)
    monkeypatch.setattr(P, "MIN_GAP_S", 0.0)  # the runs take 20 ms here, not seconds
    spec = tmp_path / "tiny.toml"
    spec.write_text('name = "tiny"\nn_steps = 4\nrepetitions = 20\n[[blocks]]\nscenario = "front-to-rear"\n'
                    'variants = ["full"]\n[blocks.grid]\nspeed = [15.0]\ngap = [1.5]\n')
    stream = io.StringIO()
    console = Console(file=stream, force_terminal=False)
    assert not console.is_terminal
    seen: list[int] = []
    report = run_sweep(spec, tmp_path / "res", jobs=0, console=console,
                       on_row=lambda row: seen.append(len(stream.getvalue().splitlines())))
    assert report.computed == 20 and report.errors == 20
    lines = stream.getvalue().splitlines()
    assert all(LINE.match(line) for line in lines), lines
    # the lines were there while the sweep ran: before the k-th run was stored, the start line and
    # one per finished run (5 % of 20 runs); then the final line
    assert seen == list(range(1, 21))
    assert lines[-1].startswith("aidm run tiny: 20/20 runs (100 %), 20 failed") and len(lines) == 21
