"""The cross-key checks of a system file (:func:`analyse`, run by the model validator of
:class:`cosim.system.loader.SystemScenario`): the FMUs' modelDescriptions (read safely) and the blocks'
interfaces, parameters and start values by name, the connections (names, causality, types, units, one source
per input), the order, algebraic loops under Gauss-Seidel, the record and the metrics, the work limits; and the
resolved :class:`~cosim.system.model.System`. Each problem is ``key.path: message``.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

from fmikit.validation import did_you_mean, short_repr

from ..scenario_checks import MAX_RECORDED_VALUES, MAX_STEPS, is_multiple
from .blocks import BlockContext, block_interface, block_types
from .fmuinfo import ArchiveError, fmu_info
from .graph import algebraic_loop, derive_order
from .model import Component, Connection, MetricSpec, System

#: the types a connection exchanges (String variables are set as parameters/start values only)
EXCHANGED = ("Real", "Integer", "Boolean")
_CONNECTION = re.compile(r"^\s*([^\s>]+?)\s*->\s*(\S+)\s*$")


class _Interface:
    """A component's variables as the checks see them: {name: (type, unit)} of inputs and outputs, its
    direct feedthrough {output: set of inputs}, and for an FMU its :class:`FMUInfo`."""

    def __init__(self, kind, inputs, outputs, feedthrough, info=None):
        self.kind, self.inputs, self.outputs, self.feedthrough, self.info = kind, inputs, outputs, feedthrough, info


def _isnum(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _value_problem(var, value) -> str | None:
    """Why ``value`` cannot be set to the variable ``var`` (a VarInfo), or None."""
    t = var.type
    ok = {"Real": _isnum(value), "Integer": isinstance(value, int) and not isinstance(value, bool),
          "Boolean": isinstance(value, bool), "String": isinstance(value, str)}.get(t, True)
    if not ok:
        want = {"Real": "a number", "Integer": "an integer", "Boolean": "true or false", "String": "a string"}[t]
        return f"{var.name} is {t}: expected {want}, got {short_repr(value)}"
    return None


def fmu_interface(name, spec, base_dir: Path, problems: list) -> _Interface | None:
    key = f"components.{name}"
    path = Path(spec.fmu)
    path = path if path.is_absolute() else base_dir / path
    if not path.exists():
        problems.append(f"{key}.fmu: file {str(path)!r} does not exist")
        return None
    try:
        info = fmu_info(path)
    except (ArchiveError, OSError) as e:
        problems.append(f"{key}.fmu: {e}")
        return None
    if not info.cosimulation:
        problems.append(f"{key}.fmu: {path.name} does not support co-simulation (only Model Exchange)")
        return None
    if info.fmi not in (2, 3):
        problems.append(f"{key}.fmu: {path.name} is FMI {info.fmi}; FMI 2.0 and 3.0 are supported")
        return None
    names = list(info.variables)
    for section in ("parameters", "start"):
        for var, value in getattr(spec, section).items():
            k = f"{key}.{section}.{var}"
            v = info.variables.get(var)
            if v is None:
                problems.append(f"{k}: {path.name} has no variable {var!r}{did_you_mean(var, names)}")
                continue
            if section == "parameters" and v.causality not in ("parameter", "structuralParameter"):
                problems.append(f"{k}: {var!r} is a variable of causality {v.causality}, not a parameter "
                                "(set it under start)")
                continue
            if section == "start" and v.causality in ("parameter", "structuralParameter"):
                problems.append(f"{k}: {var!r} is a parameter: set it under parameters")
                continue
            if v.causality in ("independent", "calculatedParameter") or v.variability == "constant":
                problems.append(f"{k}: {var!r} ({v.causality}, {v.variability}) cannot be set")
                continue
            bad = _value_problem(v, value)
            if bad:
                problems.append(f"{k}: {bad}")
    inputs = {n: (v.type, v.unit) for n, v in info.variables.items() if v.causality == "input"}
    outputs = {n: (v.type, v.unit) for n, v in info.variables.items() if v.causality == "output"}
    ft = {o: (set(inputs) if deps is None else set(deps)) for o, deps in info.feedthrough.items()}
    return _Interface("fmu", inputs, outputs, ft, info)


def block_component_interface(name, spec, ctx: BlockContext, problems: list) -> _Interface | None:
    key = f"components.{name}"
    for section in ("parameters", "start"):
        if getattr(spec, section):
            problems.append(f"{key}.{section}: a block takes its settings under config")
    if spec.block not in block_types():
        problems.append(f"{key}.block: unknown block type {spec.block!r} (known: {', '.join(block_types())})"
                        f"{did_you_mean(spec.block, block_types())}")
        return None
    ins, outs, more = block_interface(spec.block, spec.config, ctx, f"{key}.config")
    problems += more
    if more:
        return None
    return _Interface("block", dict.fromkeys(ins, ("Real", None)), dict.fromkeys(outs, ("Real", None)),
                      {o: set(ins) for o in outs})


def parse_connection(i: int, text: str, comps: dict, problems: list) -> Connection | None:
    key = f"connections[{i}]"
    m = _CONNECTION.match(text)
    if not m:
        problems.append(f"{key}: expected 'component.output -> component.input', got {short_repr(text)}")
        return None
    ends = []
    for side, end in (("output", m.group(1)), ("input", m.group(2))):
        comp, dot, var = end.partition(".")
        if not dot or not comp or not var:
            problems.append(f"{key}: {end!r} is not 'component.variable'")
            return None
        if comp not in comps:
            problems.append(f"{key}: unknown component {comp!r} in {end!r} (components: {', '.join(comps)})"
                            f"{did_you_mean(comp, comps)}")
            return None
        ends.append((comp, var, side))
    (a, ya, _), (b, ub, _) = ends
    conn = Connection(a, ya, b, ub)
    ia, ib = comps[a], comps[b]
    if ia is None or ib is None:  # the component has problems of its own (reported there)
        return None
    ok = True
    for comp, var, side, iface in ((a, ya, "output", ia), (b, ub, "input", ib)):
        have = iface.outputs if side == "output" else iface.inputs
        if var in have:
            continue
        ok = False
        other = iface.inputs if side == "output" else iface.outputs
        if var in other:
            problems.append(f"{key}: {comp}.{var} is an {'input' if side == 'output' else 'output'} of component "
                            f"{comp!r}, not an {side}")
        elif iface.info is not None and var in iface.info.variables:
            problems.append(f"{key}: {comp}.{var} is a variable of causality {iface.info.variables[var].causality} "
                            f"of component {comp!r}, not an {side}")
        else:
            problems.append(f"{key}: component {comp!r} has no {side} {var!r}{did_you_mean(var, have)} "
                            f"({side}s: {', '.join(have) or 'none'})")
    if not ok:
        return None
    (ta, ua), (tb, ubu) = ia.outputs[ya], ib.inputs[ub]
    if ta not in EXCHANGED or tb not in EXCHANGED:
        problems.append(f"{key}: {conn.source} is {ta} and {conn.target} is {tb}: connections exchange Real, "
                        "Integer and Boolean variables")
        return None
    if ta != tb:
        problems.append(f"{key}: type mismatch: {conn.source} is {ta} but {conn.target} is {tb}")
        return None
    if ua and ubu and ua != ubu:
        problems.append(f"{key}: unit mismatch: {conn.source} is in {ua!r} but {conn.target} is in {ubu!r}")
        return None
    return conn


def _time_problems(sc, problems: list) -> float:
    """The run's length (s), with the problems of start_time / stop_time / step."""
    h, duration = sc.step, sc.stop_time - sc.start_time
    if not duration > 0:
        problems.append(f"stop_time: {sc.stop_time!r} must be after start_time {sc.start_time!r}")
    elif duration / h > MAX_STEPS:
        problems.append(f"stop_time: ({sc.stop_time!r} - {sc.start_time!r}) s / step {h!r} s is "
                        f"{duration / h:.3g} steps, above the limit of {MAX_STEPS} steps per run")
    elif not is_multiple(duration, h):
        problems.append(f"stop_time: {sc.stop_time!r} - start_time {sc.start_time!r} s is not a multiple of "
                        f"step {h!r} s")
    return duration


def _step_multiple(key: str, spec, h: float, duration: float, problems: list) -> int:
    if spec.step is None:
        return 1
    if not is_multiple(spec.step, h):
        problems.append(f"{key}.step: {spec.step!r} s is not a multiple of step {h!r} s")
        return 1
    k = max(1, round(spec.step / h))
    if spec.fmu is not None and duration > 0 and round(duration / h) % k:
        problems.append(f"{key}.step: the run ({duration!r} s) is not a multiple of {spec.step!r} s: "
                        "the FMU's last step would end after stop_time")
    return k


def _components(sc, base_dir: Path, duration: float, problems: list) -> tuple[dict, dict]:
    """({name: its interface or None when it has problems}, {name: step multiple})."""
    comps: dict[str, _Interface | None] = {}
    ks: dict[str, int] = {}
    for name, spec in sc.components.items():
        key = f"components.{name}"
        ks[name] = k = _step_multiple(key, spec, sc.step, duration, problems)
        if (spec.fmu is None) == (spec.block is None):
            problems.append(f"{key}: give fmu (a co-simulation FMU) or block (one of {', '.join(block_types())}), "
                            "not " + ("both" if spec.fmu is not None else "neither"))
            comps[name] = None
        elif spec.fmu is not None:
            if spec.config:
                problems.append(f"{key}.config: only for blocks (an FMU takes parameters and start)")
            comps[name] = fmu_interface(name, spec, base_dir, problems)
        else:
            ctx = BlockContext(name, k * sc.step, base_dir, max(duration, sc.step))
            comps[name] = block_component_interface(name, spec, ctx, problems)
    return comps, ks


def _connections(sc, comps: dict, problems: list) -> list[Connection]:
    connections, fed = [], {}
    for i, text in enumerate(sc.connections):
        conn = parse_connection(i, text, comps, problems)
        if conn is None:
            continue
        if conn.target in fed:
            j, first = fed[conn.target]
            problems.append(f"connections[{i}]: input {conn.target} already has a source ({first.source} in "
                            f"connections[{j}]); an input takes one source (fan-out from an output is fine)")
            continue
        fed[conn.target] = (i, conn)
        connections.append(conn)
    return connections


def _order_problems(sc, problems: list) -> None:
    names = list(sc.components)
    for i, n in enumerate(sc.order or ()):
        if n not in sc.components:
            problems.append(f"order[{i}]: unknown component {n!r}{did_you_mean(n, names)}")
        elif sc.order.index(n) != i:
            problems.append(f"order[{i}]: {n!r} is listed twice")
    missing = [n for n in names if sc.order is not None and n not in sc.order]
    if missing:
        problems.append(f"order: every component once; missing {', '.join(missing)}")


def _loop_problems(names, connections, feedthrough, problems: list) -> None:
    cycle = algebraic_loop(names, connections, feedthrough)
    if cycle is not None:
        problems.append("connections: algebraic loop under Gauss-Seidel: " + " -> ".join(cycle) +
                        " (connections and direct feedthrough of " +
                        ", ".join(sorted({c.partition('.')[0] for c in cycle})) +
                        "): no order lets every component read values of the same instant; use exchange: "
                        "jacobi (every component reads the previous grid point) or break the loop")


def _record(sc, comps: dict, known: bool, duration: float, problems: list) -> tuple[list, int]:
    """(the recorded signals, record every this many steps)."""
    signals = {}
    for n, iface in comps.items():
        for v, (t, _) in (iface.outputs.items() if iface is not None else ()):
            if t in EXCHANGED:
                signals[f"{n}.{v}"] = "output"
        for v, (t, _) in (iface.inputs.items() if iface is not None else ()):
            if t in EXCHANGED:
                signals.setdefault(f"{n}.{v}", "input")
    record = [s for s, what in signals.items() if what == "output"] if sc.record is None else list(sc.record)
    for i, s in enumerate(sc.record if sc.record is not None and known else ()):
        if s not in signals:
            problems.append(f"record[{i}]: unknown signal {s!r}{did_you_mean(s, signals)} (an output or "
                            "input of a component, 'component.variable')")
    h, every = sc.step, 1
    if sc.record_interval is not None:
        if not is_multiple(sc.record_interval, h):
            problems.append(f"record_interval: {sc.record_interval!r} s is not a multiple of step {h!r} s")
        else:
            every = max(1, round(sc.record_interval / h))
    values = (duration / (every * h) + 1) * (len(record) + 1)
    if duration > 0 and known and values > MAX_RECORDED_VALUES:
        problems.append(f"record_interval: recording {len(record)} signals every {every * h!r} s for "
                        f"{duration!r} s is {values:.3g} values, above the limit of {MAX_RECORDED_VALUES}: "
                        "record less often or fewer signals (record)")
    return record, every


def _metrics(sc, record: list, known: bool, problems: list) -> list[MetricSpec]:
    metrics = []
    for i, m in enumerate(sc.metrics):
        if any(other.signal == m.signal for other in sc.metrics[:i]):
            problems.append(f"metrics[{i}].signal: {m.signal!r} is listed twice (one entry per signal)")
        for what, s in (("signal", m.signal), ("reference", m.reference)):
            if isinstance(s, str) and known and s not in record:
                problems.append(f"metrics[{i}].{what}: {s!r} is not recorded (record: {', '.join(record)})"
                                f"{did_you_mean(s, record)}")
        metrics.append(MetricSpec(m.signal, m.reference, None if m.wanted is None else tuple(m.wanted)))
    return metrics


def analyse(sc, base_dir: Path) -> tuple[System | None, list[str]]:
    """Every cross-key problem of a structurally valid system file (a :class:`~cosim.system.loader.SystemScenario`)
    and, without problems, the resolved :class:`System`."""
    problems: list[str] = []
    duration = _time_problems(sc, problems)
    comps, ks = _components(sc, base_dir, duration, problems)
    connections = _connections(sc, comps, problems)
    _order_problems(sc, problems)
    names = list(sc.components)
    known = all(v is not None for v in comps.values())
    feedthrough = {n: iface.feedthrough for n, iface in comps.items() if iface is not None}
    if known and sc.exchange == "gauss-seidel":
        _loop_problems(names, connections, feedthrough, problems)
    record, record_every = _record(sc, comps, known, duration, problems)
    metrics = _metrics(sc, record, known, problems)
    if problems:
        return None, problems
    order = list(sc.order) if sc.order is not None else \
        derive_order(names, {n: comps[n].kind for n in names}, connections, feedthrough)
    components = []
    for name, spec in sc.components.items():
        if spec.fmu is not None:
            p = Path(spec.fmu)
            p = (p if p.is_absolute() else base_dir / p).resolve()
            components.append(Component(name, "fmu", fmu=p, fmi=comps[name].info.fmi,
                                        parameters=dict(spec.parameters), start=dict(spec.start),
                                        step_multiple=ks[name]))
        else:
            components.append(Component(name, "block", block=spec.block, config=copy.deepcopy(spec.config),
                                        step_multiple=ks[name]))
    return System(sc.name, tuple(components), tuple(connections), sc.step, sc.stop_time, sc.start_time,
                  sc.exchange, tuple(order), tuple(record), record_every, tuple(metrics), sc.source,
                  sc.description), []


__all__ = ["EXCHANGED", "analyse", "block_component_interface", "fmu_interface", "parse_connection"]
