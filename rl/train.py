"""PPO training on the plant FMU (stable-baselines3).

:func:`train` runs PPO (MlpPolicy) on ``n_envs`` FMU environments in one process
(DummyVecEnv; on a small machine subprocesses and extra torch threads are slower), with a
linearly annealed learning rate, periodic deterministic evaluation (EvalCallback keeping
the best model by mean reward, plus the best by success rate), checkpoints, TensorBoard
and CSV logs. The output folder holds

* ``policy/``: the trained policy in the pickle-free format (:mod:`controllers.policy`:
  ``policy.json`` + ``weights.npz``; the best by success rate, or the final model if no
  evaluation ran), which ``quadcosim evaluate`` and scenarios read;
* ``config.json``: the environment config, the training settings, the command, the seed
  and library versions (also recorded in the policy's ``provenance``);
* ``sb3/``: stable-baselines3 zips (final, best, checkpoints) for resuming training only.
  Loading such a zip unpickles code from it: no quadcosim command reads them (``quadcosim
  import-policy --trust`` converts one explicitly); ``sb3/README.txt`` says so.
"""

from __future__ import annotations

import copy
import json
import math
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from cosim.result import atomic_write_text
from fmikit.arguments import SEED_MAX, whole_number
from fmikit.errors import QuadcosimError
from fmikit.out_paths import claim_out_folder

from .config import EnvConfig, EnvConfigError, dataclass_from_mapping
from .import_policy import export_sb3_policy

SB3_README = """stable-baselines3 zips of this training run (final model, best models, checkpoints), kept
for resuming training only. WARNING: loading one of these files with stable-baselines3
unpickles (runs) code stored in it. Load only zips you made yourself. No quadcosim command
reads them; the trained policy is ../policy/ (pickle-free: policy.json + weights.npz).
To convert a zip you trust: quadcosim import-policy ZIP --out DIR --trust
"""


#: the most environments one training process steps (each holds its own FMU instance: memory and start-up)
MAX_N_ENVS = 256


@dataclass(frozen=True)
class TrainConfig:
    """PPO settings (stable-baselines3 names)."""

    total_timesteps: int = 2_000_000
    n_envs: int = 8
    seed: int = 0
    learning_rate: float = 3e-4
    lr_final_fraction: float = 0.05
    n_steps: int = 1024
    batch_size: int = 512
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -0.5
    net_arch: tuple = (64, 64)
    eval_freq: int = 100_000
    eval_episodes: int = 50
    checkpoint_freq: int = 500_000
    torch_threads: int = 1
    env: dict = field(default_factory=dict)
    #: evaluation env settings over ``env`` (e.g. point goals only, a 2 cm success radius)
    eval_env: dict = field(default_factory=dict)
    #: train on rl.vec_env.FMUVecEnv (the FMUs stepped in one compiled call) instead of a DummyVecEnv
    vector_env: bool = False
    #: a saved policy folder the actor starts from (:func:`warm_start`); "" : a fresh network
    init_policy: str = ""
    #: with init_policy: the reference-velocity inputs start as minus the velocity inputs (see warm_start)
    init_velocity_error: bool = False
    #: stop after this wall time of training (s; 0: run all total_timesteps)
    max_wall_s: float = 0.0

    def __post_init__(self):
        for name in ("total_timesteps", "n_envs", "n_steps", "batch_size", "n_epochs", "eval_episodes",
                     "torch_threads"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v > 0):
                raise EnvConfigError(f"{name}: must be an integer > 0, got {v!r}")
        whole_number("seed (--seed)", self.seed, 0, SEED_MAX - 10_000)  # seed + i per environment
        if self.n_envs > MAX_N_ENVS:  # each environment holds its own FMU instance, all in this process
            raise EnvConfigError(f"n_envs (--n-envs): at most {MAX_N_ENVS} environments in one process (each holds "
                                 f"its own FMU instance), got {self.n_envs}")
        for name in ("eval_freq", "checkpoint_freq"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise EnvConfigError(f"{name}: must be an integer >= 0 (0: off), got {v!r}")
        if not (0 < self.learning_rate < 1):
            raise EnvConfigError(f"learning_rate: must be in (0, 1), got {self.learning_rate!r}")
        if not (0 <= self.lr_final_fraction <= 1):
            raise EnvConfigError(f"lr_final_fraction: must be in [0, 1], got {self.lr_final_fraction!r}")
        if not (0 < self.gamma <= 1 and 0 < self.gae_lambda <= 1):
            raise EnvConfigError(f"gamma, gae_lambda: must be in (0, 1], got {self.gamma!r}, {self.gae_lambda!r}")
        if (self.n_steps * self.n_envs) % self.batch_size:
            raise EnvConfigError(
                f"batch_size {self.batch_size} must divide n_steps * n_envs = {self.n_steps * self.n_envs}")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        if not isinstance(self.vector_env, bool) or not isinstance(self.init_policy, str):
            raise EnvConfigError("vector_env: true or false; init_policy: a policy folder or \"\"")
        EnvConfig.from_mapping(self.env)  # validate early
        EnvConfig.from_mapping({**self.env, **self.eval_env})

    @property
    def env_config(self) -> EnvConfig:
        return EnvConfig.from_mapping(self.env)

    @property
    def eval_env_config(self) -> EnvConfig:
        return EnvConfig.from_mapping({**self.env, **self.eval_env})

    @classmethod
    def from_mapping(cls, mapping) -> TrainConfig:
        return dataclass_from_mapping(cls, mapping, "training setting")


def warm_start(policy, folder, velocity_error: bool = False) -> dict:
    """Start an SB3 ActorCriticPolicy's actor from a saved policy (:mod:`controllers.policy`): its
    hidden and output layers are copied; observation entries the saved policy does not have (the
    tracking features appended after the goal-relative ones) get zero input weights, so the new actor
    acts exactly as the saved one until training changes it. With ``velocity_error`` (a basic saved
    policy, a tracking observation) the reference-velocity inputs get minus the velocity inputs' weights:
    the actor then acts as the saved policy on the velocity error v - v_ref (scaled alike), the
    feed-forward PID, LQR and MPC use. The critic starts fresh. Returns what was copied (for config.json)."""
    import torch

    from controllers.policy import load_policy
    from controllers.policy_format import OBS_NAMES, TRACKING_OBS_NAMES

    pol = load_policy(folder)
    prefix = "mlp_extractor.policy_net."
    sd = policy.state_dict()
    idx = sorted({int(k[len(prefix):].split(".")[0]) for k in sd if k.startswith(prefix)})
    names = [f"{prefix}{i}" for i in idx] + ["action_net"]
    ws, bs = pol.mlp.weights, pol.mlp.biases
    if len(names) != len(ws) or getattr(policy.activation_fn, "__name__", "") != {"tanh": "Tanh", "relu": "ReLU"}[
            pol.mlp.activation]:
        raise EnvConfigError(f"init_policy: {folder}: its network ({pol.mlp.layer_sizes}, {pol.mlp.activation}) "
                             f"does not match the trained one")
    with torch.no_grad():
        for i, (name, w, b) in enumerate(zip(names, ws, bs)):
            tw, tb = sd[f"{name}.weight"], sd[f"{name}.bias"]
            if tw.shape[0] != w.shape[0] or (i > 0 and tw.shape[1] != w.shape[1]) or tw.shape[1] < w.shape[1]:
                raise EnvConfigError(f"init_policy: {folder}: layer {i} is {w.shape}, the trained one {tuple(tw.shape)}")
            new = torch.zeros_like(tw)
            new[:, :w.shape[1]] = torch.as_tensor(w, dtype=tw.dtype)
            if i == 0 and velocity_error:
                if w.shape[1] != len(OBS_NAMES) or tw.shape[1] != len(TRACKING_OBS_NAMES):
                    raise EnvConfigError(f"init_policy: velocity_error needs a basic saved policy and the tracking "
                                         f"observation, got {w.shape[1]} -> {tw.shape[1]} inputs")
                for ref, vel in (("vx_ref", "vx"), ("vy_ref", "vy")):
                    new[:, TRACKING_OBS_NAMES.index(ref)] = -torch.as_tensor(w[:, OBS_NAMES.index(vel)],
                                                                             dtype=tw.dtype)
            tw.copy_(new)
            tb.copy_(torch.as_tensor(b, dtype=tb.dtype))
    policy.load_state_dict(sd)
    return {"from": str(folder), "weights_sha256": pol.weights_sha256, "layer_sizes": pol.mlp.layer_sizes,
            "velocity_error": bool(velocity_error)}


def linear_schedule(initial: float, final_fraction: float):
    """Learning rate annealed linearly from ``initial`` to ``initial * final_fraction``."""

    def schedule(progress_remaining: float) -> float:
        return initial * (final_fraction + (1.0 - final_fraction) * progress_remaining)

    return schedule


def make_vec_env(n_envs, env_config: EnvConfig, seed, fmu_path=None, plant="fmu", vector=False):
    """A DummyVecEnv of ``n_envs`` environments (each with its own FMU instance), Monitor-wrapped; with
    ``vector``, an :class:`rl.vec_env.FMUVecEnv` of them behind its SB3 adapter (same episodes, env i
    seeded with ``seed + i`` either way)."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .env import PlanarQuadrotorEnv

    if vector:
        from .vec_env import FMUVecEnv, sb3_vec_env

        venv = sb3_vec_env(FMUVecEnv(lambda: PlanarQuadrotorEnv(config=env_config, fmu_path=fmu_path, plant=plant),
                                     n_envs, autoreset_mode="same_step"))
        venv.seed(seed)
        return venv

    def factory(i):
        def make():
            env = Monitor(PlanarQuadrotorEnv(config=env_config, fmu_path=fmu_path, plant=plant),
                          info_keywords=("is_success",))
            env.reset(seed=seed + i)
            return env
        return make

    venv = DummyVecEnv([factory(i) for i in range(n_envs)])
    venv.seed(seed)
    return venv


def metadata(config: TrainConfig, command=None) -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "algorithm": "PPO",
        "policy": "MlpPolicy",
        "command": command if command is not None else " ".join(sys.argv),
        "seed": config.seed,
        "train": {k: v for k, v in asdict(config).items() if k != "env"},
        "env": config.env_config.as_dict(),
        "env_id": "quadcosim/PlanarQuadrotor-v0",
        "versions": {"python": platform.python_version(), "torch": torch.__version__,
                     "stable_baselines3": stable_baselines3.__version__, "gymnasium": gymnasium.__version__},
    }


def _model_identifier(fmu_path):
    from fmikit.archive import read_model_description

    return read_model_description(fmu_path).coSimulation.modelIdentifier


def trained_steps(config: TrainConfig) -> int:
    """The steps PPO trains for ``config.total_timesteps``: whole rollouts of ``n_steps * n_envs`` (rounded up)."""
    rollout = config.n_steps * config.n_envs
    return -(-config.total_timesteps // rollout) * rollout


def train(config: TrainConfig, out_dir, fmu_path=None, progress_bar=True, command=None, verbose=0,
          fmu_kind="python"):
    """Train PPO; return a dict with the output paths and a summary. See the module docstring.

    ``fmu_path`` is the plant FMU; by default the up-to-date FMU of ``fmu_kind`` ("python"
    or "native": the same plant, bit-identical trajectories, the native one faster).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    if fmu_path is None:
        from fmu_plant.build import ensure_fmu

        fmu_path = ensure_fmu(fmu_kind)  # in default_build_dir(): $QUADCOSIM_BUILD_DIR honoured
    torch.set_num_threads(config.torch_threads)
    out, sb3 = _output_folders(out_dir)
    env_cfg = config.env_config
    meta = metadata(config, command)
    meta["fmu"] = {"path": str(fmu_path), "model_identifier": _model_identifier(fmu_path)}
    atomic_write_text(out / "config.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")

    venv = make_vec_env(config.n_envs, env_cfg, config.seed, fmu_path, vector=config.vector_env)
    model = PPO(
        "MlpPolicy", venv, learning_rate=linear_schedule(config.learning_rate, config.lr_final_fraction),
        n_steps=config.n_steps, batch_size=config.batch_size, n_epochs=config.n_epochs, gamma=config.gamma,
        gae_lambda=config.gae_lambda, clip_range=config.clip_range, ent_coef=config.ent_coef,
        vf_coef=config.vf_coef, max_grad_norm=config.max_grad_norm, seed=config.seed, device="cpu",
        policy_kwargs={"net_arch": list(config.net_arch), "log_std_init": config.log_std_init},
        verbose=verbose,
    )
    if config.init_policy:
        meta["warm_start"] = warm_start(model.policy, config.init_policy, config.init_velocity_error)
    model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"] + (["stdout"] if verbose else [])))
    callbacks, eval_cb = _callbacks(config, fmu_path, out, sb3, verbose)
    if config.max_wall_s:  # first: its clock starts before the evaluation of the starting policy
        callbacks.insert(0, _WallClock(config.max_wall_s))
    total = trained_steps(config)
    if total != config.total_timesteps:
        # PPO updates after full rollouts of n_steps per environment: say so rather than overshoot silently
        print(f"train: PPO collects {config.n_steps * config.n_envs:,} steps per update (n_steps {config.n_steps} x "
              f"{config.n_envs} envs): {config.total_timesteps:,} steps asked, training {total:,} "
              f"({total // (config.n_steps * config.n_envs)} updates)", file=sys.stderr)
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=CallbackList(callbacks), progress_bar=progress_bar)
    if eval_cb is not None and not eval_cb.evaluations_successes:
        # the interval was longer than the run: evaluate once at the end, so the result is a measured one
        eval_cb.n_calls = eval_cb.eval_freq
        eval_cb._on_step()
    wall = time.perf_counter() - t0
    model.save(str(sb3 / "final_model.zip"))
    best_state = None if eval_cb is None else eval_cb.best_state
    summary = {
        "timesteps": int(model.num_timesteps), "wall_time_s": wall, "fps": model.num_timesteps / wall,
        "policy_from": "final_model" if best_state is None else "best_success_model",
        "best_success_rate": None if eval_cb is None or eval_cb.best_success < 0 else eval_cb.best_success,
        # strict JSON: null, never -Infinity, when no evaluation ran
        "best_mean_reward": None if eval_cb is None or not math.isfinite(eval_cb.best_mean_reward)
        else float(eval_cb.best_mean_reward),
    }
    meta["result"] = summary
    if eval_cb is not None:
        summary["learning_curve"] = eval_cb.curve  # (wall time, steps, success rate) per evaluation
    atomic_write_text(out / "config.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")
    policy = export_sb3_policy(model.policy, env_cfg, out / "policy",
                               {"trained_by": "quadcosim train", "config": "config.json", "training": meta},
                               state_dict=best_state)
    venv.close()
    if eval_cb is not None:
        eval_cb.eval_env.close()
    return {"policy": policy, "config": out / "config.json", **summary}


def _output_folders(out_dir) -> tuple[Path, Path]:
    """(out, out/sb3), created and checked writable (QuadcosimError naming --out); sb3/README.txt written."""
    out = claim_out_folder(out_dir, "training run", ("config.json",), ("sb3",))  # only an earlier training's folder
    sb3 = out / "sb3"
    try:
        sb3.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadcosimError(f"--out: cannot create {str(sb3)!r}: {e.strerror}") from None
    atomic_write_text(sb3 / "README.txt", SB3_README)
    return out, sb3


def _callbacks(config: TrainConfig, fmu_path, out: Path, sb3: Path, verbose) -> tuple[list, object]:
    """The training callbacks (evaluation, checkpoints) and the evaluation callback (None without one)."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    callbacks = []
    eval_cb = None
    if config.eval_freq:
        eval_env = make_vec_env(1, config.eval_env_config, config.seed + 10_000, fmu_path)
        eval_cb = BestSuccessEvalCallback(
            eval_env, n_eval_episodes=config.eval_episodes,
            eval_freq=max(1, config.eval_freq // config.n_envs), best_model_save_path=str(sb3),
            log_path=str(out / "logs"), deterministic=True, verbose=verbose,
        )
        eval_cb.curve_path = out / "logs" / "learning_curve.json"
        callbacks.append(eval_cb)
    if config.checkpoint_freq:
        callbacks.append(CheckpointCallback(max(1, config.checkpoint_freq // config.n_envs),
                                            str(sb3 / "checkpoints"), name_prefix="ppo"))
    return callbacks, eval_cb


class _WallClock(BaseCallback):
    """Stops training once ``limit`` seconds of wall time have passed."""

    def __init__(self, limit: float):
        super().__init__()
        self.limit = float(limit)

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self._t0 < self.limit


class BestSuccessEvalCallback(EvalCallback):
    """EvalCallback that also keeps ``best_success_model.zip``: the highest evaluated
    success rate, ties broken by the mean reward (and a copy of its policy weights,
    ``best_state``, exported as the trained policy); and logs ``eval/success_rate``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.best_success = -1.0
        self._best_tie_reward = -float("inf")
        self.best_state = None
        self.curve = []  # (wall time since training started, steps, success rate, mean reward) per evaluation
        self.curve_path = None
        self._t_start = None

    def _on_training_start(self) -> None:
        super()._on_training_start()
        self._t_start = time.perf_counter()
        self._on_step()  # n_calls is 0: the starting policy is evaluated too (a warm start may be the best)

    def _on_step(self) -> bool:
        n_before = len(self.evaluations_successes)
        cont = super()._on_step()
        if len(self.evaluations_successes) > n_before and self.best_model_save_path is not None:
            rate = float(np.mean(self.evaluations_successes[-1]))
            reward = float(self.last_mean_reward)
            if rate > self.best_success or (rate == self.best_success and reward > self._best_tie_reward):
                self.best_success, self._best_tie_reward = rate, reward
                self.model.save(os.path.join(self.best_model_save_path, "best_success_model.zip"))
                self.best_state = copy.deepcopy(self.model.policy.state_dict())
            self.logger.record("eval/best_success_rate", self.best_success)
            self.curve.append({"wall_s": round(time.perf_counter() - (self._t_start or time.perf_counter()), 1),
                               "timesteps": int(self.num_timesteps), "success_rate": rate, "mean_reward": reward})
            if self.curve_path is not None:
                atomic_write_text(self.curve_path, json.dumps(self.curve, indent=1) + "\n")
        return cont

