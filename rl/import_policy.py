"""Import a stable-baselines3 policy zip into the pickle-free policy format: the only place
that loads such a zip.

A stable-baselines3 ``.zip`` holds cloudpickle payloads (its ``data`` entry): loading one
runs code chosen by whoever wrote the file. :func:`import_policy` therefore refuses unless
called with ``trust=True`` (``quadcosim import-policy ZIP --out DIR --trust``), loads the
model with stable-baselines3 on the CPU, and writes its actor network (the deterministic,
mean action) with the observation and action mapping of its environment settings as a
policy folder (:mod:`controllers.policy`: ``policy.json`` + ``weights.npz``), which every
other command reads without running code. :func:`export_sb3_policy` does the same from a
live model (training writes the new format this way, without reloading a zip).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from controllers.policy import PolicyFormatError, load_policy, save_policy
from fmikit.errors import QuadcosimError

from .config import EnvConfig, EnvConfigError
from .interface import action_spec, observation_spec

#: SB3 activation classes -> the format's names
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}
#: training metadata (config.json beside a zip) kept in the policy's provenance
_PROVENANCE_KEYS = ("algorithm", "policy", "command", "seed", "train", "result", "versions", "env_id", "fmu")


class PolicyImportError(QuadcosimError, ValueError):
    """A stable-baselines3 zip cannot be imported (not trusted, not found, or not a supported policy)."""


def actor_layers(state_dict, activation_fn) -> tuple[list[np.ndarray], list[np.ndarray], str]:
    """(weights, biases, activation) of an SB3 ActorCriticPolicy's actor: policy_net's Linear layers
    and action_net, from its ``state_dict()`` (tensors or arrays)."""
    name = getattr(activation_fn, "__name__", type(activation_fn).__name__)
    if name not in _ACTIVATIONS:
        raise PolicyImportError(f"policy activation {name!r}: only {', '.join(_ACTIVATIONS)} are supported")

    def arr(v):
        return np.asarray(v.detach().cpu().numpy() if hasattr(v, "detach") else v, dtype=np.float32)

    prefix = "mlp_extractor.policy_net."
    idx = sorted({int(k[len(prefix):].split(".")[0]) for k in state_dict if k.startswith(prefix)})
    weights = [arr(state_dict[f"{prefix}{i}.weight"]) for i in idx] + [arr(state_dict["action_net.weight"])]
    biases = [arr(state_dict[f"{prefix}{i}.bias"]) for i in idx] + [arr(state_dict["action_net.bias"])]
    return weights, biases, _ACTIVATIONS[name]


def export_sb3_policy(policy, env_config: EnvConfig, out_dir, provenance: dict, state_dict=None) -> Path:
    """Write a live SB3 ActorCriticPolicy (``model.policy``) as a policy folder; return the folder.

    ``state_dict``: weights to write instead of the policy's current ones (a copy of the
    same policy's ``state_dict()`` taken earlier, e.g. at the best evaluation)."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(policy, ActorCriticPolicy):
        raise PolicyImportError(f"expected an ActorCriticPolicy (PPO/A2C MlpPolicy), got {type(policy).__name__}")
    if policy.squash_output or not isinstance(policy.pi_features_extractor, FlattenExtractor):
        raise PolicyImportError("only MlpPolicy without squashed outputs and with flat observations is supported")
    n_obs = len(observation_spec(env_config).features)
    if tuple(policy.observation_space.shape) != (n_obs,):
        raise PolicyImportError(f"observation space {policy.observation_space}: expected {n_obs} entries")
    space = policy.action_space
    if tuple(space.shape) != (2,) or not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        raise PolicyImportError(f"action space {space}: expected Box(-1, 1, (2,))")
    weights, biases, activation = actor_layers(policy.state_dict() if state_dict is None else state_dict,
                                               policy.activation_fn)
    return save_policy(out_dir, weights, biases, activation, observation_spec(env_config),
                       action_spec(env_config), env_config.as_dict(), provenance)


def import_policy(zip_path, out_dir, trust: bool = False, config_path=None, check_samples: int = 1000,
                  seed: int = 0) -> dict:
    """Convert a stable-baselines3 zip (RUNS CODE FROM THE FILE: only with ``trust=True``).

    The environment settings come from ``config_path`` (default: ``config.json`` beside the
    zip, as ``quadcosim train`` writes it; its ``env`` entry). After writing, the policy
    folder is loaded back and its numpy actions compared with SB3's deterministic
    ``predict`` on ``check_samples`` random observations; returns the folder and the largest
    difference.
    """
    z = Path(zip_path)
    if not trust:
        raise PolicyImportError(
            f"{z}: refusing to load a stable-baselines3 zip without --trust: it unpickles code from the "
            f"file (only import zips you made yourself or trust)")
    if not z.is_file():
        raise PolicyImportError(f"{z}: does not exist" if not z.exists() else f"{z}: is not a file")
    cfg_file = Path(config_path) if config_path is not None else z.with_name("config.json")
    meta = _read_config(cfg_file)
    try:
        env_config = EnvConfig.from_mapping(meta["env"])
    except EnvConfigError as e:
        raise PolicyImportError(f"{cfg_file}: env: {e}") from None
    from stable_baselines3 import PPO

    from fmu_plant.build import sha256

    try:
        model = PPO.load(str(z), device="cpu")
    except Exception as e:  # zip/pickle/torch errors of a trusted file: report the file
        raise PolicyImportError(f"{z}: cannot load as a stable-baselines3 PPO model: {type(e).__name__}: {e}") \
            from None
    provenance = {"imported_from": z.name, "sha256": sha256(z), "config": cfg_file.name,
                  "training": {k: meta[k] for k in _PROVENANCE_KEYS if k in meta}}
    out = export_sb3_policy(model.policy, env_config, out_dir, provenance)
    pol = load_policy(out)
    rng = np.random.default_rng(seed)
    obs = rng.uniform(-1.5, 1.5, size=(check_samples, pol.mlp.layer_sizes[0])).astype(np.float32)
    ref, _ = model.predict(obs, deterministic=True)
    diff = float(np.max(np.abs(pol.act(obs) - ref))) if check_samples else 0.0
    if not diff <= 1e-5:
        raise PolicyImportError(f"{z}: the imported network differs from stable-baselines3's by {diff:g}")
    return {"policy": out, "max_abs_diff": diff, "samples": check_samples}


def _read_config(f: Path) -> dict:
    if not f.is_file():
        raise PolicyImportError(f"{f}: no such file (the training config.json with the env settings; "
                                f"give it with --config)")
    try:
        meta = json.loads(f.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise PolicyImportError(f"{f}: not UTF-8 text") from None
    except (ValueError, RecursionError) as e:
        raise PolicyImportError(f"{f}: invalid JSON: {str(e)[:200]}") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("env"), dict):
        raise PolicyImportError(f"{f}: expected a JSON object with an 'env' object (the EnvConfig settings)")
    return meta


def policy_env_config(policy) -> EnvConfig:
    """The training environment (``env`` section) of a loaded policy, checked against its mapping.

    The observation and action sections are what the block runs; they must be the ones the
    environment settings imply, or evaluation would draw episodes for another agent.
    """
    where = policy.path / "policy.json" if policy.path is not None else "policy"
    try:
        cfg = EnvConfig.from_mapping(policy.env)
    except EnvConfigError as e:
        raise PolicyFormatError(f"{where}: env: {e}") from None
    if observation_spec(cfg) != policy.observation:
        raise PolicyFormatError(f"{where}: observation: differs from the one the env settings imply "
                                f"({observation_spec(cfg)})")
    if action_spec(cfg) != policy.action:
        raise PolicyFormatError(f"{where}: action: differs from the one the env settings imply "
                                f"({action_spec(cfg)})")
    return cfg
