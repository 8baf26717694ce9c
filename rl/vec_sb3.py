"""stable-baselines3's ``VecEnv`` over an :class:`rl.vec_env.FMUVecEnv` (``SB3VecEnv``, defined on first use so
that stable-baselines3 is imported only when it is asked for): :func:`rl.vec_env.sb3_vec_env`.
"""

from __future__ import annotations

import time

import numpy as np
from gymnasium.vector import AutoresetMode

from .config import EnvConfigError

_SB3 = None


def _rows(infos: dict, n: int) -> list[dict]:
    """The n envs' info dicts out of batched infos (Gymnasium's dict of arrays with ``_key`` masks): each
    key's array read once, not each env's keys one by one (FMUVecEnv._last_info, the same values)."""
    rows = [{} for _ in range(n)]
    for k, v in infos.items():
        mask = infos.get(f"_{k}")
        if k.startswith("_") or mask is None:
            continue
        have = np.flatnonzero(mask).tolist()
        if isinstance(v, dict):
            nested = _rows(v, n)
            for i in have:
                rows[i][k] = nested[i]
        else:
            for i in have:
                rows[i][k] = v[i]
    return rows


def _sb3_class():
    global _SB3
    if _SB3 is not None:
        return _SB3
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class SB3VecEnv(VecEnv):
        """stable-baselines3's ``VecEnv`` over an :class:`FMUVecEnv` in same-step autoreset mode.

        Each info dict holds the env's info of the step; at an episode's end also
        ``terminal_observation``, ``TimeLimit.truncated`` and ``episode`` ({r, l, t}, as SB3's Monitor
        writes it, so its logger and EvalCallback read episode returns and ``is_success``)."""

        def __init__(self, venv, info_keywords=("is_success",)):
            if venv.autoreset_mode != AutoresetMode.SAME_STEP:
                raise EnvConfigError("SB3VecEnv: the FMUVecEnv must use autoreset_mode='same_step'")
            self.venv = venv
            self.info_keywords = tuple(info_keywords)
            super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
            self._actions = None
            self._ret = np.zeros(venv.num_envs)
            self._len = np.zeros(venv.num_envs, dtype=np.int64)
            self._t0 = time.time()

        def reset(self):
            seeds = [s for s in self._seeds] if any(s is not None for s in self._seeds) else None
            obs, _ = self.venv.reset(seed=seeds, options=None)
            self._reset_seeds()
            self._ret[:] = 0.0
            self._len[:] = 0
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, rew, term, trunc, infos = self.venv.step(self._actions)
            self._ret += rew
            self._len += 1
            done = term | trunc
            rows = _rows(infos, self.num_envs)
            for i in np.flatnonzero(done).tolist():
                final = rows[i].get("final_info", {})
                row = dict(final)
                row["terminal_observation"] = infos["final_obs"][i]
                row["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                row["episode"] = {"r": float(self._ret[i]), "l": int(self._len[i]),
                                  "t": round(time.time() - self._t0, 6)}
                for kw in self.info_keywords:
                    if kw in final:
                        row[kw] = final[kw]
                rows[i] = row
                self._ret[i], self._len[i] = 0.0, 0
            return obs, rew.astype(np.float32), done, rows

        def close(self):
            self.venv.close()

        # through the FMUVecEnv, which brings a batched task's step state into the envs first
        def get_attr(self, attr_name, indices=None):
            return list(self.venv.get_attr(attr_name, list(self._get_indices(indices))))

        def set_attr(self, attr_name, value, indices=None):
            indices = list(self._get_indices(indices))
            self.venv.set_attr(attr_name, [value] * len(indices), indices)

        def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
            return list(self.venv.call_at(list(self._get_indices(indices)), method_name, *method_args,
                                          **method_kwargs))

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._get_indices(indices)]

    _SB3 = SB3VecEnv
    return SB3VecEnv
