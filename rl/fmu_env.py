"""A Gymnasium environment over any FMI 2.0 co-simulation FMU, configured by its variable names.

:class:`FMUEnv` steps one FMU instance for its whole life (:class:`FMUSession`): value references
are resolved once, the inputs and observations go through the pre-allocated buffers of
:class:`fmu_plant.runtime.FMUInstance`, and an episode starts by, in this order of preference,

* ``restore``: ``fmi2SetFMUstate`` of the state saved right after the first initialisation, when
  the FMU can get and set its state and the episode's start values equal the saved ones (tunable
  parameters that differ are then set after the restore);
* ``reset``: ``fmi2Reset`` and initialisation with the episode's start values;
* ``reinstantiate``: a new instance (only when ``fmi2Reset`` fails, or forced), counted. After a
  failed ``fmi2Reset`` every later episode re-instantiates (the saved state went with the old instance).

``info`` of every reset names the way taken (``info["fmu_reset"]``) and the counts so far
(``info["fmu_resets"]``). Example::

    env = FMUEnv("Pendulum.fmu", actions=[{"name": "u", "low": -2, "high": 2, "normalized": True}],
                 observations=["theta", "omega"], step_size=0.01, steps_per_action=5, episode_time=5.0,
                 start_values=lambda rng: {"theta0": rng.uniform(-1, 1)},
                 reward=lambda obs, a, info: -float(obs[0] - 0.5) ** 2)
    env = FMUEnv(config="pendulum.yaml")     # the same without code (rl.fmu_env_config)

A task on top of FMUEnv (:class:`rl.env.PlanarQuadrotorEnv`) overrides the hooks
:meth:`FMUEnv.episode_start_values`, :meth:`FMUEnv.action_to_inputs`, :meth:`FMUEnv.observe`,
:meth:`FMUEnv.step_info`, :meth:`FMUEnv.step_reward`, :meth:`FMUEnv.is_terminated` and
:meth:`FMUEnv.end_info`.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import EnvConfigError
from .fmu_env_config import ActionVariable, ObservationVariable, StartSampler, parse_list, read_config

FMU_ENV_ID = "quadcosim/FMU-v0"
RESET_MODES = ("auto", "restore", "reset", "reinstantiate")
_isfinite = math.isfinite
_MISSING = object()


def _start_of(v):
    """The declared start value of a model variable as a Python value (None when it has none)."""
    s = v.start
    if s is None:
        return None
    try:
        if v.type in ("Real", "Float64"):  # Float64: an FMI 3.0 FMU
            return float(s)
        if v.type in ("Integer", "Enumeration"):
            return int(s)
        if v.type == "Boolean":
            return s in (True, "true", "1", 1)
    except (TypeError, ValueError):
        return None
    return s


def check_variables(md, inputs=(), observations=(), start_names=(), where="FMU") -> None:
    """Check variable names against a model description; an EnvConfigError naming the first bad one."""
    variables = {v.name: v for v in md.modelVariables}

    def get(name, role):
        v = variables.get(name)
        if v is None:
            close = [n for n in variables if n.lower() == str(name).lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise EnvConfigError(f"{role} {name!r}: {where} has no variable of that name{hint}; its variables: "
                                 f"{', '.join(list(variables)[:40])}")
        return v

    for name in inputs:
        v = get(name, "action")
        if v.causality != "input":
            what = {"parameter": "a parameter", "calculatedParameter": "a calculated parameter",
                    "output": "an output", "local": "a local variable"}.get(v.causality, v.causality)
            hint = " (set it per episode in start_values)" if v.causality == "parameter" else ""
            raise EnvConfigError(f"action {name!r}: is {what} of {where}, not an input{hint}")
        if v.type not in ("Real", "Float64"):
            raise EnvConfigError(f"action {name!r}: is a {v.type} input; actions set Real inputs")
    for name in observations:
        v = get(name, "observation")
        if v.type not in ("Real", "Float64"):
            raise EnvConfigError(f"observation {name!r}: is a {v.type} variable; observations read Real variables")
    for name in start_names:
        v = get(name, "start value")
        if v.variability == "constant":
            raise EnvConfigError(f"start value {name!r}: is a constant of {where}; it cannot be set")
        settable = v.causality in ("parameter", "input") or v.initial in ("exact", "approx")
        if not settable:
            raise EnvConfigError(f"start value {name!r}: is {v.causality} with initial={v.initial or 'calculated'} "
                                 f"in {where}; only parameters, inputs and variables with a start value can be set")


class FMUSession:
    """One FMU instance over many episodes (see the module docstring for the reset ways).

    ``start(values)`` begins an episode with those start values (merged over ``base``) and returns
    (the output values, the way taken); ``step(inputs, t, h)`` is one doStep.
    """

    kind = "fmu"

    def __init__(self, path, inputs, outputs, base=None, reset_mode="auto", instance_name="fmu_env",
                 start_time=0.0, md=None):
        from fmu_plant.archive import ArchiveError, read_model_description, safe_extract
        from fmu_plant.runtime import FMUInstance

        if reset_mode not in RESET_MODES:
            raise EnvConfigError(f"reset_mode: expected one of {', '.join(RESET_MODES)}, got {reset_mode!r}")
        path = Path(path)
        if not path.exists():
            raise EnvConfigError(f"fmu_path: {path}: no such FMU")
        try:
            self.md = md if md is not None else read_model_description(path)
        except ArchiveError as e:
            raise EnvConfigError(f"fmu_path: {e}") from None
        if self.md.coSimulation is None:
            raise EnvConfigError(f"fmu_path: {path} does not support co-simulation")
        if self.md.fmiVersion not in ("2.0", "3.0"):
            raise EnvConfigError(f"fmu_path: {path} is an FMI {self.md.fmiVersion} FMU; FMUEnv runs FMI 2.0 "
                                 "and 3.0 co-simulation FMUs")
        self.path = path
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.can_restore = bool(self.md.coSimulation.canGetAndSetFMUstate)
        if reset_mode == "restore" and not self.can_restore:
            raise EnvConfigError(f"reset_mode: 'restore' but {path.name} cannot get and set its FMU state "
                                 "(canGetAndSetFMUstate is false)")
        self.mode = ("restore" if self.can_restore else "reset") if reset_mode == "auto" else reset_mode
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        self.base = dict(base or {})
        self.start_time = float(start_time)
        self.instance_name = instance_name
        self.counts = {"restore": 0, "reset": 0, "reinstantiate": 0}
        self.reset_failure = None  # why fmi2Reset was given up, if it was
        self._dir = None
        try:
            self._dir = safe_extract(path, kind="fmu") if not path.is_dir() else None
        except ArchiveError as e:
            raise EnvConfigError(f"fmu_path: {e}") from None
        self._new_instance = lambda params: FMUInstance(
            path, instance_name=instance_name, inputs=self.inputs, outputs=self.outputs, parameters=params,
            start_time=self.start_time, unzip_dir=self._dir)
        self.fmu = None
        self.snapshot = None
        try:
            self.fmu = self._new_instance(self.base)
            if self.mode == "restore":
                self.snapshot = self.fmu.get_state()
        except BaseException:
            self.close()
            raise
        # the start values held in the saved state: the base, else the FMU's declared start
        self._snap_values = {n: _start_of(v) for n, v in self.variables.items()}
        self._snap_values.update(self.base)
        self._tunable = {n for n, v in self.variables.items() if v.variability == "tunable"}

    def start(self, values: Mapping):
        """Begin an episode with start ``values`` (over the base); (outputs, way taken)."""
        del self.fmu.log[:]  # the FMU's log messages are kept for one episode (a chatty FMU cannot fill memory)
        for name, v in values.items():
            self._check_value(name, v)
        if self.mode == "restore":
            snap = self._snap_values
            diff = {k: v for k, v in values.items() if snap.get(k, _MISSING) != v}
            if all(k in self._tunable for k in diff):
                self.fmu.set_state(self.snapshot, time=self.start_time)
                if diff:
                    self.fmu.set(diff)
                self.counts["restore"] += 1
                return self.fmu.outputs(), "restore"
        full = {**self.base, **values}
        if self.mode != "reinstantiate":
            from fmpy.fmi1 import FMICallException

            try:
                self.fmu.slave.reset()  # fmi2Reset (fmpy raises on a status above warning)
            except FMICallException as e:
                self.reset_failure = f"fmi2Reset returned status {e.status}: {self.fmu.last_message()}"
                self._drop_snapshot()
                self.mode = "reinstantiate"  # from now on: fmi2Reset does not work with this FMU
            else:
                self.fmu.initialize(full, self.start_time)
                self.counts["reset"] += 1
                return self.fmu.outputs(), "reset"
        self.fmu.close()
        self.fmu = None
        self.fmu = self._new_instance(full)
        self.counts["reinstantiate"] += 1
        return self.fmu.outputs(), "reinstantiate"

    def _check_value(self, name, v):
        var = self.variables.get(name)
        if var is None:
            raise EnvConfigError(f"start value {name!r}: {self.path.name} has no variable of that name")
        t = var.type
        ok = (isinstance(v, str) if t == "String" else isinstance(v, (bool, np.bool_)) if t == "Boolean" else
              isinstance(v, (int, np.integer)) and not isinstance(v, bool) if t in ("Integer", "Enumeration") else
              isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and _isfinite(v))
        if not ok:
            raise EnvConfigError(f"start value {name!r}: expected a {'finite ' if t == 'Real' else ''}{t} value "
                                 f"for {self.path.name}, got {v!r}")

    def _drop_snapshot(self):
        if self.snapshot is not None and self.fmu is not None:
            try:
                self.fmu.free_state(self.snapshot)
            except Exception:
                pass
        self.snapshot = None

    def step(self, inputs, t, h):
        return self.fmu.step(inputs, t, h)

    def close(self):
        if getattr(self, "fmu", None) is not None:
            self._drop_snapshot()
            fmu, self.fmu = self.fmu, None
            fmu.close()
        if getattr(self, "_dir", None):
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


class FMUEnv(gym.Env):
    """A Gymnasium env over an FMI 2.0 co-simulation FMU (see the module docstring).

    Args:
        fmu_path: the .fmu file (or an extracted folder)
        actions: :class:`ActionVariable` or mappings ``{name, low, high, normalized}``: the FMU inputs
            set from the action (finite bounds; actions are clipped to them)
        observations: names (or ``{name, low, high}``) of the Real variables observed after each step
        step_size: communication step (s); default the FMU's default experiment step
        steps_per_action: doSteps per :meth:`step`, the action held
        episode_time: truncation after this time (s; a whole number of actions); None: never
        start_values: start values set before initialisation per episode: a mapping (fixed values or
            distributions, :class:`rl.fmu_env_config.StartSampler`) or a callable ``f(np_random)`` ->
            mapping; ``reset(options={"start_values": {...}})`` overrides names for one episode
        base_start_values: start values of every episode and of the saved state (default: none)
        reward, terminated: callables of (observation, action, info); default 0 and never. An object
            with ``bind(observation_names, action_names)`` is bound once; one with ``penalty`` has it
            subtracted on termination
        reset_mode: "auto" (restore if the FMU can, else reset), "restore", "reset", "reinstantiate"
        config: a YAML file or mapping of these settings (:mod:`rl.fmu_env_config`); keyword
            arguments given as well override it
        inputs: FMU input names set every step when they are not the actions (a task overriding
            :meth:`action_to_inputs`)
        plant: an object with ``start(values)``, ``step(inputs, t, h)`` and ``close()`` standing in
            for the FMU (benchmarks of the FMU boundary)
    """

    metadata = {"render_modes": []}

    def __init__(self, fmu_path=None, *, actions=None, observations=None, step_size=None, steps_per_action=None,
                 episode_time=None, start_values=None, base_start_values=None, reward=None, terminated=None,
                 reset_mode=None, instance_name=None, start_time=None, config=None, inputs=None, plant=None):
        super().__init__()
        given = {k: v for k, v in dict(
            fmu_path=fmu_path, actions=actions, observations=observations, step_size=step_size,
            steps_per_action=steps_per_action, episode_time=episode_time, start_values=start_values,
            reward=reward, terminated=terminated, reset_mode=reset_mode, instance_name=instance_name,
            start_time=start_time).items() if v is not None}
        if config is not None:
            kw, _ = read_config(config)
            kw.update(given)
            given = kw
        self._setup(inputs=inputs, plant=plant, base_start_values=base_start_values, **given)

    # ---------------------------------------------------------------- setup
    def _setup(self, fmu_path=None, actions=(), observations=(), step_size=None, steps_per_action=1,
               episode_time=None, start_values=None, base_start_values=None, reward=None, terminated=None,
               reset_mode="auto", instance_name="fmu_env", start_time=0.0, inputs=None, plant=None):
        self.plant = None
        self.action_vars = parse_list(actions or (), ActionVariable, "actions")
        self.observation_vars = parse_list(observations or (), ObservationVariable, "observations")
        self.action_names = tuple(v.name for v in self.action_vars)
        self.observation_names = tuple(v.name for v in self.observation_vars)
        self.input_names = tuple(inputs) if inputs is not None else self.action_names
        if not self.observation_names:
            raise EnvConfigError("observations: give at least one variable to observe")
        if inputs is None and not self.action_vars:
            raise EnvConfigError("actions: give at least one input variable to act on")
        if isinstance(steps_per_action, bool) or not isinstance(steps_per_action, int) or steps_per_action < 1:
            raise EnvConfigError(f"steps_per_action: must be a whole number >= 1, got {steps_per_action!r}")
        self.steps_per_action = steps_per_action
        self.start_time = _finite_or_error("start_time", start_time)
        if isinstance(start_values, Mapping):
            start_values = StartSampler(start_values)
        if start_values is not None and not callable(start_values):
            raise EnvConfigError(f"start_values: expected a mapping or a callable f(np_random), got {start_values!r}")
        self._start_values = start_values
        for key, fn in (("reward", reward), ("terminated", terminated)):
            if fn is not None and not callable(fn):
                raise EnvConfigError(f"{key}: expected a callable of (observation, action, info), got {fn!r}")
        self._reward_fn, self._terminated_fn = reward, terminated
        self._penalty = float(getattr(terminated, "penalty", 0.0) or 0.0)
        self.base_start_values = dict(base_start_values or {})

        md = None
        if plant is None:
            if fmu_path is None:
                raise EnvConfigError("fmu_path: no FMU given")
            from fmu_plant.archive import ArchiveError, read_model_description

            if not Path(fmu_path).exists():
                raise EnvConfigError(f"fmu_path: {fmu_path}: no such FMU")
            try:
                md = read_model_description(fmu_path)
            except ArchiveError as e:
                raise EnvConfigError(f"fmu_path: {e}") from None
            names = tuple(getattr(start_values, "names", ()))
            check_variables(md, self.input_names, self.observation_names, (*self.base_start_values, *names),
                            where=Path(fmu_path).name)
            if step_size is None:
                de = md.defaultExperiment
                step_size = float(de.stepSize) if de is not None and de.stepSize is not None else None
                if step_size is None:
                    raise EnvConfigError(f"step_size: not given and {Path(fmu_path).name} has no default step")
        self.step_size = _finite_or_error("step_size", step_size)
        if self.step_size <= 0:
            raise EnvConfigError(f"step_size: must be > 0, got {step_size!r}")
        self.action_time = self.step_size * self.steps_per_action
        if episode_time is None:
            self.max_actions = None
        else:
            et = _finite_or_error("episode_time", episode_time)
            n = round(et / self.action_time)
            if et <= 0 or abs(n * self.action_time - et) > 1e-9 * max(1.0, et):
                raise EnvConfigError(f"episode_time: {episode_time!r} s is not a positive whole number of actions "
                                     f"of {self.action_time!r} s")
            self.max_actions = int(n)
        self.episode_time = episode_time
        for fn in (reward, terminated):
            if hasattr(fn, "bind"):
                fn.bind(self.observation_names, self.action_names)

        if self.action_vars:
            norm = [v.normalized for v in self.action_vars]
            self._act_low = np.array([v.low for v in self.action_vars])
            self._act_high = np.array([v.high for v in self.action_vars])
            self._act_norm = np.array(norm)
            self._act_map = tuple((v.low, v.high, v.normalized) for v in self.action_vars)
            self._n_act = len(self.action_vars)
            self.action_space = spaces.Box(np.where(norm, -1.0, self._act_low).astype(np.float32),
                                           np.where(norm, 1.0, self._act_high).astype(np.float32), dtype=np.float32)
        self.observation_space = spaces.Box(
            np.array([v.low for v in self.observation_vars], dtype=np.float32),
            np.array([v.high for v in self.observation_vars], dtype=np.float32), dtype=np.float32)
        self.plant = plant if plant is not None else FMUSession(
            fmu_path, self.input_names, self.observation_names, self.base_start_values,
            reset_mode=reset_mode, instance_name=instance_name, start_time=self.start_time, md=md)
        self.fmu_path = fmu_path
        self.t = self.start_time
        self.steps = 0          # communication steps in this episode
        self.actions_taken = 0  # env.step calls in this episode
        self.values = None
        self.last_reset = None

    # ----------------------------------------------------------------- hooks
    def episode_start_values(self, options: dict) -> dict:
        """The start values of a new episode (drawn from ``self.np_random``)."""
        values = dict(self._start_values(self.np_random)) if self._start_values is not None else {}
        extra = options.pop("start_values", None)
        if extra is not None:
            if not isinstance(extra, Mapping):
                raise EnvConfigError(f"reset options: 'start_values' must be a mapping, got {extra!r}")
            if self.fmu_path is not None and isinstance(self.plant, FMUSession):
                check_variables(self.plant.md, start_names=tuple(extra), where=Path(self.fmu_path).name)
            values.update(extra)
        if options:
            raise EnvConfigError(f"reset options: unknown key(s) {', '.join(sorted(options))}")
        return values

    def action_to_inputs(self, action):
        """(the checked action as float64, the FMU input values): clipped to the bounds, scaled when
        normalized. The first is what reward and termination get."""
        a = np.asarray(action, dtype=np.float64).reshape(self._n_act)
        inputs = []
        for x, (lo, hi, norm) in zip(a.tolist(), self._act_map):
            if not _isfinite(x):
                raise EnvConfigError(f"action: must be finite, got {action!r}")
            if norm:
                x = lo + ((-1.0 if x < -1.0 else 1.0 if x > 1.0 else x) + 1.0) * 0.5 * (hi - lo)
            inputs.append(lo if x < lo else hi if x > hi else x)
        return a, inputs

    def observe(self, values, action=None) -> np.ndarray:
        """The observation from the FMU's values (``action``: the step's action, None at reset)."""
        return np.array(values, dtype=np.float32)

    def step_info(self) -> dict:
        return {"t": self.t}

    def step_reward(self, obs, action, info, terminated: bool) -> float:
        r = float(self._reward_fn(obs, action, info)) if self._reward_fn is not None else 0.0
        return r - self._penalty if terminated else r

    def is_terminated(self, obs, action, info) -> bool:
        return bool(self._terminated_fn(obs, action, info)) if self._terminated_fn is not None else False

    def end_info(self, info: dict, terminated: bool, truncated: bool) -> None:
        """Add to the info of an episode's last step."""

    # ------------------------------------------------------------ gym API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        values = self.episode_start_values(dict(options or {}))
        out, how = self.plant.start(values)
        self.last_reset = how
        self.values = out
        self.t = self.start_time
        self.steps = 0
        self.actions_taken = 0
        obs = self.observe(out)
        info = self.step_info()
        info["fmu_reset"] = how
        info["fmu_resets"] = dict(getattr(self.plant, "counts", {}))
        return obs, info

    def step(self, action):
        a, inputs = self.action_to_inputs(action)
        h, t0, plant = self.step_size, self.start_time, self.plant
        for _ in range(self.steps_per_action):
            out = plant.step(inputs, self.t, h)
            self.steps += 1
            self.t = t0 + self.steps * h
        self.actions_taken += 1
        self.values = out
        obs = self.observe(out, a)
        info = self.step_info()
        terminated = bool(self.is_terminated(obs, a, info))
        truncated = (not terminated) and self.max_actions is not None and self.actions_taken >= self.max_actions
        r = self.step_reward(obs, a, info, terminated)
        if terminated or truncated:
            self.end_info(info, terminated, truncated)
        return obs, float(r), terminated, truncated, info

    def close(self):
        plant = getattr(self, "plant", None)
        if plant is not None:
            plant.close()
            self.plant = None

    @classmethod
    def from_yaml(cls, path, **overrides) -> FMUEnv:
        """An FMUEnv from a YAML file (:mod:`rl.fmu_env_config`); keyword arguments override it."""
        return cls(config=path, **overrides)


def _finite_or_error(key, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
        raise EnvConfigError(f"{key}: must be a finite number, got {v!r}")
    return float(v)


__all__ = ["FMU_ENV_ID", "FMUEnv", "FMUSession", "check_variables"]
