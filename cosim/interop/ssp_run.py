"""A loaded SSP system run in the project's master (:func:`run_ssp`) or in libcosim (:func:`run_ssp_libcosim`).

A package with the quadrotor plant's interface runs in the quadrotor's shape: the component with the plant's
interface is the plant, every other component becomes a :class:`cosim.engine_blocks.FMUBlock`, and
``exchange="jacobi"`` delays every block output by one step (:class:`cosim.engine_blocks.OneStepDelay`); when every
component is a native FMU the master steps them in its compiled loop (:mod:`cosim.native_loop`, bit-for-bit
the Python loop's result; ``loop="python"`` keeps the Python loop). Any other package runs as a system
(:func:`.ssp_system.to_system`, :func:`cosim.system.run_system`). Every engine, this one included, is reached
through :mod:`.engines`.
"""

from __future__ import annotations

import math
import tempfile
import threading
from pathlib import Path

import numpy as np

from fmikit.archive import ArchiveError, safe_extract
from fmikit.runtime import FMUInstance
from fmu_plant.core.params import PlantParams
from fmu_plant.plant_fmu import PLANT_OUTPUTS, PlantFMU

from ..engine_blocks import FMUBlock, OneStepDelay
from .ssp_format import SSPError
from .ssp_load import SSPSystem, load_ssp

EXCHANGES = ("gauss-seidel", "jacobi")


def _signal_names(system: SSPSystem, plant: str):
    """(signal written by each output endpoint, signal read by each input endpoint)."""
    out_sig = {}
    for c in system.connections:
        if c.end[0] == plant:
            out_sig[c.start] = c.end[1]
    for c in system.connections:
        if c.start not in out_sig:
            out_sig[c.start] = c.start[1] if c.start[0] == plant else f"{c.start[0]}.{c.start[1]}"
    in_sig = {c.end: out_sig[c.start] for c in system.connections}
    return out_sig, in_sig


_EXTRACT_LOCK = threading.Lock()


def _component_fmu(system: SSPSystem, comp):
    """The component's FMU, extracted once per loaded system into the folder the system owns (removed
    by ``close()``; each run still instantiates it anew), under the FMU file's own name so messages
    name it as before; the ``.fmu`` file itself when the system owns no folder or extraction fails
    (the runtime then reports the problem as usual)."""
    fmu = Path(comp.fmu)
    if not system._tmp or fmu.is_dir():
        return fmu
    with _EXTRACT_LOCK:
        cache = system.__dict__.setdefault("_extracted_fmus", {})
        if comp.name not in cache:
            try:
                cache[comp.name] = safe_extract(fmu, Path(tempfile.mkdtemp(prefix="fmu_", dir=system._tmp))
                                                / fmu.name)
            except (ArchiveError, OSError):
                return fmu
        return cache[comp.name]


def _add_component_blocks(system: SSPSystem, plant_name: str, h: float, blocks: list) -> None:
    """Append an :class:`FMUBlock` for every component but the plant to ``blocks`` (so the caller
    closes those made before a failure)."""
    out_sig, in_sig = _signal_names(system, plant_name)
    for comp in system.components.values():
        if comp.name == plant_name:
            continue
        ins = {con: in_sig[(comp.name, con)] for con in comp.connectors if (comp.name, con) in in_sig}
        outs = {con: out_sig[(comp.name, con)] for con in comp.connectors if (comp.name, con) in out_sig}
        blocks.append(FMUBlock(_component_fmu(system, comp), comp.name, ins, outs, comp.parameters, h))


def plant_component(system: SSPSystem) -> tuple[str, bool]:
    """(the component the master steps last as its plant, whether it has the quadrotor plant's interface).

    The component with the plant FMU's interface when there is one (a package of this project: stepped as
    a :class:`PlantFMU`, as before); else the last component of ``ssd:Elements`` (any system of FMUs: every
    other component is an :class:`FMUBlock` stepped before it in the order of the data flow)."""
    try:
        return system.plant_name(), True
    except SSPError:
        return list(system.components)[-1], False


def _plant(system: SSPSystem, plant_name: str, quadrotor: bool = True):
    """The plant component as a :class:`PlantFMU` with the SSP's parameter values (or, for a component
    without the quadrotor's interface, an :class:`FMUInstance` exchanging its connected variables)."""
    comp = system.components[plant_name]
    pv = comp.parameters
    if not quadrotor:
        ins = [c.end[1] for c in system.connections if c.end[0] == plant_name]
        outs = list(dict.fromkeys(c.start[1] for c in system.connections if c.start[0] == plant_name))
        return FMUInstance(_component_fmu(system, comp), instance_name=plant_name, inputs=ins, outputs=outs,
                           parameters=pv, start_time=system.start_time)
    params = PlantParams(**{k: pv[k] for k in ("m", "g", "L", "J") if k in pv})
    x0 = [float(pv.get(s + "0", 0.0)) for s in PLANT_OUTPUTS]
    # one instance per run (not the process pool: another loaded system's folder is another path)
    return PlantFMU(_component_fmu(system, comp), params=params, x0=x0, integrator=pv.get("integrator"),
                    max_substep=pv.get("max_substep"), instance_name=plant_name, start_time=system.start_time)


def refuse_non_real(system: SSPSystem, engine: str, types: tuple[str, ...] = ("Real",)) -> None:
    """An :class:`SSPError` naming every connection whose type the engine does not exchange (``types``)."""
    bad = [f"connection {c.start[0]}.{c.start[1]} -> {c.end[0]}.{c.end[1]}: {t} values are not exchanged by the "
           f"{engine} engine ({', '.join(types)} only)" for c in system.connections
           for t in [system.components[c.start[0]].type_of(c.start[1])] if t not in (None, *types)]
    if bad:
        raise SSPError(bad, system.source)


#: most communication steps a run of an SSP may take
MAX_SSP_STEPS = 10_000_000


def check_step_and_stop(step_size, stop_time, start_time: float = 0.0, step_name: str = "step_size",
                        stop_name: str = "stop_time") -> list[str]:
    """Problems of a given communication step / stop time (None = not given): each names the argument."""
    problems = []
    if step_size is not None:
        h = _number(step_size)
        if h is None or not h > 0.0:
            problems.append(f"{step_name}: {step_size!r} must be a finite number > 0")
    if stop_time is not None:
        stop = _number(stop_time)
        if stop is None:
            problems.append(f"{stop_name}: {stop_time!r} must be a finite number")
        elif not stop > start_time:
            problems.append(f"{stop_name}: {stop_time!r} must be after the start time {start_time!r} s")
    return problems


def _number(value) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _step_and_stop(system: SSPSystem, step_size, stop_time) -> tuple[float, float]:
    problems = check_step_and_stop(step_size, stop_time, system.start_time)
    h = float(step_size) if step_size is not None else system.step_size
    stop = float(stop_time) if stop_time is not None else system.stop_time
    if h is None:
        problems.append("no communication step: give step_size or an osp:FixedStepAlgorithm annotation")
    if stop is None:
        problems.append("no stop time: give stop_time or ssd:DefaultExperiment stopTime")
    if not problems and (stop - system.start_time) / h > MAX_SSP_STEPS:
        problems.append(f"({stop!r} - {system.start_time!r}) s / {h!r} s is more than {MAX_SSP_STEPS} "
                        "communication steps")
    if problems:
        raise SSPError(problems, system.source)
    return h, stop


def run_ssp(ssp, exchange: str = "gauss-seidel", step_size: float | None = None,
            stop_time: float | None = None, fmu_log=None, loop: str = "auto"):
    """Run an SSP system (path or :class:`SSPSystem`) in the project's master; return the Result.

    ``exchange="gauss-seidel"`` (default): at each step the blocks run from the plant outputs
    at t, then the plant steps (the master's order). ``"jacobi"``: every block output is
    delayed one step (libcosim's order). ``loop``: ``"auto"`` (the master's compiled loop when every
    component is a native FMU) or ``"python"`` (:class:`cosim.master.Master`); ``meta["loop"]`` says which ran.
    """
    from ..master import Master

    if exchange not in EXCHANGES:
        raise SSPError([f"exchange: expected one of {', '.join(EXCHANGES)}, got {exchange!r}"])
    system = ssp if isinstance(ssp, SSPSystem) else load_ssp(ssp)
    own = system is not ssp
    blocks = []
    try:
        h, stop = _step_and_stop(system, step_size, stop_time)
        plant_name, quadrotor = plant_component(system)
        if not quadrotor:
            return _run_units(system, exchange, h, stop, loop)
        refuse_non_real(system, "master")
        _add_component_blocks(system, plant_name, h, blocks)
        run_blocks = [OneStepDelay(b, b.initial_outputs()) for b in blocks] if exchange == "jacobi" else blocks
        plant = _plant(system, plant_name, quadrotor)
        try:
            n_steps = max(1, int(round((stop - system.start_time) / h)))
            meta = {"ssp": system.source, "exchange": exchange, "ssp_name": system.name,
                    "components": {c.name: c.source for c in system.components.values()}}
            return Master(plant, run_blocks, h, n_steps, t0=system.start_time, loop=loop).run(meta)
        finally:
            plant.close()
    finally:
        for b in blocks:
            b.close()
        if own:
            system.close()


def _run_units(system: SSPSystem, exchange: str, h: float, stop: float, loop: str):
    """Any system of FMUs in the master: the package as a :class:`cosim.system.System` (:func:`.ssp_system.to_system`:
    Gauss-Seidel in the order of ``ssd:Elements``, or Jacobi; Real, Integer and Boolean connections; FMI 2.0 and
    3.0) run by :func:`cosim.system.run_system`; columns ``component.variable``."""
    from ..system import run_system
    from .ssp_system import to_system

    res = run_system(to_system(system, h, stop, exchange), loop=loop)
    res.metadata.update({"ssp": system.source, "ssp_name": system.name})
    return res


def run_ssp_libcosim(ssp, step_size: float | None = None,
                     stop_time: float | None = None) -> dict[str, np.ndarray]:
    """Run an SSP package (path or :class:`SSPSystem`) in libcosim; return ``{"time": t_1..t_n,
    "<component>.<var>": ...}`` for every connected output."""
    system = ssp if isinstance(ssp, SSPSystem) else load_ssp(ssp)
    try:
        return _run_libcosim(system, step_size, stop_time)
    finally:
        if system is not ssp:
            system.close()


def _run_libcosim(system: SSPSystem, step_size, stop_time) -> dict[str, np.ndarray]:
    from .libcosim import LibcosimSystem

    h, stop = _step_and_stop(system, step_size, stop_time)
    record = {}
    for c in system.connections:
        record.setdefault(c.start[0], [])
        if c.start[1] not in record[c.start[0]]:
            record[c.start[0]].append(c.start[1])
    n_steps = max(1, int(round((stop - system.start_time) / h)))
    # libcosim loads the folder load_ssp extracted safely (it never extracts the archive itself)
    lib = LibcosimSystem.from_ssp(system._tmp or system.source, h)
    return lib.run(n_steps, record)
