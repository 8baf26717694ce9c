"""N instances of one FMU stepped together: a Gymnasium ``VectorEnv`` (:class:`FMUVecEnv`) and a
stable-baselines3 ``VecEnv`` over it (:class:`SB3VecEnv`).

:class:`FMUVecEnv` holds N :class:`rl.fmu_env.FMUEnv` (or a task on top of it, such as
:class:`rl.env.PlanarQuadrotorEnv`), each with its own FMU instance and its own ``np_random``. One
vector step

1. maps each env's action to its FMU inputs (the env's own :meth:`~rl.fmu_env.FMUEnv.action_to_inputs`,
   or, for a plain FMUEnv, the same arithmetic on the whole batch; for the quadrotor task its batched
   twin, :mod:`rl.vec_task`);
2. steps every FMU: for native FMI 2.0 / 3.0 FMUs in **one compiled call** (``rl/native/vec_step.c``,
   built on first use by :func:`fmu_plant.c_library.load_c_library`): the N environments' input writes,
   ``doStep`` calls and output reads, through the FMUs' own binaries (the function pointers and instance
   handles of fmpy's loaded libraries), with the calls, order and time grid of
   :meth:`rl.fmu_env.FMUEnv.step`. pythonfmu FMUs (and stand-in plants) are stepped by a Python loop;
3. finishes each env's step (:meth:`~rl.fmu_env.FMUEnv.end_step`: observation, reward, termination,
   info), or, for a plain FMUEnv whose reward and termination are absent or declarative
   (:class:`~rl.fmu_env_config.QuadraticReward`, :class:`~rl.fmu_env_config.BoundsTermination`), the same
   on the whole batch: on the compiled step the action mapping, the FMU calls, the observations, the
   counters and the truncation of all N envs are one C call (``qv_plain``), the declarative reward and
   termination numpy on the batch; for N :class:`~rl.env.PlanarQuadrotorEnv` the task's observation,
   reward, ends and infos on the batch (:class:`rl.vec_task.QuadrotorBatch`; ``venv.task`` says which,
   ``venv.task_reason`` why an env keeps its own hooks). The step paths: :mod:`rl.vec_advance`.

So an episode is bit for bit the episode of a single env with the same seed (tests/test_rl_vec_env.py,
tests/test_vecenv_task.py).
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

import ctypes
import sys
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .config import EnvConfigError
from .fmu_env import FMUEnv
from .fmu_session import FMUSession
from .vec_advance import _Advance, _is_plain, _same_laws
from .vec_native import VEC_SOURCE as VEC_SOURCE  # re-exported
from .vec_native import _CompiledStepper, native_fmu_calls, vec_library
from .vec_sb3 import _sb3_class

_C_LONG = np.dtype(ctypes.c_long)  # the step counters, read and written by the compiled vector step
AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
                   "disabled": AutoresetMode.DISABLED}


class FMUVecEnv(_Advance, VectorEnv):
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
        self.plain = all(_is_plain(e) for e in self.envs) and _same_laws(self.envs)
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
        self._steps = np.zeros(n, dtype=_C_LONG)    # communication steps of each env's episode
        self._actions = np.zeros(n, dtype=_C_LONG)  # env.step calls of each env's episode (plain envs)
        self._values = np.zeros((n, len(first.observation_names)))  # the last outputs (plain envs)
        # a task with a batched twin of its per-env hooks (rl.vec_task: the quadrotor task) on the compiled step
        self._task, self.task_reason = None, None
        if not self.plain:
            self._task, self.task_reason = self._batched_task()
        # plain envs on the compiled step: the whole vector step in one C call (qv_plain), on these buffers
        self._plain_args = None
        if self.plain and self._stepper is not None and first.input_names == first.action_names and \
                self._obs.dtype == np.float32 and d == (len(first.observation_names),):
            self._act_buf = np.zeros((n, len(first.action_names)))
            self._plain_args = self._stepper.plain_args(self)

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

    def _batched_task(self):
        """(the batched task of the envs, None) or (None, why each env keeps its own hooks)."""
        if self._stepper is None:
            return None, "the FMUs are stepped by the Python loop"
        if "rl.env" not in sys.modules:  # no env can be a PlanarQuadrotorEnv
            return None, "no batched version of these envs' hooks"
        from .vec_task import QuadrotorBatch, task_library, why_not_batched

        why = why_not_batched(self.envs)
        if why is not None:
            return None, why
        lib, why = task_library()
        if lib is None:
            return None, why
        task = QuadrotorBatch(self, lib)
        for i in range(self.num_envs):
            task.load(i)
        return task, None

    @property
    def task(self) -> str:
        """How the envs' observations, rewards and ends are computed: ``"batched"`` (rl.vec_task), ``"plain"``
        (FMUEnv's own arithmetic on the batch) or ``"per-env"`` (each env's hooks)."""
        return "plain" if self.plain else "batched" if self._task is not None else "per-env"

    def _store_task(self):
        """Write the batched task's step state back into the envs (before their attributes are read)."""
        if self._task is not None:
            for i in range(self.num_envs):
                self._task.store(i, self._steps[i], self._actions[i], self._values[i] if self._actions[i] else None)

    def _load_task(self):
        if self._task is not None:
            for i in range(self.num_envs):
                self._task.load(i)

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
        if self._task is not None:
            self._task.load(i)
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
        ended = np.flatnonzero(done).tolist()
        finals = {i: _own(self._last_info(step_infos, i)) for i in ended}  # (rows of 2-D arrays are views)
        infos = step_infos  # (this step's own arrays): the other envs' entries stay as they are
        for i in ended:
            _hide(infos, i)  # as if env i had added no step info (the value an absent entry has)
            infos = self._add_info(infos, {"final_obs": self._obs[i].copy(), "final_info": finals[i]}, i)
            self._obs[i], info = self._reset_one(i)
            infos = self._add_info(infos, info, i)
        if ended:
            _prune(infos)
        return infos

    def _last_info(self, infos, i) -> dict:
        """Env i's info dict out of batched infos (Gymnasium's dict of arrays with ``_key`` masks)."""
        out = {}
        for k, v in infos.items():
            if k.startswith("_") or not (f"_{k}" in infos and infos[f"_{k}"][i]):
                continue
            out[k] = self._last_info(v, i) if isinstance(v, dict) else v[i]
        return out

    def env_values(self, i) -> list:
        """Env i's FMU outputs after its last step (as ``FMUEnv.values``)."""
        batched = self.plain or self._task is not None
        return self._values[i].tolist() if batched and self._actions[i] else self.envs[i].values

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

    def call(self, name: str, *args, **kwargs) -> tuple:
        """Call method ``name`` of every env (or get the attribute); the results in env order."""
        return self.call_at(range(self.num_envs), name, *args, **kwargs)

    def call_at(self, indices, name: str, *args, **kwargs) -> tuple:
        """:meth:`call` on the envs of ``indices``. The envs' attributes are up to date when they are read
        (a batched task writes its step state back first and reads it again afterwards)."""
        self._store_task()
        out = []
        try:
            for i in indices:
                f = getattr(self.envs[i], name)
                out.append(f(*args, **kwargs) if callable(f) else f)
        finally:
            self._load_task()
        return tuple(out)

    def get_attr(self, name: str, indices=None) -> tuple:
        self._store_task()
        return tuple(getattr(self.envs[i], name) for i in (range(self.num_envs) if indices is None else indices))

    def set_attr(self, name: str, values, indices=None) -> None:
        indices = list(range(self.num_envs) if indices is None else indices)
        if not isinstance(values, (list, tuple)):
            values = [values] * len(indices)
        self._store_task()
        for i, v in zip(indices, values):
            setattr(self.envs[i], name, v)
        self._load_task()


def _hide(infos: dict, i: int) -> None:
    """Env i's entries of batched infos set to what Gymnasium's _add_info leaves for an env without them
    (mask False; 0, or None in an object array)."""
    for k, v in infos.items():
        if k.startswith("_"):
            continue
        if isinstance(v, dict):
            _hide(v, i)
        else:
            v[i] = None if v.dtype == object else 0
        infos[f"_{k}"][i] = False


def _own(info: dict) -> dict:
    """``info`` with its arrays copied (out of the batched arrays they view)."""
    return {k: _own(v) if isinstance(v, dict) else v.copy() if isinstance(v, np.ndarray) else v
            for k, v in info.items()}


def _prune(infos: dict) -> None:
    """Drop the keys no env has any more (Gymnasium's infos hold a key only when some env added it)."""
    for k in [k for k in infos if not k.startswith("_")]:
        if isinstance(infos[k], dict):
            _prune(infos[k])
        if not infos[f"_{k}"].any():
            del infos[k], infos[f"_{k}"]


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
