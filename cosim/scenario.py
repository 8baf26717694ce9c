"""Scenario files: YAML (safe loader) -> one validated, frozen configuration object.

``load_scenario(path_or_mapping)`` returns a :class:`Scenario` or raises
:class:`~fmikit.errors.ScenarioError` listing *every* problem found, each as
``key.path: message`` (list items as ``disturbances[1].value``), with the file name.
Structural problems (unknown keys, wrong types, out-of-range values) come from the
pydantic models of :mod:`cosim.schema` (``extra='forbid'``, numbers strict and finite),
worded by :mod:`fmikit.validation`; the consistency checks of
:mod:`cosim.scenario_checks` (steps that are not multiples of the communication step, key
combinations that do not fit the controller type, missing files, unknown signal names) run
on the raw mapping as well, so that they are reported together with the structural ones.
The schema's names are re-exported here. Files are read by :func:`cosim.safe_yaml.read_yaml`
(bounded size, depth and alias expansion, UTF-8 only), and a run's work is bounded in the checks
(steps, recorded values, plant sub-steps): the limits are listed in docs/security.md.

A minimal scenario::

    name: step_xy
    duration: 10.0
    controller: {type: pd}
    setpoint: {x: 1.0, y: 1.0}

Keys (defaults in brackets): ``name``, ``description``; ``plant``: ``kind`` (fmu | linear
[fmu]), ``fmu`` (python | native [python], kind fmu only), ``fmi`` (2 | 3 [2]: 3 is the native
FMI 3.0 FMU, fmu native only), ``params`` (m, g, L, J [paper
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
import functools
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import PrivateAttr, ValidationError

from fmikit.errors import ScenarioError
from fmikit.keypath import apply_values
from fmikit.validation import message
from fmu_plant.core.params import PlantParams

from .controller_kinds import setpoint_kinds
from .safe_yaml import read_yaml
from .scenario_checks import consistency_problems, ratio
from .schema import (
    ACTUATOR_SIGNALS,
    PLANT_INPUT_SIGNALS,
    SETPOINT_SIGNALS,
    STATE_SIGNALS,
    ControllerConfig,
    MetricsConfig,
    Name,
    OutputConfig,
    PlantConfig,
    Pos,
    SetpointConfig,
    SourceConfig,
    StateConfig,
    StrictModel,
    Text,
)

#: the schema's names used beside the loader are re-exported (``from cosim.scenario import STATE_SIGNALS``)
__all__ = ["STATE_SIGNALS", "Scenario", "check_scenario", "load_scenario", "read_yaml"]


# --------------------------------------------------------------- scenario
@functools.lru_cache(maxsize=256)
def _folder(text: str) -> Path:
    """The Path of a scenario's folder (paths are immutable: one per folder text)."""
    return Path(text)


class Scenario(StrictModel):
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
    # (both read the private values' dict directly: an attribute read of a private value goes through
    # pydantic's __getattr__, ~50x slower, and a sweep point reads them several times per run)
    @property
    def source(self) -> str | None:
        """The file the scenario was read from (None for a mapping)."""
        return self.__pydantic_private__["_source"]

    @property
    def base_dir(self) -> Path:
        """Folder relative paths (tables, policies) are resolved from."""
        return _folder(self.__pydantic_private__["_base_dir"] or ".")

    def resolve(self, path: str) -> Path:
        p = Path(path)
        return p if p.is_absolute() else self.base_dir / p

    def plant_params(self) -> PlantParams:
        return PlantParams(**self.plant.params.model_dump())

    @property
    def n_steps(self) -> int:
        return ratio(self.duration, self.communication_step)

    @property
    def sample_period(self) -> float:
        sp = getattr(self.controller, "sample_period", None)
        return self.communication_step if sp is None else sp

    @property
    def record_every(self) -> int:
        ri = self.output.record_interval
        return 1 if ri is None else ratio(ri, self.communication_step)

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
        if self.setpoint is not None or self.controller.type in setpoint_kinds():
            names += SETPOINT_SIGNALS
        if getattr(self.controller, "motor_limits", None) is not None:
            names += ACTUATOR_SIGNALS
        return tuple(names)

    def to_dict(self) -> dict:
        """Only the keys that were given (defaults omitted): loads back to the same scenario."""
        return self.model_dump(mode="json", exclude_unset=True)

    def with_changes(self, changes: Mapping[str, Any]) -> Scenario:
        """A new validated scenario with key-path changes (:mod:`fmikit.keypath`), e.g.
        ``{"controller.gains.kp_x": 3.0, "disturbances[0].value": 0.1}``."""
        try:
            data = apply_values(self.to_dict(), changes)
        except ScenarioError as e:
            raise ScenarioError(e.problems, self.source) from None
        return load_scenario(data, base_dir=self._base_dir, source=self.source)


def rebuild_scenario_model() -> None:
    """Rebuild :class:`Scenario` with the controller union of the registry as it is now (a kind added by
    :func:`cosim.blocks.register_controller`)."""
    from .controller_kinds import controller_union

    Scenario.model_fields["controller"].annotation = controller_union()
    Scenario.model_rebuild(force=True)


# ------------------------------------------------------------- loading
def read_input(path_or_mapping, base_dir=None, source=None, what="scenario", caller="load_scenario",
               copy_mapping=True):
    """(raw mapping, folder relative paths are read from, source file name) of a YAML file (read by
    :func:`cosim.safe_yaml.read_yaml`) or a mapping (deep-copied unless ``copy_mapping`` is false; relative
    paths from ``base_dir`` or the current folder); a :class:`ScenarioError` when it is empty or not a mapping."""
    if isinstance(path_or_mapping, Mapping):
        raw = copy.deepcopy(dict(path_or_mapping)) if copy_mapping else path_or_mapping
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    elif isinstance(path_or_mapping, (str, os.PathLike)):
        path = Path(path_or_mapping)
        source = str(path)
        raw = read_yaml(path)
        base = Path(base_dir) if base_dir is not None else path.resolve().parent
        if raw is None:
            raise ScenarioError([f"the file is empty (expected a mapping of {what} keys)"], source)
    else:
        raise TypeError(f"{caller}: expected a path or a mapping, got {type(path_or_mapping).__name__}")
    if not isinstance(raw, Mapping):
        raise ScenarioError([f"(top level): expected a mapping of {what} keys, got {type(raw).__name__}"], source)
    return raw, base, source


def other_file_kind(raw) -> str | None:
    """The one message for a file of another kind given as a scenario (a sweep file, an FMUEnv config), else
    None: the newcomer gets the command to use, not one unknown-key error per key."""
    keys = set(raw) if isinstance(raw, dict) else set()
    if {"vary", "base"} & keys and not {"controller", "plant", "duration"} & keys:
        return "this is a sweep file (it has " + ", ".join(sorted({"base", "vary", "set", "samples"} & keys)) + \
            "): run it with `quadcosim sweep FILE`"
    if {"actions", "observations"} <= keys:
        return "this is an FMUEnv config (actions, observations): load it with rl.FMUEnv(config=FILE)"
    return None


def load_scenario(path_or_mapping, base_dir=None, source=None, *, copy: bool = True) -> Scenario:
    """Validate a scenario file (YAML) or mapping; return a frozen :class:`Scenario`.

    ``copy=False``: the mapping is the caller's own fresh copy, used for nothing else (a sweep point's, made by
    :func:`fmikit.keypath.apply_values`), so it is not deep-copied a second time (~0.1 ms of a point).

    Raises:
        ScenarioError: every problem found, each with its key path, and the file name
    """
    if isinstance(path_or_mapping, Scenario):
        return path_or_mapping
    raw, base, source = read_input(path_or_mapping, base_dir, source, "scenario", "load_scenario", copy)
    if raw.get("kind") == "system":
        raise ScenarioError(["kind: 'system' makes this a system file: load it with cosim.system.load_system "
                             "(quadcosim check and run take both kinds)"], source)
    kind = other_file_kind(raw)
    if kind:
        raise ScenarioError([kind], source)
    problems = []
    scenario = None
    try:
        scenario = Scenario.model_validate(raw)
    except ValidationError as e:
        problems += [message(err, raw, Scenario) for err in e.errors()]
    problems += [p for p in consistency_problems(raw, base) if p not in problems]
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
