"""Executors: where the runs of a sweep are computed.

Each executor takes the runs (already ordered by static configuration, ``Run.group``) and a
callback ``on_result(run, row, trace, worker)`` that the coordinating process calls for every
finished run, in completion order (``worker``: (pid, peak resident memory in MiB) of the
process that computed it, or None). A run's result depends only on the run (its seed and
configuration), never on the executor, the number of workers or the order.

- ``run_inprocess``: in this process, one after the other (``--jobs 0``; for debugging).
- ``run_local``: N worker processes (``multiprocessing`` spawn context), each single-threaded
  (``worker.single_thread_environ``) with its own pipe. The coordinator hands a worker the
  next run of the static configuration it already compiled; when that configuration has no
  runs left, one nobody has started (so two workers do not compile the same configuration at
  the same time), else the configuration with the most runs left, preferring one some worker
  has finished a run of (its compiled code is then in JAX's persistent cache on disk, which
  loads in seconds instead of compiling for a minute). A worker that dies (killed, out of
  memory) is replaced and its run handed out again; a run that kills a worker twice is
  recorded as an error.
- ``run_dask``: a Dask ``distributed`` client: a ``LocalCluster`` of single-threaded worker
  processes, or the scheduler at ``scheduler`` (workers started by you, e.g. with
  ``dask-jobqueue`` on SLURM; docs/experiments.md). At most ~2 runs per worker thread are in
  flight; earlier runs have higher priority, so runs of a static configuration stay together.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any, Callable, Iterator

from aidm.experiments.worker import compute, dask_compute, peak_rss_mib, single_thread_environ, worker_loop

OnResult = Callable[[Any, dict, Any, Any], None]


@contextlib.contextmanager
def environ(env: dict[str, str]) -> Iterator[None]:
    """Temporarily replace ``os.environ`` (child processes started inside inherit ``env``)."""
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def _error_row(run: Any, message: str) -> dict[str, Any]:
    row = run.identity_row()
    row.update(status="error", error=message, wall_s=None)
    return row


def run_inprocess(runs: list[Any], on_result: OnResult) -> None:
    for run in runs:
        row, trace = compute(run)
        on_result(run, row, trace, (os.getpid(), peak_rss_mib()))


# ----------------------------------------------------------------------------- local processes


@dataclass
class _Worker:
    proc: Any
    conn: Any
    group: int | None = None
    index: int | None = None  # the run it is computing
    broken: bool = False  # its pipe failed: replace it


@dataclass
class _Dispatcher:
    """Which run a worker gets next (see module doc)."""

    runs: list[Any]
    pending: "OrderedDict[int, deque[int]]" = field(default_factory=OrderedDict)
    touched: set[int] = field(default_factory=set)
    warm: set[int] = field(default_factory=set)

    def __post_init__(self) -> None:
        for i, r in enumerate(self.runs):
            self.pending.setdefault(r.group, deque()).append(i)

    def left(self) -> int:
        return sum(len(q) for q in self.pending.values())

    def next_for(self, worker: _Worker) -> int | None:
        g = worker.group
        if g is not None and self.pending.get(g):
            return self.pending[g].popleft()
        for g, q in self.pending.items():
            if q and g not in self.touched:
                self.touched.add(g)
                return q.popleft()
        open_groups = [g for g, q in self.pending.items() if q]
        if not open_groups:
            return None
        g = max(open_groups, key=lambda g: (g in self.warm, len(self.pending[g])))
        return self.pending[g].popleft()

    def give_back(self, index: int) -> None:
        self.pending[self.runs[index].group].appendleft(index)


def run_local(runs: list[Any], jobs: int, on_result: OnResult, *, poll_s: float = 1.0) -> None:
    """Compute ``runs`` on ``jobs`` single-threaded spawn-context worker processes."""
    import multiprocessing as mp

    if not runs:
        return
    ctx = mp.get_context("spawn")
    env = single_thread_environ()
    dispatch = _Dispatcher(runs)
    deaths: dict[int, int] = {}
    workers: list[_Worker] = []
    n_workers = min(jobs, len(runs))

    def start() -> _Worker:
        parent, child = ctx.Pipe(duplex=True)
        with environ(env):
            proc = ctx.Process(target=worker_loop, args=(child,), daemon=True, name="aidm-worker")
            proc.start()
        child.close()
        return _Worker(proc, parent)

    def retire(w: _Worker) -> None:
        workers.remove(w)
        if w.proc.is_alive():
            w.proc.terminate()
        w.proc.join(timeout=5)
        with contextlib.suppress(Exception):
            w.conn.close()

    def died(w: _Worker) -> None:
        """``w`` died while computing run ``w.index``: hand the run out again, or record it."""
        index, code = w.index, w.proc.exitcode
        w.index = None
        retire(w)
        deaths[index] = deaths.get(index, 0) + 1
        if deaths[index] >= 2:
            message = f"WorkerDied: the worker process died twice running this run (exit code {code})"
            on_result(runs[index], _error_row(runs[index], message), None, None)
        else:
            dispatch.give_back(index)

    def refill() -> None:
        """Replace broken or dead idle workers, then give every idle worker a run."""
        for w in [w for w in workers if w.index is None and (w.broken or not w.proc.is_alive())]:
            retire(w)
        while len(workers) < n_workers and dispatch.left() > sum(w.index is None for w in workers):
            workers.append(start())
        for w in workers:
            if w.index is not None or w.broken:
                continue
            i = dispatch.next_for(w)
            if i is None:
                return
            try:
                w.conn.send((i, runs[i]))
            except (BrokenPipeError, EOFError, OSError):
                dispatch.give_back(i)
                w.broken = True
                continue
            w.index, w.group = i, runs[i].group

    try:
        while True:
            refill()
            busy = [w for w in workers if w.index is not None]
            if not busy:
                if not dispatch.left():
                    break
                continue  # every idle worker was broken; refill replaces them
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=poll_s)
            for w in busy:
                if w.conn in ready or (w.proc.sentinel in ready and w.conn.poll()):
                    try:
                        index, (row, trace), who = w.conn.recv()
                    except (EOFError, OSError):
                        index = None
                    if index is not None:
                        w.index = None
                        dispatch.warm.add(runs[index].group)
                        on_result(runs[index], row, trace, who)
                        continue
                if w.proc.sentinel in ready or not w.proc.is_alive():
                    died(w)
    finally:
        for w in workers:
            with contextlib.suppress(Exception):
                if w.index is None:
                    w.conn.send(None)
        for w in list(workers):
            w.proc.join(timeout=5 if w.index is None else 0)
            if w.proc.is_alive():
                w.proc.terminate()
                w.proc.join(timeout=5)
            with contextlib.suppress(Exception):
                w.conn.close()


# ----------------------------------------------------------------------------- dask


def run_dask(runs: list[Any], jobs: int, on_result: OnResult, *, scheduler: str | None = None) -> None:
    """Compute ``runs`` through Dask (a LocalCluster of ``jobs`` workers, or ``scheduler``)."""
    from distributed import Client, LocalCluster, as_completed

    if not runs:
        return
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        with environ(single_thread_environ()):
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        threads = sum(client.nthreads().values()) or jobs
        window = max(2 * threads, 4)
        todo = iter(range(len(runs)))
        pending = as_completed()
        index_of: dict[Any, int] = {}

        def submit_next() -> None:
            i = next(todo, None)
            if i is None:
                return
            r = runs[i]
            fut = client.submit(dask_compute, r, key=f"aidm-run-{r.run_key}", pure=False, priority=len(runs) - i)
            index_of[fut] = i
            pending.add(fut)

        for _ in range(window):
            submit_next()
        for fut in pending:
            i = index_of.pop(fut)
            try:
                row, trace, who = fut.result()
            except Exception as e:  # a worker died (KilledWorker) or the task could not be run
                row, trace, who = _error_row(runs[i], f"{type(e).__name__}: {e}"), None, None
            fut.release()
            on_result(runs[i], row, trace, who)
            submit_next()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
