"""Reinforcement learning on the plant FMU: a Gymnasium environment, PPO training, evaluation.

Trained policies are saved in the pickle-free format of :mod:`controllers.policy` (whose block
flies them in the co-simulation master); :mod:`rl.import_policy` converts a stable-baselines3 zip.

Importing this package registers the environment ``quadcosim/PlanarQuadrotor-v0``.
"""

import gymnasium

from .config import EnvConfig, EnvConfigError
from .env import ENV_ID, PlanarQuadrotorEnv

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="rl.env:PlanarQuadrotorEnv")

__all__ = ["ENV_ID", "EnvConfig", "EnvConfigError", "PlanarQuadrotorEnv"]
