"""PPO training smoke runs, the policy block in the co-simulation master, the committed policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from rl import PlanarQuadrotorEnv  # noqa: E402
from rl.policy_block import PolicyBlock  # noqa: E402
from rl.train import TrainConfig, train  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "ppo" / "policy.zip"


@pytest.fixture(scope="module")
def smoke_run(plant_fmu, tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo_smoke")
    cfg = TrainConfig(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, eval_freq=128,
                      eval_episodes=1, checkpoint_freq=128, seed=7)
    summary = train(cfg, out, fmu_path=plant_fmu, progress_bar=False, command="test smoke run")
    return out, summary


def test_smoke_training_writes_policy_config_logs_checkpoints(smoke_run):
    out, summary = smoke_run
    assert summary["timesteps"] == 256
    assert (out / "policy.zip").stat().st_size < 1_000_000
    meta = json.loads((out / "config.json").read_text())
    assert meta["seed"] == 7 and meta["command"] == "test smoke run"
    assert meta["env"]["dt"] == 0.02 and meta["train"]["n_envs"] == 2
    assert meta["result"]["timesteps"] == 256
    rows = (out / "logs" / "progress.csv").read_text().splitlines()
    assert len(rows) >= 2 and "eval/mean_reward" in rows[0]
    assert list((out / "logs").glob("events.out.tfevents.*")), "no TensorBoard log"
    assert list((out / "checkpoints").glob("ppo_*_steps.zip")), "no checkpoint"
    assert (out / "best_model.zip").exists() and (out / "best_success_model.zip").exists()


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
    from quadcosim.cli import main

    rc = main(["train", "--out", str(tmp_path), "--timesteps", "64", "--n-envs", "1", "--eval-freq", "0",
               "--checkpoint-freq", "0", "--fmu", str(plant_fmu), "--no-progress", "--seed", "3"])
    assert rc == 0
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["command"].startswith("quadcosim") or meta["command"]
    assert (tmp_path / "policy.zip").exists()


def test_invalid_training_settings_are_refused():
    from rl import EnvConfigError

    with pytest.raises(EnvConfigError, match="batch_size"):
        TrainConfig(n_envs=3, n_steps=100, batch_size=64)
    with pytest.raises(EnvConfigError, match="mass_range"):
        TrainConfig(env={"mass_range": 1.5})


def test_policy_block_matches_the_environment_through_the_master(smoke_run, plant_fmu):
    """The trained policy flies the same trajectory in the env and in the co-simulation master."""
    from cosim.master import run_scenario

    out, _ = smoke_run
    policy = out / "policy.zip"
    x0 = [0.2, -0.1, 0.05, 0.1, 0.0, 0.3]
    goal = [0.5, 0.4]
    env = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    block = PolicyBlock(policy)
    try:
        obs, info = env.reset(seed=0, options={"state": x0, "goal": goal})
        env_states = [info["state"]]
        block.reset(0.0)
        for k in range(50):
            action, _ = block.model.predict(obs, deterministic=True)
            # the block sees the same measurements and produces the same action and inputs
            u = block.step(k * 0.02, [*goal, *env.state])
            np.testing.assert_allclose(block.last_action, np.clip(action, -1, 1), rtol=0, atol=1e-7)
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
    from fmu_plant.core.errors import QuadcosimError

    with pytest.raises(QuadcosimError, match="config.json"):
        PolicyBlock(tmp_path / "missing.zip")
    (tmp_path / "config.json").write_text(json.dumps({"env": {}}))
    with pytest.raises(QuadcosimError, match="no such file"):
        PolicyBlock(tmp_path / "missing.zip")


# ------------------------------------------------------- the committed policy
def test_policy_is_committed():
    """results/ppo/policy.zip is part of the project (issue 5); its absence is a failure, not a skip."""
    assert COMMITTED.exists(), f"{COMMITTED} is missing"
    assert (COMMITTED.parent / "config.json").exists() and (COMMITTED.parent / "evaluation.json").exists()


needs_committed = pytest.mark.skipif(not COMMITTED.exists(), reason="no committed policy (test_policy_is_committed fails)")


@needs_committed
def test_committed_evaluation_belongs_to_the_committed_policy():
    from fmu_plant.build import sha256

    ev = json.loads((COMMITTED.parent / "evaluation.json").read_text())
    assert ev["policy_sha256"] == sha256(COMMITTED)
    assert ev["episodes"] >= 100 and ev["success_rate"] >= 0.95
    assert 0.0 <= ev["success_rate_2cm"] <= ev["success_rate"] <= 1.0
    assert len(ev["random_goal"]["ppo"]["per_episode"]) == ev["episodes"]
    assert COMMITTED.stat().st_size < 1_000_000
    meta = json.loads((COMMITTED.parent / "config.json").read_text())
    assert "quadcosim train" in meta["command"] and "seed" in meta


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
    a = PPO.load(str(out / "final_model.zip"), device="cpu").policy.state_dict()
    b = PPO.load(str(tmp_path / "final_model.zip"), device="cpu").policy.state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    cfg8 = TrainConfig(total_timesteps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, eval_freq=0,
                       checkpoint_freq=0, seed=8)
    train(cfg8, tmp_path / "other", fmu_path=plant_fmu, progress_bar=False, command="other seed")
    c = PPO.load(str(tmp_path / "other" / "final_model.zip"), device="cpu").policy.state_dict()
    assert any(not torch.equal(a[k], c[k]) for k in a)


@needs_committed
def test_episode_env_changes_only_how_episodes_are_drawn(plant_fmu, tmp_path):
    from fmu_plant.core.errors import QuadcosimError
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
