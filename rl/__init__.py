"""Reinforcement learning on the plant FMU: a Gymnasium environment, PPO training, evaluation.

:class:`FMUEnv` wraps any FMI 2.0 co-simulation FMU as a Gymnasium environment by variable names
(or a YAML file, :mod:`rl.fmu_env_config`); the planar quadrotor task
:class:`PlanarQuadrotorEnv` is built on it. Trained policies are saved in the pickle-free format
of :mod:`controllers.policy` (whose block flies them in the co-simulation master);
:mod:`rl.import_policy` converts a stable-baselines3 zip.

Importing this package registers the environments ``quadcosim/PlanarQuadrotor-v0`` and
``quadcosim/FMU-v0`` (an :class:`FMUEnv`: ``gymnasium.make("quadcosim/FMU-v0", config="env.yaml")``), both
with a vector entry point: ``gymnasium.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point",
...)`` gives an :class:`rl.vec_env.FMUVecEnv` (N FMUs stepped in one compiled call).
"""

import gymnasium

from .config import EnvConfig, EnvConfigError
from .env import ENV_ID, PlanarQuadrotorEnv
from .fmu_env import FMU_ENV_ID, FMUEnv

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="rl.env:PlanarQuadrotorEnv",
                       vector_entry_point="rl.vec_env:make_quadrotor_vec_env")
if FMU_ENV_ID not in gymnasium.registry:
    gymnasium.register(id=FMU_ENV_ID, entry_point="rl.fmu_env:FMUEnv", vector_entry_point="rl.vec_env:make_fmu_vec_env")

__all__ = ["ENV_ID", "FMU_ENV_ID", "EnvConfig", "EnvConfigError", "FMUEnv", "FMUVecEnv", "PlanarQuadrotorEnv"]


def __getattr__(name):
    if name == "FMUVecEnv":  # (rl.vec_env imported on first use)
        from .vec_env import FMUVecEnv

        return FMUVecEnv
    raise AttributeError(f"module 'rl' has no attribute {name!r}")
