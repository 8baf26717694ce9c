"""PPO training smoke runs, import-policy, the policy block in the co-simulation master, the committed policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

# stable-baselines3 (the rl extra) is needed by the training tests only: they skip without it, with the reason;
# the committed policy's tests run (and fail) regardless
from controllers.policy import PolicyBlock, load_policy
from rl import PlanarQuadrotorEnv
from rl.train import TrainConfig, train, trained_steps

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "ppo" / "policy"


@pytest.fixture(scope="module")
def smoke_run(plant_fmu, tmp_path_factory):
    pytest.importorskip("stable_baselines3", reason="needs the rl extra: pip install \"quadcosim[rl]\"")
    out = tmp_path_factory.mktemp("ppo_smoke")
    cfg = TrainConfig(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, eval_freq=128,
                      eval_episodes=1, checkpoint_freq=128, seed=7)
    summary = train(cfg, out, fmu_path=plant_fmu, progress_bar=False, command="test smoke run")
    return out, summary


def test_smoke_training_writes_policy_config_logs_checkpoints(smoke_run):
    out, summary = smoke_run
    assert summary["timesteps"] == 256
    assert summary["policy"] == out / "policy" and summary["policy_from"] == "best_success_model"
    assert (out / "policy" / "weights.npz").stat().st_size < 1_000_000
    assert load_policy(out / "policy").provenance["training"]["seed"] == 7
    assert not list(out.glob("*.zip")), "SB3 zips live in sb3/ only"
    assert "unpickles (runs) code" in (out / "sb3" / "README.txt").read_text()
    meta = json.loads((out / "config.json").read_text())
    assert meta["seed"] == 7 and meta["command"] == "test smoke run"
    assert meta["env"]["dt"] == 0.02 and meta["train"]["n_envs"] == 2
    assert meta["result"]["timesteps"] == 256
    rows = (out / "logs" / "progress.csv").read_text().splitlines()
    assert len(rows) >= 2 and "eval/mean_reward" in rows[0]
    assert list((out / "logs").glob("events.out.tfevents.*")), "no TensorBoard log"
    assert list((out / "sb3" / "checkpoints").glob("ppo_*_steps.zip")), "no checkpoint"
    assert (out / "sb3" / "best_model.zip").exists() and (out / "sb3" / "best_success_model.zip").exists()


def test_lr_is_annealed(smoke_run):
    from rl.train import linear_schedule

    s = linear_schedule(3e-4, 0.05)
    assert s(1.0) == pytest.approx(3e-4) and s(0.0) == pytest.approx(1.5e-5)
    out, _ = smoke_run
    import csv

    lrs = [float(r["train/learning_rate"]) for r in csv.DictReader((out / "logs" / "progress.csv").open())
           if r.get("train/learning_rate")]
    assert lrs and lrs[-1] < 3e-4


def test_cli_train_smoke(plant_fmu, tmp_path):
    pytest.importorskip("stable_baselines3", reason="needs the rl extra: pip install \"quadcosim[rl]\"")
    from quadcosim.cli import main

    rc = main(["train", "--out", str(tmp_path), "--timesteps", "64", "--n-envs", "1", "--eval-freq", "0",
               "--checkpoint-freq", "0", "--fmu", str(plant_fmu), "--no-progress", "--seed", "3"])
    assert rc == 0
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["command"].startswith("quadcosim ")  # the command line as typed (None would fail)
    assert (tmp_path / "policy" / "policy.json").exists() and (tmp_path / "sb3" / "final_model.zip").exists()


def test_train_runs_whole_rollouts_evaluates_at_the_end_and_writes_strict_json(plant_fmu, tmp_path, capsys):
    """100 steps asked with rollouts of 2 x 32: 128 trained, and said; an evaluation interval longer than the run
    still gives one evaluation at the end (a measured success rate, not -1); config.json has no -Infinity."""
    pytest.importorskip("stable_baselines3", reason="needs the rl extra: pip install \"quadcosim[rl]\"")
    cfg = TrainConfig(total_timesteps=100, n_envs=2, n_steps=32, batch_size=64, n_epochs=1, eval_freq=10**6,
                      eval_episodes=1, checkpoint_freq=0, seed=5)
    assert trained_steps(cfg) == 128 and trained_steps(TrainConfig(total_timesteps=20_000)) == 24_576
    r = train(cfg, tmp_path, fmu_path=plant_fmu, progress_bar=False, command="quadcosim train (test)")
    assert r["timesteps"] == 128
    assert "100 steps asked, training 128 (2 updates)" in capsys.readouterr().err

    def no_constants(name):
        raise AssertionError(f"config.json holds {name}, which strict JSON parsers reject")

    meta = json.loads((tmp_path / "config.json").read_text(), parse_constant=no_constants)
    assert meta["result"]["best_success_rate"] in (0.0, 1.0)  # one episode evaluated
    assert isinstance(meta["result"]["best_mean_reward"], float)
    rows = (tmp_path / "logs" / "progress.csv").read_text().splitlines()
    assert "eval/mean_reward" in rows[0]


def test_invalid_training_settings_are_refused():
    from rl import EnvConfigError

    with pytest.raises(EnvConfigError, match="batch_size"):
        TrainConfig(n_envs=3, n_steps=100, batch_size=64)
    with pytest.raises(EnvConfigError, match="mass_range"):
        TrainConfig(env={"mass_range": 1.5})


def test_policy_block_matches_the_environment_through_the_master(smoke_run, plant_fmu):
    """The trained policy flies the same trajectory in the env and in the co-simulation master."""
    from stable_baselines3 import PPO

    from cosim.master import run_scenario

    out, _ = smoke_run
    policy = out / "policy"
    model = PPO.load(str(out / "sb3" / "best_success_model.zip"), device="cpu")  # our own file
    x0 = [0.2, -0.1, 0.05, 0.1, 0.0, 0.3]
    goal = [0.5, 0.4]
    env = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    block = PolicyBlock(policy)
    try:
        obs, info = env.reset(seed=0, options={"state": x0, "goal": goal})
        env_states = [info["state"]]
        block.reset(0.0)
        for k in range(50):
            action = block.policy.act(obs)
            sb3_action, _ = model.predict(obs, deterministic=True)
            np.testing.assert_allclose(action, sb3_action, rtol=0, atol=1e-6)
            # the block sees the same measurements and produces the same action and inputs
            u = block.step(k * 0.02, [*goal, *env.state])
            np.testing.assert_allclose(block.last_action, action, rtol=0, atol=0)
            obs, _, term, trunc, info = env.step(action)
            assert u[0] == pytest.approx(sum(env.thrusts), rel=1e-6)
            env_states.append(info["state"])
            if term or trunc:
                break
    finally:
        env.close()
    sc = {"name": "policy_vs_env", "duration": 0.02 * (len(env_states) - 1), "communication_step": 1e-3,
          "initial_state": dict(zip(("x", "y", "phi", "vx", "vy", "omega"), x0)),
          "controller": {"type": "policy", "policy": str(policy)}, "setpoint": {"x": goal[0], "y": goal[1]}}
    r = run_scenario(sc, fmu_path=plant_fmu)
    states = np.column_stack([r[s] for s in ("x", "y", "phi", "vx", "vy", "omega")])[::20]
    assert states.shape == np.array(env_states).shape
    np.testing.assert_allclose(states, env_states, rtol=1e-9, atol=1e-9)


def test_policy_block_errors_name_the_problem(tmp_path):
    from fmikit.errors import QuadcosimError

    with pytest.raises(QuadcosimError, match="missing.* does not exist"):
        PolicyBlock(tmp_path / "missing")
    with pytest.raises(QuadcosimError, match="without policy.json"):
        PolicyBlock(tmp_path)


def _observations(n_random=1000, seed=0):
    """Random observations over the observation box's working range plus ones from env rollouts."""
    rng = np.random.default_rng(seed)
    obs = [rng.uniform(-1.5, 1.5, (n_random, 11)).astype(np.float32)]
    obs.append(rng.uniform(-10, 10, (200, 11)).astype(np.float32))  # up to the clip bound
    return np.concatenate(obs)


def test_import_policy_equals_sb3_deterministic_actions(smoke_run, tmp_path, capsys):
    """import-policy --trust of a freshly trained SB3 zip: the numpy MLP equals SB3's predict to 1e-6."""
    from stable_baselines3 import PPO

    from quadcosim.cli import main

    out, _ = smoke_run
    zip_path = out / "sb3" / "final_model.zip"
    rc = main(["import-policy", str(zip_path), "--out", str(tmp_path / "conv"), "--trust",
               "--config", str(out / "config.json")])
    assert rc == 0, capsys.readouterr().err
    assert "max |difference|" in capsys.readouterr().out
    pol = load_policy(tmp_path / "conv")
    model = PPO.load(str(zip_path), device="cpu")
    obs = _observations()
    assert len(obs) >= 1000
    ref, _ = model.predict(obs, deterministic=True)
    got = pol.act(obs)
    assert np.max(np.abs(got - ref)) <= 1e-6
    assert np.std(ref) > 1e-3  # not a constant network
    # one at a time, as the block calls it
    for o, r in zip(obs[:200], ref[:200]):
        np.testing.assert_allclose(pol.act(o), r, rtol=0, atol=1e-6)
    meta = json.loads((tmp_path / "conv" / "policy.json").read_text())
    assert meta["provenance"]["imported_from"] == "final_model.zip"
    assert meta["provenance"]["training"]["seed"] == 7
    # a missing training config is a message, not a traceback
    rc = main(["import-policy", str(zip_path), "--out", str(tmp_path / "c2"), "--trust"])
    assert rc == 2 and "config.json" in capsys.readouterr().err


def test_import_policy_with_trust_does_run_the_files_code(tmp_path):
    """What --trust means: SB3 unpickles the crafted payload (the marker appears)."""
    pytest.importorskip("stable_baselines3", reason="needs the rl extra: pip install \"quadcosim[rl]\"")
    from test_security_policy import crafted_zip

    from rl.import_policy import import_policy

    marker = tmp_path / "PWNED"
    z = crafted_zip(tmp_path, marker)
    with pytest.raises(Exception):  # noqa: B017 - the crafted zip is no model; what matters is the marker
        import_policy(z, tmp_path / "conv", trust=True)
    assert marker.exists()


# ------------------------------------------------------- the committed policy
def test_policy_is_committed():
    """results/ppo/policy/ is part of the project (docs/decisions.md, "The committed policy's acceptance"); its absence is a failure, not a skip."""
    assert (COMMITTED / "policy.json").exists() and (COMMITTED / "weights.npz").exists(), f"{COMMITTED} is missing"
    assert (COMMITTED.parent / "config.json").exists() and (COMMITTED.parent / "evaluation.json").exists()


needs_committed = pytest.mark.skipif(not COMMITTED.exists(), reason="no committed policy (test_policy_is_committed fails)")


@needs_committed
def test_committed_evaluation_belongs_to_the_committed_policy():
    from fmu_plant.build import sha256

    ev = json.loads((COMMITTED.parent / "evaluation.json").read_text())
    pol = load_policy(COMMITTED)
    # evaluated either in this format or (before the conversion) as the zip the weights were imported from
    assert ev["policy_sha256"] in (sha256(COMMITTED / "policy.json"), pol.provenance.get("sha256"))
    assert ev["episodes"] >= 100 and ev["success_rate"] >= 0.95
    assert 0.0 <= ev["success_rate_2cm"] <= ev["success_rate"] <= 1.0
    assert len(ev["random_goal"]["ppo"]["per_episode"]) == ev["episodes"]
    assert (COMMITTED / "weights.npz").stat().st_size < 1_000_000
    meta = json.loads((COMMITTED.parent / "config.json").read_text())
    assert "quadcosim train" in meta["command"] and "seed" in meta
    assert pol.provenance["training"]["command"] == meta["command"]


def _sb3_from_weights(policy):
    """A stable-baselines3 PPO MlpPolicy carrying the policy's actor weights (the old inference path)."""
    import gymnasium
    import torch
    from stable_baselines3 import PPO

    class _Spaces(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(-10.0, 10.0, (11,), np.float32)
        action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)

    model = PPO("MlpPolicy", _Spaces(), device="cpu", seed=0,
                policy_kwargs={"net_arch": policy.mlp.layer_sizes[1:-1]})
    sd = model.policy.state_dict()
    hidden = sorted({int(k.split(".")[2]) for k in sd if k.startswith("mlp_extractor.policy_net.")})
    names = [f"mlp_extractor.policy_net.{i}" for i in hidden] + ["action_net"]
    for name, w, b in zip(names, policy.mlp.weights, policy.mlp.biases):
        sd[f"{name}.weight"] = torch.tensor(w, dtype=torch.float32)
        sd[f"{name}.bias"] = torch.tensor(b, dtype=torch.float32)
    model.policy.load_state_dict(sd)
    return model


@needs_committed
def test_committed_policy_scores_as_before(plant_fmu, tmp_path, monkeypatch):
    """The first episodes of the committed evaluation (seed 12345): numpy inference gives the same
    outcomes as the recorded evaluation.json and as SB3's predict (the old path) recomputed here."""
    pytest.importorskip("stable_baselines3", reason="needs the rl extra: pip install \"quadcosim[rl]\"")
    from controllers.policy import Policy
    from rl.evaluate import evaluate

    ev = json.loads((COMMITTED.parent / "evaluation.json").read_text())
    k = 4
    new = evaluate(COMMITTED, episodes=k, seed=ev["seed"], out_dir=tmp_path / "new", fmu_path=plant_fmu,
                   comparisons=False, controllers=("ppo",))["random_goal"]["ppo"]["per_episode"]
    model = _sb3_from_weights(load_policy(COMMITTED))
    monkeypatch.setattr(Policy, "act", lambda self, obs: model.predict(obs, deterministic=True)[0])
    old = evaluate(COMMITTED, episodes=k, seed=ev["seed"], out_dir=tmp_path / "old", fmu_path=plant_fmu,
                   comparisons=False, controllers=("ppo",))["random_goal"]["ppo"]["per_episode"]
    recorded = ev["random_goal"]["ppo"]["per_episode"][:k]
    for a, b, r in zip(new, old, recorded):
        assert a["goal"] == b["goal"] == r["goal"] and a["initial_state"] == r["initial_state"]
        assert a["success"] == b["success"] == r["success"]
        assert a["success_2cm"] == b["success_2cm"] == r["success_2cm"]
        assert a["final_error"] == pytest.approx(b["final_error"], abs=1e-6)
        assert a["final_error"] == pytest.approx(r["final_error"], abs=1e-6)


@needs_committed
def test_committed_policy_succeeds_through_the_master(plant_fmu, tmp_path):
    """Fast variant: 10 random goals through the co-simulation master on the FMU."""
    from rl.evaluate import evaluate

    rep = evaluate(COMMITTED, episodes=10, seed=2024, out_dir=tmp_path, fmu_path=plant_fmu, comparisons=False,
                   controllers=("ppo",))
    assert rep["success_rate"] >= 0.9, rep["random_goal"]["ppo"]["per_episode"]


@needs_committed
@pytest.mark.slow
def test_committed_policy_full_criteria(plant_fmu, tmp_path):
    """100 random goals (>= 95 %) and the step to (1, 1) criteria, beside PD."""
    from rl.evaluate import evaluate

    rep = evaluate(COMMITTED, episodes=100, seed=12345, out_dir=tmp_path, fmu_path=plant_fmu, plots=False)
    assert rep["criteria"]["all_passed"], rep["criteria"]


def test_training_is_reproducible_with_the_same_seed(plant_fmu, tmp_path, smoke_run):
    """Same seed and settings -> the same trained weights (what makes the committed policy reproducible)."""
    import torch
    from stable_baselines3 import PPO

    out, _ = smoke_run
    cfg = TrainConfig(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, eval_freq=128,
                      eval_episodes=1, checkpoint_freq=128, seed=7)
    train(cfg, tmp_path, fmu_path=plant_fmu, progress_bar=False, command="again")
    a = PPO.load(str(out / "sb3" / "final_model.zip"), device="cpu").policy.state_dict()
    b = PPO.load(str(tmp_path / "sb3" / "final_model.zip"), device="cpu").policy.state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert (out / "policy" / "weights.npz").read_bytes() == (tmp_path / "policy" / "weights.npz").read_bytes()
    cfg8 = TrainConfig(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, eval_freq=0,
                       checkpoint_freq=0, seed=8)
    train(cfg8, tmp_path / "other", fmu_path=plant_fmu, progress_bar=False, command="other seed")
    c = PPO.load(str(tmp_path / "other" / "sb3" / "final_model.zip"), device="cpu").policy.state_dict()
    assert any(not torch.equal(a[k], c[k]) for k in a)


@needs_committed
def test_episode_env_changes_only_how_episodes_are_drawn(plant_fmu, tmp_path):
    from fmikit.errors import QuadcosimError
    from rl.evaluate import evaluate

    rep = evaluate(COMMITTED, episodes=2, seed=1, out_dir=tmp_path, fmu_path=plant_fmu, comparisons=False,
                   controllers=("ppo",), episode_env={"mass_range": 0.15, "wind_max": 0.2})
    per = rep["random_goal"]["ppo"]["per_episode"]
    assert all(p["mass"] != 0.18 and any(p["disturbance"]) for p in per)
    assert rep["episode_env"]["mass_range"] == 0.15
    assert json.loads((tmp_path / "evaluation.json").read_text())["episodes"] == 2
    with pytest.raises(QuadcosimError, match="obs_error_clip"):
        evaluate(COMMITTED, episodes=1, out_dir=tmp_path, fmu_path=plant_fmu, comparisons=False,
                 episode_env={"obs_error_clip": 3.0})
