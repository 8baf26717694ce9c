"""The quadrotor task's step on a whole batch: :class:`QuadrotorBatch`, used by :class:`rl.vec_env.FMUVecEnv`
for N :class:`rl.env.PlanarQuadrotorEnv` on the compiled vector step.

A single env maps its action to the FMU inputs, then builds its observation, termination, reward and info
with Python per env (its hooks in :mod:`rl.env`, the observer of :mod:`controllers.policy`). This class does
the same arithmetic on arrays of the N envs, operation for operation and in the same order, so that every
observation, reward, end and info is bit for bit the single env's (tests/test_vecenv_task.py compares them
over 1,000 seeded steps with resets, gusts, wind, moving references and tracking observations). The
functions whose last bits numpy does not promise to share with Python's ``math`` (``hypot``, ``sin``,
``cos``, ``exp``) are Python's own, mapped over the batch; a gust's value and a moving reference's state
are the env's own functions, called for the envs that have one.

The episode's draws and resets stay the env's own (:meth:`rl.env.PlanarQuadrotorEnv.reset`);
:meth:`load` copies a freshly reset env's episode into the batch. During the batched steps the envs'
own step attributes (``state``, ``goal``, ``t``, the observer's integral, ...) are not kept up to date:
:meth:`store` writes them back (``FMUVecEnv.call``, ``get_attr`` and ``set_attr`` do it first, and
reload afterwards), except the render trail, which only a rendering env keeps (the batch takes envs
without a ``render_mode`` only).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .config import EnvConfig, EnvConfigError

#: the EnvConfig fields whose laws the batch repeats; a field not listed (a new one) must be at its
#: default for the batch to be used, otherwise the envs keep their own per-env hooks
KNOWN_FIELDS = frozenset((
    "m", "g", "L", "J", "dt", "episode_time", "integrator", "max_substep", "thrust_to_weight",
    "start_box", "goal_box", "rest_start_prob", "v0_max", "phi0_max", "omega0_max", "flight_box", "max_tilt",
    "success_radius", "success_tilt", "success_time", "obs_error_clip", "int_radius", "int_limit",
    "tracking_obs", "accel_scale", "accel_limit", "precision_scale", "w_alive", "w_dist", "w_precision",
    "w_tilt", "w_rate", "w_vel", "w_effort", "w_smooth", "crash_penalty", "w_overshoot", "reward_scale",
    "mass_range", "inertia_range", "wind_max", "torque_dist_max", "gust_prob", "gust_max_x", "gust_max_y",
    "track_prob", "track_period_min", "track_period_max", "track_size_min", "track_size_max",
))

_hypot, _sin, _cos, _exp = math.hypot, math.sin, math.cos, math.exp


def why_not_batched(envs) -> str | None:
    """Why the envs cannot be stepped by :class:`QuadrotorBatch` (None: they can)."""
    from .env import PlanarQuadrotorEnv

    e0 = envs[0]
    for i, e in enumerate(envs):
        if type(e) is not PlanarQuadrotorEnv:
            return f"env {i} is a {type(e).__name__}, not a PlanarQuadrotorEnv"
        if e.render_mode is not None:
            return f"env {i} renders (render_mode {e.render_mode!r})"
        if e.config != e0.config or e.motor_max != e0.motor_max or e.nominal != e0.nominal:
            return f"env {i} has another config than env 0"
        if e.steps_per_action != e0.steps_per_action or e.observer.spec != e0.observer.spec:
            return f"env {i} has another observation or action timing than env 0"
    cfg = e0.config
    for f in dataclasses.fields(EnvConfig):
        if f.name not in KNOWN_FIELDS and getattr(cfg, f.name) != (
                f.default if f.default is not dataclasses.MISSING else f.default_factory()):
            return f"EnvConfig.{f.name} = {getattr(cfg, f.name)!r} is not repeated by rl.vec_task"
    if len(e0.observer.spec.features) != e0.observation_space.shape[0]:
        return "the observation has other features than the observer's"
    return None


class QuadrotorBatch:
    """The per-step state and arithmetic of N :class:`~rl.env.PlanarQuadrotorEnv` (see the module docstring)."""

    def __init__(self, envs):
        self.envs = envs
        n = self.n = len(envs)
        e0 = envs[0]
        self.cfg = e0.config
        self.spec = e0.observer.spec
        self.motor_max, self.arm = e0.motor_max, e0.nominal.L
        self.t0, self.h, self.max_actions = e0.start_time, e0.step_size, e0.max_actions
        self.goal = np.zeros((n, 2))
        self.ref_velocity = np.zeros((n, 2))
        self.dist = np.zeros((n, 3))
        self.mass = np.zeros(n)
        self.integral = np.zeros((n, 2))
        self.prev_action = np.zeros((n, 2))
        self.prev_ref = np.zeros((n, 2))
        self.has_prev_ref = np.zeros(n, dtype=bool)
        self.first = np.zeros(n, dtype=bool)
        self.recent_ok = np.zeros(n, dtype=np.int64)
        self.state = np.zeros((n, 6))
        self.thrusts = [(0.0, 0.0)] * n
        self.prev = [(0.0, 0.0)] * n  # each env's previous action before its last step (env._prev)
        self.gusts: dict[int, tuple] = {}       # env -> its gust of this episode
        self.references: dict[int, object] = {}  # env -> its moving reference of this episode

    # ------------------------------------------------------------ the envs' own attributes
    def load(self, i: int) -> None:
        """Take env i's episode and step state (after its reset, or after a user changed its attributes)."""
        e = self.envs[i]
        self.goal[i] = e.goal
        self.ref_velocity[i] = e.ref_velocity
        self.dist[i] = e._dist
        self.mass[i] = e.params.m
        ob = e.observer
        self.integral[i] = ob.integral
        self.prev_action[i] = ob.prev_action
        self.has_prev_ref[i] = ob.prev_ref_velocity is not None
        self.prev_ref[i] = ob.prev_ref_velocity if ob.prev_ref_velocity is not None else (0.0, 0.0)
        self.first[i] = ob._first
        self.recent_ok[i] = e._recent_ok
        self.state[i] = e.state
        self.thrusts[i] = e.thrusts
        self.prev[i] = e._prev
        for table, value in ((self.gusts, e.gust), (self.references, e.reference)):
            if value is None:
                table.pop(i, None)
            else:
                table[i] = value

    def store(self, i: int, steps: int, actions_taken: int, values) -> None:
        """Write the batch's step state of env i back into the env (its attributes as its own steps leave them)."""
        e = self.envs[i]
        if values is not None:
            e.values = np.asarray(values, dtype=np.float64).tolist()
            e.state = list(e.values)
        e.goal = tuple(self.goal[i].tolist())
        e.ref_velocity = tuple(self.ref_velocity[i].tolist())
        ob = e.observer
        ob.integral = self.integral[i].tolist()
        ob.prev_action = tuple(self.prev_action[i].tolist())
        ob.prev_ref_velocity = tuple(self.prev_ref[i].tolist()) if self.has_prev_ref[i] else None
        ob._first = bool(self.first[i])
        e._recent_ok = int(self.recent_ok[i])
        e.thrusts = self.thrusts[i]
        e._prev = self.prev[i]
        e.steps, e.actions_taken = int(steps), int(actions_taken)
        e.t = e.start_time + e.steps * e.step_size

    # ------------------------------------------------------------------------ the step
    def inputs(self, actions, rows, steps) -> np.ndarray:
        """The checked actions of ``rows`` (clipped, float64; EnvConfigError for the first that is not
        finite) and the FMU inputs they map to (one row each, PlanarQuadrotorEnv.action_to_inputs);
        ``steps``: the rows' communication steps before this one."""
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(len(actions), 2)[rows], -1.0, 1.0)
        finite = np.isfinite(a).all(axis=1)
        if not finite.all():
            bad = int(np.arange(self.n)[rows][np.flatnonzero(~finite)[0]])
            raise EnvConfigError(f"action: must be finite, got {actions[bad]!r}")
        rlist = np.arange(self.n)[rows].tolist()
        pa = self.prev_action[rows].copy()  # (rows may be a slice: a view otherwise)
        for j, i in enumerate(rlist):
            self.prev[i] = tuple(pa[j].tolist())
        f = 0.5 * self.motor_max * (a + 1.0)  # controllers.policy.action_to_thrusts
        f1, f2 = f[:, 0], f[:, 1]
        u = np.empty((len(a), 5))
        u[:, 0] = f1 + f2  # controllers.actuator.thrusts_to_inputs
        u[:, 1] = 0.5 * self.arm * (f1 - f2)
        u[:, 2:] = self.dist[rows]
        for i, t1, t2 in zip(rlist, f1.tolist(), f2.tolist()):
            self.thrusts[i] = (t1, t2)
        if self.gusts:
            from .env import gust_value

            for j, i in enumerate(rlist):
                gust = self.gusts.get(i)
                if gust is not None:
                    gx, gy = gust_value(gust, self.t0 + int(steps[j]) * self.h)
                    u[j, 2] = self.dist[i, 0] + gx
                    u[j, 3] = self.dist[i, 1] + gy
        self._a, self._pa = a, pa
        return u

    def finish(self, rows, out, times, actions_taken):
        """Observation, termination, truncation, reward and infos of ``rows`` after their FMUs stepped
        (``out``: their outputs, ``times``: their times after the step, ``actions_taken``: their counts).
        Returns (obs float32, rewards, terminated, truncated, the infos of the rows as arrays)."""
        cfg, spec, a = self.cfg, self.spec, self._a
        rlist = np.arange(self.n)[rows].tolist()
        self.state[rows] = out
        self.prev_action[rows] = a  # Observer.record_action: a is clipped already
        for j, i in enumerate(rlist):  # PlanarQuadrotorEnv._set_reference(t)
            ref = self.references.get(i)
            if ref is not None:
                x, y, vx, vy = ref.state(float(times[j]))
                self.goal[i] = (x, y)
                self.ref_velocity[i] = (vx, vy)
        goal, refv = self.goal[rows], self.ref_velocity[rows]
        x, y, phi, vx, vy, omega = (out[:, c] for c in range(6))
        ex, ey = goal[:, 0] - x, goal[:, 1] - y
        d = np.array(list(map(_hypot, ex.tolist(), ey.tolist())))
        # Observer.observe
        first = self.first[rows]
        integ = self.integral[rows].copy()
        upd = ~first & (d < spec.integral_radius)
        if upd.any():
            lim = spec.integral_limit
            for c, e in ((0, ex), (1, ey)):
                integ[:, c] = np.where(upd, np.minimum(lim, np.maximum(-lim, integ[:, c] + e * spec.dt)), integ[:, c])
            self.integral[rows] = integ
        self.first[rows] = False
        far = d > spec.error_clip
        oex, oey = ex, ey
        if far.any():
            scale = np.where(far, spec.error_clip / np.where(far, d, 1.0), 1.0)
            oex, oey = np.where(far, ex * scale, ex), np.where(far, ey * scale, ey)
        phil = phi.tolist()
        cols = [oex, oey, vx * spec.velocity_scale, vy * spec.velocity_scale, np.array(list(map(_sin, phil))),
                np.array(list(map(_cos, phil))), omega * spec.rate_scale, integ[:, 0] / spec.integral_limit,
                integ[:, 1] / spec.integral_limit, a[:, 0], a[:, 1]]
        if spec.tracking:
            have = self.has_prev_ref[rows]
            prev = self.prev_ref[rows]
            lim = spec.accel_limit
            acc = [np.where(have, np.minimum(lim, np.maximum(-lim, (refv[:, c] - prev[:, c]) / spec.dt)), 0.0)
                   for c in (0, 1)]
            self.prev_ref[rows] = refv
            self.has_prev_ref[rows] = True
            cols += [refv[:, 0] * spec.velocity_scale, refv[:, 1] * spec.velocity_scale, acc[0] * spec.accel_scale,
                     acc[1] * spec.accel_scale]
        obs = np.stack(cols, axis=1).astype(np.float32)
        np.clip(obs, -spec.bound, spec.bound, out=obs)
        # PlanarQuadrotorEnv.is_terminated, the truncation of FMUEnv.end_step
        term = (np.abs(x) > cfg.flight_box) | (np.abs(y) > cfg.flight_box) | (np.abs(phi) > cfg.max_tilt)
        trunc = ~term & (actions_taken >= self.max_actions) if self.max_actions is not None else \
            np.zeros(len(term), dtype=bool)
        # PlanarQuadrotorEnv.step_reward
        pa = self._pa
        da0, da1 = a[:, 0] - pa[:, 0], a[:, 1] - pa[:, 1]
        evx, evy = vx - refv[:, 0], vy - refv[:, 1]
        prec = np.array(list(map(_exp, (-d / cfg.precision_scale).tolist())))
        r = (cfg.w_alive - cfg.w_dist * d + cfg.w_precision * prec
             - cfg.w_tilt * phi * phi - cfg.w_rate * omega * omega - cfg.w_vel * (evx * evx + evy * evy)
             - cfg.w_effort * (a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1]) - cfg.w_smooth * (da0 * da0 + da1 * da1))
        w_over = getattr(cfg, "w_overshoot", 0.0)
        if w_over:
            ox = np.where(ex != 0.0, _pos(np.where(ex > 0, -evx, evx)), 0.0)
            oy = np.where(ey != 0.0, _pos(np.where(ey > 0, -evy, evy)), 0.0)
            r = r - w_over * (ox * ox + oy * oy)
        r = np.where(term, r - cfg.crash_penalty, r)
        ok = (d < cfg.success_radius) & (np.abs(phi) < cfg.success_tilt)
        self.recent_ok[rows] = np.where(ok, self.recent_ok[rows] + 1, 0)
        r = r * cfg.reward_scale
        thrusts = np.full(len(rlist), None, dtype=object)
        for j, i in enumerate(rlist):
            thrusts[j] = self.thrusts[i]
        info = {"state": np.array(out, dtype=np.float64), "goal": goal, "t": np.asarray(times, dtype=np.float64),
                "thrusts": thrusts, "mass": self.mass[rows]}
        ended = term | trunc
        if ended.any():  # PlanarQuadrotorEnv.end_info
            info["is_success"] = (trunc & (self.recent_ok[rows] >= cfg.success_steps), ended)
        return obs, r, term, trunc, info


def _pos(v):
    """max(0.0, v) elementwise as Python's max takes it (0.0 unless v > 0)."""
    return np.where(v > 0.0, v, 0.0)


__all__ = ["KNOWN_FIELDS", "QuadrotorBatch", "why_not_batched"]
