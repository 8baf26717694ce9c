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

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import EnvConfigError

_NUMBER = (int, float, np.integer, np.floating)


def _finite(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, _NUMBER) or not math.isfinite(float(v)):
        raise EnvConfigError(f"{where}: must be a finite number, got {v!r}")
    return float(v)


def _bound(where: str, v, default: float) -> float:
    if v is None:
        return default
    if isinstance(v, bool) or not isinstance(v, _NUMBER) or math.isnan(float(v)):
        raise EnvConfigError(f"{where}: must be a number, got {v!r}")
    return float(v)


def _keys(where: str, mapping: Mapping, allowed: Sequence[str], required: Sequence[str] = ()):
    if not isinstance(mapping, Mapping):
        raise EnvConfigError(f"{where}: expected a mapping, got {mapping!r}")
    unknown = sorted(str(k) for k in mapping if k not in allowed)
    if unknown:
        raise EnvConfigError(f"{where}: unknown key(s) {', '.join(unknown)} (allowed: {', '.join(allowed)})")
    missing = [k for k in required if k not in mapping]
    if missing:
        raise EnvConfigError(f"{where}: missing {', '.join(missing)}")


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
        if not isinstance(self.name, str) or not self.name:
            raise EnvConfigError(f"action variable name: expected a non-empty string, got {self.name!r}")
        for key in ("low", "high"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, _NUMBER) or not math.isfinite(float(v)):
                raise EnvConfigError(f"action {self.name!r}: {key} must be a finite number, got {v!r}")
        if not self.low < self.high:
            raise EnvConfigError(f"action {self.name!r}: low ({self.low!r}) must be below high ({self.high!r})")
        if not isinstance(self.normalized, bool):
            raise EnvConfigError(f"action {self.name!r}: normalized must be true or false, got {self.normalized!r}")

    @classmethod
    def parse(cls, spec, where: str) -> ActionVariable:
        if isinstance(spec, ActionVariable):
            return spec
        _keys(where, spec, ("name", "low", "high", "normalized"), ("name", "low", "high"))
        return cls(spec["name"], spec["low"], spec["high"], spec.get("normalized", False))


@dataclass(frozen=True)
class ObservationVariable:
    """One FMU variable read after every step (bounds of the observation space, default unbounded)."""

    name: str
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise EnvConfigError(f"observation variable name: expected a non-empty string, got {self.name!r}")
        if not self.low < self.high:
            raise EnvConfigError(f"observation {self.name!r}: low ({self.low!r}) must be below high ({self.high!r})")

    @classmethod
    def parse(cls, spec, where: str) -> ObservationVariable:
        if isinstance(spec, ObservationVariable):
            return spec
        if isinstance(spec, str):
            return cls(spec)
        _keys(where, spec, ("name", "low", "high"), ("name",))
        name = spec["name"]
        return cls(name, _bound(f"{where}.low", spec.get("low"), -math.inf),
                   _bound(f"{where}.high", spec.get("high"), math.inf))


def parse_list(items, cls, where: str) -> tuple:
    if isinstance(items, (str, Mapping)) or not isinstance(items, Sequence):
        raise EnvConfigError(f"{where}: expected a list, got {items!r}")
    out = tuple(cls.parse(s, f"{where}[{i}]") for i, s in enumerate(items))
    names = [v.name for v in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise EnvConfigError(f"{where}: variable(s) listed twice: {', '.join(dup)}")
    return out


class StartSampler:
    """Start values per episode from a mapping: a fixed value (number, string, boolean) or a
    distribution ``{uniform: [low, high]}``, ``{normal: [mean, std]}``, ``{choice: [values]}``.

    ``sampler(rng)`` draws in the mapping's order from ``rng`` (the env's ``np_random``), so a
    seeded reset fixes the episode.
    """

    KINDS = ("uniform", "normal", "choice")

    def __init__(self, spec: Mapping, where: str = "start_values"):
        if not isinstance(spec, Mapping):
            raise EnvConfigError(f"{where}: expected a mapping of variable names, got {spec!r}")
        self.items = []
        for name, v in spec.items():
            w = f"{where}.{name}"
            if isinstance(v, Mapping):
                _keys(w, v, self.KINDS)
                if len(v) != 1:
                    raise EnvConfigError(f"{w}: give exactly one of {', '.join(self.KINDS)}")
                kind, args = next(iter(v.items()))
                if kind == "choice":
                    if isinstance(args, (str, Mapping)) or not isinstance(args, Sequence) or not args:
                        raise EnvConfigError(f"{w}.choice: expected a non-empty list, got {args!r}")
                    for i, a in enumerate(args):
                        if isinstance(a, _NUMBER) and not isinstance(a, bool):
                            _finite(f"{w}.choice[{i}]", a)
                    self.items.append((name, kind, tuple(args)))
                    continue
                if isinstance(args, (str, Mapping)) or not isinstance(args, Sequence) or len(args) != 2:
                    raise EnvConfigError(f"{w}.{kind}: expected two numbers, got {args!r}")
                a, b = (_finite(f"{w}.{kind}[{i}]", x) for i, x in enumerate(args))
                if kind == "uniform" and not a <= b:
                    raise EnvConfigError(f"{w}.uniform: low {a!r} is above high {b!r}")
                if kind == "normal" and b < 0:
                    raise EnvConfigError(f"{w}.normal: standard deviation {b!r} is negative")
                self.items.append((name, kind, (a, b)))
            elif isinstance(v, (bool, str)):
                self.items.append((name, "fixed", v))
            else:
                self.items.append((name, "fixed", _finite(w, v)))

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
        _keys(where, spec, ("constant", "observations", "actions"))
        self.constant = _finite(f"{where}.constant", spec.get("constant", 0.0))
        self.obs_terms = []
        obs = spec.get("observations") or {}
        _keys(f"{where}.observations", obs, tuple(obs))
        for name, term in obs.items():
            w = f"{where}.observations.{name}"
            _keys(w, term, ("target", "weight"), ("weight",))
            self.obs_terms.append((name, _finite(f"{w}.target", term.get("target", 0.0)),
                                   _finite(f"{w}.weight", term["weight"])))
        act = spec.get("actions") or {}
        _keys(f"{where}.actions", act, tuple(act))
        self.act_terms = [(name, _finite(f"{where}.actions.{name}", w)) for name, w in act.items()]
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
        _keys(where, spec, ("bounds", "penalty"))
        self.penalty = _finite(f"{where}.penalty", spec.get("penalty", 0.0))
        bounds = spec.get("bounds") or {}
        _keys(f"{where}.bounds", bounds, tuple(bounds))
        self.bounds = []
        for name, lh in bounds.items():
            w = f"{where}.bounds.{name}"
            if isinstance(lh, (str, Mapping)) or not isinstance(lh, Sequence) or len(lh) != 2:
                raise EnvConfigError(f"{w}: expected [low, high], got {lh!r}")
            lo, hi = _bound(f"{w}[0]", lh[0], -math.inf), _bound(f"{w}[1]", lh[1], math.inf)
            if not lo < hi:
                raise EnvConfigError(f"{w}: low {lo!r} must be below high {hi!r}")
            self.bounds.append((name, lo, hi))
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
    _keys("FMUEnv config", data, CONFIG_KEYS)
    kw = {k: v for k, v in data.items() if k not in ("fmu", "reward", "termination")}
    if "fmu" in data:
        fmu = data["fmu"]
        if not isinstance(fmu, str) or not fmu:
            raise EnvConfigError(f"fmu: expected a file name, got {fmu!r}")
        p = Path(fmu)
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
