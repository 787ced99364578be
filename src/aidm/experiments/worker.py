"""What a worker does with one run: simulate, measure, return the row and the trace.

``compute(run) -> (row, trace | None)`` never raises for a failing run: the exception's type
and message go into the row (``status = "error"``). Before simulating it checks that this
process's model code is the code the run key was made with (``ModelChanged``: the source of
the model changed on disk between the sweep's start and this worker's first run, e.g. a worker
restarted after an edit); the trace's metadata records the fingerprint. The trace comes back without the
per-step particle arrays unless the spec stores them (they are large and ``Trace.to_parquet``
writes them only with ``particles=True``); the coordinator writes both to the store.

Threads: each worker process runs one run at a time on one thread, so that N workers on N
cores do not compete (``pin_threads``, called before JAX creates its CPU backend; the local
executor also puts these variables into the environment the worker processes start with).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from typing import Any

SINGLE_THREAD_ENV = {
    # The XLA flags below do not switch off the CPU client's intra-op (Eigen) thread pool of
    # this JAX version (its tf_XLAEigen threads stay busy); the pool's size is PJRT_NPROC.
    "PJRT_NPROC": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
XLA_SINGLE_THREAD = ("--xla_cpu_multi_thread_eigen=false", "intra_op_parallelism_threads=1")


def single_thread_environ(environ: dict[str, str] | None = None) -> dict[str, str]:
    """A copy of ``environ`` (default ``os.environ``) with the single-thread settings:
    ``XLA_FLAGS`` gains ``--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``
    (kept flags stay), ``PJRT_NPROC`` (XLA's CPU thread pool) and OMP/MKL/OpenBLAS threads = 1."""
    env = dict(os.environ if environ is None else environ)
    flags = env.get("XLA_FLAGS", "").split()
    for f in XLA_SINGLE_THREAD:
        if f not in flags:
            flags.append(f)
    env["XLA_FLAGS"] = " ".join(flags)
    env.update(SINGLE_THREAD_ENV)
    return env


def pin_threads() -> None:
    """Apply ``single_thread_environ`` to this process. Effective only before JAX initialises
    its backend (the first computation), which is why workers call it first."""
    os.environ.update(single_thread_environ())


def _strip(trace: Any) -> Any:
    """The trace without its particle arrays (not written without ``particles``)."""
    import numpy as np

    T = len(trace.t)
    return dataclasses.replace(
        trace,
        predicted_ov_xy=np.zeros((T, 0, 0, 2)),
        planned_ego=np.zeros((T, 0, 5)),
        belief_particles=None,
    )


class ModelChanged(RuntimeError):
    """This worker's model code is not the code the run's key was made with."""


def check_model(run: Any) -> None:
    """Raise ``ModelChanged`` unless this process's model fingerprint is the run's."""
    from aidm.fingerprint import model_fingerprint

    mine = model_fingerprint()
    if run.model_fingerprint and mine != run.model_fingerprint:
        raise ModelChanged(f"this worker's model code (fingerprint {mine}) is not the code the sweep started with "
                           f"({run.model_fingerprint}): the source changed during the sweep; rerun the command")


def simulate(run: Any):
    """The closed-loop run of ``run`` (a separate function so tests can replace it)."""
    from aidm.sim import run as sim_run

    return sim_run(run.scenario, run.params, run.seed)


def compute(run: Any) -> tuple[dict[str, Any], Any]:
    """(summary row, trace or None) of one ``aidm.experiments.expand.Run``."""
    from aidm.analysis.summaries import summarise

    row = run.identity_row()
    t0 = time.perf_counter()
    trace = None
    try:
        check_model(run)
        trace = simulate(run)
        trace.meta["model_fingerprint"] = run.model_fingerprint
        row.update(summarise(trace, run.scenario))
        row.update(status="ok", error=None)
    except Exception as e:  # a failing run is a result, not the end of the sweep
        trace = None
        row.update(status="error", error=f"{type(e).__name__}: {e}")
    row["wall_s"] = time.perf_counter() - t0
    if trace is not None and not run.particles:
        trace = _strip(trace)
    return row, trace


def peak_rss_mib() -> float | None:
    """This process's peak resident memory [MiB] (None where the platform does not say)."""
    try:
        import resource
    except ImportError:  # not on every platform
        return None
    kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kib / 1024.0 if os.uname().sysname != "Darwin" else kib / 2**20


def worker_loop(conn: Any) -> None:
    """Body of a local worker process: receive ``(index, run)`` on ``conn``, send back
    ``(index, (row, trace), (pid, peak RSS MiB))``; stop on ``None`` or when the coordinator
    goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the coordinator decides about Ctrl-C
    pin_threads()
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        index, run = msg
        result = compute(run)
        try:
            conn.send((index, result, (os.getpid(), peak_rss_mib())))
        except (BrokenPipeError, EOFError, OSError):
            return


def dask_compute(run: Any) -> tuple[dict[str, Any], Any, tuple[int, float | None]]:
    """``compute`` for a Dask worker (pins threads first, if JAX has not started yet), with
    the worker's (pid, peak RSS MiB)."""
    pin_threads()
    row, trace = compute(run)
    return row, trace, (os.getpid(), peak_rss_mib())
