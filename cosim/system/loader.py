"""System scenario files: YAML (safe loader) -> a validated :class:`SystemScenario` -> the resolved
:class:`cosim.system.model.System`.

A file is a system when its top level has ``kind: system`` (:func:`is_system_file`). Keys (defaults in
brackets; the full description with an example is in scenarios/README.md):

* ``kind: system``, ``name``, ``description``;
* ``step`` (the base communication step h, s), ``start_time`` [0], ``stop_time`` (a multiple of ``step``
  after ``start_time``);
* ``components``: ``{NAME: {...}}``, each either ``fmu: PATH`` (a co-simulation FMU, FMI 2.0 or 3.0, any
  vendor; the path relative to the file) with ``parameters: {VAR: value}`` (variables of causality
  parameter) and ``start: {VAR: value}`` (start values of inputs and other variables), or ``block: TYPE``
  with ``config: {...}`` (:mod:`cosim.system.blocks`); ``step`` [the base step]: the component's own
  step, a multiple of the base step;
* ``connections``: ``["a.y -> b.u", ...]``: output ``y`` of ``a`` feeds input ``u`` of ``b``; fan-out is
  allowed, an input takes one source; the types must agree and, where both ends declare a unit, the units;
  an input nobody feeds keeps its start value;
* ``exchange``: ``gauss-seidel`` [default] or ``jacobi``; ``order``: the Gauss-Seidel order (every
  component once) [derived from the connections, :func:`cosim.system.graph.derive_order`]; under
  Gauss-Seidel a direct-feedthrough cycle (an algebraic loop) is refused;
* ``record``: the signals ``comp.var`` recorded [every output of every component], ``record_interval``
  [the base step];
* ``metrics``: ``[{signal: comp.var, reference: NUMBER | comp.var, wanted: [...]}]``: the step metrics of
  :mod:`cosim.metrics`.

The structure is the pydantic models below; the cross-key checks are the model validator of
:class:`SystemScenario` (the file's folder in the validation context). Every problem of a file is reported at
once (:class:`~fmu_plant.core.errors.ScenarioError`), each with its key path (``components.plant.parameters.mass: ...``, ``connections[2]: ...``); unknown keys are refused with
the keys allowed and a "did you mean". ModelDescriptions are read by :func:`cosim.system.fmuinfo.fmu_info`
(the project's safe archive reader; nothing is extracted or run to check a file).
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, PrivateAttr, ValidationError, ValidationInfo, model_validator
from pydantic_core import PydanticCustomError

from fmu_plant.core.errors import ScenarioError

from ..keypath import apply_values
from ..metrics import STEP_METRICS
from ..scenario import read_input
from ..scenario_checks import MAX_RECORDED_VALUES, MAX_STEPS, is_multiple
from ..scenario_errors import did_you_mean, message, short_repr
from ..schema import Flag, Name, Num, Pos, StrictModel, Text
from .blocks import BlockContext, block_interface, block_types
from .fmuinfo import ArchiveError, fmu_info
from .graph import algebraic_loop, derive_order
from .model import Component, Connection, MetricSpec, System

ComponentName = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", max_length=80)]
Scalar = Flag | Annotated[int, Field(strict=True)] | Num | Text
#: the types a connection exchanges (String variables are set as parameters/start values only)
EXCHANGED = ("Real", "Integer", "Boolean")
#: the error type of the model validator's cross-key problems
CROSS_KEY = "system_cross_key"
_CONNECTION = re.compile(r"^\s*([^\s>]+?)\s*->\s*(\S+)\s*$")


class ComponentSpec(StrictModel):
    """One component: ``fmu`` or ``block`` (see the module docstring)."""

    fmu: Text | None = None
    block: Text | None = None
    config: dict[str, Any] = {}
    parameters: dict[str, Scalar] = {}
    start: dict[str, Scalar] = {}
    step: Pos | None = None


class MetricConfig(StrictModel):
    signal: Text
    reference: Num | Text | None = None
    wanted: list[Literal[STEP_METRICS]] | None = None  # type: ignore[valid-type]


class SystemScenario(StrictModel):
    """A validated system file (frozen); :attr:`system` is the resolved :class:`System`.
    Build it with :func:`load_system`."""

    kind: Literal["system"]
    name: Name
    description: Text = ""
    step: Pos
    start_time: Num = 0.0
    stop_time: Num
    exchange: Literal["gauss-seidel", "jacobi"] = "gauss-seidel"
    order: list[Text] | None = None
    components: dict[ComponentName, ComponentSpec] = Field(min_length=1)
    connections: list[Text] = []
    record: list[Text] | None = None
    record_interval: Pos | None = None
    metrics: list[MetricConfig] = []

    _source: str | None = PrivateAttr(default=None)
    _base_dir: str | None = PrivateAttr(default=None)
    _system: System | None = PrivateAttr(default=None)

    @property
    def source(self) -> str | None:
        return self._source

    @property
    def base_dir(self) -> Path:
        return Path(self._base_dir or ".")

    @property
    def system(self) -> System:
        """The resolved system (FMU paths absolute, order and record filled in)."""
        return self._system

    @model_validator(mode="after")
    def _cross_keys(self, info: ValidationInfo):
        """The cross-key checks (:func:`_analyse`: files, modelDescriptions, connections, order, loops, record,
        metrics), all problems in one error (``ctx["problems"]``, unpacked by :func:`load_system`), and the
        resolved :attr:`system`. Needs the file's folder in the validation context (``base_dir``)."""
        ctx = info.context or {}
        if "base_dir" not in ctx:
            raise PydanticCustomError(CROSS_KEY, "{problems}", {"problems": [
                "(top level): validate a system file with cosim.system.load_system (the checks need its folder)"]})
        self._source, self._base_dir = ctx.get("source"), str(ctx["base_dir"])
        system, problems = _analyse(self, Path(ctx["base_dir"]))
        if problems:
            raise PydanticCustomError(CROSS_KEY, "{problems}", {"problems": problems})
        self._system = system
        return self

    def to_dict(self) -> dict:
        """Only the keys that were given: loads back to the same system."""
        return self.model_dump(mode="json", exclude_unset=True)

    def with_changes(self, changes: Mapping[str, Any]) -> SystemScenario:
        """A new validated system with key-path changes (:mod:`cosim.keypath`), e.g.
        ``{"components.plant.parameters.k": 20.0, "stop_time": 2.0}``."""
        try:
            data = apply_values(self.to_dict(), changes)
        except ScenarioError as e:
            raise ScenarioError(e.problems, self.source) from None
        return load_system(data, base_dir=self._base_dir, source=self.source)


def is_system_file(raw) -> bool:
    """True for the raw mapping of a system file (``kind: system``)."""
    return isinstance(raw, Mapping) and raw.get("kind") == "system"


# -------------------------------------------------------------- interfaces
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


def _fmu_interface(name, spec: ComponentSpec, base_dir: Path, problems: list) -> _Interface | None:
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


def _block_interface(name, spec: ComponentSpec, ctx: BlockContext, problems: list) -> _Interface | None:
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


def _parse_connection(i: int, text: str, comps: dict, problems: list) -> Connection | None:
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


def _analyse(sc: SystemScenario, base_dir: Path) -> tuple[System | None, list[str]]:
    """Every cross-key problem of a structurally valid file and, without problems, the resolved System."""
    problems: list[str] = []
    h = sc.step
    duration = sc.stop_time - sc.start_time
    if not duration > 0:
        problems.append(f"stop_time: {sc.stop_time!r} must be after start_time {sc.start_time!r}")
    elif duration / h > MAX_STEPS:
        problems.append(f"stop_time: ({sc.stop_time!r} - {sc.start_time!r}) s / step {h!r} s is "
                        f"{duration / h:.3g} steps, above the limit of {MAX_STEPS} steps per run")
    elif not is_multiple(duration, h):
        problems.append(f"stop_time: {sc.stop_time!r} - start_time {sc.start_time!r} s is not a multiple of "
                        f"step {h!r} s")
    comps: dict[str, _Interface | None] = {}
    ks: dict[str, int] = {}
    for name, spec in sc.components.items():
        key = f"components.{name}"
        k = 1
        if spec.step is not None:
            if not is_multiple(spec.step, h):
                problems.append(f"{key}.step: {spec.step!r} s is not a multiple of step {h!r} s")
            else:
                k = max(1, round(spec.step / h))
                if spec.fmu is not None and duration > 0 and round(duration / h) % k:
                    problems.append(f"{key}.step: the run ({duration!r} s) is not a multiple of {spec.step!r} s: "
                                    "the FMU's last step would end after stop_time")
        ks[name] = k
        if (spec.fmu is None) == (spec.block is None):
            problems.append(f"{key}: give fmu (a co-simulation FMU) or block (one of {', '.join(block_types())}), "
                            "not " + ("both" if spec.fmu is not None else "neither"))
            comps[name] = None
        elif spec.fmu is not None:
            if spec.config:
                problems.append(f"{key}.config: only for blocks (an FMU takes parameters and start)")
            comps[name] = _fmu_interface(name, spec, base_dir, problems)
        else:
            ctx = BlockContext(name, k * h, base_dir, max(duration, h))
            comps[name] = _block_interface(name, spec, ctx, problems)
    connections, fed = [], {}
    for i, text in enumerate(sc.connections):
        conn = _parse_connection(i, text, comps, problems)
        if conn is None:
            continue
        if conn.target in fed:
            j, first = fed[conn.target]
            problems.append(f"connections[{i}]: input {conn.target} already has a source ({first.source} in "
                            f"connections[{j}]); an input takes one source (fan-out from an output is fine)")
            continue
        fed[conn.target] = (i, conn)
        connections.append(conn)
    names = list(sc.components)
    order = None
    if sc.order is not None:
        for i, n in enumerate(sc.order):
            if n not in sc.components:
                problems.append(f"order[{i}]: unknown component {n!r}{did_you_mean(n, names)}")
            elif sc.order.index(n) != i:
                problems.append(f"order[{i}]: {n!r} is listed twice")
        missing = [n for n in names if n not in sc.order]
        if missing:
            problems.append(f"order: every component once; missing {', '.join(missing)}")
        order = list(sc.order)
    known = all(v is not None for v in comps.values())
    feedthrough = {n: iface.feedthrough for n, iface in comps.items() if iface is not None}
    if known and sc.exchange == "gauss-seidel":
        cycle = algebraic_loop(names, connections, feedthrough)
        if cycle is not None:
            problems.append("connections: algebraic loop under Gauss-Seidel: " + " -> ".join(cycle) +
                            " (connections and direct feedthrough of " +
                            ", ".join(sorted({c.partition('.')[0] for c in cycle})) +
                            "): no order lets every component read values of the same instant; use exchange: "
                            "jacobi (every component reads the previous grid point) or break the loop")
    signals = {}
    for n, iface in comps.items():
        if iface is None:
            continue
        for v, (t, _) in iface.outputs.items():
            if t in EXCHANGED:
                signals[f"{n}.{v}"] = "output"
        for v, (t, _) in iface.inputs.items():
            if t in EXCHANGED:
                signals.setdefault(f"{n}.{v}", "input")
    record = [s for s, what in signals.items() if what == "output"] if sc.record is None else list(sc.record)
    if sc.record is not None and known:
        for i, s in enumerate(sc.record):
            if s not in signals:
                problems.append(f"record[{i}]: unknown signal {s!r}{did_you_mean(s, signals)} (an output or "
                                "input of a component, 'component.variable')")
    record_every = 1
    if sc.record_interval is not None:
        if not is_multiple(sc.record_interval, h):
            problems.append(f"record_interval: {sc.record_interval!r} s is not a multiple of step {h!r} s")
        else:
            record_every = max(1, round(sc.record_interval / h))
    if duration > 0 and known:
        values = (duration / (record_every * h) + 1) * (len(record) + 1)
        if values > MAX_RECORDED_VALUES:
            problems.append(f"record_interval: recording {len(record)} signals every {record_every * h!r} s for "
                            f"{duration!r} s is {values:.3g} values, above the limit of {MAX_RECORDED_VALUES}: "
                            "record less often or fewer signals (record)")
    metrics = []
    for i, m in enumerate(sc.metrics):
        if any(other.signal == m.signal for other in sc.metrics[:i]):
            problems.append(f"metrics[{i}].signal: {m.signal!r} is listed twice (one entry per signal)")
        for what, s in (("signal", m.signal), ("reference", m.reference)):
            if isinstance(s, str) and known and s not in record:
                problems.append(f"metrics[{i}].{what}: {s!r} is not recorded (record: {', '.join(record)})"
                                f"{did_you_mean(s, record)}")
        metrics.append(MetricSpec(m.signal, m.reference, None if m.wanted is None else tuple(m.wanted)))
    if problems:
        return None, problems
    if order is None:
        order = derive_order(names, {n: comps[n].kind for n in names}, connections, feedthrough)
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
    system = System(sc.name, tuple(components), tuple(connections), h, sc.stop_time, sc.start_time, sc.exchange,
                    tuple(order), tuple(record), record_every, tuple(metrics), sc.source, sc.description)
    return system, []


# ------------------------------------------------------------------ loading
def load_system(path_or_mapping, base_dir=None, source=None) -> SystemScenario:
    """Validate a system file (YAML) or mapping; return a frozen :class:`SystemScenario` (``.system``: the
    resolved :class:`System`).

    Raises:
        ScenarioError: every problem found, each with its key path, and the file name
    """
    if isinstance(path_or_mapping, SystemScenario):
        return path_or_mapping
    raw, base, source = read_input(path_or_mapping, base_dir, source, "system", "load_system")
    try:
        sc = SystemScenario.model_validate(raw, context={"base_dir": base, "source": source})
    except ValidationError as e:
        errors = e.errors()
        crossed = [p for err in errors if err["type"] == CROSS_KEY for p in err["ctx"]["problems"]]
        if crossed:  # the structure is valid: the model validator's cross-key problems
            raise ScenarioError(crossed, source) from None
        problems = [message(err, raw, SystemScenario) for err in errors]
        problems += [p for p in _partial_problems(raw, base, errors) if p not in problems]
        raise ScenarioError(problems, source) from None
    return sc


def _partial_problems(raw: Mapping, base: Path, errors) -> list[str]:
    """The cross-key problems of a file whose structure is invalid somewhere, so that they come at once:
    the file without its invalid parts (top-level keys, components) checked again; problems that involve a
    dropped part are left out (its own message is already listed)."""
    bad_top, bad_comps = set(), set()
    for err in errors:
        loc = err["loc"]
        if len(loc) >= 2 and loc[0] == "components" and isinstance(raw.get("components"), Mapping):
            bad_comps.add(loc[1])
        elif loc:
            bad_top.add(loc[0])
    data = {k: v for k, v in raw.items() if k not in bad_top}
    if isinstance(data.get("components"), Mapping):
        data["components"] = {k: v for k, v in data["components"].items() if k not in bad_comps}
    placeholders = {"kind": "system", "name": "system", "step": 1e-3}
    for key, value in placeholders.items():
        data.setdefault(key, value)
    data.setdefault("stop_time", data.get("start_time", 0.0) + data["step"]
                    if _isnum(data.get("start_time", 0.0)) and _isnum(data["step"]) else 1.0)
    if not data.get("components"):
        return []
    try:
        SystemScenario.model_validate(data, context={"base_dir": base})
        return []
    except ValidationError as e:
        problems = [p for err in e.errors() if err["type"] == CROSS_KEY for p in err["ctx"]["problems"]]
    dropped = bad_comps | {k for k in bad_top if k in placeholders or k in ("stop_time", "start_time")}
    keep = []
    for p in problems:
        words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", p.split(":", 1)[-1])) | {p.split(".")[0], p.split(":")[0]}
        if not (words & {str(d) for d in dropped}) and not p.startswith(tuple(str(k) for k in bad_top)):
            keep.append(p)
    return keep


def check_system(path_or_mapping) -> list[str]:
    """The problems of a system file (empty list when valid)."""
    try:
        load_system(path_or_mapping)
    except ScenarioError as e:
        return e.problems
    return []


__all__ = ["ComponentSpec", "MetricConfig", "SystemScenario", "check_system", "is_system_file", "load_system"]
