"""A Gymnasium environment over any FMI 2.0 co-simulation FMU, configured by its variable names.

:class:`FMUEnv` steps one FMU instance for its whole life (:class:`FMUSession`): value references
are resolved once, the inputs and observations go through the pre-allocated buffers of
:class:`fmikit.runtime.FMUInstance`, and an episode starts by, in this order of preference,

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
from collections.abc import Mapping
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import EnvConfigError
from .fmu_env_config import (
    ActionVariable,
    ObservationVariable,
    StartSampler,
    check_timing,
    parse_list,
    read_config,
)
from .fmu_session import FMUSession, check_variables

FMU_ENV_ID = "quadcosim/FMU-v0"
_isfinite = math.isfinite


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
        base_start_values: start values of every episode and of the saved state (default: none): an
            episode whose start values are these (and the FMU's declared ones) restores the saved state
            instead of a reset (see :mod:`rl.fmu_session`: restoring is checked once, and given up with a
            warning for an FMU whose FMU state does not hold all of its state)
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
            base_start_values=base_start_values, reward=reward, terminated=terminated, reset_mode=reset_mode,
            instance_name=instance_name, start_time=start_time).items() if v is not None}
        if config is not None:
            kw, _ = read_config(config)
            kw.update(given)
            given = kw
        self._setup(inputs=inputs, plant=plant, **given)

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
            md, step_size = self._read_fmu(fmu_path, step_size, start_values)
        self._set_timing(step_size, episode_time)
        for fn in (reward, terminated):
            if hasattr(fn, "bind"):
                fn.bind(self.observation_names, self.action_names)
        self._set_spaces()
        self.plant = plant if plant is not None else FMUSession(
            fmu_path, self.input_names, self.observation_names, self.base_start_values,
            reset_mode=reset_mode, instance_name=instance_name, start_time=self.start_time, md=md,
            probe_step=self.step_size)
        self.fmu_path = fmu_path
        self.t = self.start_time
        self.steps = 0          # communication steps in this episode
        self.actions_taken = 0  # env.step calls in this episode
        self.values = None
        self.last_reset = None

    def _read_fmu(self, fmu_path, step_size, start_values):
        """(model description, step size) of the FMU, its variables checked (EnvConfigError otherwise)."""
        if fmu_path is None:
            raise EnvConfigError("fmu_path: no FMU given")
        from fmikit.archive import ArchiveError, read_model_description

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
        return md, step_size

    def _set_timing(self, step_size, episode_time):
        """The communication step, the time of one action and the actions of an episode, checked."""
        self.step_size = _finite_or_error("step_size", step_size)
        if self.step_size <= 0:
            raise EnvConfigError(f"step_size: must be > 0, got {step_size!r}")
        check_timing(self.step_size, self.steps_per_action, self.start_time)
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

    def _set_spaces(self):
        """The action mapping (normalised to [-1, 1] or not) and both spaces."""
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
        return self.end_step(a, out)

    def end_step(self, a, out):
        """The rest of :meth:`step` once the FMU stepped (``out``: its outputs after the action's
        last doStep; ``self.steps`` and ``self.t`` already advanced). :class:`rl.vec_env.FMUVecEnv`
        steps the FMUs of many envs in one compiled call and finishes each env's step here."""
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
