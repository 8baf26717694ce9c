"""A trained policy as data, and the block that flies it: no pickle, no code from the file.

A policy is a folder holding two files:

* ``policy.json`` (UTF-8 JSON object, validated strictly, see :func:`load_policy`): the
  format name and version, the network (``layer_sizes``, ``activation``), the observation
  mapping (the features in order and their scaling, the goal-relative terms), the action
  mapping (motor thrusts, motor limit, rotor span), the sample period, and two free-form
  sections that the block never interprets: ``env`` (the training environment's settings,
  used by ``quadcosim evaluate``) and ``provenance`` (where the weights came from);
* ``weights.npz``: the MLP's weights ``W0, b0, W1, b1, ...`` (``W`` as (out, in)), read with
  ``numpy.load(allow_pickle=False)`` after the archive's members, sizes, dtypes, shapes and
  values were checked; its SHA-256 is recorded in ``policy.json``.

Inference is numpy only (float64 from the stored float32 weights): ``a = clip(W_n h_{n-1} +
b_n, -1, 1)`` with ``h_k = act(W_k h_{k-1} + b_k)`` and ``h_0`` the observation of
:class:`Observer`. The observation and action mapping live here, once: the RL environment
(``rl/interface.py``) imports them, so a policy sees the same signals in the co-simulation
as in training. The files are read and checked by :mod:`controllers.policy_format`. A
stable-baselines3 zip is never opened here (``quadcosim import-policy --trust`` converts one,
and is the only place that loads such a file).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError, SimulationError
from fmikit.out_paths import claim_out_folder

from .actuator import thrusts_to_inputs
from .base import Block
from .policy_format import (
    ACTIVATIONS,
    FORMAT,
    OBS_NAMES,
    POLICY_FILE,
    TRACKING_OBS_NAMES,
    VERSION,
    WEIGHTS_FILE,
    PolicyFormatError,
    policy_file,
    read_policy_json,
    read_weights,
)

#: observations are clipped to this magnitude (the observation space's bound)
OBS_BOUND = 10.0
V_SCALE = 0.5       # 1/(m/s)
OMEGA_SCALE = 0.1   # 1/(rad/s)

POLICY_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega")


# --------------------------------------------------------- the mapping
def action_to_thrusts(action, motor_max: float) -> tuple[float, float]:
    """Motor thrusts (F1, F2) in N for an action in [-1, 1]^2 (clipped)."""
    a1 = min(1.0, max(-1.0, float(action[0])))
    a2 = min(1.0, max(-1.0, float(action[1])))
    return 0.5 * motor_max * (a1 + 1.0), 0.5 * motor_max * (a2 + 1.0)


@dataclass(frozen=True)
class ObservationSpec:
    """Settings of :class:`Observer` (the ``observation`` section of ``policy.json`` plus the sample period).

    ``tracking``: the features are :data:`TRACKING_OBS_NAMES` (the reference's velocity and
    acceleration appended, scaled by ``velocity_scale`` and ``accel_scale``, the acceleration
    clipped to +-``accel_limit`` m/s^2), else :data:`OBS_NAMES`."""

    dt: float
    error_clip: float = 1.5
    integral_radius: float = 0.3
    integral_limit: float = 0.2
    velocity_scale: float = V_SCALE
    rate_scale: float = OMEGA_SCALE
    bound: float = OBS_BOUND
    tracking: bool = False
    accel_scale: float = 0.5
    accel_limit: float = 3.0

    def __post_init__(self):
        for k, v in self.__dict__.items():
            if k == "tracking":
                if not isinstance(v, bool):
                    raise PolicyFormatError(f"observation.tracking: must be true or false, got {v!r}")
            elif not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise PolicyFormatError(f"observation.{k}: must be a finite number > 0, got {v!r}")

    @property
    def features(self) -> tuple[str, ...]:
        return TRACKING_OBS_NAMES if self.tracking else OBS_NAMES

    def as_json(self) -> dict:
        skip = ("dt", "tracking") + (() if self.tracking else ("accel_scale", "accel_limit"))
        d = {k: v for k, v in self.__dict__.items() if k not in skip}
        return {"features": list(self.features), "dtype": "float32", **d}


class Observer:
    """Observation of the planar quadrotor relative to a goal (see :data:`OBS_NAMES`).

    * ``ex, ey``: goal minus position (m), scaled down to a length of at most
      ``error_clip`` (1.5 m)
    * ``vx, vy``: velocity * ``velocity_scale`` (0.5 s/m)
    * ``sin_phi, cos_phi``: of the roll angle
    * ``omega``: rate * ``rate_scale`` (0.1 s/rad)
    * ``int_ex, int_ey``: integral of the position error (m s) over samples of ``dt``,
      integrated only while within ``integral_radius`` of the goal (not at the first sample
      after a reset), clipped to +-``integral_limit``, divided by ``integral_limit``
    * ``prev_a1, prev_a2``: the previous action (0 after a reset)
    * with ``spec.tracking``: ``vx_ref, vy_ref``: the reference's velocity * ``velocity_scale``;
      ``ax_ref, ay_ref``: its change since the previous sample / ``dt`` (0 at the first sample),
      clipped to +-``accel_limit``, * ``accel_scale``

    Every entry is then clipped to +-``bound``; the result is float32. Callers call
    ``observe`` once per control step and ``record_action`` after choosing the action.
    """

    def __init__(self, spec: ObservationSpec):
        self.spec = spec
        self._dt = spec.dt
        self._r_int = spec.integral_radius
        self._lim = spec.integral_limit
        self._clip = spec.error_clip
        self._vs = spec.velocity_scale
        self._ws = spec.rate_scale
        self._bound = spec.bound
        self._tracking = spec.tracking
        self._as, self._alim = spec.accel_scale, spec.accel_limit
        self.reset()

    def reset(self):
        self.integral = [0.0, 0.0]
        self.prev_action = (0.0, 0.0)
        self.prev_ref_velocity = None
        self._first = True

    def observe(self, state, goal, ref_velocity=(0.0, 0.0)) -> np.ndarray:
        """The observation at a sample (``ref_velocity``: the reference's velocity, read by a tracking spec)."""
        x, y, phi, vx, vy, omega = state[:6]
        ex, ey = goal[0] - x, goal[1] - y
        if self._first:
            self._first = False
        elif math.hypot(ex, ey) < self._r_int:
            lim = self._lim
            self.integral[0] = min(lim, max(-lim, self.integral[0] + ex * self._dt))
            self.integral[1] = min(lim, max(-lim, self.integral[1] + ey * self._dt))
        d = math.hypot(ex, ey)
        if d > self._clip:
            ex, ey = ex * (self._clip / d), ey * (self._clip / d)
        feats = (ex, ey, vx * self._vs, vy * self._vs, math.sin(phi), math.cos(phi), omega * self._ws,
                 self.integral[0] / self._lim, self.integral[1] / self._lim, self.prev_action[0], self.prev_action[1])
        if self._tracking:
            rvx, rvy = float(ref_velocity[0]), float(ref_velocity[1])
            prev = self.prev_ref_velocity
            ax = ay = 0.0
            if prev is not None:
                lim = self._alim
                ax = min(lim, max(-lim, (rvx - prev[0]) / self._dt))
                ay = min(lim, max(-lim, (rvy - prev[1]) / self._dt))
            self.prev_ref_velocity = (rvx, rvy)
            feats += (rvx * self._vs, rvy * self._vs, ax * self._as, ay * self._as)
        obs = np.array(feats, dtype=np.float32)
        return np.clip(obs, -self._bound, self._bound, out=obs)

    def record_action(self, action):
        self.prev_action = (min(1.0, max(-1.0, float(action[0]))), min(1.0, max(-1.0, float(action[1]))))


@dataclass(frozen=True)
class ActionSpec:
    """The ``action`` section: actions in [-1, 1]^2 are motor thrusts F_i = motor_max (a_i + 1) / 2,
    u1 = F1 + F2, u2 = (arm_length / 2)(F1 - F2) (``arm_length`` is the rotor span L)."""

    motor_max: float
    arm_length: float

    def __post_init__(self):
        for k, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise PolicyFormatError(f"action.{k}: must be a finite number > 0, got {v!r}")

    def as_json(self) -> dict:
        return {"mapping": "motor_thrusts", "clip": [-1.0, 1.0], "motor_max": self.motor_max,
                "arm_length": self.arm_length}


# --------------------------------------------------------------- the MLP
class MLP:
    """A feed-forward network: hidden layers with ``activation``, a linear output layer (numpy, float64)."""

    def __init__(self, weights: Sequence[np.ndarray], biases: Sequence[np.ndarray], activation: str = "tanh"):
        if activation not in ACTIVATIONS:
            raise PolicyFormatError(f"network.activation: expected one of {', '.join(ACTIVATIONS)}, "
                                    f"got {activation!r}")
        self.weights = [np.asarray(w, dtype=np.float64) for w in weights]
        self.biases = [np.asarray(b, dtype=np.float64) for b in biases]
        self.activation = activation
        self._act = ACTIVATIONS[activation]

    @property
    def layer_sizes(self) -> list[int]:
        return [self.weights[0].shape[1]] + [w.shape[0] for w in self.weights]

    def __call__(self, obs) -> np.ndarray:
        """The network's output for one observation (1-D) or a batch (2-D, one row each)."""
        h = np.asarray(obs, dtype=np.float64)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = h @ w.T + b
            if i < last:
                h = self._act(h)
        return h


@dataclass(frozen=True)
class Policy:
    """A loaded policy: the network, the mappings, and the file's free-form sections."""

    mlp: MLP
    observation: ObservationSpec
    action: ActionSpec
    sample_period: float
    env: dict
    provenance: dict
    path: Path | None = None
    weights_sha256: str = ""

    def act(self, obs) -> np.ndarray:
        """The deterministic action in [-1, 1]^2 for an observation (or a batch)."""
        return np.clip(self.mlp(obs), -1.0, 1.0)

    def to_json(self) -> dict:
        return {
            "format": FORMAT, "version": VERSION,
            "weights": {"file": WEIGHTS_FILE, "sha256": self.weights_sha256},
            "network": {"layer_sizes": self.mlp.layer_sizes, "activation": self.mlp.activation},
            "observation": self.observation.as_json(), "action": self.action.as_json(),
            "sample_period": self.sample_period, "env": self.env, "provenance": self.provenance,
        }


def save_policy(out_dir, weights, biases, activation, observation: ObservationSpec, action: ActionSpec,
                env: dict, provenance: dict) -> Path:
    """Write ``policy.json`` and ``weights.npz`` into ``out_dir``; return the folder.

    The weights are stored as float32; the folder is then loaded back with
    :func:`load_policy` (so what is written is what a reader accepts).
    """
    # only an earlier policy folder is written into (import-policy --out, train): a user's folder is refused
    out = claim_out_folder(out_dir, "policy folder", (POLICY_FILE,), (WEIGHTS_FILE,))
    out.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for i, (w, b) in enumerate(zip(weights, biases)):
        arrays[f"W{i}"] = np.ascontiguousarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.ascontiguousarray(b, dtype=np.float32)
    tmp = out / (WEIGHTS_FILE + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(out / WEIGHTS_FILE)
    digest = hashlib.sha256((out / WEIGHTS_FILE).read_bytes()).hexdigest()
    mlp = MLP(list(arrays.values())[0::2], list(arrays.values())[1::2], activation)
    pol = Policy(mlp, observation, action, observation.dt, dict(env), dict(provenance), out, digest)
    text = json.dumps(pol.to_json(), indent=1, sort_keys=True, allow_nan=False) + "\n"
    tmpj = out / (POLICY_FILE + ".tmp")
    tmpj.write_text(text, encoding="utf-8")
    tmpj.replace(out / POLICY_FILE)
    load_policy(out)
    return out


def load_policy(path) -> Policy:
    """Load a policy folder (or its ``policy.json``); PolicyFormatError naming the file and key."""
    f = policy_file(path)
    data = read_policy_json(f)
    weights, biases = read_weights(f.parent / WEIGHTS_FILE, data["network"]["layer_sizes"],
                                   data["weights"]["sha256"])
    obs = {k: v for k, v in data["observation"].items() if k not in ("features", "dtype")}
    obs["tracking"] = tuple(data["observation"].get("features", OBS_NAMES)) == TRACKING_OBS_NAMES
    try:
        spec = ObservationSpec(dt=data["sample_period"], **obs)
        action = ActionSpec(motor_max=data["action"]["motor_max"], arm_length=data["action"]["arm_length"])
    except PolicyFormatError as e:
        raise PolicyFormatError(f"{f}: {e}") from None
    if not (math.isfinite(data["sample_period"]) and data["sample_period"] > 0):
        raise PolicyFormatError(f"{f}: sample_period: must be a finite number > 0 s")
    return Policy(MLP(weights, biases, data["network"]["activation"]), spec, action,
                  float(data["sample_period"]), data.get("env", {}), data.get("provenance", {}), f.parent,
                  data["weights"]["sha256"])


# ----------------------------------------------------------- the block
class PolicyBlock(Block):
    """Maps (x_des, y_des, x, y, phi, vx, vy, omega) to (u1, u2) with a trained policy.

    Args:
        policy: a policy folder (or its ``policy.json``), or a loaded :class:`Policy`
        name: block name
        outputs: names of the (u1, u2) outputs; add "F1", "F2" to also write the thrusts
        feed_forward: also read the reference's velocity ``vx_des, vy_des`` (a tracking policy
            uses it; without it a tracking policy sees a reference at rest; a basic policy ignores it)

    It samples every ``sample_period`` of the policy (0.02 s for the committed one); the
    master holds its outputs in between, as the FMU holds its inputs over one environment step.
    """

    inputs = POLICY_INPUTS

    def __init__(self, policy, name: str = "policy", outputs: Sequence[str] = ("u1", "u2"),
                 feed_forward: bool = False):
        self.policy = policy if isinstance(policy, Policy) else load_policy(policy)
        self.feed_forward = bool(feed_forward) and self.policy.observation.tracking
        self.inputs = POLICY_INPUTS + (("vx_des", "vy_des") if self.feed_forward else ())
        outputs = tuple(outputs)
        if len(outputs) not in (2, 4):
            raise QuadcosimError(f"policy block outputs: expected (u1, u2[, F1, F2]) names, got {outputs!r}")
        self.name = name
        self.outputs = outputs
        self.sample_period = self.policy.sample_period
        self.observer = Observer(self.policy.observation)
        self._motor_max = self.policy.action.motor_max
        self._span = self.policy.action.arm_length
        self.last_action = (0.0, 0.0)

    def reset(self, t0: float = 0.0) -> None:
        self.observer.reset()
        self.last_action = (0.0, 0.0)

    def act(self, state, goal, ref_velocity=(0.0, 0.0)) -> np.ndarray:
        """The policy's action for a state and goal (updates the observer's memory)."""
        obs = self.observer.observe(state, goal, ref_velocity)
        action = self.policy.act(obs)
        self.observer.record_action(action)
        return action

    def step(self, t, u):
        action = self.act(u[2:8], (u[0], u[1]), (u[8], u[9]) if self.feed_forward else (0.0, 0.0))
        if not np.all(np.isfinite(action)):  # min(1, max(-1, nan)) is -1: "motors off", silently
            # the policy FMU's message (controllers/native/policy_controller.c: the first output, u1, is then NaN)
            raise SimulationError(f"{self.name}: the policy gave a non-finite u1 at t = {float(t)!r}", time=float(t),
                                  signal=self.outputs[0])
        self.last_action = (float(action[0]), float(action[1]))
        f1, f2 = action_to_thrusts(action, self._motor_max)
        u1, u2 = thrusts_to_inputs(f1, f2, self._span)
        return (u1, u2) if len(self.outputs) == 2 else (u1, u2, f1, f2)
