"""One policy for reusing FMU instances, for every part of the project that runs an FMU many times
(the master's plant and its compiled loop's C twins, sweeps, :class:`rl.fmu_session.FMUSession`).

Instantiating is the expensive part of a short run: a pythonfmu instantiation re-runs the model script and
leaves about 10 KB behind in pythonfmu's wrapper, a native one loads and relocates nothing new but still
allocates, and both re-read nothing they would not read again. So an instance is created once per process
and role and *restarted* for every later run:

* :func:`restart` is the one way an instance starts again with new start values, in order:
  ``restore`` (the FMU state saved after the first initialisation, when only tunable start values differ
  from the ones it holds and the FMU can get and set its state), ``reset`` (``fmi2Reset``/``fmi3Reset``, the
  start values, initialisation) or ``reinstantiate`` (a new instance, when the reset failed: the FMU
  does not support it). It returns the way taken.
* :class:`InstancePool` keeps free, initialised instances per (FMU file, its size and modification time,
  role) and hands them out restarted; an instance busy in another run of the process is never shared (a
  fresh one is made and closed on release), and one whose restart failed is closed and replaced.

The pool of this process is :data:`POOL`; :func:`close_pool` (also run at interpreter exit) frees it.
``QUADCOSIM_INSTANCE_REUSE=0`` turns reuse off (every run creates its instances and frees them after: the
reference the tests compare reuse with, byte for byte).
"""

from __future__ import annotations

import atexit
import os
import threading
from collections.abc import Callable, Hashable
from pathlib import Path

from .errors import SimulationError

#: the ways an instance starts again (RESET_WAYS[0] lets restart() choose)
RESET_WAYS = ("auto", "restore", "reset", "reinstantiate")
#: free instances kept per key at most
MAX_FREE = 4
#: ``QUADCOSIM_INSTANCE_REUSE=0``: no instance is kept for a later run
REUSE_ENV = "QUADCOSIM_INSTANCE_REUSE"


def restart(fmu, values: dict, start_time: float, way: str = "reset", snapshot=None,
            snapshot_values: dict | None = None, tunable=frozenset(), failure: list | None = None) -> str:
    """Start ``fmu`` (an initialised :class:`~fmikit.runtime.FMUInstance`) again with the start ``values``.

    ``way``: ``restore`` (set ``snapshot``, saved when the instance held ``snapshot_values``, then the values
    that differ, which must all be in ``tunable``; otherwise it falls through to a reset), ``reset`` or
    ``reinstantiate`` (returned at once: the caller makes a new instance). Returns the way taken;
    ``"reinstantiate"`` when the reset itself failed (the FMU does not support it: the caller then makes a
    new instance and should not try the reset again; why is appended to ``failure``). Raises
    :class:`SimulationError` when setting the values or the initialisation fails.
    """
    if way == "restore" and snapshot is not None:
        held = snapshot_values or {}
        missing = object()
        diff = {k: v for k, v in values.items() if held.get(k, missing) != v}
        if all(k in tunable for k in diff):
            fmu.set_state(snapshot, time=start_time)
            if diff:
                fmu.set(diff)
            return "restore"
    if way == "reinstantiate":
        return "reinstantiate"
    from fmpy.fmi1 import FMICallException

    from .runtime import _log_read_here
    from .runtime_guard import SIGINT_GUARD

    try:
        with SIGINT_GUARD.call(), _log_read_here(getattr(fmu, "_logging_on", True)):
            fmu.slave.reset()  # fmi2Reset / fmi3Reset (fmpy raises on a status above warning)
    except FMICallException as e:
        if failure is not None:
            failure.append(f"fmi2Reset returned status {e.status}: {fmu.last_message()}")
        return "reinstantiate"
    fmu.initialize(values, start_time)
    return "reset"


def file_key(path) -> tuple:
    """The identity of an FMU file: its device, inode, size and modification time (a rebuilt FMU is another
    file; the same file by another path is the same)."""
    try:
        st = Path(path).stat()
    except OSError as e:
        raise SimulationError(f"{path}: no such FMU ({e.strerror})") from None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


class InstancePool:
    """Free, initialised FMU instances of this process, per (FMU file, role) key (see the module docstring)."""

    def __init__(self, max_free: int = MAX_FREE):
        self.max_free = max_free
        self._free: dict[tuple, list] = {}
        self._lock = threading.Lock()
        #: how instances were handed out (tests and benchmarks read it)
        self.counts = {"created": 0, "reused": 0, "replaced": 0}

    def acquire(self, path, role: Hashable, create: Callable[[], object], start: Callable[[object], object]):
        """(instance, release): a free instance of ``path`` for ``role`` started again with ``start(instance)``
        (e.g. ``lambda f: restart(f, values, t0)``), or a new one from ``create()`` (already started).

        ``start`` may return ``"reinstantiate"`` (see :func:`restart`) or raise :class:`SimulationError`:
        the instance is then closed and a new one created. Call ``release(instance, ok)`` when the run is
        over: the instance goes back to the pool (a failed run's instance too: its next start resets it).
        """
        key = (*file_key(path), role)
        inst = None
        with self._lock:
            free = self._free.get(key)
            if free:
                inst = free.pop()
        if inst is not None:
            try:
                way = start(inst)
            except SimulationError:
                way = "reinstantiate"
            if way == "reinstantiate":
                inst.close()
                inst = None
                self.counts["replaced"] += 1
            else:
                self.counts["reused"] += 1
        if inst is None:
            inst = create()
            self.counts["created"] += 1

        def release(i, ok=True):
            if os.environ.get(REUSE_ENV) == "0":
                i.close()
                return
            with self._lock:
                free = self._free.setdefault(key, [])
                if len(free) < self.max_free and all(f is not i for f in free):
                    free.append(i)
                    return
            i.close()

        return inst, release

    def close(self):
        """Free every pooled instance."""
        with self._lock:
            instances = [i for free in self._free.values() for i in free]
            self._free.clear()
        for i in instances:
            i.close()


#: the instance pool of this process
POOL = InstancePool()


@atexit.register
def close_pool():
    """Free every instance of :data:`POOL` (also called at interpreter exit)."""
    POOL.close()


__all__ = ["MAX_FREE", "POOL", "RESET_WAYS", "REUSE_ENV", "InstancePool", "close_pool", "file_key", "restart"]
