"""Running a sweep: every point not yet in the journal, in this process or on Dask; the table
and the metadata at the end.

``run_sweep(workers=0)`` runs the points one by one in this process. Otherwise the points go
to Dask (an embedded LocalCluster of single-threaded worker processes, :mod:`.cluster`; an
existing scheduler; or a given client) in batches of points per task, each batch run in a plain
loop by :func:`run_batch`. Where the time of a sweep went beside the runs themselves, and what is
done about it (measured end to end with ``benchmarks/sweep_scaling.py``, per process and thread
from ``/proc`` and with py-spy; benchmarks/RESULTS.md has the figures and the load):

* full garbage collections: a sweep's process holds the command line's modules, pandas and Dask,
  ~124,000 objects against ~57,000 in a plain loop of ``run_scenario``, and each full collection
  walked them all: 5 ms per run of step_xy against 1.8 ms in the plain loop. The points run with
  the start-up heap frozen (:func:`~.cluster.frozen_heap` here, ``gc.freeze`` in each embedded
  worker once started): 0.1 ms. A run then costs the same in a worker's task thread as in a plain
  loop (164 against 163.5 ms of CPU).
* the workers' start: each worker process imported Dask, then at its first task the co-simulation
  (a first run of ~400 ms against ~230 ms in this process), all after this process had imported Dask
  and started the scheduler. The embedded workers are forked from a fork server started first
  (:func:`prestart_local_workers`, called by the ``sweep`` command once the sweep file is loaded, before
  it imports pandas and Dask) that imports both once while this process sets up (:mod:`.cluster`): a 2-point sweep on one
  worker 1.95 s against 2.3 s before and 1.19 s without Dask.
* the tail: with the base scenario scattered, the scheduler gave the tasks to the workers in turns as
  they were submitted, the last ones first, and with equal batches one worker ran the last one alone
  (31 against 29 of 60 points, ~0.3 s of one worker idle at the end). The base scenario now goes with
  each task, the batches shrink towards the end (:func:`batches`: about 1/(2 x workers) of the points
  left, at most :data:`MAX_BATCH`, down to one point) and run in the order of the cut (priorities):
  the two workers end within a run of each other.

``DIR/metadata.json`` (sweep, points done, ok/failed, versions, FMU checksums; the wall time is in
``DIR/run-log.json``, not committed) says
``complete: false`` while a sweep runs and ``true`` once the table is written.
"""

from __future__ import annotations

import copy
import math
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from cosim.result import atomic_write_text
from fmikit.errors import QuadcosimError, ScenarioError
from fmikit.keypath import apply_values

from .cluster import Executor, frozen_heap, start_forkserver, tune_worker
from .common import JOURNAL, METADATA, RUN_LOG, SweepError, write_json
from .folder import TRAJECTORIES, check_folder, written_files
from .journal import Journal, JournalLock, matching_records
from .spec import validate_scenario
from .sweep_metadata import sweep_metadata
from .table import Record, build_table, write_table

#: a Dask task (a batch of points) aims at this many seconds of runs, whatever a run costs: the scheduler's
#: per-task overhead (a few ms) stays a few per cent, and a lost worker loses little
TASK_SECONDS = 0.5
#: at most this many points per task (bounds a task's records in memory)
MAX_BATCH = 4096
#: a batch is at most 1/(TAIL_SHARE * workers) of the points not yet handed out (so smaller at the end)
TAIL_SHARE = 2
#: tasks handed to the scheduler per worker thread at a time (one running, one waiting)
IN_FLIGHT = 2


# -------------------------------------------------------------------- one run (worker)
def _flatten_metrics(metrics, prefix="", out=None) -> dict:
    out = {} if out is None else out
    if isinstance(metrics, (dict, Mapping)):  # (dict first: an ABC check costs ~1 us, a point has ~30 values)
        for k, v in metrics.items():
            key = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, (dict, Mapping)):
                _flatten_metrics(v, key, out)
            else:
                out[key] = v
    return out


def _finite_or_none(v):
    if type(v) is float or v is None:  # (what the metrics hold: the same value, without the checks below)
        return v
    if hasattr(v, "item"):
        v = v.item()
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return v


#: parts of cosim.metrics.compute_metrics that are not per-run numbers (left out of the table)
_NOT_METRICS = ("complete", "note", "recovery_tolerance")
_NOT_METRICS_SET = frozenset(_NOT_METRICS)


def evaluate(scenario, result) -> dict:
    """Flat {metric name: number or None} of a finished run (``x.overshoot``, ``recovery_time``...),
    from the project's metrics module."""
    from cosim.metrics import compute_metrics
    from cosim.native_metrics import kernels

    # the array passes in C where they can be built (the same numbers: tests/test_sweep_metrics_native.py)
    flat = _flatten_metrics(compute_metrics(result, scenario, kernels=kernels()))
    return {k: _finite_or_none(v) for k, v in flat.items() if _is_metric(k)}


_SCALARS = (float, int, str, bool, type(None))  # a point's values that need no copy
_METRIC_KEYS: dict = {}  # flat metric name -> whether it goes in the table (the same few dozen names every point)


def _is_metric(key: str) -> bool:
    got = _METRIC_KEYS.get(key)
    if got is None:
        got = _NOT_METRICS_SET.isdisjoint(key.split("."))
        if len(_METRIC_KEYS) < 4096:
            _METRIC_KEYS[key] = got
    return got


_PLANT_PATHS: dict = {}  # (plant FMU kind, build folder's variables) -> (path, (size, mtime)): checked once


def plant_path(kind: str) -> Path:
    """The up-to-date plant FMU of ``kind`` (:func:`cosim.master.plant_fmu_path`), its build stamp checked
    once per process while the file stays the same: a point costs a few ms, the stamp's check (hashing the
    sources and the FMU's bytes) as much again."""
    from cosim.master import plant_fmu_path
    from fmikit.stamp import checked_once

    key = (kind, os.environ.get("QUADCOSIM_BUILD_DIR"), os.environ.get("XDG_CACHE_HOME"))
    return checked_once(_PLANT_PATHS, key, lambda: plant_fmu_path(kind))


def run_point(base: Mapping, values: Mapping, fmu_path=None, base_dir=None, trajectory: bool = False) -> dict:
    """Run one sweep point; never raises for a bad point: returns its record.

    The record has ``status`` ('ok' or 'failed'), ``error_type``, ``error``, ``metrics``
    (a flat dict), and for the journal only ``wall_s``, ``cpu_s`` and ``pid``; with ``trajectory``
    also ``trajectory`` (the recorded result as CSV text, written beside the table, never journaled).
    The FMU instances are the process's (:mod:`fmikit.instance_pool`: the plant and the compiled
    loop's twins restarted between runs), so a worker never re-instantiates per point, and a point
    whose every block has a C twin (:mod:`cosim.native_loop`) runs in the compiled loop.
    """
    from cosim.master import run_scenario
    from cosim.system.prepared import run_reused

    t0, c0 = time.perf_counter(), time.process_time()
    rec = {"status": "ok", "error_type": "", "error": "", "metrics": {}}
    try:
        # one copy of the base (apply_values'), not two: the values set in it copied here unless scalars
        mapping = apply_values(base, {k: v if type(v) in _SCALARS else copy.deepcopy(v) for k, v in values.items()})
        scenario = validate_scenario(mapping, base_dir, copy=False)
        if fmu_path is None and scenario.plant.kind == "fmu":
            fmu_path = plant_path(scenario.plant.fmu_kind)
        # a trajectory asks for the whole Result; otherwise the structure's prepared run (its values written
        # into the system and the compiled loop's table made for an earlier point: cosim.system.prepared)
        result = run_scenario(scenario, fmu_path=fmu_path) if trajectory else \
            run_reused(scenario, fmu_path, copy=False)
        rec["metrics"] = evaluate(scenario, result)
        if trajectory:
            rec["trajectory"] = result.csv_text()
    except ScenarioError as e:
        rec.update(status="failed", error_type="ScenarioError", error="; ".join(e.problems))
    except QuadcosimError as e:  # SimulationError (divergence, FMU error), FMU build errors...
        rec.update(status="failed", error_type=type(e).__name__, error=str(e))
    except Exception as e:  # an unexpected error of one point must not stop the sweep
        rec.update(status="failed", error_type=type(e).__name__, error=f"{type(e).__name__}: {e}")
    # journal only (not in the table, which must not depend on the machine): timing and worker
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0
    rec["pid"] = os.getpid()
    rec["rss_mb"] = _peak_rss_mb()  # the worker's memory over the study (benchmarks/RESULTS.md)
    return rec


def _peak_rss_mb():
    """This process's peak resident memory so far (MB), where the platform says it."""
    try:
        import resource
    except ImportError:  # Windows
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return round(peak / (1 << 20 if sys.platform == "darwin" else 1 << 10), 1)


def prestart_local_workers() -> bool:
    """Start the embedded workers' fork server now, importing what a worker needs to run a point while
    this process goes on (pandas, Dask, the scheduler); see
    :func:`~cosim.studies.cluster.start_forkserver`."""
    return start_forkserver((__name__,))


def run_batch(run_fn, base: Mapping, values: list, fmu_path=None, base_dir=None, keep=None) -> list:
    """The records of a few points run one after the other (a Dask task); ``keep[j]``: point j returns its
    trajectory too."""
    tune_worker()
    keep = keep or [False] * len(values)
    return [run_fn(base, v, fmu_path, base_dir, trajectory=True) if k else run_fn(base, v, fmu_path, base_dir)
            for v, k in zip(values, keep)]


# ------------------------------------------------------------------------ on Dask
def prepare_fmus(sweep) -> list:
    """Build (once, in this process) every plant FMU the sweep's points use; return their paths.

    Workers then find them up to date instead of racing to build them."""
    from cosim.master import plant_fmu_path

    plant = sweep.base.get("plant") or {}
    if plant.get("kind", "fmu") != "fmu" and "plant.kind" not in sweep.paths:
        return []
    kinds = {plant.get("fmu", "python")}
    fmis = {plant.get("fmi", 2)}
    for f in sweep.fields:
        if f.path == "plant.fmu":
            kinds |= set(f.values or f.args)
        elif f.path == "plant.fmi":
            fmis |= set(f.values or f.args)
    # the FMU names of cosim.master.run_scenario: FMI 3.0 exists as the native FMU only
    names = {k if fmi == 2 else f"{k}-fmi3" for k in kinds for fmi in fmis}
    return [plant_fmu_path(k) for k in sorted(names) if k in ("python", "native", "native-fmi3")]


def batch_size(left: int, n_workers: int, cost: float | None) -> int:
    """How many of the ``left`` points the next task takes: about :data:`TASK_SECONDS` of runs at ``cost``
    seconds per point (one point while the cost is not known yet), at most 1/(TAIL_SHARE * n_workers) of
    the points left (guided self-scheduling: the batches shrink towards the end so the workers finish
    together) and at most :data:`MAX_BATCH`; at least one."""
    tail = math.ceil(left / (TAIL_SHARE * max(1, n_workers)))
    by_cost = 1 if not cost or not math.isfinite(cost) else int(TASK_SECONDS / max(cost, 1e-9))
    return max(1, min(by_cost, tail, MAX_BATCH, left))


class _Cost:
    """The running estimate of a point's cost (s): a moving average of the records' ``wall_s``."""

    def __init__(self):
        self.value = None

    def update(self, recs):
        walls = [r.get("wall_s") for r in recs if isinstance(r.get("wall_s"), (int, float))]
        walls = [w for w in walls if math.isfinite(w) and w >= 0]
        if walls:
            mean = sum(walls) / len(walls)
            self.value = mean if self.value is None else 0.7 * self.value + 0.3 * mean


#: Dask errors that are the cluster's, not a point's: the sweep stops (its journal holds what finished)
def _lost_cluster(e: BaseException) -> bool:
    from asyncio import CancelledError as AsyncCancelled
    from concurrent.futures import CancelledError

    names = {"CommClosedError", "FutureCancelledError", "SchedulerClosedError"}
    return isinstance(e, (CancelledError, AsyncCancelled)) or type(e).__name__ in names


def _run_on_dask(client, run_fn, sweep, todo, fmu_path, base_dir, done, keep=frozenset()):
    """Run ``todo`` on Dask: batches cut as the runs' cost becomes known (:func:`batch_size`), at most
    :data:`IN_FLIGHT` per worker thread handed out at a time, each record reported by ``done`` as its batch
    returns. A worker that dies has its tasks run again elsewhere by Dask (a record is journaled only once
    its batch came back, so never twice); a task that kills workers repeatedly (a crash in an FMU) gives
    failed records; a scheduler that goes away stops the sweep with a :class:`SweepError`."""
    from distributed import as_completed

    n_workers = max(1, sum(client.nthreads().values()))
    cost, futures, i, n_tasks = _Cost(), {}, 0, 0
    ac = as_completed(loop=client.loop)

    def submit():
        nonlocal i, n_tasks
        size = batch_size(len(todo) - i, n_workers, cost.value)
        batch = todo[i:i + size]
        i += size
        fut = client.submit(run_batch, run_fn, sweep.base, [p.values for p in batch], fmu_path, base_dir,
                            [p.id in keep for p in batch], key=f"{sweep.name}-{batch[0].hash}-{len(batch)}",
                            pure=False, priority=-n_tasks)
        n_tasks += 1
        futures[fut] = batch
        ac.add(fut)

    try:
        while i < len(todo) and len(futures) < IN_FLIGHT * n_workers:
            submit()
        for fut in ac:
            batch = futures.pop(fut)
            try:
                recs = fut.result()
            except Exception as e:
                if _lost_cluster(e):
                    why = " ".join(str(e).split())[:300]
                    raise SweepError(f"the Dask cluster went away during the sweep ({type(e).__name__}: {why}); "
                                     "the points that finished are in the journal: run the sweep again to resume"
                                     ) from None
                # the task failed or killed its workers (e.g. a crash in the FMU): its points failed
                recs = [{"status": "failed", "error_type": type(e).__name__, "error": f"{type(e).__name__}: {e}",
                         "metrics": {}, "wall_s": float("nan")}] * len(batch)
            cost.update(recs)
            while i < len(todo) and len(futures) < IN_FLIGHT * n_workers:
                submit()
            for p, rec in zip(batch, recs):
                done(p, dict(rec))
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise


# ---------------------------------------------------------------------------- the sweep
def _backend(workers, scheduler, client):
    if client is not None:
        return str(client.scheduler.address)
    return "local" if workers == 0 else (scheduler or f"LocalCluster({workers or os.cpu_count()})")


def _progress_bar(sweep, points, todo, progress):
    from ..progress import progress as progress_bar

    done = len(points) - len(todo)
    if done:  # said even with --quiet: a resumed sweep does not jump to 100 % without a word
        print(f"{sweep.name}: resumed: {done} of {len(points)} points from the journal"
              + (f", {len(todo)} to run" if todo else ", nothing left to run"), file=sys.stderr)
    if not progress:
        return None
    return progress_bar(total=len(points), initial=done, desc=sweep.name, unit="run",
                        dynamic_ncols=True, leave=True)


def kept_points(points: list, n: int) -> set:
    """The ids of the ``n`` points whose trajectories a sweep keeps: spread evenly over the points in their
    order (the first and the last among them), whatever runs where."""
    if n <= 0 or not points:
        return set()
    if n == 1:
        return {points[0].id}
    m = len(points)
    return {points[round(k * (m - 1) / (n - 1))].id for k in range(min(n, m))}


def run_sweep(sweep, out_dir, workers=None, scheduler=None, client=None, progress=True,
              retry_failed=False, fmu_path=None, run_fn=None, plot=True, keep_trajectories: int = 0):
    """Run every point of ``sweep`` not yet in ``out_dir``'s journal; write the table.

    Returns the results table (pandas DataFrame). ``client`` uses an existing
    ``distributed.Client``; otherwise ``scheduler`` (an address) or an embedded
    LocalCluster of ``workers`` processes (default: this machine's cores). ``workers=0``
    runs the points one by one in this process (no Dask).

    One sweep at a time per ``out_dir`` (:class:`~cosim.studies.journal.JournalLock`, held to the
    end; a second one is a :class:`SweepError`). Ctrl-C stops the sweep (KeyboardInterrupt, exit
    130): a point is journaled only once its run returned, so an interrupt is never a point's result
    and the resumed sweep gives the table of an uninterrupted one.

    ``keep_trajectories`` N: the full recorded result of N points (:func:`kept_points`) is written as
    ``DIR/trajectories/point-<id>.csv`` (the others' only as their metrics in the table).
    """
    out_dir = Path(out_dir)
    check_folder(out_dir, sweep.name)  # only our own earlier result is written over (.folder)
    out_dir.mkdir(parents=True, exist_ok=True)
    with JournalLock(out_dir):
        return _run_sweep(sweep, out_dir, workers, scheduler, client, progress, retry_failed, fmu_path, run_fn,
                          plot, keep_trajectories)


def _run_sweep(sweep, out_dir, workers, scheduler, client, progress, retry_failed, fmu_path, run_fn, plot,
               keep_trajectories=0):
    from cosim.master import fmu_sha256

    run_fn = run_fn or run_point
    fmus = [Path(fmu_path)] if fmu_path is not None else prepare_fmus(sweep)
    fmu_path = None if fmu_path is None else str(fmu_path)
    points = sweep.points(salt=",".join(fmu_sha256(p) for p in fmus))
    journal = Journal(out_dir / JOURNAL).open()
    records = matching_records(journal, points)
    if retry_failed:
        records = {h: r for h, r in records.items() if r.get("status") == "ok"}
    todo = [p for p in points if p.hash not in records]
    local = workers != 0 and client is None and scheduler is None
    if todo and local:  # the workers' imports go on in the fork server while this process sets up
        prestart_local_workers()
    base_dir = str(Path(sweep.base_source).parent) if sweep.base_source else None
    started = time.time()
    backend = _backend(workers, scheduler, client)
    write_json(out_dir / METADATA, sweep_metadata(sweep, points, records, fmus, False, 0.0, backend))
    bar = _progress_bar(sweep, points, todo, progress)
    keep = kept_points(points, keep_trajectories)
    failed = [sum(r["status"] != "ok" for r in records.values())]

    def done(p, rec):
        trajectory = rec.pop("trajectory", None)
        if trajectory is not None:  # beside the table, never in the journal
            (out_dir / TRAJECTORIES).mkdir(exist_ok=True)
            atomic_write_text(out_dir / TRAJECTORIES / f"point-{p.id}.csv", trajectory)
        rec = {"point_id": p.id, "point_hash": p.hash, "values": p.values, **rec}
        journal.append(rec)
        records[p.hash] = Record(rec)  # what the table and the metadata read of it
        if bar is not None:
            bar.update(1)
            if rec["status"] != "ok":
                failed[0] += 1
                bar.set_postfix_str(f"failed: {failed[0]}")

    try:
        if todo and workers == 0 and client is None and scheduler is None:
            with frozen_heap():
                for p in todo:
                    if p.id in keep:
                        done(p, run_fn(sweep.base, p.values, fmu_path, base_dir, trajectory=True))
                    else:
                        done(p, run_fn(sweep.base, p.values, fmu_path, base_dir))
        elif todo:
            ex = None if client is not None else Executor(workers, scheduler, modules=(__name__,))
            try:
                _run_on_dask(client if client is not None else ex.client, run_fn, sweep, todo, fmu_path,
                             base_dir, done, keep)
            finally:
                if ex is not None:
                    ex.close()
    finally:
        journal.close()
        if bar is not None:
            bar.close()
    df = build_table(sweep, points, records)
    # what metadata.json says (written once the table is), then the points and their records go: at 10^5 points
    # they are ~45 MB the table's writing (pyarrow, the CSV) would otherwise come on top of (benchmarks/sweep_memory.py)
    meta = sweep_metadata(sweep, points, records, fmus, True, time.time() - started, backend)
    n_points, n_run = len(points), len(todo)
    del points, todo
    records.clear()
    write_table(df, out_dir)
    if plot and sweep.plot:
        from .plots import draw

        draw(sweep, df, out_dir)
    write_json(out_dir / METADATA, meta)
    # where and how long: in an uncommitted run log beside the journal (git-ignored), not in metadata.json
    write_json(out_dir / RUN_LOG, {"wall_time_s": round(time.time() - started, 3), "backend": backend,
                                   "fmus": [str(Path(p).resolve()) for p in fmus],
                                   "points_run": n_run, "points_from_journal": n_points - n_run,
                                   "peak_rss_mb": _peak_rss_mb(),  # this process's (the workers': the journal)
                                   "files": written_files(out_dir, sweep.name)})
    return df
