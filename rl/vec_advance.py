"""The step paths of :class:`rl.vec_env.FMUVecEnv` (a mixin, :class:`_Advance`): how the active envs of one
vector step get their inputs, their FMUs stepped and their observations, rewards, ends and infos:

* plain FMUEnvs on the compiled step: the whole step in one C call (``qv_plain``, :meth:`_advance_plain_c`),
  a declarative reward and termination on the batch in numpy; on the Python loop the same arithmetic in
  numpy (:meth:`_advance_plain`);
* a task with a batched twin (:mod:`rl.vec_task`, the quadrotor task): :meth:`_advance_task`;
* any other env: its own hooks around the compiled step, or its own ``step`` (:meth:`_advance`).
"""

from __future__ import annotations

import numpy as np

from .config import EnvConfigError
from .fmu_env import FMUEnv


def _same_laws(envs) -> bool:
    """True when every env maps actions and computes reward and termination as env 0 does (the batched
    arithmetic of a plain vector step uses env 0's)."""
    def law(fn):
        return None if fn is None else (type(fn), {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                                   for k, v in vars(fn).items() if k != "_bound"})

    e0 = envs[0]
    key = (getattr(e0, "_act_map", None), law(e0._reward_fn), law(e0._terminated_fn), e0._penalty)
    return all((getattr(e, "_act_map", None), law(e._reward_fn), law(e._terminated_fn), e._penalty) == key
               for e in envs[1:])


def _is_plain(env) -> bool:
    """True when every hook of ``env`` is FMUEnv's own and its reward/termination can run on a batch."""
    hooks = ("action_to_inputs", "observe", "step_info", "step_reward", "is_terminated", "end_info", "end_step")
    if any(getattr(type(env), h) is not getattr(FMUEnv, h) for h in hooks):
        return False
    return all(fn is None or callable(getattr(fn, "batch", None)) for fn in (env._reward_fn, env._terminated_fn))


class _Advance:
    """The step paths of FMUVecEnv (see the module docstring)."""

    def _advance(self, actions, active, infos):
        """Step the active envs (a mask; None: every env): their actions, the FMUs, their observations,
        rewards and infos."""
        if self.plain:
            return self._advance_plain(actions, active, infos)
        if self._task is not None:
            return self._advance_task(actions, active, infos)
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

    def _advance_task(self, actions, active, infos):
        """:meth:`_advance` for a batched task (rl.vec_task): its inputs, the FMUs in one compiled call, its
        observations, rewards, ends and infos, on the whole batch."""
        n, st, task, k, h, t0 = self.num_envs, self._stepper, self._task, self._k, self._h, self._t0
        if active is not None and active.all():
            active = None
        task.inputs(actions, active, self._steps)
        st.steps[:] = self._steps
        st.step(active, k, t0, h)
        rows = slice(None) if active is None else np.flatnonzero(active)
        self._steps[rows] += k
        self._actions[rows] += 1
        times = t0 + self._steps * h
        self._values[rows] = st.outputs[rows]
        info, masks = task.finish(active, times)
        for key, value in info.items():  # as Gymnasium's _add_info adds each env's info
            mask = masks[key]
            if key not in infos:
                if mask.all():
                    infos[key], infos[f"_{key}"] = value, mask.copy()
                    continue
                infos[key] = np.full(n, None, dtype=object) if value.dtype == object else \
                    np.zeros(value.shape, dtype=value.dtype)
                infos[f"_{key}"] = np.zeros(n, dtype=np.bool_)
            infos[key][mask] = value[mask]
            infos[f"_{key}"][mask] = True
        return infos

    def _advance_plain_c(self, actions, active, infos):
        """:meth:`_advance_plain` in one C call (``qv_plain``: actions, FMU calls, observations, counters,
        times, truncation), a declarative reward and termination on the batch in numpy."""
        e0, n = self.envs[0], self.num_envs
        if actions.dtype.kind not in "fiub":
            actions = np.asarray(actions, dtype=np.float64)
        np.copyto(self._act_buf, actions.reshape(n, e0._n_act), casting="same_kind")
        everyone = active is None or bool(active.all())
        args = self._plain_args
        args.k, args.t0, args.h = self._k, self._t0, self._h
        got = self._stepper.plain(args, None if everyone else active)
        if got <= -2:
            bad = -2 - got
            raise EnvConfigError(f"action: must be finite, got {actions[bad]!r} (env {bad})")
        idx = slice(None) if everyone else np.flatnonzero(active)
        if e0._reward_fn is not None or e0._terminated_fn is not None:
            obs, a = self._obs[idx], self._act_buf[idx]
            if e0._terminated_fn is not None:
                term = np.asarray(e0._terminated_fn.batch(obs, a), dtype=bool)
                self._term[idx] = term
                if e0.max_actions is not None:
                    self._trunc[idx] = ~term & (self._actions[idx] >= e0.max_actions)
            if e0._reward_fn is not None:
                self._rewards[idx] = np.asarray(e0._reward_fn.batch(obs, a), dtype=np.float64)
            if e0._penalty:
                self._rewards[idx] = np.where(self._term[idx], self._rewards[idx] - e0._penalty, self._rewards[idx])
        times = self._stepper.times
        if "t" not in infos:
            if everyone:
                infos["t"], infos["_t"] = times.copy(), np.ones(n, dtype=bool)
                return infos
            infos["t"], infos["_t"] = np.zeros(n), np.zeros(n, dtype=bool)
        infos["t"][idx], infos["_t"][idx] = times[idx], True
        return infos

    def _advance_plain(self, actions, active, infos):
        """:meth:`_advance` for plain FMUEnvs: the same arithmetic as FMUEnv's hooks, on the whole batch
        (``active``: a mask of the envs to step, or None for every env)."""
        if self._plain_args is not None:
            return self._advance_plain_c(actions, active, infos)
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
