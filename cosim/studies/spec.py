"""Sweep files: parsing and validation (every problem listed at once, with its key path).

A sweep file (YAML) names a base scenario and the scenario fields to vary::

    name: region_of_attraction
    base: ../paper/recover_phi_1.yaml        # relative to the sweep file
    set: {duration: 8.0}                      # optional fixed changes to the base
    vary:
      initial_state.phi:   {linspace: [-3.0, 3.0, 13]}      # grid: start, stop, count
      initial_state.omega: {values: [-20, 0, 20]}           # grid: explicit values
      plant.params.m:      {uniform: [0.7, 1.3], relative: true}   # random: factor of the base value
      disturbances[1].value: {normal: [0.1, 0.02]}          # random; also choice: [a, b, ...]
    samples: 50        # random draws (per grid combination), only with random fields
    seed: 1
    success: {recovery_time: {max: 7.0}}      # optional: a 'success' column from the metrics
    plot: {...}                               # optional: the study's plot (cosim.studies.plots)

Field paths are key paths into the scenario mapping (:mod:`fmikit.keypath`), list items as
``[i]`` (the form of the scenario's own error messages). Grids also take
``range: [start, stop, step]``. Each path is checked against the scenario schema when the
sweep is loaded, by validating the base scenario with a representative value at that path,
so a typo is a :class:`ScenarioError` naming ``vary.<path>`` and the sweep file.

Bounded work: the number of points (the product of the grid sizes times ``samples``) is
counted from the field specs before any value is generated and refused above
:data:`MAX_POINTS` (``load_sweep(..., max_points=N)``, ``quadcosim sweep --max-points N``);
every number of a field spec must be finite (NaN and inf are refused with the key path).
One ``vary`` entry is parsed by :mod:`cosim.studies.fields`.
"""

from __future__ import annotations

import copy
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field as PydanticField
from pydantic import PrivateAttr, ValidationError, ValidationInfo, field_validator, model_validator

from fmikit.errors import ScenarioError
from fmikit.keypath import fmt, get_path, set_path, split, valid_path
from fmikit.validation import CROSS_KEY, StrictModel, Text, cross_key, invalid, problems_of, short_repr

from .common import is_number
from .fields import Field, count_points, parse_field, representative
from .points import Point, generate_points

SWEEP_KEYS = ("name", "description", "base", "set", "vary", "samples", "seed", "success", "plot")
SUCCESS_BOUNDS = ("min", "max")
#: a sweep's name: one folder name (its default output folder is results/studies/<name>)
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,119}$")
#: the most points of one sweep unless ``max_points`` says otherwise (each point is a
#: co-simulation of about a second: 10^5 points are a day on two cores)
MAX_POINTS = 100_000


@dataclass
class Sweep:
    """A validated sweep: the base scenario mapping and the fields to vary."""

    name: str
    base: dict
    fields: tuple[Field, ...]
    samples: int = 1
    seed: int | None = None
    success: dict = field(default_factory=dict)  # metric -> {"min": v, "max": v}
    plot: dict | None = None
    description: str = ""
    source: str | None = None
    base_source: str | None = None

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(f.path for f in self.fields)

    @property
    def n_points(self) -> int:
        """The number of points, counted without generating them."""
        return count_points(self.fields, self.samples)

    def points(self, salt: str = "") -> list[Point]:
        return generate_points(self, salt)


def _load_yaml(path: Path):
    from cosim.scenario import read_yaml  # safe loader, duplicate keys rejected

    return read_yaml(path)


def validate_scenario(mapping, base_dir=None, copy: bool = True):
    """Validate a scenario mapping; return the config (ScenarioError on problems). ``copy=False``: the
    mapping is the caller's fresh copy (:func:`cosim.scenario.load_scenario`)."""
    from cosim.scenario import load_scenario

    return load_scenario(mapping, base_dir=base_dir, copy=copy)


def _config_value(config, path):
    node = config
    for part in split(path):
        if isinstance(part, int) or isinstance(node, (list, tuple, dict)):
            try:
                node = node[part]
                continue
            except (KeyError, IndexError, TypeError):
                return None
        node = getattr(node, part, None)
        if node is None:
            return None
    return node


def _strip_path(problem: str, path: str) -> str:
    """``"a.b: msg"`` for a problem of the scenario at the field's own path, else ``"a.b: <problem>"``."""
    canon = fmt(split(path))
    if problem.startswith(canon + ":"):
        return path + problem[len(canon):]
    return f"{path}: {problem}"


# ----------------------------------------------------------------- the sections
def _read(path_or_mapping, base_dir):
    """(data, source, base_dir) of a sweep file or mapping."""
    if isinstance(path_or_mapping, (str, os.PathLike)):
        p = Path(path_or_mapping)
        return _load_yaml(p), str(p), Path(base_dir) if base_dir is not None else p.parent
    return path_or_mapping, None, Path(base_dir) if base_dir is not None else Path.cwd()


class _SuccessBounds(StrictModel):
    min: Annotated[float, PydanticField(strict=True)] | None = None
    max: Annotated[float, PydanticField(strict=True)] | None = None

    @model_validator(mode="after")
    def _one(self):
        if self.min is None and self.max is None:
            raise invalid("expected a mapping with min and/or max")
        return self


def _whole(v, low: int) -> int:
    if not (isinstance(v, int) and not isinstance(v, bool) and v >= low):
        raise invalid(f"expected an integer >= {low}, got {short_repr(v)}")
    return v


class SweepFile(StrictModel):
    """A sweep file's keys and their types (:data:`SWEEP_KEYS`, unknown keys refused); its cross-key checks
    (the base scenario with ``set`` applied, each ``vary`` field against the scenario schema, samples and
    seed for random fields, the number of points, the plot) are the model validator :meth:`_cross_keys`,
    which needs ``base_dir`` (and ``source``, ``max_points``) in the validation context."""

    name: Any = None
    description: Text = ""
    base: Any = None
    set: Any = None
    vary: Any = None
    samples: Any = None
    seed: Any = None
    success: dict[str, _SuccessBounds] | None = None
    plot: Any = None
    _parts: dict = PrivateAttr(default_factory=dict)

    @field_validator("name")
    @classmethod
    def _folder_name(cls, v):
        if v is None:
            return v
        if not isinstance(v, str) or not v:
            raise invalid(f"expected a non-empty string, got {short_repr(v)}")
        if not SAFE_NAME.match(v):  # the default output folder is results/studies/<name>: never '..' or '/abs'
            raise invalid(f"{short_repr(v)} must be one folder name: letters, digits and _ . + - "
                          "(starting with a letter or digit, at most 120)")
        return v

    @field_validator("samples")
    @classmethod
    def _samples(cls, v):
        return v if v is None else _whole(v, 1)

    @field_validator("seed")
    @classmethod
    def _seed(cls, v):
        return v if v is None else _whole(v, 0)

    @model_validator(mode="after")
    def _cross_keys(self, info: ValidationInfo):
        ctx = info.context or {}
        parts, problems = _cross_key_parts(self.model_dump(exclude_unset=True), Path(ctx.get("base_dir", ".")),
                                           ctx.get("max_points", MAX_POINTS))
        if problems:
            raise cross_key(problems)
        self._parts = parts
        return self


def _default_name(source) -> str:
    """A sweep file's stem made one safe path component (its name when it gives none)."""
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", Path(source).stem).lstrip("_.+-")[:120] or "sweep"


def _raw_base(raw_base, base_dir, problems):
    """(base mapping or None, its source path or None)."""
    if raw_base is None:
        problems.append("base: required (path of the base scenario, relative to the sweep file)")
        return None, None
    if isinstance(raw_base, Mapping):
        return copy.deepcopy(dict(raw_base)), None
    if not isinstance(raw_base, str):
        problems.append(f"base: expected a scenario path or mapping, got {short_repr(raw_base)}")
        return None, None
    bp = Path(raw_base)
    if not bp.is_absolute():
        bp = base_dir / bp
    base = None
    try:
        base = _load_yaml(bp)
    except ScenarioError as e:
        problems.append(f"base: {bp}: {'; '.join(e.problems)}")
    if base is not None and not isinstance(base, Mapping):
        problems.append(f"base: {bp}: expected a scenario mapping, got {type(base).__name__}")
        base = None
    return base, str(bp)


def _base(data, base_dir, problems):
    """(base mapping with ``set`` applied or None, its source, its config, the scenario folder)."""
    base, base_source = _raw_base(data.get("base"), base_dir, problems)
    scen_dir = Path(base_source).parent if base_source else base_dir
    fixed = data.get("set", {}) or {}
    if not isinstance(fixed, Mapping):
        problems.append(f"set: expected a mapping of scenario key paths to values, got {short_repr(fixed)}")
        fixed = {}
    for path, value in fixed.items():
        if not valid_path(path):
            problems.append(f"set: bad key path {path!r} (expected e.g. controller.model.m)")
        elif base is not None:
            try:
                base = set_path(base, path, value)
            except ScenarioError as e:
                problems.extend(f"set.{path}: {p}" for p in e.problems)
    config = None
    if base is not None:
        try:
            config = validate_scenario(base, scen_dir)
        except ScenarioError as e:
            problems.extend(f"base: {p}" for p in e.problems)
            base = None
    return base, base_source, config, scen_dir


def _fields(data, base, base_config, problems, max_points=MAX_POINTS):
    fields_ = []
    vary = data.get("vary")
    if not isinstance(vary, Mapping) or not vary:
        problems.append(f"vary: expected a mapping of scenario key paths to value specs, got {short_repr(vary)}")
        vary = {}
    for path, spec in vary.items():
        where = f"vary.{path}"
        if not valid_path(path):
            problems.append(f"vary: bad key path {path!r} (expected e.g. initial_state.phi or "
                            "disturbances[0].value)")
            continue
        f = parse_field(path, spec, problems, where, max_points)
        if f is None:
            continue
        if f.relative:
            bv = get_path(base, path, None) if base is not None else None
            if bv is None and base_config is not None:
                bv = _config_value(base_config, path)
            if base is not None and not is_number(bv):
                problems.append(f"{where}.relative: needs a numeric base value at {path}, got {short_repr(bv)}")
                continue
            f = Field(**{**f.__dict__, "base_value": float(bv) if bv is not None else None})
        fields_.append(f)
    return fields_


def _samples_seed(data, has_random, problems):
    """(samples, seed) with the checks that involve the fields (their types are :class:`SweepFile`'s)."""
    samples, seed = data.get("samples"), data.get("seed")
    samples = samples if isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1 else None
    seed = seed if isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0 else None
    if samples is None:
        if has_random and data.get("samples") is None:
            problems.append("samples: required with random fields (uniform/normal/choice)")
        samples = 1
    elif not has_random and samples != 1:
        problems.append(f"samples: {samples} given but no field is random (use uniform/normal/choice)")
    if has_random and seed is None and "seed" not in data:
        problems.append("seed: required with random fields (the sweep must be reproducible)")
    return samples, seed


def _check_paths(base, fields_, scen_dir, problems):
    """Each varied path against the scenario schema, with a representative value."""
    for f in fields_:
        value = representative(f)
        if f.relative and f.base_value is not None and is_number(value):
            value = value * f.base_value
        try:
            validate_scenario(set_path(base, f.path, value), scen_dir)
        except ScenarioError as e:
            problems.extend(f"vary.{_strip_path(p, f.path)}" for p in e.problems)


def _count_problem(fields_, samples, max_points) -> list[str]:
    n = count_points(fields_, samples)
    if n <= max_points:
        return []
    sizes = [f"{len(f.values)} ({f.path})" for f in fields_ if f.kind == "grid"]
    if any(f.kind == "random" for f in fields_):
        sizes.append(f"{samples} (samples)")
    key = "samples" if any(f.kind == "random" for f in fields_) else "vary"
    return [f"{key}: {' x '.join(sizes)} = {n} points, above the limit of {max_points} points "
            "(raise it with --max-points)"]


def _cross_key_parts(data: Mapping, base_dir: Path, max_points: int) -> tuple[dict, list[str]]:
    """The parts of a sweep that involve more than one key (the base with ``set``, the fields, samples and
    seed, the count, the plot, each path against the schema) and their problems; tolerant of keys whose
    structure is invalid (their own messages come from :class:`SweepFile`)."""
    problems: list[str] = []
    base, base_source, base_config, scen_dir = _base(data, base_dir, problems)
    fields_ = _fields(data, base, base_config, problems, max_points)
    samples, seed = _samples_seed(data, any(f.kind == "random" for f in fields_), problems)
    problems.extend(_count_problem(fields_, samples, max_points))
    plot = data.get("plot")
    if plot is not None:
        from .plots import check_plot

        problems.extend(check_plot(plot, [f.path for f in fields_]))
    if base is not None:
        _check_paths(base, fields_, scen_dir, problems)
    return {"base": base, "base_source": base_source, "fields": tuple(fields_), "samples": samples,
            "seed": seed}, problems


def load_sweep(path_or_mapping, base_dir=None, max_points: int = MAX_POINTS) -> Sweep:
    """Load and validate a sweep (a YAML file or a mapping, :class:`SweepFile`); every problem listed at once.

    More than ``max_points`` points (counted before any is generated) is a problem.

    A mapping's ``base`` may itself be a scenario mapping instead of a path; relative paths
    are resolved against ``base_dir`` (default: the sweep file's folder, or the cwd).
    """
    data, source, base_dir = _read(path_or_mapping, base_dir)
    if not isinstance(data, Mapping):
        raise ScenarioError(f"(top): expected a mapping of {', '.join(SWEEP_KEYS)}, got {type(data).__name__}",
                            source=source)
    problems = []
    if data.get("name") is None and not source:  # (a file's name defaults to its stem)
        problems.append("name: expected a non-empty string, got None")
    try:
        sweep = SweepFile.model_validate(data, context={"base_dir": base_dir, "max_points": max_points})
    except ValidationError as e:
        sweep = None
        problems += problems_of(e, data, SweepFile)
        if not any(err["type"] == CROSS_KEY for err in e.errors()):
            # the structure is invalid somewhere: the cross-key problems too, so that all come at once
            problems += [p for p in _cross_key_parts(data, base_dir, max_points)[1] if p not in problems]
    if problems:
        raise ScenarioError(problems, source=source)
    parts = sweep._parts
    name = data.get("name") or (_default_name(source) if source else "sweep")
    return Sweep(name=name, base=parts["base"], fields=parts["fields"], samples=parts["samples"],
                 seed=parts["seed"], success={k: dict(v) for k, v in (data.get("success") or {}).items()},
                 plot=data.get("plot"), description=sweep.description, source=source,
                 base_source=parts["base_source"])
