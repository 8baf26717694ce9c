"""Run a :class:`~cosim.system.model.System` on the one engine, :class:`cosim.master.Master`.

:func:`system_units` makes the engine's :class:`~cosim.master.Unit` of every component (FMUs through
:class:`fmikit.runtime.FMUInstance`, FMI 2.0 or 3.0 co-simulation, Real, Integer and Boolean variables;
blocks from :mod:`cosim.system.blocks`) and closes the FMU instances afterwards; :func:`run_system` runs
it and returns the :class:`~cosim.result.Result` with columns named ``component.variable``. FMU instances come
from the process's instance pool (:mod:`fmikit.instance_pool`: created once per FMU file and exchanged
variables, restarted with fmi2Reset and the start values for every later run, as the quadrotor's plant).

Signals: every exchanged output ``c.y`` is a signal; an input fed by a connection reads its source's
signal; an input nobody feeds reads its own signal ``c.u``, its start value (the file's ``start``, else
the modelDescription's, else 0) for the whole run. A recorded input is recorded as the value it reads.
As in :func:`cosim.master.run_scenario`: Ctrl-C waits until no FMU call is in progress, a failure keeps the
partial result (``error.result``), the metadata names every FMU with its SHA-256 and the package versions.
"""

from __future__ import annotations

import contextlib
from dataclasses import asdict
from datetime import datetime, timezone
from pathlib import Path

from fmikit.errors import SimulationError
from fmikit.instance_pool import POOL, restart
from fmikit.runtime import FMUInstance

from ..engine import Master, Unit, deferred_sigint, fmu_sha256
from ..result import Result, package_versions
from ..sigint import interrupted_after_the_run
from .blocks import BlockContext, build_block
from .checks import EXCHANGED
from .fmuinfo import fmu_info
from .loader import SystemScenario, load_system
from .model import System


class FMUComponent:
    """A stepped unit over one FMU instance: ``step(u, t, h)`` sets the inputs (Real/Float64 through
    :meth:`FMUInstance.step`'s buffers; Integer, Boolean, and FMI 3.0's Float32, Int8 ... UInt64 and
    enumerations through their own typed calls), steps and returns the outputs in ``output_names`` order."""

    def __init__(self, comp, info, inputs, outputs, start_time: float):
        self.name = comp.name
        self.input_names, self.output_names = tuple(inputs), tuple(outputs)
        var = info.variables

        def fast(n):  # exchanged through FMUInstance's Float64 buffers
            return var[n].type == "Real" and var[n].fmi_type in ("Real", "Float64")

        real_in = [n for n in inputs if fast(n)]
        real_out = [n for n in outputs if fast(n)]
        values = comp.start_values()
        # one instance per FMU file and exchanged variables, restarted for every run (fmikit.instance_pool)
        self.fmu, self._release = POOL.acquire(
            comp.fmu, ("system component", tuple(real_in), tuple(real_out)),
            lambda: FMUInstance(comp.fmu, instance_name=comp.name, inputs=real_in, outputs=real_out,
                                parameters=values, start_time=start_time),
            lambda f: restart(f, values, start_time))
        self.md = self.fmu.md
        self.all_real = len(real_in) == len(inputs) and len(real_out) == len(outputs)
        #: the FMUInstance the compiled loop may step directly (:func:`cosim.native_loop.stepped_instance`)
        self.compiled_instance = self.fmu if self.all_real else None
        if self.all_real:  # the FMU instance's own fast path, nothing in between
            self.step = self.fmu.step
            self.outputs = self.fmu.outputs
            return
        others = sorted({var[n].fmi_type for n in (*inputs, *outputs) if not fast(n)})
        self.not_compiled = (f"{Path(comp.fmu).name} exchanges {', '.join(others)} variables (the compiled "
                             "loop exchanges Float64 ones only)")
        vr, slave, v = self.fmu.vr, self.fmu.slave, 3 if self.fmu.fmi3 else 2

        def calls(name, setter):
            """(FMI function name, fmpy method, value conversion) for variable ``name``."""
            t, ft = var[name].type, var[name].fmi_type
            conv = {"Boolean": bool, "Integer": int}.get(t, float)
            if v == 2:
                kind = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean"}[t]
            else:
                kind = "Int64" if ft == "Enumeration" else ft
            method = f"{'set' if setter else 'get'}{kind}"
            return f"fmi{v}{method[0].upper()}{method[1:]}", getattr(slave, method), conv

        self._in = [(i, vr(n), *calls(n, True)) for i, n in enumerate(inputs) if not fast(n)]
        self._real_in = [i for i, n in enumerate(inputs) if fast(n)]
        self._out_real = [i for i, n in enumerate(outputs) if fast(n)]
        self._out = [(i, vr(n), *calls(n, False)) for i, n in enumerate(outputs) if not fast(n)]

    def _read_others(self, out):
        call = self.fmu._call
        for i, vr, name, fn, conv in self._out:
            out[i] = conv(call(name, fn, [vr])[0])

    def step(self, u, t, h):
        call = self.fmu._call
        for i, vr, name, fn, conv in self._in:
            call(f"{name}({self.input_names[i]})", fn, [vr], [conv(u[i])])
        real = self.fmu.step([u[i] for i in self._real_in], t, h)
        out = [None] * len(self.output_names)
        for j, i in enumerate(self._out_real):
            out[i] = real[j]
        self._read_others(out)
        return out

    def outputs(self):
        real = self.fmu.outputs()
        out = [None] * len(self.output_names)
        for j, i in enumerate(self._out_real):
            out[i] = real[j]
        self._read_others(out)
        return out

    def close(self, ok: bool = True):
        """Hand the instance back to the pool (kept for the next run; a failed one is reset then)."""
        self._release(self.fmu, ok)


def _start_value(info, comp, var):
    if var in comp.start:
        return comp.start[var]
    v = info.variables[var]
    if v.start is None:
        return False if v.type == "Boolean" else 0 if v.type == "Integer" else 0.0
    if v.type == "Real":
        return float(v.start)
    if v.type == "Integer":
        return int(v.start)
    if v.type == "Boolean":
        return v.start in (True, "true", "1", 1)
    return v.start


def _variable(signal: str) -> str:
    return signal.partition(".")[2]


@contextlib.contextmanager
def system_units(system: System, base_dir: Path | None = None, *, local_names: bool = False,
                 labels: dict | None = None, cache: dict | None = None, metadata: bool = True):
    """Yield (units in ``system.order``, initial signal values, recorded column -> engine signal,
    metadata: ``components`` {name: kind, FMU path, sha256, ...} and ``units`` {recorded signal: unit});
    the FMU instances are closed on the way out.

    ``local_names``: the engine's signals and the columns are named by variable alone (``x`` for ``plant.x``:
    a preset whose variable names are its signal names, each written once, :mod:`cosim.system.preset`);
    ``labels``: how messages name a component (default ``component 'NAME'``); ``cache``: shared by the
    blocks of the run (:class:`~cosim.system.blocks.BlockContext`; a preset hands in the blocks it built);
    ``metadata=False``: the fourth item is None (a preset writes its own metadata: no per-component
    checksums and units to gather per run)."""
    base_dir = Path(base_dir) if base_dir is not None else (Path(system.source).resolve().parent
                                                          if system.source else Path.cwd())
    name = _variable if local_names else str
    feeds = {c.target: c.source for c in system.connections}
    labels = labels or {}
    opened, units, initial, meta, units_of = [], {}, {}, {}, {}
    cache = {} if cache is None else cache
    try:
        for comp in system.components:
            if comp.kind == "fmu":
                info = fmu_info(Path(comp.fmu))
                ins = [n for n in info.of("input") if info.variables[n].type in EXCHANGED]
                outs = [n for n in info.of("output") if info.variables[n].type in EXCHANGED]
                for var in ins:
                    sig = f"{comp.name}.{var}"
                    if sig not in feeds:
                        initial[name(sig)] = _start_value(info, comp, var)
                obj = FMUComponent(comp, info, ins, outs, system.start_time)
                opened.append(obj)
                stepped = True
                if metadata:
                    for var in (*ins, *outs):
                        if info.variables[var].unit:
                            units_of[f"{comp.name}.{var}"] = info.variables[var].unit
                    meta[comp.name] = {"kind": "fmu", "fmu": str(comp.fmu), "fmi": info.fmi,
                                       "sha256": fmu_sha256(Path(comp.fmu)), "model_name": info.model_name,
                                       "guid": info.guid, "generation_tool": info.generation_tool,
                                       "step": comp.step_multiple * system.step}
            else:
                ctx = BlockContext(comp.name, comp.step_multiple * system.step, base_dir,
                                   system.stop_time - system.start_time, cache)
                obj = build_block(comp.block, comp.config, ctx)
                stepped = hasattr(obj, "input_names")  # a plant-like block (step(u, t, h)): the linear plant
                ins, outs = (list(obj.input_names), list(obj.output_names)) if stepped else \
                    (list(obj.inputs), list(obj.outputs))
                if metadata:
                    meta[comp.name] = {"kind": "block", "block": comp.block, "type": type(obj).__name__,
                                       "step": comp.step_multiple * system.step}
            units[comp.name] = Unit(comp.name, obj, stepped,
                                    tuple(name(feeds.get(f"{comp.name}.{v}", f"{comp.name}.{v}")) for v in ins),
                                    tuple(name(f"{comp.name}.{v}") for v in outs), comp.step_multiple,
                                    labels.get(comp.name, f"component {comp.name!r}"), tuple(ins), tuple(outs))
        columns = {name(s): name(feeds.get(s, s)) for s in system.record}
        meta = {"components": meta, "units": {s: units_of[s] for s in system.record if s in units_of}} \
            if metadata else None
        yield [units[n] for n in system.order], initial, columns, meta
    finally:
        for obj in opened:
            obj.close()


def _system_dict(system: System) -> dict:
    d = asdict(system)
    for c in d["components"]:
        if c["fmu"] is not None:
            c["fmu"] = str(c["fmu"])
    return d


def run_system(system, loop: str = "auto") -> Result:
    """Run a system (a :class:`System`, a :class:`SystemScenario`, a path or a mapping) and return its Result,
    columns ``component.variable``. On a failure the :class:`SimulationError` carries the partial result."""
    base_dir = None
    if not isinstance(system, System):
        sc = system if isinstance(system, SystemScenario) else load_system(system)
        system, base_dir = sc.system, sc.base_dir
    meta = {"scenario_name": system.name, "scenario_source": system.source, "kind": "system",
            "system": _system_dict(system), "exchange": system.exchange, "order": list(system.order),
            "versions": package_versions(),
            "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    with deferred_sigint() as intr:
        with system_units(system, base_dir) as (units, initial, columns, comp_meta):
            meta.update(comp_meta)
            engine_record = list(dict.fromkeys(columns.values()))
            master = Master.of_units(units, system.step, system.n_steps, t0=system.start_time,
                                     record_every=system.record_every, record=engine_record,
                                     exchange=system.exchange, initial=initial, loop=loop)
            try:
                result = master.run(meta)
            except SimulationError as e:
                if getattr(e, "result", None) is not None:
                    e.result = _columns(e.result, columns)
                raise
            except KeyboardInterrupt as e:
                if getattr(e, "result", None) is not None:
                    e.result = _columns(e.result, columns)
                raise
        result = _columns(result, columns)
        return interrupted_after_the_run(intr, result, float(result.time[-1]))


def _columns(result: Result, columns: dict) -> Result:
    """The result with a column per recorded signal (an input recorded under its own name)."""
    if all(k == v for k, v in columns.items()):
        return result
    cols = {name: result[src] for name, src in columns.items()}
    return Result(result.time, cols, result.metadata)


__all__ = ["FMUComponent", "run_system", "system_units"]
