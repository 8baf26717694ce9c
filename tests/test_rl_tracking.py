"""The tracking observation (reference velocity and acceleration), moving references and gusts in
training, and the warm start of a new actor from a saved policy."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.policy import ObservationSpec, Observer, PolicyBlock, load_policy, save_policy
from controllers.policy_format import OBS_NAMES, TRACKING_OBS_NAMES
from rl.config import EnvConfig, EnvConfigError
from rl.env import PlanarQuadrotorEnv, draw_episode, gust_value
from rl.interface import action_spec, observation_spec

ROBUST = "results/ppo/robust/policy"


def test_tracking_observer_features():
    spec = ObservationSpec(dt=0.02, tracking=True, accel_scale=0.5, accel_limit=3.0)
    obs = Observer(spec)
    state = (0.1, 0.2, 0.05, 0.3, -0.1, 0.4)
    o0 = obs.observe(state, (0.5, 0.5), (0.2, -0.4))
    assert o0.shape == (15,) and o0.dtype == np.float32
    assert o0[11] == np.float32(0.1) and o0[12] == np.float32(-0.2)  # velocity * 0.5
    assert o0[13] == 0.0 and o0[14] == 0.0  # no previous sample: no acceleration
    o1 = obs.observe(state, (0.5, 0.5), (0.21, -0.5))
    assert o1[13] == np.float32(min(3.0, (0.21 - 0.2) / 0.02) * 0.5)
    assert o1[14] == np.float32(-3.0 * 0.5)  # -5 m/s^2 clipped to the limit
    basic = Observer(ObservationSpec(dt=0.02)).observe(state, (0.5, 0.5))
    assert np.array_equal(basic, o0[:11])  # the first 11 features are the basic observation


def test_basic_spec_json_unchanged_and_tracking_round_trip(tmp_path):
    basic = ObservationSpec(dt=0.02)
    assert basic.as_json()["features"] == list(OBS_NAMES) and "accel_scale" not in basic.as_json()
    cfg = EnvConfig(tracking_obs=True)
    spec = observation_spec(cfg)
    assert spec.features == TRACKING_OBS_NAMES
    rng = np.random.default_rng(0)
    sizes = (15, 8, 2)
    ws = [rng.normal(size=(b, a)) for a, b in zip(sizes[:-1], sizes[1:])]
    bs = [rng.normal(size=b) for b in sizes[1:]]
    save_policy(tmp_path / "p", ws, bs, "tanh", spec, action_spec(cfg), cfg.as_dict(), {})
    pol = load_policy(tmp_path / "p")
    assert pol.observation == spec and pol.mlp.layer_sizes == [15, 8, 2]
    data = json.loads((tmp_path / "p" / "policy.json").read_text())
    data["network"]["layer_sizes"] = [11, 8, 2]
    (tmp_path / "p" / "policy.json").write_text(json.dumps(data))
    with pytest.raises(Exception, match="the observation has 15 entries"):
        load_policy(tmp_path / "p")


def test_committed_basic_policy_json_is_what_save_writes():
    pol = load_policy(ROBUST)
    on_disk = json.loads((pol.path / "policy.json").read_text())
    assert on_disk["observation"] == pol.observation.as_json()


def test_block_with_feed_forward_acts_as_the_policy_on_the_env_observation(native_fmu_path, tmp_path):
    """A tracking episode with a gust: the block (feed_forward on), fed the env's state, reference and
    reference velocity, chooses the action the policy chooses on the env's observation."""
    env = PlanarQuadrotorEnv(config={"tracking_obs": True, "track_prob": 1.0, "gust_prob": 1.0},
                             fmu_path=native_fmu_path)
    rng = np.random.default_rng(1)
    sizes = (15, 16, 2)
    pol_dir = save_policy(tmp_path / "trk", [rng.normal(size=(b, a)) for a, b in zip(sizes[:-1], sizes[1:])],
                          [np.zeros(b) for b in sizes[1:]], "tanh", observation_spec(env.config),
                          action_spec(env.config), env.config.as_dict(), {})
    block = PolicyBlock(pol_dir, feed_forward=True)
    assert block.inputs[-2:] == ("vx_des", "vy_des")
    assert PolicyBlock(pol_dir).inputs == block.inputs[:-2]
    assert len(PolicyBlock("results/ppo/robust/policy", feed_forward=True).inputs) == 8  # a basic policy
    obs, _ = env.reset(seed=3)
    assert env.reference is not None and env.gust is not None
    block.reset()
    for _ in range(150):
        a = block.act(env.state, env.goal, env.ref_velocity)
        assert np.array_equal(a, block.policy.act(obs))
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    env.close()


def test_env_observation_equals_the_block_observation(native_fmu_path):
    cfg = {"tracking_obs": True, "track_prob": 1.0}
    env = PlanarQuadrotorEnv(config=cfg, fmu_path=native_fmu_path)
    shadow = Observer(observation_spec(env.config))
    obs, _ = env.reset(seed=11)
    assert np.array_equal(obs, shadow.observe(env.state, env.goal, env.ref_velocity))
    rng = np.random.default_rng(2)
    moved = 0.0
    for _ in range(120):
        a = rng.uniform(-0.2, 0.2, 2)
        shadow.record_action(a)
        obs, _, term, trunc, _ = env.step(a)
        assert np.array_equal(obs, shadow.observe(env.state, env.goal, env.ref_velocity))
        moved = max(moved, abs(obs[11]) + abs(obs[12]))
        if term or trunc:
            break
    assert moved > 0.05  # the reference moved
    env.close()


def test_no_extra_draws_without_tracking_or_gusts(native_fmu_path):
    """Older settings keep their episodes: nothing beyond draw_episode is drawn."""
    env = PlanarQuadrotorEnv(config={}, fmu_path=native_fmu_path)
    env.reset(seed=7)
    rng = np.random.default_rng(7)
    draw_episode(rng, env.config)
    assert env.np_random.bit_generator.state == rng.bit_generator.state
    assert env.reference is None and env.gust is None
    env.close()


def test_gust_shape():
    gust = (0.3, -0.2, 1.0, 1.0)
    assert gust_value(gust, 0.99) == (0.0, 0.0) and gust_value(gust, 2.01) == (0.0, 0.0)
    fx, fy = gust_value(gust, 1.5)
    assert math.isclose(fx, 0.3) and math.isclose(fy, -0.2)


def test_bad_tracking_settings():
    with pytest.raises(EnvConfigError, match="track_prob"):
        EnvConfig(track_prob=1.5)
    with pytest.raises(EnvConfigError, match="track_period_min"):
        EnvConfig(track_period_min=5.0, track_period_max=4.0)
    with pytest.raises(EnvConfigError, match="tracking_obs"):
        EnvConfig(tracking_obs=1)


def _ppo_with_tracking_inputs():
    """A PPO model (64-64 MlpPolicy) over a stand-in env with the tracking observation's 15 inputs."""
    import gymnasium
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)

    class Dummy(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(-10, 10, (15,), np.float32)
        action_space = gymnasium.spaces.Box(-1, 1, (2,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros(15, np.float32), {}

        def step(self, a):
            return np.zeros(15, np.float32), 0.0, True, False, {}

    return PPO("MlpPolicy", DummyVecEnv([Dummy]), n_steps=8, batch_size=8, device="cpu",
               policy_kwargs={"net_arch": [64, 64]})


def test_warm_start_acts_as_the_saved_policy():
    from rl.train import warm_start

    model = _ppo_with_tracking_inputs()
    info = warm_start(model.policy, ROBUST)
    saved = load_policy(ROBUST)
    obs = np.random.default_rng(0).uniform(-1.5, 1.5, (500, 15)).astype(np.float32)
    ours, _ = model.predict(obs, deterministic=True)
    ref = saved.act(obs[:, :11])
    assert np.max(np.abs(ours - ref)) < 1e-5 and info["layer_sizes"] == [11, 64, 64, 2]


@pytest.fixture(scope="module")
def native_fmu_path(tmp_path_factory):
    import shutil

    from fmu_plant.build import ensure_fmu

    d = tmp_path_factory.mktemp("trk")
    return Path(shutil.copy(ensure_fmu("native"), d / "PlanarQuadrotorNative.fmu"))



def test_warm_start_with_velocity_error_acts_on_the_velocity_error():
    """--init-velocity-error: the actor acts as the saved policy does on (vx - vx_ref, vy - vy_ref)."""
    from rl.train import warm_start

    model = _ppo_with_tracking_inputs()
    assert warm_start(model.policy, ROBUST, velocity_error=True)["velocity_error"] is True
    obs = np.random.default_rng(1).uniform(-1.5, 1.5, (500, 15)).astype(np.float32)
    ours, _ = model.predict(obs, deterministic=True)
    basic = obs[:, :11].astype(np.float64)
    basic[:, 2] -= obs[:, 11]
    basic[:, 3] -= obs[:, 12]
    assert np.max(np.abs(ours - load_policy(ROBUST).act(basic))) < 1e-5


def test_learning_curve_figure(tmp_path):
    from rl.learning_curve import main

    curve = [{"wall_s": 0.0, "timesteps": 0, "success_rate": 0.85, "mean_reward": 30.0},
             {"wall_s": 600.0, "timesteps": 50_000, "success_rate": 0.9, "mean_reward": 31.0}]
    (tmp_path / "c.json").write_text(json.dumps(curve))
    assert main([str(tmp_path / "c.json"), str(tmp_path / "fig.png")]) == 0
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main([]) == 2
