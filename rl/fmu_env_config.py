"""The configuration of :class:`rl.fmu_env.FMUEnv`: variables, per-episode start values, and the
declarative reward and termination of its YAML form.

Everything here is plain data checked when it is built; every problem is an
:class:`~rl.config.EnvConfigError` naming the variable or key (``actions[1].high``,
``start_values.theta0``, ``reward.observations.theta.weight``).

YAML form (every key but ``fmu`` and ``actions``/``observations`` is optional)::

    fmu: Pendulum.fmu              # relative to the YAML file's folder
    step_size: 0.01                # communication step (default: the FMU's default experiment)
    steps_per_action: 5            # doSteps per env.step, the action held
    episode_time: 5.0              # truncation (s); none: never truncated
    actions:                       # FMU inputs set from the action, each with finite bounds
      - {name: u, low: -2.0, high: 2.0, normalized: true}   # the agent acts in [-1, 1]
    observations: [theta, omega]   # or {name: theta, low: -4, high: 4}
    base_start_values:             # start values of every episode and of the saved state: an episode
      theta0: 0.0                  #   whose start values equal them restores it (fmi2SetFMUstate)
    start_values:                  # set before initialisation, drawn per episode with env.np_random
      theta0: {uniform: [-1.0, 1.0]}
      omega0: 0.0
      damping: {normal: [0.1, 0.01]}
      l: {choice: [0.9, 1.0, 1.1]}
    reward:                        # constant - sum w (obs - target)^2 - sum w a^2
      constant: 1.0
      observations: {theta: {target: 0.5, weight: 1.0}, omega: {weight: 0.01}}
      actions: {u: 0.001}
    termination:                   # terminated when an observation leaves its interval
      bounds: {theta: [-3.0, 3.0]}
      penalty: 10.0                # subtracted from the reward of the terminating step
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from fmikit.errors import ScenarioError

from .config import EnvConfigError

_NUMBER = (int, float, np.integer, np.floating)


def _schema():
    """The pydantic models of the config (:mod:`rl.fmu_env_schema`), imported on first use: building the
    command line's parser imports this module, and pydantic costs start-up time."""
    from . import fmu_env_schema

    return fmu_env_schema


def _fail(problems, source=None):
    """An :class:`EnvConfigError` listing ``problems`` (each ``key.path: message``) as a scenario error does."""
    err = EnvConfigError(str(ScenarioError(problems, source)))
    err.problems = list(problems)
    raise err


def validated(model, raw, where: str = "", named: str | None = None):
    """``raw`` validated as ``model`` (a model class, or the name of one of :mod:`rl.fmu_env_schema`), or an
    :class:`EnvConfigError`
    with every problem located below ``where``; ``named`` is appended to each (``(action 'u')``)."""
    from fmikit.validation import check, within

    got, problems = check(getattr(_schema(), model) if isinstance(model, str) else model, raw)
    if problems:
        located = within(where, problems)
        _fail([f"{p} ({named})" if named else p for p in located])
    return got


def _name_of(spec) -> str | None:
    name = spec.get("name") if isinstance(spec, Mapping) else getattr(spec, "name", None)
    return name if isinstance(name, str) else None


@dataclass(frozen=True)
class ActionVariable:
    """One FMU input set from one action component.

    ``normalized``: the agent acts in [-1, 1], mapped linearly onto [low, high]; otherwise the
    action space is [low, high] itself. Actions are clipped to the bounds either way.
    """

    name: str
    low: float
    high: float
    normalized: bool = False

    def __post_init__(self):
        spec = validated("ActionSpec", asdict(self), "action", f"action {_name_of(self)!r}")
        object.__setattr__(self, "low", spec.low)
        object.__setattr__(self, "high", spec.high)

    @classmethod
    def parse(cls, spec, where: str) -> ActionVariable:
        if isinstance(spec, ActionVariable):
            return spec
        name = _name_of(spec)
        s = validated("ActionSpec", spec, where, f"action {name!r}" if name else None)
        return cls(s.name, s.low, s.high, s.normalized)


@dataclass(frozen=True)
class ObservationVariable:
    """One FMU variable read after every step (bounds of the observation space, default unbounded)."""

    name: str
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self):
        spec = validated("ObservationSpec", asdict(self), "observation", f"observation {_name_of(self)!r}")
        object.__setattr__(self, "low", spec.low)
        object.__setattr__(self, "high", spec.high)

    @classmethod
    def parse(cls, spec, where: str) -> ObservationVariable:
        if isinstance(spec, ObservationVariable):
            return spec
        if isinstance(spec, str):
            return cls(spec)
        name = _name_of(spec)
        s = validated("ObservationSpec", spec, where, f"observation {name!r}" if name else None)
        return cls(s.name, s.low, s.high)


def parse_list(items, cls, where: str) -> tuple:
    if isinstance(items, (str, Mapping)) or not isinstance(items, Sequence):
        _fail([f"{where}: expected a list, got {items!r}"])
    problems, out = [], []
    for i, s in enumerate(items):
        try:
            out.append(cls.parse(s, f"{where}[{i}]"))
        except EnvConfigError as e:
            problems += getattr(e, "problems", [str(e)])
    if problems:
        _fail(problems)
    names = [v.name for v in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        _fail([f"{where}: variable(s) listed twice: {', '.join(dup)}"])
    return tuple(out)


class StartSampler:
    """Start values per episode from a mapping: a fixed value (number, string, boolean) or a
    distribution ``{uniform: [low, high]}``, ``{normal: [mean, std]}``, ``{choice: [values]}``.

    ``sampler(rng)`` draws in the mapping's order from ``rng`` (the env's ``np_random``), so a
    seeded reset fixes the episode.
    """

    KINDS = ("uniform", "normal", "choice")

    def __init__(self, spec: Mapping, where: str = "start_values"):
        if not isinstance(spec, Mapping):
            _fail([f"{where}: expected a mapping of variable names, got {spec!r}"])
        from fmikit.validation import check, within

        self.items, problems = [], []
        for name, v in spec.items():
            w = f"{where}.{name}"
            if isinstance(v, Mapping):
                got, found = check(_schema().Distribution, v)
                if got is not None:
                    kind = next(k for k in type(got).model_fields if getattr(got, k) is not None)
                    self.items.append((name, kind, tuple(getattr(got, kind))))
            else:
                got, found = check(_schema().Fixed, {"value": v})
                found = ["(top level)" + f[len("value"):] if f.startswith("value:") else f for f in found]
                if got is not None:
                    self.items.append((name, "fixed", got.value))
            problems += within(w, found)
        if problems:
            _fail(problems)

    @property
    def names(self) -> tuple:
        return tuple(name for name, _, _ in self.items)

    def __call__(self, rng: np.random.Generator) -> dict:
        out = {}
        for name, kind, args in self.items:
            if kind == "fixed":
                out[name] = args
            elif kind == "uniform":
                out[name] = float(rng.uniform(*args))
            elif kind == "normal":
                out[name] = float(rng.normal(*args))
            else:
                v = args[int(rng.integers(len(args)))]
                out[name] = float(v) if isinstance(v, _NUMBER) and not isinstance(v, bool) else v
        return out


class QuadraticReward:
    """``constant - sum_i w_i (obs_i - target_i)^2 - sum_j w_j a_j^2`` by variable names.

    A callable of (observation, action, info); :meth:`bind` resolves the names to indices once.
    """

    def __init__(self, spec: Mapping, where: str = "reward"):
        s = validated("RewardSpec", spec, where)
        self.constant = s.constant
        self.obs_terms = [(name, t.target, t.weight) for name, t in (s.observations or {}).items()]
        self.act_terms = list((s.actions or {}).items())
        self._bound = None

    def bind(self, observation_names: Sequence[str], action_names: Sequence[str]):
        for name, _, _ in self.obs_terms:
            if name not in observation_names:
                raise EnvConfigError(f"reward.observations.{name}: not an observation "
                                     f"(observations: {', '.join(observation_names)})")
        for name, _ in self.act_terms:
            if name not in action_names:
                raise EnvConfigError(f"reward.actions.{name}: not an action (actions: {', '.join(action_names)})")
        oi = np.array([list(observation_names).index(n) for n, _, _ in self.obs_terms], dtype=int)
        self._bound = (oi, np.array([t for _, t, _ in self.obs_terms]), np.array([w for _, _, w in self.obs_terms]),
                       np.array([list(action_names).index(n) for n, _ in self.act_terms], dtype=int),
                       np.array([w for _, w in self.act_terms]))
        return self

    def __call__(self, obs, action, info) -> float:
        return float(self.batch(np.asarray(obs)[None], np.asarray(action)[None])[0])

    def batch(self, obs, action) -> np.ndarray:
        """The rewards of a batch (one row per env; :class:`rl.vec_env.FMUVecEnv`). The terms are
        summed one by one in a fixed order, so a row's reward does not depend on the batch."""
        if self._bound is None:
            raise EnvConfigError("reward: QuadraticReward used before bind() (FMUEnv binds it)")
        oi, target, wo, ai, wa = self._bound
        o, a = np.asarray(obs, dtype=np.float64), np.asarray(action, dtype=np.float64)
        r = np.full(len(o), self.constant)
        for j, t, w in zip(oi.tolist(), target.tolist(), wo.tolist()):
            e = o[:, j] - t
            r -= w * (e * e)
        for j, w in zip(ai.tolist(), wa.tolist()):
            r -= w * (a[:, j] * a[:, j])
        return r


class BoundsTermination:
    """Terminated when an observation leaves its interval ``{name: [low, high]}``; ``penalty``
    is subtracted from the reward of the terminating step (by FMUEnv)."""

    def __init__(self, spec: Mapping, where: str = "termination"):
        s = validated("TerminationSpec", spec, where)
        self.penalty = s.penalty
        self.bounds = [(name, lo, hi) for name, (lo, hi) in (s.bounds or {}).items()]
        self._bound = None

    def bind(self, observation_names: Sequence[str], action_names: Sequence[str]):
        for name, _, _ in self.bounds:
            if name not in observation_names:
                raise EnvConfigError(f"termination.bounds.{name}: not an observation "
                                     f"(observations: {', '.join(observation_names)})")
        self._bound = (np.array([list(observation_names).index(n) for n, _, _ in self.bounds], dtype=int),
                       np.array([lo for _, lo, _ in self.bounds]), np.array([hi for _, _, hi in self.bounds]))
        return self

    def __call__(self, obs, action, info) -> bool:
        return bool(self.batch(np.asarray(obs)[None], None)[0])

    def batch(self, obs, action) -> np.ndarray:
        """Terminated or not, per row of a batch of observations (:class:`rl.vec_env.FMUVecEnv`)."""
        if self._bound is None:
            raise EnvConfigError("termination: BoundsTermination used before bind() (FMUEnv binds it)")
        idx, lo, hi = self._bound
        o = np.asarray(obs, dtype=np.float64)[:, idx]
        return np.any(o < lo, axis=1) | np.any(o > hi, axis=1)


#: FMUEnv's timing bounds: a step too small to advance the clock (1e-300 s: time never moves), or an action of
#: endless doSteps (1e12: a hang), is refused with a message
MIN_STEP_SIZE = 1e-9
MAX_STEPS_PER_ACTION = 100_000


def check_timing(step_size: float, steps_per_action: int, start_time: float) -> None:
    """Raise an :class:`EnvConfigError` unless the step advances time from ``start_time`` and an action is a
    bounded number of doSteps (``step_size`` already a finite number > 0)."""
    if steps_per_action > MAX_STEPS_PER_ACTION:
        raise EnvConfigError(f"steps_per_action: at most {MAX_STEPS_PER_ACTION} doSteps per action, got "
                             f"{steps_per_action!r}")
    if step_size < MIN_STEP_SIZE or start_time + step_size == start_time:
        raise EnvConfigError(f"step_size: {step_size!r} s is too small (at least {MIN_STEP_SIZE:g} s, and large "
                             f"enough to advance the time from start_time {start_time!r})")


#: the keys of the YAML/mapping form of FMUEnv
CONFIG_KEYS = ("fmu", "actions", "observations", "step_size", "steps_per_action", "episode_time", "start_time",
               "start_values", "base_start_values", "reward", "termination", "reset_mode", "instance_name")


@functools.cache
def _config_model():
    """The model of the YAML/mapping form: the keys :data:`CONFIG_KEYS` (each checked where it is used: the
    variables, start values, reward and termination by their models, the numbers by FMUEnv), ``fmu`` a name."""
    from typing import Annotated, Any

    from pydantic import Field, create_model

    from fmikit.validation import StrictModel

    fields = {k: (Any, None) for k in CONFIG_KEYS}
    fields["fmu"] = (Annotated[str, Field(strict=True, min_length=1)], None)
    return create_model("ConfigFile", __base__=StrictModel, **fields)


def read_config(source) -> tuple[dict, object]:
    """(the FMUEnv keyword arguments, the folder relative paths are resolved in) of a YAML file or a
    mapping. Declarative ``start_values``/``reward``/``termination`` become their objects."""
    from pathlib import Path

    base = None
    if isinstance(source, Mapping):
        data = dict(source)
    else:
        from cosim.safe_yaml import read_yaml

        path = Path(source)
        data = read_yaml(path)
        base = path.resolve().parent
        if not isinstance(data, Mapping):
            raise EnvConfigError(f"{path}: expected a mapping of FMUEnv settings, got {type(data).__name__}")
    validated(_config_model(), data)
    kw = {k: v for k, v in data.items() if k not in ("fmu", "reward", "termination")}
    if "fmu" in data:
        p = Path(data["fmu"])
        kw["fmu_path"] = str(p if p.is_absolute() or base is None else base / p)
    if isinstance(kw.get("start_values"), Mapping):
        kw["start_values"] = StartSampler(kw["start_values"])
    if isinstance(data.get("reward"), Mapping):
        kw["reward"] = QuadraticReward(data["reward"])
    elif data.get("reward") is not None:
        kw["reward"] = data["reward"]
    if isinstance(data.get("termination"), Mapping):
        kw["terminated"] = BoundsTermination(data["termination"])
    elif data.get("termination") is not None:
        kw["terminated"] = data["termination"]
    return kw, base
