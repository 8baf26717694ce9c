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
once (:class:`~fmikit.errors.ScenarioError`), each with its key path (``components.plant.parameters.mass: ...``, ``connections[2]: ...``); unknown keys are refused with
the keys allowed and a "did you mean". ModelDescriptions are read by :func:`cosim.system.fmuinfo.fmu_info`
(the project's safe archive reader; nothing is extracted or run to check a file).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, PrivateAttr, ValidationError, ValidationInfo, model_validator
from pydantic_core import PydanticCustomError

from fmikit.errors import ScenarioError
from fmikit.keypath import apply_values
from fmikit.validation import message

from ..metrics import STEP_METRICS
from ..scenario import read_input
from ..schema import Flag, Name, Num, Pos, StrictModel, Text
from .checks import _isnum, analyse
from .model import System

ComponentName = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", max_length=80)]
Scalar = Flag | Annotated[int, Field(strict=True)] | Num | Text
#: the error type of the model validator's cross-key problems
CROSS_KEY = "system_cross_key"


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
        """The cross-key checks (:func:`cosim.system.checks.analyse`: files, modelDescriptions, connections, order, loops, record,
        metrics), all problems in one error (``ctx["problems"]``, unpacked by :func:`load_system`), and the
        resolved :attr:`system`. Needs the file's folder in the validation context (``base_dir``)."""
        ctx = info.context or {}
        if "base_dir" not in ctx:
            raise PydanticCustomError(CROSS_KEY, "{problems}", {"problems": [
                "(top level): validate a system file with cosim.system.load_system (the checks need its folder)"]})
        self._source, self._base_dir = ctx.get("source"), str(ctx["base_dir"])
        system, problems = analyse(self, Path(ctx["base_dir"]))
        if problems:
            raise PydanticCustomError(CROSS_KEY, "{problems}", {"problems": problems})
        self._system = system
        return self

    def to_dict(self) -> dict:
        """Only the keys that were given: loads back to the same system."""
        return self.model_dump(mode="json", exclude_unset=True)

    def with_changes(self, changes: Mapping[str, Any]) -> SystemScenario:
        """A new validated system with key-path changes (:mod:`fmikit.keypath`), e.g.
        ``{"components.plant.parameters.k": 20.0, "stop_time": 2.0}``."""
        try:
            data = apply_values(self.to_dict(), changes)
        except ScenarioError as e:
            raise ScenarioError(e.problems, self.source) from None
        return load_system(data, base_dir=self._base_dir, source=self.source)


def is_system_file(raw) -> bool:
    """True for the raw mapping of a system file (``kind: system``)."""
    return isinstance(raw, Mapping) and raw.get("kind") == "system"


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
