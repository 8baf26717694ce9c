"""Scenario files: YAML (safe loader) -> one validated, frozen configuration object.

``load_scenario(path_or_mapping)`` returns a :class:`Scenario` or raises
:class:`~fmu_plant.core.errors.ScenarioError` listing *every* problem found, each as
``key.path: message`` (list items as ``disturbances[1].value``), with the file name.
Structural problems (unknown keys, wrong types, out-of-range values) come from the
pydantic models below (``extra='forbid'``, numbers strict and finite); the consistency
checks (steps that are not multiples of the communication step, key combinations that do
not fit the controller type, missing files, unknown signal names) run on the raw mapping
as well, so that they are reported together with the structural ones.

A minimal scenario::

    name: step_xy
    duration: 10.0
    controller: {type: pd}
    setpoint: {x: 1.0, y: 1.0}

Keys (defaults in brackets): ``name``, ``description``; ``plant``: ``kind`` (fmu | linear
[fmu]), ``fmu`` (python | native [python], kind fmu only), ``params`` (m, g, L, J [paper
values, g = 9.8]), ``integrator`` (rk4 | euler [rk4]), ``max_substep`` [1e-3 s],
``linear_method`` (exact | integrator [exact], kind linear only: exact zero-order-hold
discretisation or the plant's own integrator); ``initial_state`` (x, y, phi, vx, vy, omega
[0]); ``duration`` (s, required); ``communication_step`` [1e-3 s]; ``controller`` (see
:class:`PDController`, :class:`OpenLoopController`, :class:`PolicyController`);
``setpoint`` (``{x, y}`` from t = 0, or ``steps: [{time, x, y}, ...]``, or ``waypoints:
{points: [{x, y}, ...], tolerance, hold}``; ``initial`` setpoint before the first step
[the initial position]); ``disturbances`` (list of sources with a ``signal``: wind_fx,
wind_fy or torque_dist); ``output`` (``record_interval`` [communication step], ``signals``
[all]); ``metrics`` (``signals`` for step metrics [those with a setpoint step],
``wanted`` [all], ``recovery_tolerance``).
"""

from __future__ import annotations

import copy
import math
import os
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from fmu_plant.core.errors import ScenarioError
from fmu_plant.core.params import PAPER_VALUES, PlantParams

STATE_SIGNALS = ("x", "y", "phi", "vx", "vy", "omega")
PLANT_INPUT_SIGNALS = ("u1", "u2", "wind_fx", "wind_fy", "torque_dist")
DISTURBANCE_SIGNALS = ("wind_fx", "wind_fy", "torque_dist")
SETPOINT_SIGNALS = ("x_des", "y_des")
ACTUATOR_SIGNALS = ("u1_cmd", "u2_cmd", "F1", "F2")

#: metric names a scenario may ask for (see :mod:`cosim.metrics`)
METRIC_NAMES = (
    "overshoot", "rise_time_10_90", "rise_time_paper", "settling_time_2pct", "steady_state_error",
    "peak_abs_phi", "control_effort", "recovery_time", "final_state",
)

Num = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Pos = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0)]
NonNeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
Name = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$", max_length=120)]
Text = Annotated[str, Field(strict=True)]
Flag = Annotated[bool, Field(strict=True)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------ plant
class ParamsConfig(_Model):
    m: Pos = PAPER_VALUES["m"]
    g: NonNeg = PAPER_VALUES["g"]
    L: Pos = PAPER_VALUES["L"]
    J: Pos = PAPER_VALUES["J"]


class PlantConfig(_Model):
    kind: Literal["fmu", "linear"] = "fmu"
    fmu: Literal["python", "native"] = "python"
    params: ParamsConfig = ParamsConfig()
    integrator: Literal["rk4", "euler"] = "rk4"
    max_substep: Pos = 1e-3
    linear_method: Literal["exact", "integrator"] = "exact"


class StateConfig(_Model):
    x: Num = 0.0
    y: Num = 0.0
    phi: Num = 0.0
    vx: Num = 0.0
    vy: Num = 0.0
    omega: Num = 0.0

    def as_tuple(self):
        return tuple(getattr(self, n) for n in STATE_SIGNALS)


# ---------------------------------------------------------------- sources
class _Source(_Model):
    #: the signal written; required in ``disturbances``, not allowed in ``controller.inputs``
    signal: Literal["wind_fx", "wind_fy", "torque_dist"] | None = None


class ConstantSource(_Source):
    type: Literal["constant"]
    value: Num


class HoverSource(_Source):
    """The hover thrust m g of the plant plus ``offset``."""

    type: Literal["hover"]
    offset: Num = 0.0


class StepSource(_Source):
    type: Literal["step"]
    time: NonNeg
    value: Num
    before: Num = 0.0


class SineSource(_Source):
    type: Literal["sine"]
    amplitude: Num
    frequency: Pos
    offset: Num = 0.0
    phase: Num = 0.0
    start: NonNeg = 0.0


class TableSource(_Source):
    """Values from a CSV file (relative paths from the scenario's folder)."""

    type: Literal["table"]
    file: Text
    column: Text | None = None  # default: the signal's name
    time_column: Text = "time"
    interpolation: Literal["linear", "previous"] = "linear"


class GustSource(_Source):
    type: Literal["gust"]
    start: NonNeg
    end: Pos
    value: Num
    shape: Literal["rect", "one_minus_cosine"] = "rect"


SourceConfig = Annotated[
    ConstantSource | HoverSource | StepSource | SineSource | TableSource | GustSource,
    Field(discriminator="type"),
]


# ------------------------------------------------------------- controller
class GainsConfig(_Model):
    """Gains of the cascaded PD (the paper's Kp1/Kd1 = y, Kp2/Kd2 = x, Kp3/Kd3 = phi)."""

    kp_y: Num = 7.0
    kd_y: Num = 1.42
    kp_x: Num = 2.5
    kd_x: Num = 0.56
    kp_phi: Num = 0.04
    kd_phi: Num = 0.008

    def law_kwargs(self):
        return {"kp1": self.kp_y, "kd1": self.kd_y, "kp2": self.kp_x, "kd2": self.kd_x,
                "kp3": self.kp_phi, "kd3": self.kd_phi}


class ControllerModelConfig(_Model):
    """The mass and gravity the controller assumes for its hover feed-forward (default: the plant's)."""

    m: Pos | None = None
    g: NonNeg | None = None


class MotorLimitsConfig(_Model):
    f_max: Pos
    f_min: NonNeg = 0.0


class PDController(_Model):
    type: Literal["pd"]
    gains: GainsConfig = GainsConfig()
    sample_period: Pos | None = None  # default: the communication step
    phidot_des: Literal["finite_difference", "analytic"] = "finite_difference"
    x_loop_sign: Literal["corrected", "printed"] = "corrected"
    first_sample: Literal["compute", "zero"] = "compute"
    model: ControllerModelConfig = ControllerModelConfig()
    motor_limits: MotorLimitsConfig | None = None


class OpenLoopController(_Model):
    type: Literal["open_loop"]
    inputs: dict[Literal["u1", "u2"], SourceConfig] = {}
    motor_limits: MotorLimitsConfig | None = None


class PolicyController(_Model):
    """A trained policy (SB3 zip) run by the block that ``rl/policy_block.py`` registers."""

    type: Literal["policy"]
    policy: Text
    sample_period: Pos | None = None
    deterministic: Flag = True
    options: dict[str, Any] = {}
    motor_limits: MotorLimitsConfig | None = None


ControllerConfig = Annotated[
    PDController | OpenLoopController | PolicyController, Field(discriminator="type")
]


# --------------------------------------------------------------- setpoint
class SetpointStepConfig(_Model):
    time: NonNeg
    x: Num
    y: Num


class PointConfig(_Model):
    x: Num
    y: Num


class WaypointsConfig(_Model):
    points: list[PointConfig] = Field(min_length=1)
    tolerance: Pos = 0.05
    hold: NonNeg = 0.0


class SetpointConfig(_Model):
    x: Num | None = None
    y: Num | None = None
    steps: list[SetpointStepConfig] | None = None
    waypoints: WaypointsConfig | None = None
    initial: PointConfig | None = None


# ---------------------------------------------------------- output/metrics
class OutputConfig(_Model):
    record_interval: Pos | None = None  # default: the communication step
    signals: list[Text] | None = None  # default: every signal


class ToleranceConfig(_Model):
    x: Pos = 0.02
    y: Pos = 0.02
    phi: Pos = 0.02


class MetricsConfig(_Model):
    signals: list[Text] | None = None  # step metrics of these signals (default: those with a setpoint)
    wanted: list[Literal[METRIC_NAMES]] | None = None  # type: ignore[valid-type]
    recovery_tolerance: ToleranceConfig = ToleranceConfig()


# --------------------------------------------------------------- scenario
class Scenario(_Model):
    """A validated scenario (frozen). Build it with :func:`load_scenario`."""

    name: Name
    description: Text = ""
    plant: PlantConfig = PlantConfig()
    initial_state: StateConfig = StateConfig()
    duration: Pos
    communication_step: Pos = 1e-3
    controller: ControllerConfig
    setpoint: SetpointConfig | None = None
    disturbances: list[SourceConfig] = []
    output: OutputConfig = OutputConfig()
    metrics: MetricsConfig = MetricsConfig()

    _source: str | None = PrivateAttr(default=None)
    _base_dir: str | None = PrivateAttr(default=None)

    # -------------------------------------------------------- derived values
    @property
    def source(self) -> str | None:
        """The file the scenario was read from (None for a mapping)."""
        return self._source

    @property
    def base_dir(self) -> Path:
        """Folder relative paths (tables, policies) are resolved from."""
        return Path(self._base_dir or ".")

    def resolve(self, path: str) -> Path:
        p = Path(path)
        return p if p.is_absolute() else self.base_dir / p

    def plant_params(self) -> PlantParams:
        return PlantParams(**self.plant.params.model_dump())

    @property
    def n_steps(self) -> int:
        return _ratio(self.duration, self.communication_step)

    @property
    def sample_period(self) -> float:
        sp = getattr(self.controller, "sample_period", None)
        return self.communication_step if sp is None else sp

    @property
    def record_every(self) -> int:
        ri = self.output.record_interval
        return 1 if ri is None else _ratio(ri, self.communication_step)

    def setpoint_schedule(self):
        """[(time, x_des, y_des), ...] and the initial setpoint, or None for waypoints/no setpoint."""
        x0, y0 = self.initial_state.x, self.initial_state.y
        sp = self.setpoint
        if sp is None:
            return [], (x0, y0)
        init = (sp.initial.x, sp.initial.y) if sp.initial else (x0, y0)
        if sp.steps is not None:
            return [(s.time, s.x, s.y) for s in sp.steps], init
        if sp.waypoints is not None:
            return None, init
        return [(0.0, x0 if sp.x is None else sp.x, y0 if sp.y is None else sp.y)], init

    def signal_names(self) -> tuple[str, ...]:
        """Every signal a run of this scenario produces, in result-column order."""
        names = list(STATE_SIGNALS) + list(PLANT_INPUT_SIGNALS)
        if self.setpoint is not None or self.controller.type in ("pd", "policy"):
            names += SETPOINT_SIGNALS
        if self.controller.motor_limits is not None:
            names += ACTUATOR_SIGNALS
        return tuple(names)

    def to_dict(self) -> dict:
        """Only the keys that were given (defaults omitted): loads back to the same scenario."""
        return self.model_dump(mode="json", exclude_unset=True)

    def with_changes(self, changes: Mapping[str, Any]) -> Scenario:
        """A new validated scenario with key-path changes (:mod:`cosim.keypath`), e.g.
        ``{"controller.gains.kp_x": 3.0, "disturbances[0].value": 0.1}``."""
        from .keypath import apply_values

        try:
            data = apply_values(self.to_dict(), changes)
        except ScenarioError as e:
            raise ScenarioError(e.problems, self.source) from None
        return load_scenario(data, base_dir=self._base_dir, source=self.source)


# ------------------------------------------------------------ helpers
def _ratio(value: float, step: float) -> int:
    return max(1, int(round(value / step)))


def _is_multiple(value: float, step: float) -> bool:
    k = round(value / step)
    return k >= 1 and abs(k * step - value) <= 1e-9 * max(abs(value), step)


def _fmt_path(parts) -> str:
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out or "(top level)"


def _isnum(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_UNION_ORIGINS = (Union, types.UnionType)


def _unwrap(tp):
    """Strip Annotated/Optional; return the bare type (a model class, list, dict, Union...)."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
            continue
        if origin in _UNION_ORIGINS:
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) == 1:
                tp = args[0]
                continue
        return tp


def _allowed_keys(loc) -> list[str] | None:
    """Field names of the model at pydantic location ``loc`` (tags included), or None."""
    tp = Scenario
    for el in loc:
        tp = _unwrap(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(el) if isinstance(el, str) else None
            if field is None:
                return None
            tp = field.annotation
            continue
        origin = typing.get_origin(tp)
        if origin is list and isinstance(el, int):
            tp = typing.get_args(tp)[0]
        elif origin is dict:
            tp = typing.get_args(tp)[1]
        elif origin in _UNION_ORIGINS:
            for member in typing.get_args(tp):
                member = _unwrap(member)
                f = getattr(member, "model_fields", {}).get("type")
                if f is not None and el in typing.get_args(f.annotation):
                    tp = member
                    break
            else:
                return None
        else:
            return None
    tp = _unwrap(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return list(tp.model_fields)
    return None


def _path_from_loc(loc, raw) -> list:
    """Turn a pydantic location into a key path of the raw data (dropping union tags)."""
    parts, node = [], raw
    for i, el in enumerate(loc):
        last = i == len(loc) - 1
        if el == "[key]":
            continue
        if isinstance(node, Mapping) and el in node:
            parts.append(el)
            node = node[el]
        elif isinstance(node, list) and isinstance(el, int) and 0 <= el < len(node):
            parts.append(el)
            node = node[el]
        elif last:
            parts.append(el)
        # else: a discriminated-union tag pydantic inserted into the location
    return parts


def _message(err, raw) -> str:
    typ, inp, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    parts = _path_from_loc(err["loc"], raw)
    got = f", got {inp!r}"
    if typ == "missing":
        msg = "required key missing"
    elif typ == "extra_forbidden":
        allowed = _allowed_keys(err["loc"][:-1])
        msg = "unknown key" + (f" (allowed: {', '.join(allowed)})" if allowed else "")
    elif typ in ("float_type", "float_parsing", "int_type", "int_parsing"):
        msg = "expected a number" + got
    elif typ == "finite_number":
        msg = "must be a finite number" + got
    elif typ in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[typ]
        bound = next(iter(ctx.values()), "?")
        msg = f"must be {op} {bound:g}{got}" if isinstance(bound, (int, float)) else err["msg"] + got
    elif typ == "literal_error":
        msg = f"expected one of {ctx.get('expected', '?')}{got}"
        if err["loc"] and err["loc"][-1] == "[key]":
            msg = f"unknown key (expected one of {ctx.get('expected', '?')})"
    elif typ == "string_type":
        msg = "expected a string" + got
    elif typ == "string_pattern_mismatch":
        msg = "expected a name of letters, digits and _ . + - (starting with a letter or digit)" + got
    elif typ == "bool_type":
        msg = "expected true or false" + got
    elif typ == "list_type":
        msg = "expected a list" + got
    elif typ in ("dict_type", "model_type", "model_attributes_type"):
        msg = "expected a mapping" + got
    elif typ == "too_short":
        msg = "must not be empty"
    elif typ == "union_tag_not_found":
        parts = parts + ["type"]
        msg = f"required key missing (one of {_controller_or_source_tags(err['loc'])})"
    elif typ == "union_tag_invalid":
        parts = parts + ["type"]
        msg = f"expected one of {ctx.get('expected_tags', '?')}, got {ctx.get('tag')!r}"
    else:
        msg = err["msg"] + got
    return f"{_fmt_path(parts)}: {msg}"


def _controller_or_source_tags(loc) -> str:
    return "pd, open_loop, policy" if loc and loc[0] == "controller" and len(loc) == 1 else \
        "constant, hover, step, sine, table, gust"


# ------------------------------------------------------- consistency checks
def _get(raw, *keys):
    node = raw
    for k in keys:
        if not isinstance(node, Mapping) or k not in node:
            return None
        node = node[k]
    return node


def _consistency_problems(raw: Mapping, base_dir: Path) -> list[str]:
    """Cross-key checks on the raw mapping (each check only where its values are valid)."""
    from controllers.sources import Table

    problems = []
    h = raw.get("communication_step", 1e-3)
    h = h if _isnum(h) and h > 0 else None
    duration = raw.get("duration")
    duration = duration if _isnum(duration) and duration > 0 else None
    if h is not None:
        if duration is not None and not _is_multiple(duration, h):
            problems.append(f"duration: {duration!r} s is not a multiple of communication_step {h!r} s")
        for path in (("controller", "sample_period"), ("output", "record_interval")):
            v = _get(raw, *path)
            if _isnum(v) and v > 0 and not _is_multiple(v, h):
                problems.append(f"{'.'.join(path)}: {v!r} s is not a multiple of communication_step {h!r} s")

    plant = raw.get("plant")
    if isinstance(plant, Mapping):
        kind = plant.get("kind", "fmu")
        if kind == "linear" and "fmu" in plant:
            problems.append("plant.fmu: only for kind fmu (this plant is linear)")
        if kind == "fmu" and "linear_method" in plant:
            problems.append("plant.linear_method: only for kind linear (this plant is an FMU)")

    ctrl = raw.get("controller")
    if isinstance(ctrl, Mapping):
        for name, src in (ctrl.get("inputs") or {}).items() if isinstance(ctrl.get("inputs"), Mapping) else ():
            if isinstance(src, Mapping) and "signal" in src:
                problems.append(f"controller.inputs.{name}.signal: not allowed here (the key names the signal)")
        if isinstance(ctrl.get("policy"), str) and ctrl.get("type") == "policy":
            p = Path(ctrl["policy"])
            p = p if p.is_absolute() else base_dir / p
            if not p.exists():
                problems.append(f"controller.policy: file {str(p)!r} does not exist")
        lim = ctrl.get("motor_limits")
        if isinstance(lim, Mapping) and _isnum(lim.get("f_max")) and _isnum(lim.get("f_min", 0.0)):
            if not lim.get("f_min", 0.0) < lim["f_max"]:
                problems.append(f"controller.motor_limits.f_min: {lim.get('f_min')!r} must be below f_max "
                                f"{lim['f_max']!r}")

    sp = raw.get("setpoint")
    if isinstance(sp, Mapping):
        forms = [k for k in ("steps", "waypoints") if k in sp] + (["x/y"] if ("x" in sp or "y" in sp) else [])
        if len(forms) > 1:
            problems.append(f"setpoint: give one of x/y, steps or waypoints, not {' and '.join(forms)}")
        if not forms:
            problems.append("setpoint: give x/y, steps or waypoints")
        steps = sp.get("steps")
        if isinstance(steps, list):
            times = [(i, s.get("time")) for i, s in enumerate(steps) if isinstance(s, Mapping)]
            times = [(i, t) for i, t in times if _isnum(t)]
            for (_, a), (i, b) in zip(times, times[1:]):
                if b <= a:
                    problems.append(f"setpoint.steps[{i}].time: {b!r} s is not after the previous step ({a!r} s)")
            for i, t in times:
                if duration is not None and t > duration:
                    problems.append(f"setpoint.steps[{i}].time: {t!r} s is after the end ({duration!r} s)")

    sources = []
    dist = raw.get("disturbances")
    if isinstance(dist, list):
        for i, d in enumerate(dist):
            if isinstance(d, Mapping):
                sources.append((f"disturbances[{i}]", d, d.get("signal")))
                if "signal" not in d:
                    problems.append(f"disturbances[{i}].signal: required key missing "
                                    f"(one of {', '.join(DISTURBANCE_SIGNALS)})")
                if d.get("type") == "hover":
                    problems.append(f"disturbances[{i}].type: 'hover' is a thrust source, not a disturbance")
    if isinstance(ctrl, Mapping) and isinstance(ctrl.get("inputs"), Mapping):
        sources += [(f"controller.inputs.{k}", v, k) for k, v in ctrl["inputs"].items() if isinstance(v, Mapping)]
    for key, src, signal in sources:
        if src.get("type") == "gust" and _isnum(src.get("start")) and _isnum(src.get("end")):
            if not src["end"] > src["start"]:
                problems.append(f"{key}.end: {src['end']!r} s must be after start {src['start']!r} s")
        if src.get("type") == "table" and isinstance(src.get("file"), str):
            column = src.get("column", signal)
            if isinstance(column, str) and isinstance(src.get("time_column", "time"), str):
                p = Path(src["file"])
                try:
                    Table.from_csv(p if p.is_absolute() else base_dir / p, column,
                                   time_column=src.get("time_column", "time"), key=key)
                except ScenarioError as e:
                    problems += e.problems

    known = set(STATE_SIGNALS) | set(PLANT_INPUT_SIGNALS)
    if isinstance(ctrl, Mapping):
        if sp is not None or ctrl.get("type") in ("pd", "policy"):
            known |= set(SETPOINT_SIGNALS)
        if ctrl.get("motor_limits") is not None:
            known |= set(ACTUATOR_SIGNALS)
    out = raw.get("output")
    recorded = None
    if isinstance(out, Mapping) and isinstance(out.get("signals"), list):
        recorded = {s for s in out["signals"] if isinstance(s, str)}
        for i, s in enumerate(out["signals"]):
            if isinstance(s, str) and s not in known:
                problems.append(f"output.signals[{i}]: unknown signal {s!r} (known here: {', '.join(sorted(known))})")
    met = raw.get("metrics")
    if isinstance(met, Mapping) and isinstance(met.get("signals"), list):
        for i, s in enumerate(met["signals"]):
            if isinstance(s, str) and s not in known:
                problems.append(f"metrics.signals[{i}]: unknown signal {s!r} (known here: {', '.join(sorted(known))})")
            elif isinstance(s, str) and recorded is not None and s not in recorded:
                problems.append(f"metrics.signals[{i}]: {s!r} is not recorded (add it to output.signals)")
    return problems


# ------------------------------------------------------------- loading
class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that rejects duplicate keys (safe_load silently keeps the last)."""


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            loader._dup_problems.append(
                f"line {key_node.start_mark.line + 1}: duplicate key {key!r} (first at line {seen[key]})")
        else:
            seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.1 (PyYAML) reads 1e-3 as a float but 1e5 or 1.0e307 as strings; accept them as
# numbers as YAML 1.2 does.
_UniqueKeyLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def read_yaml(path: Path):
    """Read one YAML document safely; syntax errors and duplicate keys become ScenarioError."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError([f"cannot read the file: {e.strerror}"], str(path)) from None
    loader = _UniqueKeyLoader(text)
    loader._dup_problems = []
    try:
        data = loader.get_single_data()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise ScenarioError([f"{where}invalid YAML: {getattr(e, 'problem', None) or e}"], str(path)) from None
    finally:
        loader.dispose()
    if loader._dup_problems:
        raise ScenarioError(loader._dup_problems, str(path))
    return data


def load_scenario(path_or_mapping, base_dir=None, source=None) -> Scenario:
    """Validate a scenario file (YAML) or mapping; return a frozen :class:`Scenario`.

    Raises:
        ScenarioError: every problem found, each with its key path, and the file name
    """
    if isinstance(path_or_mapping, Scenario):
        return path_or_mapping
    if isinstance(path_or_mapping, Mapping):
        raw = copy.deepcopy(dict(path_or_mapping))
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    elif isinstance(path_or_mapping, (str, os.PathLike)):
        path = Path(path_or_mapping)
        source = str(path)
        raw = read_yaml(path)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
        if raw is None:
            raise ScenarioError(["the file is empty (expected a mapping of scenario keys)"], source)
    else:
        raise TypeError(f"load_scenario: expected a path or a mapping, got {type(path_or_mapping).__name__}")
    if not isinstance(raw, Mapping):
        raise ScenarioError([f"(top level): expected a mapping of scenario keys, got {type(raw).__name__}"], source)
    problems = []
    scenario = None
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as e:
        problems += [_message(err, raw) for err in e.errors()]
    problems += [p for p in _consistency_problems(raw, base) if p not in problems]
    if problems:
        raise ScenarioError(problems, source)
    scenario._source = source
    scenario._base_dir = str(base)
    return scenario


def check_scenario(path_or_mapping) -> list[str]:
    """The problems of a scenario (empty list when valid)."""
    try:
        load_scenario(path_or_mapping)
    except ScenarioError as e:
        return e.problems
    return []
