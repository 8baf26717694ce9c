"""The agent's interface to the plant, shared by the environment and the policy block.

* :func:`action_to_thrusts` / :func:`thrusts_to_inputs`: actions in [-1, 1]^2 are the two
  motor thrusts F1 (right rotor, at +L/2) and F2 (left rotor), each in [0, motor_max];
  action 0 is hover for the nominal plant. u1 = F1 + F2, u2 = (L/2)(F1 - F2).
* :class:`Observer`: builds the float32 observation from a measured state and a goal, and
  keeps the memory the observation needs (integral of the position error, previous
  action). The environment and :class:`rl.policy_block.PolicyBlock` both call
  ``observe`` once per control step and ``record_action`` after choosing the action, so a
  trained policy sees exactly the same signals in the co-simulation as in training.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.actuator import thrusts_to_inputs as thrusts_to_inputs  # re-exported for rl users

from .config import EnvConfig

#: names of the observation entries, in order
OBS_NAMES = ("ex", "ey", "vx", "vy", "sin_phi", "cos_phi", "omega", "int_ex", "int_ey", "prev_a1",
             "prev_a2")
OBS_DIM = len(OBS_NAMES)
#: observations are clipped to this magnitude (the observation space's bound)
OBS_BOUND = 10.0
_V_SCALE = 0.5       # 1/(m/s)
_OMEGA_SCALE = 0.1   # 1/(rad/s)


def action_to_thrusts(action, motor_max: float) -> tuple[float, float]:
    """Motor thrusts (F1, F2) in N for an action in [-1, 1]^2 (clipped)."""
    a1 = min(1.0, max(-1.0, float(action[0])))
    a2 = min(1.0, max(-1.0, float(action[1])))
    return 0.5 * motor_max * (a1 + 1.0), 0.5 * motor_max * (a2 + 1.0)


class Observer:
    """Observation of the planar quadrotor relative to a goal (see :data:`OBS_NAMES`).

    * ``ex, ey``: goal minus position (m), scaled down to a length of at most
      ``obs_error_clip`` (1.5 m)
    * ``vx, vy``: velocity * 0.5 (s/m)
    * ``sin_phi, cos_phi``: of the roll angle
    * ``omega``: rate * 0.1 (s/rad)
    * ``int_ex, int_ey``: integral of the position error (m s), integrated only while
      within ``int_radius`` of the goal, clipped to +-``int_limit``, divided by ``int_limit``
    * ``prev_a1, prev_a2``: the previous action (0 after a reset)
    """

    def __init__(self, config: EnvConfig):
        self.config = config
        self._dt = config.dt
        self._r_int = config.int_radius
        self._lim = config.int_limit
        self._clip = config.obs_error_clip
        self.reset()

    def reset(self):
        self.integral = [0.0, 0.0]
        self.prev_action = (0.0, 0.0)
        self._first = True

    def observe(self, state, goal) -> np.ndarray:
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
        obs = np.array(
            (ex, ey, vx * _V_SCALE, vy * _V_SCALE, math.sin(phi), math.cos(phi), omega * _OMEGA_SCALE,
             self.integral[0] / self._lim, self.integral[1] / self._lim,
             self.prev_action[0], self.prev_action[1]),
            dtype=np.float32,
        )
        return np.clip(obs, -OBS_BOUND, OBS_BOUND, out=obs)

    def record_action(self, action):
        self.prev_action = (min(1.0, max(-1.0, float(action[0]))), min(1.0, max(-1.0, float(action[1]))))
