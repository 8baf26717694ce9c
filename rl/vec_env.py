"""N instances of one FMU stepped together: a Gymnasium ``VectorEnv`` (:class:`FMUVecEnv`) and a
stable-baselines3 ``VecEnv`` over it (:class:`SB3VecEnv`).

:class:`FMUVecEnv` holds N :class:`rl.fmu_env.FMUEnv` (or a task on top of it, such as
:class:`rl.env.PlanarQuadrotorEnv`), each with its own FMU instance and its own ``np_random``. One
vector step

1. maps each env's action to its FMU inputs (the env's own :meth:`~rl.fmu_env.FMUEnv.action_to_inputs`,
   or, for a plain FMUEnv, the same arithmetic on the whole batch with numpy);
2. steps every FMU: for native FMI 2.0 / 3.0 FMUs in **one compiled call** (``rl/native/vec_step.c``,
   built on first use by :func:`fmu_plant.c_library.load_c_library`): the N environments' input writes,
   ``doStep`` calls and output reads, through the FMUs' own binaries (the function pointers and instance
   handles of fmpy's loaded libraries), with the calls, order and time grid of
   :meth:`rl.fmu_env.FMUEnv.step`. pythonfmu FMUs (and stand-in plants) are stepped by a Python loop;
3. finishes each env's step (:meth:`~rl.fmu_env.FMUEnv.end_step`: observation, reward, termination,
   info), or, for a plain FMUEnv whose reward and termination are absent or declarative
   (:class:`~rl.fmu_env_config.QuadraticReward`, :class:`~rl.fmu_env_config.BoundsTermination`), the same
   on the whole batch.

So an episode is bit for bit the episode of a single env with the same seed (tests/test_rl_vec_env.py).
Seeds: ``reset(seed=s)`` seeds env i with ``s + i`` (a list gives one seed each), as Gymnasium's
``SyncVectorEnv``.

Autoreset (Gymnasium 1.x, ``metadata["autoreset_mode"]``): ``"next_step"`` (the default, as
``SyncVectorEnv``): the step after an env's episode ended resets it, returning its first observation
with reward 0 and neither terminated nor truncated, and its action is ignored; ``"same_step"``: the env is
reset in the step its episode ends, whose ``info`` then holds ``final_obs`` and ``final_info`` for it;
``"disabled"``: ended envs are reset by ``reset(options={"reset_mask": mask})``. Infos are
Gymnasium's dict of arrays with ``_key`` masks.

:class:`SB3VecEnv` adapts an :class:`FMUVecEnv` (same-step autoreset) to stable-baselines3's ``VecEnv``:
a list of info dicts with ``terminal_observation``, ``TimeLimit.truncated`` and the env's end-of-episode
info (``is_success``), and episode statistics (``info["episode"]``) as SB3's ``Monitor`` writes them.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .config import EnvConfigError
from .fmu_env import FMUEnv
from .fmu_session import FMUSession
from .vec_native import VEC_SOURCE as VEC_SOURCE  # re-exported
from .vec_native import _CompiledStepper, native_fmu_calls, vec_library
from .vec_sb3 import _sb3_class

AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
                   "disabled": AutoresetMode.DISABLED}


def _is_plain(env) -> bool:
    """True when every hook of ``env`` is FMUEnv's own and its reward/termination can run on a batch."""
    hooks = ("action_to_inputs", "observe", "step_info", "step_reward", "is_terminated", "end_info", "end_step")
    if any(getattr(type(env), h) is not getattr(FMUEnv, h) for h in hooks):
        return False
    return all(fn is None or callable(getattr(fn, "batch", None)) for fn in (env._reward_fn, env._terminated_fn))


class FMUVecEnv(VectorEnv):
    """N FMU environments stepped together (see the module docstring).

    Args:
        env_fns: a callable returning one :class:`~rl.fmu_env.FMUEnv` (called ``num_envs`` times), or a
            sequence of such callables (or of envs)
        num_envs: the number of envs (with a single callable)
        autoreset_mode: ``"next_step"`` (default), ``"same_step"`` or ``"disabled"``
        compiled: ``"auto"`` (the compiled vector step when every FMU is native and a C compiler
            exists, else the Python loop) or ``"python"`` (always the Python loop)

    ``FMUVecEnv.from_fmu(path, num_envs, **FMUEnv keywords)`` builds N FMUEnvs of one FMU (instance
    names ``<instance_name>_<i>``). ``stepper`` names the way the FMUs are stepped (``"compiled"`` or
    ``"python"``) and ``stepper_reason`` why the compiled one is not used.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, env_fns, num_envs: int | None = None, autoreset_mode: str = "next_step",
                 compiled: str = "auto"):
        if autoreset_mode not in AUTORESET_MODES:
            raise EnvConfigError(f"autoreset_mode: expected one of {', '.join(AUTORESET_MODES)}, got {autoreset_mode!r}")
        if compiled not in ("auto", "python"):
            raise EnvConfigError(f"compiled: expected 'auto' or 'python', got {compiled!r}")
        if callable(env_fns):
            if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
                raise EnvConfigError(f"num_envs: must be a whole number >= 1, got {num_envs!r}")
            env_fns = [env_fns] * num_envs
        env_fns = list(env_fns)
        if not env_fns or (num_envs is not None and len(env_fns) != num_envs):
            raise EnvConfigError(f"env_fns: expected {num_envs or 'at least one'} env(s), got {len(env_fns)}")
        self.envs: list[FMUEnv] = []
        try:
            for fn in env_fns:
                env = fn if isinstance(fn, gym.Env) else fn()
                if not isinstance(env.unwrapped, FMUEnv):
                    raise EnvConfigError(f"env_fns: expected FMUEnv environments, got {type(env).__name__}")
                self.envs.append(env.unwrapped)
            self._check_alike()
        except BaseException:
            for env in self.envs:
                env.close()
            raise
        first = self.envs[0]
        self.num_envs = len(self.envs)
        self.autoreset_mode = AUTORESET_MODES[autoreset_mode]
        self.metadata = {**getattr(first, "metadata", {}), "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.spec = getattr(first, "spec", None)
        self.closed = False
        self.plain = all(_is_plain(e) for e in self.envs)
        self._k, self._h, self._t0 = first.steps_per_action, first.step_size, first.start_time
        self._stepper, self.stepper_reason = None, None
        if compiled == "python":
            self.stepper_reason = "the Python loop was asked for (compiled='python')"
        else:
            self._stepper, self.stepper_reason = self._compiled_stepper()
        self.stepper = "compiled" if self._stepper is not None else "python"
        n, d = self.num_envs, first.observation_space.shape
        self._obs = np.zeros((n, *d), dtype=first.observation_space.dtype)
        self._rewards = np.zeros(n)
        self._term = np.zeros(n, dtype=bool)
        self._trunc = np.zeros(n, dtype=bool)
        self._autoreset = np.zeros(n, dtype=bool)
        self._steps = np.zeros(n, dtype=np.int64)    # communication steps of each env's episode
        self._actions = np.zeros(n, dtype=np.int64)  # env.step calls of each env's episode (plain envs)
        self._values = np.zeros((n, len(first.observation_names)))  # the last outputs (plain envs)

    @classmethod
    def from_fmu(cls, fmu_path=None, num_envs: int = 1, autoreset_mode: str = "next_step", compiled: str = "auto",
                 **env_kwargs) -> FMUVecEnv:
        """``num_envs`` :class:`~rl.fmu_env.FMUEnv` of one FMU (keywords as FMUEnv's, ``config`` included)."""
        base = env_kwargs.pop("instance_name", None)
        if base is None and env_kwargs.get("config") is not None:
            from .fmu_env_config import read_config

            base = read_config(env_kwargs["config"])[0].get("instance_name")
        base = base or "fmu_env"
        fns = [lambda i=i: FMUEnv(fmu_path, instance_name=f"{base}_{i}", **env_kwargs) for i in range(num_envs)]
        return cls(fns, num_envs, autoreset_mode=autoreset_mode, compiled=compiled)

    def _check_alike(self):
        first = self.envs[0]
        for i, e in enumerate(self.envs[1:], 1):
            for key in ("step_size", "steps_per_action", "start_time", "max_actions", "input_names",
                        "observation_names"):
                if getattr(e, key) != getattr(first, key):
                    raise EnvConfigError(f"env_fns: env {i} has {key} {getattr(e, key)!r}, env 0 "
                                         f"{getattr(first, key)!r}: the envs of one vector env must agree")
            if e.observation_space != first.observation_space or e.action_space != first.action_space:
                raise EnvConfigError(f"env_fns: env {i} has other spaces than env 0")
            if e is first or any(e is o for o in self.envs[:i]):
                raise EnvConfigError(f"env_fns: env {i} is the same object as another env")

    def _compiled_stepper(self):
        for i, e in enumerate(self.envs):
            if not isinstance(e.plant, FMUSession):
                return None, f"env {i} steps a {type(e.plant).__name__}, not an FMU"
            row, why = native_fmu_calls(e.plant.fmu)
            if row is None:
                return None, f"env {i}: {why}"
        lib, why = vec_library()
        if lib is None:
            return None, why
        try:
            return _CompiledStepper(self.envs, lib), None
        except ValueError as e:
            return None, str(e)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | Sequence | None = None, options: dict | None = None):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list of {n} seeds (one per env) expected, got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask']: a boolean array of shape ({n},) with a True value expected")
        else:
            mask = np.ones(n, dtype=bool)
        infos: dict = {}
        for i in np.flatnonzero(mask).tolist():
            self._obs[i], info = self._reset_one(i, seed=seeds[i], options=options or None)
            infos = self._add_info(infos, info, i)
        self._term[mask] = self._trunc[mask] = self._autoreset[mask] = False
        return self._obs.copy(), infos

    def _reset_one(self, i, seed=None, options=None):
        obs, info = self.envs[i].reset(seed=seed, options=options)
        self._steps[i] = 0
        self._actions[i] = 0
        if self._stepper is not None:
            self._stepper.after_reset(i)
        return obs, info

    # ------------------------------------------------------------------- step
    def step(self, actions):
        actions = np.asarray(actions)
        n = self.num_envs
        if actions.shape[:1] != (n,):
            raise ValueError(f"actions: expected one action per env ({n}), got shape {actions.shape}")
        infos: dict = {}
        if not self._autoreset.any():  # no env to reset (the common step): every env steps
            infos = self._advance(actions, None, infos)
        else:
            infos = self._advance_after_resets(actions, infos)
        done = self._term | self._trunc
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            infos = self._reset_done(done, infos)
        self._autoreset = done
        return self._obs.copy(), self._rewards.copy(), self._term.copy(), self._trunc.copy(), infos

    def _advance_after_resets(self, actions, infos):
        """A step with envs whose episode ended: next-step autoreset resets them (their action ignored)."""
        n = self.num_envs
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset.copy()
            for i in np.flatnonzero(resetting).tolist():
                self._obs[i], info = self._reset_one(i)
                infos = self._add_info(infos, info, i)
            active = ~resetting
        else:
            if self.autoreset_mode == AutoresetMode.DISABLED:
                raise ValueError(f"step: env(s) {np.flatnonzero(self._autoreset).tolist()} ended their episode; "
                                 "reset them first (autoreset_mode 'disabled': reset(options={'reset_mask': ...}))")
            resetting = np.zeros(n, dtype=bool)
            active = np.ones(n, dtype=bool)
        self._rewards[resetting] = 0.0
        self._term[resetting] = self._trunc[resetting] = False
        if active.any():
            infos = self._advance(actions, active, infos)
        return infos

    def _reset_done(self, done, step_infos):
        """Same-step autoreset, as SyncVectorEnv: an ended env's step info goes into final_info, its reset
        info to the top."""
        infos = {}
        for i in range(self.num_envs):
            info = self._last_info(step_infos, i)
            if done[i]:
                infos = self._add_info(infos, {"final_obs": self._obs[i].copy(), "final_info": info}, i)
                self._obs[i], info = self._reset_one(i)
            infos = self._add_info(infos, info, i)
        return infos

    def _last_info(self, infos, i) -> dict:
        """Env i's info dict out of batched infos (Gymnasium's dict of arrays with ``_key`` masks)."""
        out = {}
        for k, v in infos.items():
            if k.startswith("_") or not (f"_{k}" in infos and infos[f"_{k}"][i]):
                continue
            out[k] = self._last_info(v, i) if isinstance(v, dict) else v[i]
        return out

    def _advance(self, actions, active, infos):
        """Step the active envs (a mask; None: every env): their actions, the FMUs, their observations,
        rewards and infos."""
        if self.plain:
            return self._advance_plain(actions, active, infos)
        if active is None:
            active = np.ones(self.num_envs, dtype=bool)
        idx = np.flatnonzero(active).tolist()
        envs, st = self.envs, self._stepper
        if st is None:
            for i in idx:
                self._obs[i], self._rewards[i], self._term[i], self._trunc[i], info = envs[i].step(actions[i])
                infos = self._add_info(infos, info, i)
            return infos
        checked = {}
        for i in idx:
            a, inputs = envs[i].action_to_inputs(actions[i])
            checked[i] = a
            st.inputs[i] = inputs
            st.steps[i] = envs[i].steps
        k, h, t0 = self._k, self._h, self._t0
        st.step(None if active.all() else active, k, t0, h)
        for i in idx:
            env = envs[i]
            env.steps += k
            env.t = t0 + env.steps * h
            out = st.outputs[i].tolist()
            self._obs[i], self._rewards[i], self._term[i], self._trunc[i], info = env.end_step(checked[i], out)
            infos = self._add_info(infos, info, i)
        return infos

    def _advance_plain(self, actions, active, infos):
        """:meth:`_advance` for plain FMUEnvs: the same arithmetic as FMUEnv's hooks, on the whole batch
        (``active``: a mask of the envs to step, or None for every env)."""
        e0, st, k, h, t0, n = self.envs[0], self._stepper, self._k, self._h, self._t0, self.num_envs
        everyone = active is None or bool(active.all())
        idx = slice(None) if everyone else np.flatnonzero(active)
        a = np.asarray(actions, dtype=np.float64).reshape(n, e0._n_act)
        if not everyone:
            a = a[idx]
        if not np.isfinite(a).all():
            rows = np.arange(n)[idx]
            bad = rows[np.flatnonzero(~np.isfinite(a).all(axis=1))[0]]
            raise EnvConfigError(f"action: must be finite, got {actions[bad]!r} (env {bad})")
        lo, hi, norm = e0._act_low, e0._act_high, e0._act_norm
        x = np.where(norm, lo + (np.clip(a, -1.0, 1.0) + 1.0) * 0.5 * (hi - lo), a)
        x = np.where(x < lo, lo, np.where(x > hi, hi, x))
        if st is not None:
            st.inputs[idx] = x
            st.steps[idx] = self._steps[idx]
            st.step(None if everyone else active, k, t0, h)
            out = st.outputs.copy() if everyone else st.outputs[idx]
        else:
            rows = np.arange(n)[idx].tolist()
            out = np.empty((len(rows), len(e0.observation_names)))
            for row, i in enumerate(rows):
                env, inputs = self.envs[i], x[row].tolist()
                for j in range(k):
                    o = env.plant.step(inputs, t0 + (int(self._steps[i]) + j) * h, h)
                out[row] = o
        m = len(out)
        self._steps[idx] += k
        self._actions[idx] += 1
        times = t0 + self._steps[idx] * h
        obs = out.astype(e0.observation_space.dtype)
        self._obs[idx] = obs
        term = np.zeros(m, dtype=bool) if e0._terminated_fn is None else \
            np.asarray(e0._terminated_fn.batch(obs, a), dtype=bool)
        r = np.zeros(m) if e0._reward_fn is None else np.asarray(e0._reward_fn.batch(obs, a), dtype=np.float64)
        if e0._penalty:
            r = np.where(term, r - e0._penalty, r)
        trunc = ~term & (self._actions[idx] >= e0.max_actions) if e0.max_actions is not None else \
            np.zeros(m, dtype=bool)
        self._rewards[idx], self._term[idx], self._trunc[idx] = r, term, trunc
        self._values[idx] = out  # (the sub-envs' own counters are not kept up to date on this path)
        if "t" not in infos:
            infos["t"], infos["_t"] = np.zeros(n), np.zeros(n, dtype=bool)
        infos["t"][idx], infos["_t"][idx] = times, True
        return infos

    def env_values(self, i) -> list:
        """Env i's FMU outputs after its last step (as ``FMUEnv.values``)."""
        return self._values[i].tolist() if self.plain and self._actions[i] else self.envs[i].values

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call method ``name`` of every env (or get the attribute); the results in env order."""
        out = []
        for env in self.envs:
            f = getattr(env, name)
            out.append(f(*args, **kwargs) if callable(f) else f)
        return tuple(out)

    def get_attr(self, name: str) -> tuple:
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        for env, v in zip(self.envs, values):
            setattr(env, name, v)


def make_fmu_vec_env(num_envs: int = 1, vector_kwargs: dict | None = None, **env_kwargs) -> FMUVecEnv:
    """The ``vector_entry_point`` of ``quadcosim/FMU-v0``: ``gymnasium.make_vec("quadcosim/FMU-v0",
    num_envs=N, vectorization_mode="vector_entry_point", config="env.yaml")``."""
    return FMUVecEnv.from_fmu(num_envs=num_envs, **(vector_kwargs or {}), **env_kwargs)


def make_quadrotor_vec_env(num_envs: int = 1, vector_kwargs: dict | None = None, **env_kwargs) -> FMUVecEnv:
    """The ``vector_entry_point`` of ``quadcosim/PlanarQuadrotor-v0`` (keywords as PlanarQuadrotorEnv's)."""
    from .env import PlanarQuadrotorEnv

    return FMUVecEnv(lambda: PlanarQuadrotorEnv(**env_kwargs), num_envs, **(vector_kwargs or {}))


# ---------------------------------------------------------------- stable-baselines3
def sb3_vec_env(venv: FMUVecEnv, info_keywords: Sequence[str] = ("is_success",)):
    """An SB3 ``VecEnv`` over ``venv`` (which must use same-step autoreset): see :class:`SB3VecEnv`."""
    return _sb3_class()(venv, info_keywords)


def __getattr__(name):
    if name == "SB3VecEnv":
        return _sb3_class()
    raise AttributeError(name)


__all__ = ["AUTORESET_MODES", "FMUVecEnv", "make_fmu_vec_env", "make_quadrotor_vec_env",
           "native_fmu_calls", "sb3_vec_env", "vec_library"]
