"""The quadrotor task's step on a whole batch: :class:`QuadrotorBatch`, used by :class:`rl.vec_env.FMUVecEnv`
for N :class:`rl.env.PlanarQuadrotorEnv` on the compiled vector step.

A single env maps its action to the FMU inputs, then builds its observation, termination, reward and info
with Python per env (its hooks in :mod:`rl.env`, the observer of :mod:`controllers.policy`). This class does
the same arithmetic for the N envs in two C calls around the compiled FMU step (``rl/native/quadrotor_task.c``:
the action mapping before, the observation, ends and reward after), operation for operation and in the same
order, so that every observation, reward, end and info is bit for bit the single env's
(tests/test_vecenv_task.py compares them over seeded steps with resets, gusts, wind, moving references,
tracking observations and the overshoot term). The functions whose last bits libm does not promise to share
with Python's ``math`` (``hypot`` is CPython's own; ``sin``, ``cos``, ``exp``) are Python's, mapped over the
batch; a gust's value and a moving reference's state are the env's own functions, called for the envs that
have one.

The episode's draws and resets stay the env's own (:meth:`rl.env.PlanarQuadrotorEnv.reset`);
:meth:`load` copies a freshly reset env's episode into the batch. During the batched steps the envs'
own step attributes (``state``, ``goal``, ``t``, the observer's integral, ...) are not kept up to date:
:meth:`store` writes them back (``FMUVecEnv.call``, ``get_attr`` and ``set_attr`` do it first, and
reload afterwards), except the render trail, which only a rendering env keeps (the batch takes envs
without a ``render_mode`` only).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
from pathlib import Path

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


TASK_SOURCE = Path(__file__).resolve().parent / "native" / "quadrotor_task.c"
_D, _L, _P = ctypes.c_double, ctypes.c_long, ctypes.c_void_p


class _Settings(ctypes.Structure):
    """quadrotor_task.c's qt_settings."""
    _fields_ = [*((f, _L) for f in ("n_envs", "tracking", "max_actions", "success_steps", "n_feat")),
                *((f, _D) for f in ("motor_max", "arm", "dt", "r_int", "i_lim", "e_clip", "v_scale", "w_scale",
                                    "bound", "a_scale", "a_lim", "flight_box", "max_tilt", "w_alive", "w_dist",
                                    "w_precision", "w_tilt", "w_rate", "w_vel", "w_effort", "w_smooth",
                                    "w_overshoot", "crash_penalty", "reward_scale", "success_radius",
                                    "success_tilt"))]


#: quadrotor_task.c's qt_arrays, in its order: (field, the numpy dtype of the array)
_ARRAYS = (("actions", np.float64), ("a", np.float64), ("pa", np.float64), ("prev_action", np.float64),
           ("thrusts", np.float64), ("dist", np.float64), ("gust", np.float64), ("has_gust", np.uint8),
           ("inputs", np.float64), ("out", np.float64), ("goal", np.float64), ("ref_velocity", np.float64),
           ("d", np.float64), ("sin_phi", np.float64), ("cos_phi", np.float64), ("prec", np.float64),
           ("integral", np.float64), ("first", np.uint8), ("prev_ref", np.float64), ("has_prev_ref", np.uint8),
           ("recent_ok", ctypes.c_long), ("actions_taken", ctypes.c_long), ("obs", np.float32),
           ("rewards", np.float64), ("term", np.bool_), ("trunc", np.bool_), ("success", np.uint8))


class _Arrays(ctypes.Structure):
    _fields_ = [(f, _P) for f, _ in _ARRAYS]


def task_library():
    """(quadrotor_task.c compiled and loaded, None) or (None, why not)."""
    from fmu_plant.c_library import load_c_library

    lib, why = load_c_library(TASK_SOURCE, "vec-task")
    if lib is not None and not getattr(lib, "_qt_typed", False):
        lib.qt_inputs.restype = _L
        lib.qt_inputs.argtypes = [_P, _P, _P]
        lib.qt_finish.restype = None
        lib.qt_finish.argtypes = [_P, _P, _P]
        lib._qt_typed = True
    return lib, why


class QuadrotorBatch:
    """The per-step state and arithmetic of the N :class:`~rl.env.PlanarQuadrotorEnv` of ``venv`` (an
    :class:`rl.vec_env.FMUVecEnv` on the compiled step), on its buffers (see the module docstring)."""

    def __init__(self, venv, lib):
        self.venv, self.lib, self.envs = venv, lib, venv.envs
        n = self.n = len(self.envs)
        e0 = self.envs[0]
        cfg, spec = self.cfg, self.spec = e0.config, e0.observer.spec
        self.t0, self.h = e0.start_time, e0.step_size
        self.mass = np.zeros(n)
        self.state = np.zeros((n, 6))
        self.gusts: dict[int, tuple] = {}       # env -> its gust of this episode
        self.references: dict[int, object] = {}  # env -> its moving reference of this episode
        st = venv._stepper
        given = {"inputs": st.inputs, "out": st.outputs, "actions_taken": venv._actions, "obs": venv._obs,
                 "rewards": venv._rewards, "term": venv._term, "trunc": venv._trunc}
        shapes = {"actions": 2, "a": 2, "pa": 2, "prev_action": 2, "thrusts": 2, "dist": 3, "gust": 2, "goal": 2,
                  "ref_velocity": 2, "integral": 2, "prev_ref": 2}
        self.b = {}
        for name, dtype in _ARRAYS:
            arr = given.get(name)
            if arr is None:
                arr = np.zeros((n, shapes[name]) if name in shapes else n, dtype=dtype)
            # the C side reads and writes them in place: contiguous, of its element types, never reallocated
            assert arr.flags.c_contiguous and arr.dtype == np.dtype(dtype) and len(arr) == n, name
            self.b[name] = arr
        self.arrays = _Arrays(*(self.b[f].ctypes.data for f, _ in _ARRAYS))
        self.settings = _Settings(
            n, int(spec.tracking), -1 if e0.max_actions is None else e0.max_actions, cfg.success_steps,
            len(spec.features), e0.motor_max, e0.nominal.L, spec.dt, spec.integral_radius, spec.integral_limit,
            spec.error_clip, spec.velocity_scale, spec.rate_scale, spec.bound, spec.accel_scale, spec.accel_limit,
            cfg.flight_box, cfg.max_tilt, cfg.w_alive, cfg.w_dist, cfg.w_precision, cfg.w_tilt, cfg.w_rate,
            cfg.w_vel, cfg.w_effort, cfg.w_smooth, float(getattr(cfg, "w_overshoot", 0.0)), cfg.crash_penalty,
            cfg.reward_scale, cfg.success_radius, cfg.success_tilt)
        self._p_settings, self._p_arrays = ctypes.addressof(self.settings), ctypes.addressof(self.arrays)
        self._mask = np.zeros(n, dtype=np.uint8)

    # ------------------------------------------------------------ the envs' own attributes
    def load(self, i: int) -> None:
        """Take env i's episode and step state (after its reset, or after a user changed its attributes)."""
        e, b = self.envs[i], self.b
        b["goal"][i] = e.goal
        b["ref_velocity"][i] = e.ref_velocity
        b["dist"][i] = e._dist
        self.mass[i] = e.params.m
        ob = e.observer
        b["integral"][i] = ob.integral
        b["prev_action"][i] = ob.prev_action
        b["has_prev_ref"][i] = ob.prev_ref_velocity is not None
        b["prev_ref"][i] = ob.prev_ref_velocity if ob.prev_ref_velocity is not None else (0.0, 0.0)
        b["first"][i] = ob._first
        b["recent_ok"][i] = e._recent_ok
        self.state[i] = e.state
        b["thrusts"][i] = e.thrusts
        b["pa"][i] = e._prev
        b["has_gust"][i] = e.gust is not None
        for table, value in ((self.gusts, e.gust), (self.references, e.reference)):
            if value is None:
                table.pop(i, None)
            else:
                table[i] = value

    def store(self, i: int, steps: int, actions_taken: int, values) -> None:
        """Write the batch's step state of env i back into the env (its attributes as its own steps leave them)."""
        e, b = self.envs[i], self.b
        if values is not None:
            e.values = np.asarray(values, dtype=np.float64).tolist()
            e.state = list(e.values)
        e.goal = tuple(b["goal"][i].tolist())
        e.ref_velocity = tuple(b["ref_velocity"][i].tolist())
        ob = e.observer
        ob.integral = b["integral"][i].tolist()
        ob.prev_action = tuple(b["prev_action"][i].tolist())
        ob.prev_ref_velocity = tuple(b["prev_ref"][i].tolist()) if b["has_prev_ref"][i] else None
        ob._first = bool(b["first"][i])
        e._recent_ok = int(b["recent_ok"][i])
        e.thrusts = tuple(b["thrusts"][i].tolist())
        e._prev = tuple(b["pa"][i].tolist())
        e.steps, e.actions_taken = int(steps), int(actions_taken)
        e.t = e.start_time + e.steps * e.step_size

    # ------------------------------------------------------------------------ the step
    def _mask_of(self, active):
        if active is None:
            return None
        np.copyto(self._mask, active, casting="unsafe")
        return self._mask.ctypes.data

    def inputs(self, actions, active, steps) -> None:
        """The FMU inputs of the active envs (``active``: a mask, None: all) in the stepper's input buffer
        (PlanarQuadrotorEnv.action_to_inputs; EnvConfigError for the first action that is not finite, nothing
        changed then); ``steps``: every env's communication steps before this one."""
        b, given = self.b, actions
        if actions.dtype.kind not in "fiub":
            actions = np.asarray(actions, dtype=np.float64)
        np.copyto(b["actions"], actions.reshape(self.n, 2), casting="same_kind")
        for i, gust in self.gusts.items():  # rl.env.gust_value at the step's start time (FMUEnv.t)
            if active is None or active[i]:
                b["gust"][i] = _gust_value(gust, self.t0 + int(steps[i]) * self.h)
        got = self.lib.qt_inputs(self._p_settings, self._p_arrays, self._mask_of(active))
        if got <= -2:
            raise EnvConfigError(f"action: must be finite, got {given[-2 - got]!r}")

    def finish(self, active, times) -> dict:
        """Observations, rewards, ends (in the vector env's buffers) and the infos of the active envs after their
        FMUs stepped (``times``: every env's time after the step). Returns the infos as arrays over all envs
        (Gymnasium's layout with the ``_key`` masks)."""
        b = self.b
        rows = slice(None) if active is None else np.flatnonzero(active)
        for i, ref in self.references.items():  # PlanarQuadrotorEnv._set_reference(t)
            if active is None or active[i]:
                x, y, vx, vy = ref.state(float(times[i]))
                b["goal"][i] = (x, y)
                b["ref_velocity"][i] = (vx, vy)
        out, goal = b["out"], b["goal"]
        ex, ey = (goal[:, 0] - out[:, 0]).tolist(), (goal[:, 1] - out[:, 1]).tolist()
        d = b["d"]
        d[:] = list(map(_hypot, ex, ey))
        phi = out[:, 2].tolist()
        b["sin_phi"][:] = list(map(_sin, phi))
        b["cos_phi"][:] = list(map(_cos, phi))
        b["prec"][:] = list(map(_exp, (-d / self.cfg.precision_scale).tolist()))
        self.lib.qt_finish(self._p_settings, self._p_arrays, self._mask_of(active))
        self.state[rows] = out[rows]
        n = self.n
        on = np.ones(n, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
        thrusts = np.fromiter(map(tuple, b["thrusts"].tolist()), dtype=object, count=n)  # (f1, f2) of floats
        info = {"state": out.copy(), "goal": goal.copy(), "t": np.asarray(times, dtype=np.float64), "thrusts": thrusts,
                "mass": self.mass.copy()}
        masks = dict.fromkeys(info, on)
        ended = (self.venv._term | self.venv._trunc) & on
        if ended.any():  # PlanarQuadrotorEnv.end_info
            info["is_success"] = b["success"] != 0
            masks["is_success"] = ended
        return info, masks


def _gust_value(gust, t):
    from .env import gust_value

    return gust_value(gust, t)


__all__ = ["KNOWN_FIELDS", "TASK_SOURCE", "QuadrotorBatch", "task_library", "why_not_batched"]
