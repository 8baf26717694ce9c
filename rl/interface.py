"""The agent's interface to the plant, shared by the environment and the policy block.

The mapping itself lives in :mod:`controllers.policy` (one source, also used by the policy
block in the co-simulation master); this module adapts it to an :class:`EnvConfig`:

* :func:`action_to_thrusts` / :func:`thrusts_to_inputs`: actions in [-1, 1]^2 are the two
  motor thrusts F1 (right rotor, at +L/2) and F2 (left rotor), each in [0, motor_max];
  action 0 is hover for the nominal plant. u1 = F1 + F2, u2 = (L/2)(F1 - F2).
* :class:`Observer`: builds the float32 observation from a measured state and a goal
  (:data:`OBS_NAMES`), configured from an :class:`EnvConfig` (:func:`observation_spec`).
* :func:`action_spec`: the action section of a saved policy for an :class:`EnvConfig`.
"""

from __future__ import annotations

from controllers.actuator import thrusts_to_inputs as thrusts_to_inputs  # re-exported for rl users
from controllers.policy import OBS_BOUND, OBS_NAMES, ActionSpec, ObservationSpec, action_to_thrusts
from controllers.policy import Observer as _Observer
from controllers.policy_format import OBS_DIM

from .config import EnvConfig

__all__ = ["OBS_BOUND", "OBS_DIM", "OBS_NAMES", "Observer", "action_spec", "action_to_thrusts",
           "observation_spec", "thrusts_to_inputs"]


def observation_spec(config: EnvConfig) -> ObservationSpec:
    """The observation settings of an environment (sample period dt, error clip, integral)."""
    return ObservationSpec(dt=config.dt, error_clip=config.obs_error_clip, integral_radius=config.int_radius,
                           integral_limit=config.int_limit,
                           **({"tracking": True, "accel_scale": config.accel_scale, "accel_limit": config.accel_limit}
                              if config.tracking_obs else {}))


def action_spec(config: EnvConfig) -> ActionSpec:
    """The action mapping of an environment (motor limit of the nominal plant, rotor span)."""
    return ActionSpec(motor_max=config.motor_max, arm_length=config.L)


class Observer(_Observer):
    """:class:`controllers.policy.Observer` configured from an :class:`EnvConfig`."""

    def __init__(self, config: EnvConfig):
        self.config = config
        super().__init__(observation_spec(config))
