"""One protocol for every co-simulation engine that runs an SSP system: :class:`Engine` and :data:`ENGINES`.

Every engine takes a loaded system (:class:`~.ssp_load.SSPSystem`, any SSP 1.0 package the loader
accepts) and returns a :class:`cosim.result.Result` with the same conventions:

* columns ``component.variable``, one for every connected output (the start of a connection);
* ``time``: the time at which a row's values hold (the end of the step that produced them, computed as
  ``t0 + k h`` from an integer step counter); the master also records t0, the others start at t1;
* metadata keys :data:`METADATA_KEYS` (engine, exchange order, step, what it applied, how it labels time).

``quadcosim run-ssp --engine NAME`` and ``quadcosim compare`` loop over :data:`ENGINES`; an engine that is
not installed says in one line what to install (:meth:`Engine.unavailable`: the first missing requirement
and the extra that installs it).

The engines and what each applies by default (docs/using-the-fmu-in-other-tools.md has the table):

============  ==========  ===========================================================================
engine        exchange    parameter values applied
============  ==========  ===========================================================================
master        gauss-seidel every binding the loader resolved (components' inline and .ssv bindings, then
              or jacobi   the system's), set before initialisation
libcosim      jacobi      the same resolved values, set by this engine as libcosim initial values (on top of
                          what libcosim's own SSP parser applies)
ecos          jacobi      the package's one parameter set, by name (ecos applies only a named set): a package
                          whose values ecos would not apply as resolved is refused, naming why
ecos-cli      jacobi      the same, as ``ecos simulate --parameterSet NAME`` (a process without Python)
fmpy          jacobi      the resolved values as fmpy's ``parameter_set`` (fmpy applies no SSD binding
                          itself; String values it cannot set are refused unless they equal the FMU's start)
toolbox       jacobi      the resolved values as start values of fmucontainer's JSON description (the
                          toolbox's own SSP import drops every binding); the container run by fmpy
============  ==========  ===========================================================================

``Engine.run`` also takes a :class:`cosim.system.System`: the master runs it directly
(:func:`cosim.system.run_system`, blocks too), the others on the package :func:`.ssp_system.export_system_ssp`
writes for it.
"""

from __future__ import annotations

import importlib.util
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError, SimulationError

from ..result import Result
from .engine_inputs import _folder_or_file, _ssp_file, fmpy_parameter_set
from .ssp_format import SSPError
from .ssp_load import SSPSystem

#: the metadata every engine's Result carries (beside Result's own ``complete`` and ``error``)
METADATA_KEYS = ("engine", "ssp", "ssp_name", "exchange", "communication_step", "start_time", "stop_time",
                 "steps", "applies", "parameter_set", "time_labels", "relabelled", "components")
#: what the time column means, the same for every engine
TIME_LABELS = "end of step: t0 + k h for the values after step k (integer step counter)"


class EngineUnavailable(SSPError):
    """An engine cannot run here: one line names the first missing requirement and how to install it."""


@dataclass(frozen=True)
class Requirement:
    """Something an engine needs: a module (or a check returning why it is missing) and how to install it."""

    what: str
    install: str
    module: str | None = None
    check: Callable[[], str | None] | None = None

    def missing(self) -> str | None:
        """None when present, else why not (one line)."""
        if self.module is not None and importlib.util.find_spec(self.module) is None:
            return f"needs {self.what} ({self.install})"
        if self.check is not None:
            why = self.check()
            if why == "not installed":
                return f"needs {self.what} ({self.install})"
            if why is not None:
                return f"needs {self.what}: {why} ({self.install})"
        return None


def _tbb_check() -> str | None:
    from .ecos import tbb_missing

    return tbb_missing()


def _ecos_cli_check() -> str | None:
    from .ecos import _binaries_dir

    folder = _binaries_dir()
    return None if (folder / "ecos").is_file() else f"ecospy {folder} holds no ecos executable"


class Engine:
    """An engine that runs an SSP system: its name, what it needs, its exchange orders and ``run``."""

    name = ""
    summary = ""
    #: exchange orders it can run, the default first
    exchanges: tuple[str, ...] = ("jacobi",)
    requires: tuple[Requirement, ...] = ()
    #: what parameter values it applies by default (one line, for the docs and the metadata)
    applies = ""

    def unavailable(self) -> str | None:
        """None if the engine can run here; else one line naming the first missing requirement."""
        for req in self.requires:
            why = req.missing()
            if why is not None:
                return f"the {self.name} engine {why}"
        return None

    def available(self) -> tuple[bool, str]:
        """(True, "available") or (False, the one-line reason)."""
        why = self.unavailable()
        return (why is None, why or "available")

    def check(self, exchange: str | None = None, **options) -> list[str]:
        """Problems of the options for this engine (each names the option)."""
        problems = []
        if exchange is not None and exchange not in self.exchanges:
            problems.append(f"--exchange {exchange}: the {self.name} engine exchanges in {self.exchanges[0]} order "
                            f"only; drop the flag or use --engine master")
        for key, value in options.items():
            if value is not None:
                problems.append(f"--{key.replace('_', '-')} {value}: only the master has this option; drop the "
                                "flag or use --engine master")
        return problems

    def run(self, system, step_size: float | None = None, stop_time: float | None = None,
            exchange: str | None = None, **options) -> Result:
        """Run ``system``; return the Result (columns ``component.variable``, metadata :data:`METADATA_KEYS`).

        ``system``: a loaded SSP package (:class:`~.ssp_load.SSPSystem`) or a :class:`cosim.system.System`
        (exported to a temporary package first, :func:`.ssp_system.export_system_ssp`; its step, stop time and
        exchange order are the defaults)."""
        from ..system import System

        why = self.unavailable()
        if why is not None:
            raise EngineUnavailable([why], self.name)
        if isinstance(system, System):
            return self._run_system(system, step_size, stop_time, exchange, **options)
        problems = self.check(exchange, **options)
        if problems:
            raise SSPError(problems, self.name)
        from .ssp_run import _step_and_stop

        h, stop = _step_and_stop(system, step_size, stop_time)
        n = max(1, int(round((stop - system.start_time) / h)))
        try:
            return self._run(system, h, n, exchange or self.exchanges[0], **options)
        except (QuadcosimError, KeyboardInterrupt, MemoryError):
            raise
        except Exception as e:  # another tool's own failure (fmpy raises a bare Exception): one line naming it
            raise SimulationError(f"{system.source}: the {self.name} engine failed: {type(e).__name__}: "
                                  f"{str(e).strip().splitlines()[0] if str(e).strip() else '(no message)'}") from e

    def _run(self, system: SSPSystem, h: float, n: int, exchange: str, **options) -> Result:
        raise NotImplementedError

    def _run_system(self, system, step_size, stop_time, exchange, **options) -> Result:
        """A :class:`cosim.system.System` through the package every engine reads (its order is kept: refused
        by an engine that does not run it)."""
        from .ssp_load import load_ssp
        from .ssp_system import export_system_ssp

        exchange = exchange or system.exchange
        with tempfile.TemporaryDirectory(prefix="quadcosim_engine_") as td:
            ssp = export_system_ssp(system, Path(td) / "system.ssp")
            with load_ssp(ssp) as loaded:
                return self.run(loaded, step_size or system.step, stop_time or system.stop_time, exchange, **options)

    # ------------------------------------------------------------ shared
    def _metadata(self, system: SSPSystem, h: float, n: int, exchange: str, **extra) -> dict:
        meta = {"engine": self.name, "ssp": system.source, "ssp_name": system.name, "exchange": exchange,
                "communication_step": h, "start_time": system.start_time, "stop_time": system.start_time + n * h,
                "steps": n, "applies": self.applies, "parameter_set": None, "time_labels": TIME_LABELS,
                "relabelled": None, "components": {c.name: c.source for c in system.components.values()}}
        meta.update(extra)
        return meta

    @staticmethod
    def _grid(system: SSPSystem, h: float, first: int, n: int) -> np.ndarray:
        """t0 + k h for k = first..n (from the integer counter, never accumulated)."""
        return system.start_time + np.arange(first, n + 1) * h


def connected_outputs(system: SSPSystem) -> list[tuple[str, str]]:
    """The recorded outputs (:meth:`~.ssp_load.SSPSystem.recorded_outputs`)."""
    return system.recorded_outputs()


def _dict_result(raw: dict, system: SSPSystem, meta: dict, grid: np.ndarray) -> Result:
    """A Result of ``{"time": ..., "comp.var": ...}`` rows, on the integer-counter ``grid``."""
    n = len(grid)
    cols = {}
    for comp, var in connected_outputs(system):
        key = f"{comp}.{var}"
        values = np.asarray(raw[key], dtype=float)
        if len(values) < n:
            raise SSPError([f"the {meta['engine']} engine returned {len(values)} rows of {key}, expected {n}"],
                           system.source)
        cols[key] = values[:n]
    return Result(grid, cols, meta)


# ---------------------------------------------------------------- the engines
class MasterEngine(Engine):
    name = "master"
    summary = "the project's master (Gauss-Seidel or Jacobi; compiled loop for native FMUs)"
    exchanges = ("gauss-seidel", "jacobi")
    requires = (Requirement("fmpy", "pip install fmpy; a dependency of quadcosim", module="fmpy"),)
    applies = ("every binding the loader resolved: the components' inline and .ssv bindings in document order, "
               "then the ssd:System's (component.variable names)")

    def check(self, exchange=None, loop=None, **options):
        return super().check(exchange, **options)

    def _run_system(self, system, step_size, stop_time, exchange, loop=None):
        """A :class:`cosim.system.System` run directly by :func:`cosim.system.run_system` (blocks too, no package)."""
        from dataclasses import replace

        from ..system import run_system

        problems = self.check(exchange)
        if problems:
            raise SSPError(problems, self.name)
        changes = {k: v for k, v in (("step", step_size), ("stop_time", stop_time), ("exchange", exchange))
                   if v is not None}
        system = replace(system, **changes) if changes else system
        res = run_system(system, loop=loop or "auto")
        meta = {**res.metadata, "engine": self.name, "ssp": None, "ssp_name": system.name,
                "communication_step": system.step, "start_time": system.start_time, "stop_time": system.stop_time,
                "steps": system.n_steps, "applies": "the system's parameters and start values", "parameter_set": None,
                "time_labels": TIME_LABELS, "relabelled": None,
                "components": {c.name: str(c.fmu) if c.kind == "fmu" else c.block for c in system.components}}
        return Result(res.time, res.columns, meta)

    def _run(self, system, h, n, exchange, loop=None):
        from .ssp_run import _signal_names, plant_component, run_ssp

        res = run_ssp(system, exchange=exchange, step_size=h, stop_time=system.start_time + n * h,
                      loop=loop or "auto")
        plant, quadrotor = plant_component(system)
        if quadrotor:  # the quadrotor's shape names the plant's signals by their variables
            out_sig, _ = _signal_names(system, plant)
            for var in system.components[plant].variables:
                out_sig.setdefault((plant, var), var)
            cols = {f"{comp}.{var}": res[out_sig[(comp, var)]] for comp, var in connected_outputs(system)
                    if out_sig.get((comp, var)) in res.columns}
        else:
            cols = {f"{comp}.{var}": res[f"{comp}.{var}"] for comp, var in connected_outputs(system)}
        meta = self._metadata(system, h, n, exchange, loop=res.metadata.get("loop"),
                              loop_reason=res.metadata.get("loop_reason"),
                              **{k: res.metadata[k] for k in ("complete", "error", "wall_time_s")})
        return Result(self._grid(system, h, 0, n), cols, meta)


class LibcosimEngine(Engine):
    name = "libcosim"
    summary = "libcosim (libcosimpy), the Open Simulation Platform's engine (Jacobi)"
    requires = (Requirement("libcosimpy", "pip install 'quadcosim[cosim]'", module="libcosimpy"),)
    applies = ("the loader's resolved values, set as libcosim initial values (over what libcosim's SSP parser "
               "applies itself)")

    def _run(self, system, h, n, exchange):
        from .libcosim import LibcosimSystem
        from .ssp_run import refuse_non_real

        refuse_non_real(system, self.name)
        fmi3 = [c.name for c in system.components.values() if c.fmi_version.startswith("3")]
        if fmi3:
            raise SSPError([f"component {c!r}: an FMI 3.0 FMU; libcosim runs FMI 2.0 FMUs only (use --engine master "
                            "or ecos)" for c in fmi3], system.source)
        record = {}
        for comp, var in connected_outputs(system):
            record.setdefault(comp, []).append(var)
        lib = LibcosimSystem.from_ssp(system._tmp or system.folder or system.source, h)
        for comp in system.components.values():
            if comp.parameters:
                lib.set_start(comp.name, comp.parameters)
        raw = lib.run(n, record)
        return _dict_result(raw, system, self._metadata(system, h, n, exchange), self._grid(system, h, 1, n))


class EcosEngine(Engine):
    name = "ecos"
    summary = "ecos (ecospy in this process; Jacobi, time added in floats)"
    requires = (Requirement("ecospy", "pip install 'quadcosim[ecos]'", module="ecospy"),
                Requirement("the 'tbb' package", "pip install 'quadcosim[ecos]'", check=_tbb_check))
    applies = "the package's one parameter set, passed by name; a package ecos would not apply as resolved is refused"

    def _run(self, system, h, n, exchange):
        from .ecos import parameter_set_name, run_ssp_ecos
        from .ssp_run import refuse_non_real

        refuse_non_real(system, self.name, ("Real", "Integer", "Boolean"))
        pset = parameter_set_name(system)
        raw = run_ssp_ecos(system, step_size=h, stop_time=system.start_time + n * h, parameter_set=pset)
        meta = self._metadata(system, h, n, exchange, parameter_set=pset,
                              relabelled="ecos returns t += h accumulated in floats; rows relabelled t0 + k h")
        return _dict_result(raw, system, meta, self._grid(system, h, 1, n))


class EcosCliEngine(EcosEngine):
    name = "ecos-cli"
    summary = "the ecos CLI bundled with ecospy (a process without Python: native FMUs only; CSV of 6 decimals)"
    requires = (*EcosEngine.requires,
                Requirement("ecospy's bundled ecos executable", "pip install 'quadcosim[ecos]'",
                            check=_ecos_cli_check))
    applies = "the package's one parameter set, as ecos simulate --parameterSet NAME"

    def _run(self, system, h, n, exchange):
        from .ecos import _folder, fmu_errors, parameter_set_name, run_ssp_ecos_cli
        from .ssp_run import refuse_non_real

        refuse_non_real(system, self.name)
        pset = parameter_set_name(system)
        if pset == "":
            raise SSPError(["the components bind a parameter set without a name, which ecos simulate cannot be "
                            "given (--parameterSet ''); use --engine ecos (ecospy applies it)"], system.source)
        with tempfile.TemporaryDirectory(prefix="quadcosim_ecos_") as work:
            proc, raw = run_ssp_ecos_cli(_folder(system), work, h, system.start_time + n * h, parameter_set=pset)
        if raw is None:
            errors = fmu_errors(proc.stdout)
            detail = (f"{errors[0][0]} returned {errors[0][1]}: {errors[0][2]}" if errors
                      else f"rc {proc.returncode}: {(proc.stderr or proc.stdout).strip()[-300:]}")
            raise SSPError([f"ecos simulate failed: {detail}"], system.source)
        meta = self._metadata(system, h, n, exchange, parameter_set=pset,
                              relabelled="the CSV's time (6 decimals) relabelled t0 + k h")
        return _dict_result(raw, system, meta, self._grid(system, h, 1, n))


class FmpyEngine(Engine):
    name = "fmpy"
    summary = "fmpy's simulate_ssp (Jacobi; every input starts from 0; time added in floats)"
    requires = (Requirement("fmpy", "pip install fmpy; a dependency of quadcosim", module="fmpy.ssp"),)
    applies = ("the loader's resolved values, passed as fmpy's parameter_set (fmpy applies no binding of the SSD "
               "itself); a String it cannot set is refused unless it equals the FMU's start value")

    def _run(self, system, h, n, exchange):
        from fmpy.ssp.simulation import simulate_ssp

        from .ssp_run import refuse_non_real

        refuse_non_real(system, self.name, ("Real", "Integer", "Boolean"))
        fmi3 = [c.name for c in system.components.values() if c.fmi_version.startswith("3")]
        if fmi3:
            raise SSPError([f"component {c!r}: an FMI 3.0 FMU; fmpy's simulate_ssp steps FMI 1.0 and 2.0 FMUs only"
                            for c in fmi3], system.source)
        pset = fmpy_parameter_set(system)
        stop = system.start_time + n * h
        # fmpy adds time += h in floats and steps while time < stop: half a step more takes exactly n steps
        rows = simulate_ssp(_ssp_file(system), start_time=system.start_time, stop_time=stop - 0.5 * h,
                            step_size=h, parameter_set=pset)
        raw = {name: rows[name] for name in rows.dtype.names}
        meta = self._metadata(system, h, n, exchange, relabelled=(
            "fmpy labels the row after step k with the step's start time t_(k-1) (accumulated in floats); "
            "relabelled t0 + k h"))
        return _dict_result(raw, system, meta, self._grid(system, h, 1, n))


class ToolboxEngine(Engine):
    name = "toolbox"
    summary = ("fmu-manipulation-toolbox's container FMU (fmucontainer; parallel mode, Jacobi), run by fmpy's "
               "simulate_fmu in a child process")
    requires = (Requirement("fmu-manipulation-toolbox", "pip install fmu_manipulation_toolbox",
                            module="fmu_manipulation_toolbox"),)
    applies = ("the loader's resolved values, as start values of the container's description (the toolbox's own "
               "SSP import drops every binding)")

    def _run(self, system, h, n, exchange):
        from .ssp_run import refuse_non_real
        from .toolbox import build_container, simulate_container

        refuse_non_real(system, self.name)
        stop = system.start_time + n * h
        with tempfile.TemporaryDirectory(prefix="quadcosim_toolbox_") as td:
            fmu = build_container(_folder_or_file(system), Path(td), "container", step_size=h)
            rows = simulate_container(fmu, system.start_time, stop, h)  # in a child process (see there)
        raw = {name: rows[name] for name in rows.dtype.names}
        meta = self._metadata(system, h, n, exchange, relabelled="fmpy's output times relabelled t0 + k h")
        return _dict_result(raw, system, meta, self._grid(system, h, 0, n))


#: every engine, by name, in the order the CLI and ``compare`` list them
ENGINES: dict[str, Engine] = {e.name: e for e in (MasterEngine(), LibcosimEngine(), EcosEngine(), EcosCliEngine(),
                                                    FmpyEngine(), ToolboxEngine())}


def get_engine(name: str) -> Engine:
    """The engine called ``name`` (an :class:`SSPError` listing the names otherwise)."""
    try:
        return ENGINES[name]
    except KeyError:
        raise SSPError([f"--engine {name}: expected one of {', '.join(ENGINES)}"], "run-ssp") from None


def max_differences(a: Result, b: Result, atol_time: float = 1e-9) -> dict[str, float]:
    """The largest |difference| of every column both results have, on the times both recorded."""
    ta, tb = np.asarray(a.time), np.asarray(b.time)
    ia = np.searchsorted(ta, tb - atol_time)
    ia = np.clip(ia, 0, len(ta) - 1)
    same = np.abs(ta[ia] - tb) <= atol_time
    if not same.any():
        return {}
    rows_a, rows_b = ia[same], np.nonzero(same)[0]
    out = {}
    for name in a.names:
        if name in b.columns:
            d = np.abs(a[name][rows_a] - b[name][rows_b])
            out[name] = float(np.max(d)) if d.size else 0.0
            if not math.isfinite(out[name]):
                out[name] = math.inf
    return out
