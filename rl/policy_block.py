"""A trained policy as a co-simulation block (:class:`controllers.base.Block`).

The block reads the setpoint and the measured state, builds the observation with the
environment's own :class:`rl.interface.Observer` and maps the action to (u1, u2) with the
environment's :func:`rl.interface.action_to_thrusts` / :func:`thrusts_to_inputs`, all
configured from the ``config.json`` saved beside the policy. It samples every ``dt`` of
training (0.02 s by default); the master holds its outputs in between, as the FMU holds
its inputs over one environment step.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from controllers.base import Block
from fmu_plant.core.errors import QuadcosimError

from .config import EnvConfig
from .interface import Observer, action_to_thrusts, thrusts_to_inputs

POLICY_INPUTS = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega")


_MODELS: dict = {}


def load_model(path):
    """Load a stable-baselines3 PPO model on the CPU (QuadcosimError if it cannot be read).

    Loaded models are cached per (file, size, modification time): evaluations run many
    scenarios with the same policy, and a block never changes its model's weights.
    """
    from stable_baselines3 import PPO

    p = Path(path)
    if not p.exists():
        raise QuadcosimError(f"policy: no such file {str(p)!r}")
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _MODELS:
        try:
            _MODELS[key] = PPO.load(str(p), device="cpu")
        except Exception as e:  # zip/pickle/torch errors: report the file
            raise QuadcosimError(f"policy: cannot load {str(p)!r}: {type(e).__name__}: {e}") from e
    return _MODELS[key]


class PolicyBlock(Block):
    """Maps (x_des, y_des, x, y, phi, vx, vy, omega) to (u1, u2) with a trained policy.

    Args:
        policy: path of a policy zip (its ``config.json`` beside it gives the environment
            settings), or a loaded model with ``predict``
        env_config: the :class:`EnvConfig` of training (default: read from ``config.json``)
        name: block name
        outputs: names of the (u1, u2) outputs; add "F1", "F2" to also write the thrusts
        deterministic: use the policy's mean action (default True)
    """

    inputs = POLICY_INPUTS

    def __init__(self, policy, env_config: EnvConfig | dict | None = None, name: str = "policy",
                 outputs: Sequence[str] = ("u1", "u2"), deterministic: bool = True):
        if isinstance(policy, (str, Path)):
            if env_config is None:
                from .train import load_policy_config

                env_config = load_policy_config(policy)["env"]
            self.policy_path = str(policy)
            self.model = load_model(policy)
        else:
            self.policy_path = None
            self.model = policy
        if env_config is None:
            raise QuadcosimError("policy block: env_config is required with an in-memory model")
        outputs = tuple(outputs)
        if len(outputs) not in (2, 4):
            raise QuadcosimError(f"policy block outputs: expected (u1, u2[, F1, F2]) names, got {outputs!r}")
        self.config = EnvConfig.from_mapping(env_config)
        self.name = name
        self.outputs = outputs
        self.sample_period = self.config.dt
        self.deterministic = bool(deterministic)
        self.observer = Observer(self.config)
        self._motor_max = self.config.motor_max
        self._span = self.config.L
        self.last_action = (0.0, 0.0)

    def reset(self, t0: float = 0.0) -> None:
        self.observer.reset()
        self.last_action = (0.0, 0.0)

    def act(self, state, goal) -> np.ndarray:
        """The policy's action for a state and goal (updates the observer's memory)."""
        obs = self.observer.observe(state, goal)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        action = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        self.observer.record_action(action)
        return action

    def step(self, t, u):
        x_des, y_des = u[0], u[1]
        action = self.act(u[2:8], (x_des, y_des))
        self.last_action = (float(action[0]), float(action[1]))
        f1, f2 = action_to_thrusts(action, self._motor_max)
        u1, u2 = thrusts_to_inputs(f1, f2, self._span)
        return (u1, u2) if len(self.outputs) == 2 else (u1, u2, f1, f2)


def _policy_factory(scenario, outputs: tuple) -> list:
    """Blocks of a scenario's ``controller: {type: policy, policy: PATH}`` (see cosim.blocks)."""
    from fmu_plant.core.errors import ScenarioError

    c = scenario.controller
    if c.options:
        raise ScenarioError([f"controller.options: the policy block takes no options, got "
                             f"{', '.join(sorted(c.options))}"], scenario.source)
    block = PolicyBlock(scenario.resolve(c.policy), outputs=outputs, deterministic=c.deterministic)
    if c.sample_period is not None and abs(c.sample_period - block.sample_period) > 1e-12:
        raise ScenarioError([f"controller.sample_period: {c.sample_period!r} s differs from the policy's "
                             f"training step dt = {block.sample_period!r} s"], scenario.source)
    return [block]


def _register():
    try:
        from cosim.blocks import register_controller
    except ImportError:  # the co-simulation package is optional for the block itself
        return
    register_controller("policy", _policy_factory)


_register()
