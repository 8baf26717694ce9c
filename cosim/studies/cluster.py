"""The embedded Dask cluster of a sweep: its worker processes, how they start and what they are tuned for.

What it costs to run the points on local worker processes instead of in a plain loop, and what is
done about it (measured with ``benchmarks/sweep_scaling.py``, see benchmarks/RESULTS.md):

* start-up: a spawned worker process is a new interpreter that imports Dask and then, at its first
  task, the co-simulation (~0.6 s of CPU), after this process has imported Dask and started the
  scheduler. Where there is a fork server (Linux, macOS) the workers are forked from one
  (:func:`start_forkserver`) that imports :data:`WORKER_MODULES` once (0.55 s of CPU for any number
  of workers), started before this process imports Dask and sets up the scheduler, so the imports
  overlap; a forked worker registers within ~50 ms, ready to run.
* a worker runs its tasks in a thread while its event loop (the main thread) wakes up ~170 times a
  second by default (the statistical profiler every 10 ms, the memory monitor every 100 ms, the tick
  every 20 ms, the system monitor every 500 ms), each time taking the GIL from the running
  co-simulation. The embedded cluster runs with :data:`QUIET_WORKERS` (profiler off, the monitors
  and the tick once a second or slower, no work stealing on the scheduler).
* the heap: :data:`WORKER_SETUP` freezes it (``gc.freeze``) once a worker has started, so the
  garbage collector's full collections no longer walk Dask's and the co-simulation's modules
  (:func:`frozen_heap` does the same for the points run in the sweep's own process).
* glibc gives each thread but the main one its own malloc arena, which hands freed memory back to
  the system eagerly (and Dask starts workers with ``MALLOC_TRIM_THRESHOLD_=64 KiB``): every run
  re-faulted hundreds of pages. :func:`tune_worker` (once per worker process, before its first run)
  keeps freed memory in the process (trim threshold 256 MiB, top pad 64 MiB).

A cluster given by ``--scheduler`` or as a client keeps its own settings.
"""

from __future__ import annotations

import contextlib
import os
import sys

from .common import SweepError

#: glibc mallopt parameters and the values :func:`tune_worker` sets
M_TRIM_THRESHOLD, M_TOP_PAD = -1, -2
TRIM_THRESHOLD, TOP_PAD = 256 << 20, 64 << 20
#: Dask settings of the embedded LocalCluster: fewer event-loop wake-ups during a run
QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.scheduler.work-stealing": False,
}
#: imported once in the fork server the embedded workers are forked from: Dask and what a co-simulation
#: imports (at module level or on its first run), so a worker's first run imports nothing of it
#: (tests/test_sweep_cluster.py checks it); each caller adds its own module
WORKER_MODULES = ("distributed", "cosim.master", "cosim.system.preset", "cosim.system.prepared", "cosim.system.run",
                  "cosim.blocks", "cosim.native_metrics",
                  "cosim.metrics", "fmikit.archive",
                  "fmu_plant.build", "fmikit.fmu_archive", "fmikit.locations", "fmu_plant.python_build",
                  "fmikit.runtime", "fmpy.fmi2", "fmpy.validation", "lxml.etree", "pythonfmu")
#: the fork server's (and so the workers') environment: the thread counts Dask's nanny gives its workers,
#: set before numpy is imported there (the nanny sets them again in each worker, too late for numpy)
WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

#: a preload (the text of a module) run in each embedded worker process once it has started:
#: * it ignores SIGINT. A terminal sends Ctrl-C to every process of the group; the sweep's own process stops
#:   the sweep and closes the cluster, instead of each worker dying with a KeyboardInterrupt traceback (and
#:   its running batch lost);
#: * it freezes the heap (``gc.freeze``): Dask's and the co-simulation's modules (~120,000 objects) are then
#:   left out of the garbage collector's full collections, which otherwise walked them all a few times a
#:   minute (~5 ms per run of step_xy, see :func:`frozen_heap`).
WORKER_SETUP = ("import gc\nimport signal\n\n\ndef dask_setup(worker):\n"
                "    signal.signal(signal.SIGINT, signal.SIG_IGN)  # quadcosim: the sweep handles Ctrl-C\n"
                "    gc.freeze()  # quadcosim: the start-up heap out of the full collections\n")

_TUNED: list = []


def tune_worker() -> bool:
    """Keep freed memory in this process (glibc only; once per process). True if it was set."""
    if _TUNED:
        return _TUNED[0]
    ok = False
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None)
            ok = bool(libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)) and bool(libc.mallopt(M_TOP_PAD, TOP_PAD))
        except (OSError, AttributeError):  # not glibc (e.g. musl has no mallopt)
            ok = False
    _TUNED.append(ok)
    return ok


def start_method() -> str:
    """How the embedded workers are started: ``forkserver`` where there is one, else ``spawn``."""
    import multiprocessing

    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def start_forkserver(modules=()) -> bool:
    """Start multiprocessing's fork server now (if it is not running), importing :data:`WORKER_MODULES`
    and ``modules`` there while this process goes on. False where there is no fork server (or no Dask)."""
    import importlib.util

    if start_method() != "forkserver" or importlib.util.find_spec("distributed") is None:
        return False
    import multiprocessing
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload([*WORKER_MODULES, *modules])
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        with sigint_blocked():  # the fork server and the workers forked from it inherit the blocked Ctrl-C
            forkserver.ensure_running()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return True


def local_cluster(n_workers: int, modules=()):
    """A LocalCluster of ``n_workers`` single-threaded processes started with :data:`QUIET_WORKERS`,
    forked from the fork server (:func:`start_forkserver`, with ``modules``) where there is one."""
    import logging

    method = start_method()
    if method == "forkserver":
        start_forkserver(modules)
    import dask
    from distributed import LocalCluster

    # the nannies hand this configuration to their workers (WORKER_SETUP: Ctrl-C ignored, the heap frozen)
    with dask.config.set(QUIET_WORKERS), dask.config.set({"distributed.worker.preload": [WORKER_SETUP],
                                                          "distributed.worker.multiprocessing-method": method}):
        # no dashboard; the scheduler's HTTP routes (health, metrics) on a free port of this machine only: with
        # dashboard_address=None alone they took 8787 and warned "Port 8787 is already in use" when it was taken
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=None, silence_logs=logging.ERROR,
                            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})


class Executor:
    """A Dask client on an embedded LocalCluster (processes, 1 thread each) or on a scheduler."""

    def __init__(self, workers=None, scheduler=None, connect_timeout=10, modules=()):
        from distributed import Client

        self.cluster = None
        self._quiet = None
        if scheduler:
            self._quiet = quiet_dask_logs()
            try:
                self.client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError, ValueError) as e:
                self._quiet()
                raise SweepError(f"--scheduler: cannot connect to {scheduler!r}: {' '.join(str(e).split())}") \
                    from None
        else:
            self.client = None
            try:
                with sigint_blocked():  # the workers (and their loop thread) inherit the blocked Ctrl-C
                    self.cluster = local_cluster(workers or os.cpu_count() or 1, modules)
                    self.client = Client(self.cluster)
            except BaseException:  # a Ctrl-C during the start arrives here, once unblocked
                self.close()
                raise

    def close(self):
        try:
            if self.client is not None:
                self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()
            if self._quiet is not None:
                self._quiet()
                self._quiet = None


def quiet_dask_logs():
    """Dask's client logs nothing below CRITICAL until the returned function is called (a scheduler that
    goes away makes it log its reconnection attempts with tracebacks; the sweep says what happened in
    one line instead); the previous levels are restored by that call."""
    import logging

    loggers = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.batched",
                                              "distributed.core", "distributed.comm", "distributed.utils")]
    old = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)

    def restore():
        for lg, level in zip(loggers, old):
            lg.setLevel(level)

    return restore


@contextlib.contextmanager
def frozen_heap():
    """The objects alive now moved out of the garbage collector's full collections while inside
    (``gc.freeze``, undone on leaving), for the points run in this process.

    A sweep's process holds the command line's modules, pandas and Dask besides the co-simulation:
    ~120,000 objects against ~57,000 in a plain loop of ``run_scenario``. A full collection, a few
    times a minute, walked them all: 5 ms per run of step_xy against 1.8 ms in the plain loop and
    0.1 ms frozen (30 runs each, in one process)."""
    import gc

    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@contextlib.contextmanager
def sigint_blocked():
    """SIGINT blocked in this thread while inside; a Ctrl-C that came meanwhile is delivered on leaving.

    The embedded cluster is started inside: a Ctrl-C during its start then arrives once the cluster
    and its client exist, and closes them (not a half-started cluster left to the garbage collector)."""
    import signal
    import threading

    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
