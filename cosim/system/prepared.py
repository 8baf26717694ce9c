"""A quadrotor scenario's STRUCTURE made once, its VALUES written per run: the cheap run of a sweep point.

:func:`cosim.system.preset.run_preset` translates a scenario into its :class:`~cosim.system.model.System`,
opens its units, builds the compiled loop's component table, runs and writes the scenario's metadata, for
every run. The points of a sweep mostly differ in values only (an initial state, plant parameters, gains,
setpoints, disturbance amplitudes), and a run of the all-native loop costs ~5 ms of stepping against ~2.5 ms
of that set-up (benchmarks/sweep_point_cost.py). :func:`run_reused` keeps, per thread, the
:class:`PreparedPreset` of each structure seen last:

* the *structure* of a validated scenario (:func:`structure`): its time grid and record, its plant FMU,
  and its blocks' types, names, signals and sample periods (what :func:`~cosim.system.preset._translate`
  turns into components, connections and the order). Two scenarios of one structure have the same system
  but for values;
* per run only the *values* are written: the blocks are built from the point's scenario (cheap: no
  translation, no units), the plant FMU instance restarted with the point's start values
  (:func:`fmikit.instance_pool.restart`, as the pool does), and the compiled loop's table, made once,
  takes the new blocks' values (:func:`cosim.native_rebind.rebind`: the twins' parameters, the
  PD twin restarted with its block's gains).

The scenario is validated by the caller as for any run (every rule, the same error with its key path). The
run is the compiled loop's, with the same calls in the same order as a new run's: the same numbers, bit for
bit (tests/test_sweep_reuse.py compares the tables with and without). It returns a :class:`~cosim.result.Result`
without the scenario's metadata (``loop``, ``complete``, the master's part only): what metrics need. Anything
else runs as before, through :func:`cosim.master.run_scenario`: a structure seen for the first time (so a
missing or bad FMU gives its usual error), a run the compiled loop cannot step (a Python block, a pythonfmu
or linear plant), ``QUADCOSIM_INSTANCE_REUSE=0`` (every run creates its instances: the reference),
``QUADCOSIM_PREPARED=0`` (every run translated, its table built: the reference of the table's reuse), and a
structure whose table could not be made. A run that fails (divergence, an FMU error) raises the same error
as :func:`run_scenario` and its table is made anew for the next point (the plant restarted as the pool restarts
a failed instance); Ctrl-C or any other exception drops the prepared structure (its instances go back to the pool).
"""

from __future__ import annotations

import contextlib
import os
import threading

from fmikit.errors import SimulationError
from fmikit.instance_pool import REUSE_ENV, restart
from fmu_plant.plant_fmu import plant_parameters

from ..engine import Master
from ..native_loop import compiled_loop
from ..native_rebind import Restructured, rebind
from ..result import Result
from ..sigint import deferred_sigint, interrupted_after_the_run
from .blocks import scenario_part_key
from .preset import PLANT, _translate

#: prepared structures kept per thread (the oldest is closed beyond)
MAX_PREPARED = 4
#: ``QUADCOSIM_PREPARED=0``: every run translated and its table built anew (the reference the benchmark and
#: the tests compare the reused table with; the FMU instances are still the pool's)
PREPARED_ENV = "QUADCOSIM_PREPARED"


class NotReusable(Exception):
    """This structure cannot be run by a :class:`PreparedPreset` (the compiled loop cannot step it)."""


def structure(sc, blocks, plant_fmu) -> tuple:
    """What a scenario's :class:`~cosim.system.model.System` is made of besides values (hashable): two
    scenarios with the same structure translate into the same components, connections, order and record."""
    out = sc.output
    return (sc.communication_step, sc.n_steps, out.record_interval, None if out.signals is None else
            tuple(out.signals), sc.plant.kind, str(plant_fmu), sc.plant.fmi,
            tuple((type(b), b.name, tuple(b.inputs), tuple(b.outputs), b.sample_period) for b in blocks))


class PreparedPreset:
    """One translated scenario with its units open (the plant's FMU instance held) and, after its first run,
    its compiled loop's table: :meth:`run` runs any scenario of the same :func:`structure`."""

    def __init__(self, sc, plant_fmu, blocks):
        from .run import system_units

        self.key = structure(sc, blocks, plant_fmu)
        system, blocks, path, config = _translate(sc, plant_fmu, blocks=blocks)
        self.system, self.path = system, path
        self._stack = contextlib.ExitStack()
        cache: dict = {}
        cache[scenario_part_key(config, cache)] = (sc, blocks)
        try:
            self.units, self.initial, self.columns, _ = self._stack.enter_context(
                system_units(system, sc.base_dir, local_names=True, labels={PLANT: "plant"}, cache=cache,
                             metadata=False))
        except BaseException:
            self._stack.close()
            raise
        self.plant = self.units[-1].obj
        self.table = None
        self._fresh = True  # the plant was started with this scenario's values by the pool
        self.closed = False

    def close(self):
        if self.closed:
            return
        self.closed = True
        try:
            if self.table is not None:
                self.table.release(True)
        finally:
            self._stack.close()

    def _table(self, master):
        if self.table is None:
            table, why = compiled_loop(master, "auto", reusable=True)
            if table is None:
                raise NotReusable(why)
            self.table = table
            return table
        return rebind(self.table, master)

    def run(self, sc, blocks, copy: bool = True, key=None) -> Result:
        """Run ``sc`` (validated, of this structure, else :class:`Restructured`; ``blocks`` built from it, new
        ones for this run): its values written, the
        compiled loop's table reused. ``copy=False``: the columns are views of the table's recording buffer,
        written over by the next run (a caller that reads them at once, e.g. the metrics); ``key``: the
        scenario's :func:`structure` if the caller has it."""
        system = self.system
        if (key if key is not None else structure(sc, blocks, self.key[5])) != self.key:
            raise Restructured(f"scenario {sc.name!r} is not of this structure")
        if not self._fresh:
            values = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                                      sc.plant.max_substep)
            failure: list = []
            if restart(self.plant.fmu, values, system.start_time, failure=failure) != "reset":
                raise Restructured(f"the plant FMU could not be reset: {'; '.join(failure)}")
        self._fresh = False
        by_name = {b.name: b for b in blocks}
        units = [u if u.stepped else u._replace(obj=by_name[u.name]) for u in self.units]
        master = Master.of_units(units, system.step, system.n_steps, t0=system.start_time,
                                 record_every=system.record_every, record=list(self.columns.values()),
                                 exchange=system.exchange, initial=self.initial)
        try:
            result = master.run({}, table=self._table)
        except SimulationError:  # the point failed (its error is the run's): the table went with its twins; the
            if self.table is not None:  # plant is restarted for the next point as the pool restarts a failed one
                self.table.release(False)
                self.table = None
            raise
        if self.table is not None and self.table._python:  # the PD twin refused: the Python loop ran it (as a
            self.table.release(True)  # new table's run would), and the next run makes a new table
            self.table = None
        if copy:
            result.columns = {k: v.copy() for k, v in result.columns.items()}
        return result


_LOCAL = threading.local()


def _prepared() -> dict:
    got = getattr(_LOCAL, "prepared", None)
    if got is None:
        got = _LOCAL.prepared = {}
    return got


def close_prepared():
    """Close this thread's prepared structures (their FMU instances go back to the pool)."""
    prepared = _prepared()
    while prepared:
        _, p = prepared.popitem()
        if p is not None and not isinstance(p, str):  # (None, "next": nothing prepared yet)
            p.close()


def run_reused(sc, fmu_path=None, copy: bool = True) -> Result:
    """Run the validated scenario ``sc`` as :func:`cosim.master.run_scenario` does, on its structure's
    :class:`PreparedPreset` when there is one (the second run of a structure on): the same numbers, a
    Result without the scenario's metadata. ``fmu_path``: the plant FMU (default: ``plant.fmu``'s).
    ``copy=False``: see :meth:`PreparedPreset.run`. Raises what :func:`run_scenario` raises."""
    from ..blocks import build_blocks
    from ..engine import plant_fmu_path
    from .preset import run_preset

    if sc.plant.kind != "fmu" or os.environ.get(REUSE_ENV, "1") == "0" or os.environ.get(PREPARED_ENV) == "0":
        return run_preset(sc, fmu_path)
    if fmu_path is None:
        fmu_path = plant_fmu_path(sc.plant.fmu_kind)
    blocks = build_blocks(sc, plant_fmu=fmu_path)  # (the run's blocks, whichever path runs it)
    key = structure(sc, blocks, fmu_path)
    prepared = _prepared()

    def run_scenario(sc, fmu_path):
        return run_preset(sc, fmu_path, blocks=blocks)

    if key not in prepared:  # first seen: the ordinary run (its errors as ever); prepared for the next one
        result = run_scenario(sc, fmu_path=fmu_path)
        if len(prepared) >= MAX_PREPARED:
            old = prepared.pop(next(iter(prepared)))
            if old is not None and not isinstance(old, str):  # (None, "next": nothing prepared yet)
                old.close()
        prepared[key] = None if result.metadata.get("loop") != "compiled" else "next"
        return result
    p = prepared[key]
    if p is None:  # the Python loop's structure: today's path
        return run_scenario(sc, fmu_path=fmu_path)
    with deferred_sigint() as intr:
        try:
            if p == "next":
                p = prepared[key] = PreparedPreset(sc, fmu_path, blocks)
            result = p.run(sc, blocks, copy=copy, key=key)
        except (Restructured, NotReusable):
            if not isinstance(p, str):
                p.close()
            prepared[key] = None
            return run_scenario(sc, fmu_path=fmu_path)
        except SimulationError:  # a point's failure: the structure stays prepared (PreparedPreset.run)
            raise
        except BaseException:
            if not isinstance(p, str):
                p.close()
            prepared.pop(key, None)
            raise
        return interrupted_after_the_run(intr, result, float(result.time[-1]))


__all__ = ["PREPARED_ENV", "NotReusable", "PreparedPreset", "close_prepared", "run_reused", "structure"]
