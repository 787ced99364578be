"""Faults a cluster user meets, on a real Dask cluster: does a sweep survive them?

Each fault runs the real command, ``aidm run SPEC --executor dask --jobs 2 --results DIR``
(a ``dask.distributed.LocalCluster`` of 2 single-threaded worker processes), as a separate
process, on a 16-run front-to-rear spec of the tiny driver (``benchmarks/faults.toml``), and
compares the stored summaries with those of an uninterrupted sweep (every column but the wall
time, run by run):

1. ``kill-worker``: SIGKILL of one Dask worker process once 3 runs are stored;
2. ``kill-command``: SIGKILL of the whole command (its process group: client, scheduler,
   nannies and workers) once 4 runs are stored, then the same command again;
3. ``disk-full``: the results folder on a 512 KiB tmpfs (the 16 runs need about 1 MB) (mounted here; the fault is skipped with
   its reason where mounting is not allowed), then, after growing it, the same command again;
4. ``two-commands``: a second ``aidm run`` on the same folder while the first runs;
5. ``damaged-files``: a finished folder with one summary truncated and one trace overwritten
   with garbage, then the same command again.

For each: runs kept (stored before the rerun and not rewritten), recomputed, lost (planned
but missing at the end), duplicated, temporary or unreadable files left, whether the summaries
are identical to the uninterrupted sweep's, and what the command printed. Figures go to
``--out`` (JSON) and into docs/experiments.md.

    python benchmarks/faults.py [--only kill-worker ...] [--work /tmp/aidm-faults] [--out benchmarks/faults.json]
    python benchmarks/faults.py --table            # the Markdown table of docs/experiments.md, from --out
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

HERE = Path(__file__).resolve().parent
SPEC = HERE / "faults.toml"
FAULTS = ("kill-worker", "kill-command", "disk-full", "two-commands", "damaged-files")
TIMEOUT_S = 900


def command(results: Path) -> list[str]:
    return [sys.executable, "-m", "aidm.cli", "run", str(SPEC), "--executor", "dask", "--jobs", "2", "--results", str(results)]


def start(results: Path) -> subprocess.Popen:
    """The sweep command in a process group of its own (so the whole of it can be killed)."""
    return subprocess.Popen(command(results), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "COLUMNS": "200"})


def finish(proc: subprocess.Popen) -> dict:
    out, err = proc.communicate(timeout=TIMEOUT_S)
    return {"exit_code": proc.returncode, "stderr_lines": [l for l in err.splitlines() if l.strip()][-6:],
            "stdout_tail": out.splitlines()[-3:]}


def run(results: Path) -> dict:
    return finish(start(results))


def stored(results: Path) -> dict[str, float]:
    """Summary file name -> mtime of the stored runs."""
    folder = results / "summaries"
    if not folder.is_dir():
        return {}
    return {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.suffix == ".parquet" and not p.name.startswith(".")}


def wait_for(results: Path, n: int, proc: subprocess.Popen, timeout: float = TIMEOUT_S) -> None:
    t0 = time.monotonic()
    while len(stored(results)) < n:
        if proc.poll() is not None:
            raise RuntimeError(f"the sweep ended before {n} runs were stored: {proc.stderr.read()[-2000:]}")
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"fewer than {n} runs stored after {timeout} s")
        time.sleep(0.2)


def summaries(results: Path) -> dict[str, dict]:
    """run_key -> its summary row without the wall time (the store's own reader)."""
    from aidm.experiments.query import connect

    con = connect(results)
    cur = con.execute("SELECT * EXCLUDE (wall_s) FROM summaries ORDER BY run_key")
    cols = [d[0] for d in cur.description]
    return {r[0]: dict(zip(cols, r)) for r in cur.fetchall()}


def leftovers(results: Path) -> dict:
    from aidm.experiments.store import Store, parquet_problem

    live = [p for d in ("runs", "summaries") if (results / d).is_dir() for p in (results / d).iterdir()]
    return {"temporary_files": sum(p.name.startswith(".tmp-") for p in live),
            "unreadable_files": sum(1 for p in live if p.suffix == ".parquet" and not p.name.startswith(".")
                                    and parquet_problem(p, whole=True) is not None),
            "damaged_by_scan": len(Store(results).scan().damaged)}


def outcome(results: Path, reference: dict[str, dict], before: dict[str, float] | None = None) -> dict:
    now = stored(results)
    rows = summaries(results)
    keys = set(rows)
    planned = set(reference)
    kept = sum(1 for k, t in (before or {}).items() if now.get(k) == t)
    out = {
        "planned": len(planned), "stored": len(keys), "lost": len(planned - keys), "unexpected": len(keys - planned),
        "kept_from_before": kept, "recomputed_after": len(now) - kept if before is not None else None,
        "identical_to_uninterrupted": rows == reference,
        "differing_runs": sum(1 for k in planned & keys if rows[k] != reference[k]),
    }
    out.update(leftovers(results))
    return out


def worker_pids(proc: subprocess.Popen) -> list[int]:
    """PIDs of the Dask worker processes under the command: a LocalCluster's nannies run in the
    command's own process and spawn one worker process each (``multiprocessing.spawn``; the
    resource tracker is not one)."""
    try:
        children = psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []
    out = []
    for c in children:
        try:
            if "spawn_main" in " ".join(c.cmdline()):
                out.append(c.pid)
        except psutil.Error:
            continue
    return out


def alive_in_group(pgid: int) -> int:
    n = 0
    for p in psutil.process_iter(["pid"]):
        try:
            if os.getpgid(p.pid) == pgid:
                n += 1
        except (ProcessLookupError, psutil.Error, PermissionError):
            continue
    return n


# ----------------------------------------------------------------------------- the faults


def kill_worker(work: Path, reference: dict) -> dict:
    results = work / "kill-worker"
    proc = start(results)
    wait_for(results, 3, proc)
    pids = []
    t0 = time.monotonic()
    while not pids and time.monotonic() - t0 < 60:
        pids = worker_pids(proc)
        time.sleep(0.2)
    if not pids:
        proc.kill()
        raise RuntimeError("found no Dask worker process to kill")
    os.kill(pids[0], signal.SIGKILL)
    at = len(stored(results))
    res = finish(proc)
    return {"killed_worker_pid": pids[0], "runs_stored_when_killed": at, **res, **outcome(results, reference)}


def kill_command(work: Path, reference: dict) -> dict:
    results = work / "kill-command"
    proc = start(results)
    wait_for(results, 4, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    time.sleep(2.0)
    orphans = alive_in_group(proc.pid)
    before = stored(results)
    tmp_after_kill = leftovers(results)["temporary_files"]
    res = run(results)
    return {"runs_stored_when_killed": len(before), "processes_left_after_kill": orphans,
            "temporary_files_after_kill": tmp_after_kill, **res, **outcome(results, reference, before)}


def disk_full(work: Path, reference: dict) -> dict:
    mount = work / "tmpfs"
    mount.mkdir(parents=True, exist_ok=True)
    got = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mount)], capture_output=True, text=True)
    if got.returncode != 0:
        return {"skipped": f"cannot mount a tmpfs here: {got.stderr.strip() or got.returncode}"}
    try:
        results = mount / "results"
        full = run(results)
        usage = shutil.disk_usage(mount)
        state = {"exit_code": full["exit_code"], "stderr_lines": full["stderr_lines"], **leftovers(results),
                 "runs_stored_on_full_disk": len(stored(results)), "free_bytes": usage.free}
        before = stored(results)
        subprocess.run(["mount", "-o", "remount,size=200m", str(mount)], check=True)
        again = run(results)
        return {"full_disk": state, **{f"rerun_{k}": v for k, v in again.items()}, **outcome(results, reference, before)}
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


def two_commands(work: Path, reference: dict) -> dict:
    results = work / "two-commands"
    first = start(results)
    wait_for(results, 1, first)
    second = run(results)
    res = finish(first)
    return {"second_command": second, "first_exit_code": res["exit_code"], **outcome(results, reference)}


def damaged_files(work: Path, reference: dict, complete: Path) -> dict:
    results = work / "damaged-files"
    shutil.copytree(complete, results)
    names = sorted(stored(results))
    summary = results / "summaries" / names[0]
    data = summary.read_bytes()
    summary.write_bytes(data[: len(data) // 2])  # a truncated summary
    trace = results / "runs" / names[1]
    trace.write_bytes(b"garbage " * 100)  # an overwritten trace
    before = stored(results)
    res = run(results)
    return {"damaged": [f"summaries/{names[0]} (truncated)", f"runs/{names[1]} (garbage)"], **res,
            "set_aside": sorted(str(p.relative_to(results)) for p in (results / "damaged").rglob("*.parquet")),
            **outcome(results, reference, before)}


def table(record: dict) -> str:
    """The Markdown table of the figures (docs/experiments.md)."""
    head = ("| fault | runs stored at the fault | kept | recomputed | lost | unexpected | identical to uninterrupted "
            "| temporary / unreadable files left | what the command said |\n|---|---|---|---|---|---|---|---|---|")
    out = [head]
    for name in FAULTS:
        r = record.get(name)
        if r is None:
            continue
        if "skipped" in r:
            out.append(f"| {name} | skipped: {r['skipped']} |||||||")
            continue
        if name == "disk-full":
            at, said = r["full_disk"]["runs_stored_on_full_disk"], (r["full_disk"]["stderr_lines"] or [""])[-1]
            said = f"exit {r['full_disk']['exit_code']}: `{said[:160]}`; rerun after growing the tmpfs: exit {r['rerun_exit_code']}"
        elif name == "two-commands":
            at, said = "—", f"second command: exit {r['second_command']['exit_code']}: `{r['second_command']['stderr_lines'][-1][:160]}`"
        elif name == "damaged-files":
            at, said = "16 (2 files damaged)", f"exit {r['exit_code']}: `{r['stderr_lines'][0][:160]}…`"
        elif name == "kill-worker":
            at, said = r["runs_stored_when_killed"], f"exit {r['exit_code']} (Dask rescheduled the lost worker's runs)"
        else:
            at = r["runs_stored_when_killed"]
            said = (f"killed: {r['processes_left_after_kill']} processes left, {r['temporary_files_after_kill']} temporary "
                    f"files; rerun: exit {r['exit_code']}")
        kept = r["kept_from_before"] if r.get("recomputed_after") is not None else "—"
        recomputed = r["recomputed_after"] if r.get("recomputed_after") is not None else "—"
        ident = "yes" if r["identical_to_uninterrupted"] else f"**no** ({r['differing_runs']} runs differ)"
        out.append(f"| {name} | {at} | {kept} | {recomputed} | {r['lost']} | {r['unexpected']} | {ident} | "
                   f"{r['temporary_files']} / {r['unreadable_files']} | {said} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", choices=FAULTS, help="run only these faults (repeatable)")
    ap.add_argument("--work", default="/tmp/aidm-faults")
    ap.add_argument("--out", default=str(HERE / "faults.json"))
    ap.add_argument("--table", action="store_true", help="print the Markdown table of --out and stop")
    args = ap.parse_args(argv)
    if args.table:
        print(table(json.loads(Path(args.out).read_text())))
        return 0
    work = Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    t0 = time.perf_counter()
    ref_dir = work / "uninterrupted"
    ref_run = run(ref_dir)
    if ref_run["exit_code"] != 0:
        print(json.dumps(ref_run, indent=2))
        return 1
    reference = summaries(ref_dir)
    record = {"timestamp": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "spec": str(SPEC.relative_to(HERE.parent)),
              "command": " ".join(["aidm", *command(Path("DIR"))[3:]]), "cpus": os.cpu_count(),
              "uninterrupted": {"runs": len(reference), "wall_s": round(time.perf_counter() - t0, 1), **ref_run}}
    chosen = args.only or FAULTS
    for name in chosen:
        t1 = time.perf_counter()
        if name == "kill-worker":
            out = kill_worker(work, reference)
        elif name == "kill-command":
            out = kill_command(work, reference)
        elif name == "disk-full":
            out = disk_full(work, reference)
        elif name == "two-commands":
            out = two_commands(work, reference)
        else:
            out = damaged_files(work, reference, ref_dir)
        out["wall_s"] = round(time.perf_counter() - t1, 1)
        record[name] = out
        print(f"{name}: {json.dumps(out, default=str)}", flush=True)
    out_path = Path(args.out)
    if args.only and out_path.exists():  # keep the other faults' figures of an earlier full run
        earlier = json.loads(out_path.read_text())
        earlier.update({k: record[k] for k in chosen})
        earlier.setdefault("reruns", []).append({"timestamp": record["timestamp"], "faults": list(chosen)})
        record = earlier
    out_path.write_text(json.dumps(record, indent=2, default=str) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
