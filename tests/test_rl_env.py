"""The Gymnasium environment over the plant FMU."""

from __future__ import annotations

import math

import gymnasium as gym  # a core dependency: imported, never skipped
import numpy as np
import pytest

from rl import ENV_ID, EnvConfig, EnvConfigError, PlanarQuadrotorEnv  # noqa: E402
from rl.interface import OBS_DIM, Observer, action_to_thrusts, thrusts_to_inputs  # noqa: E402


@pytest.fixture(scope="module")
def env(plant_fmu):
    e = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    yield e
    e.close()


def rollout(env, seed, n=60, options=None):
    obs, info = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    out = [obs]
    states = [info["state"]]
    for _ in range(n):
        obs, r, term, trunc, info = env.step(env.action_space.sample() * 0.3)
        out.append(obs)
        states.append(info["state"])
        if term or trunc:
            break
    return np.array(out), np.array(states)


def test_gymnasium_and_sb3_env_checkers(plant_fmu):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    e = gym.make(ENV_ID, fmu_path=plant_fmu, render_mode="rgb_array")
    try:
        check_env(e.unwrapped, skip_render_check=False)
    finally:
        e.close()
    e2 = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    try:
        sb3_check_env(e2, warn=True)
    finally:
        e2.close()


def test_spaces_and_float32_observation(env):
    obs, info = env.reset(seed=3, options={"state": [0.1, 0.2, 0.3, 0.4, -0.5, 2.0], "goal": [0.6, -0.3]})
    assert env.observation_space.contains(obs)
    assert obs.dtype == np.float32 and obs.shape == (OBS_DIM,)
    assert env.action_space.shape == (2,) and env.action_space.low.min() == -1.0
    # goal minus position, scaled velocities, sin/cos phi, scaled rate, integral, previous action
    expected = [0.5, -0.5, 0.2, -0.25, math.sin(0.3), math.cos(0.3), 0.2, 0, 0, 0, 0]
    np.testing.assert_allclose(obs, expected, rtol=1e-6, atol=1e-7)
    obs, _, _, _, _ = env.step(np.array([0.25, -0.5]))
    np.testing.assert_allclose(obs[9:], [0.25, -0.5])


def test_far_goal_error_is_scaled_to_the_clip_length(env):
    obs, _ = env.reset(seed=0, options={"state": [0, 0, 0, 0, 0, 0.0], "goal": [3.0, -4.0]})
    clip = env.config.obs_error_clip
    np.testing.assert_allclose(obs[:2], [0.6 * clip, -0.8 * clip], rtol=1e-6)


def test_same_seed_same_episode(env):
    a_obs, a_states = rollout(env, seed=123)
    b_obs, b_states = rollout(env, seed=123)
    c_obs, _ = rollout(env, seed=124)
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_states, b_states)
    assert not np.array_equal(a_obs[0], c_obs[0])


def test_reset_sets_the_exact_initial_state_in_the_fmu(env):
    x0 = [0.3, -0.7, 0.2, 0.1, -0.4, 0.5]
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.5, -0.5]))
    env.reset(seed=0, options={"state": x0, "goal": [1.0, 1.0]})
    assert env.plant.fmu.outputs() == x0          # bit-exact, read back from the FMU
    assert env.plant.fmu.get(["x0", "phi0"]) == [0.3, 0.2]
    assert env.t == 0.0 and env.steps == 0


def test_restore_saved_fmu_state_is_exact(env):
    """Episodes from rest at the origin restore the FMU snapshot (fmi2SetFMUstate)."""
    opts = {"restore": True, "goal": [0.5, 0.5]}
    first_obs, first = rollout(env, seed=5, n=40, options=opts)
    assert first[0].tolist() == [0.0] * 6
    rollout(env, seed=9, n=40)                    # disturb: another episode, other state
    again_obs, again = rollout(env, seed=5, n=40, options=opts)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first_obs, again_obs)


def test_fmu_and_direct_plant_give_the_same_episode(plant_fmu):
    """The FMU steps the same integrator as the direct backend used for benchmarks."""
    fmu_env = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    direct_env = PlanarQuadrotorEnv(plant="direct")
    try:
        _, s_fmu = rollout(fmu_env, seed=42, n=100)
        _, s_dir = rollout(direct_env, seed=42, n=100)
    finally:
        fmu_env.close()
    assert len(s_fmu) > 10
    np.testing.assert_allclose(s_fmu, s_dir, rtol=1e-12, atol=1e-12)


def test_thousands_of_resets_do_not_grow_memory(env):
    """1000 resets after a warm-up of 1000: no growth beyond noise (a leaked FMU state copy per reset,
    ~1 kB, would add ~1 MB, 2.5x the limit; a re-instantiation per reset would add sys.path entries).
    Measured here: RSS flat after the first ~750 cycles of 2 resets, within 64 kB before."""
    import gc
    import sys

    import psutil  # the dev extra

    proc = psutil.Process()

    def resets(n):
        for i in range(n):
            env.reset(seed=i)                         # fmi2Reset + initialisation with new start values
            env.step(np.zeros(2))
            env.reset(seed=i, options={"restore": True})  # fmi2SetFMUstate of the saved state
            env.step(np.zeros(2))

    # warm-up: the first fmi2Reset calls grow the heap once, then it is flat. pythonfmu's
    # reset leaves cyclic garbage (the old slave object) that the cyclic GC frees on its own
    # schedule, so collect before both readings: what remains is memory still referenced.
    resets(500)
    gc.collect()
    rss0 = proc.memory_info().rss
    n_path = len(sys.path)
    resets(500)
    gc.collect()
    growth = proc.memory_info().rss - rss0
    assert len(sys.path) == n_path
    assert growth < 400_000, f"RSS grew by {growth / 1e6:.2f} MB over 1000 resets"


def test_action_mapping_hover_and_limits():
    cfg = EnvConfig()
    f1, f2 = action_to_thrusts((0.0, 0.0), cfg.motor_max)
    u1, u2 = thrusts_to_inputs(f1, f2, cfg.L)
    assert u1 == pytest.approx(cfg.m * cfg.g) and u2 == 0.0
    assert action_to_thrusts((1.0, -1.0), cfg.motor_max) == (cfg.motor_max, 0.0)
    assert action_to_thrusts((7.0, -3.0), cfg.motor_max) == (cfg.motor_max, 0.0)  # clipped
    assert cfg.motor_max == pytest.approx(cfg.m * cfg.g)  # 2x half the weight per motor


def test_hover_at_goal_is_truncated_and_successful(env):
    obs, _ = env.reset(seed=0, options={"state": [0.2, 0.1, 0, 0, 0, 0], "goal": [0.2, 0.1]})
    terminated = truncated = False
    n = 0
    while not (terminated or truncated):
        obs, r, terminated, truncated, info = env.step(np.zeros(2))
        n += 1
    assert truncated and not terminated
    assert n == env.config.max_steps == 250
    assert info["is_success"] is True
    assert r > 0


def test_flip_terminates_and_is_no_success(env):
    env.reset(seed=0, options={"state": [0, 0, 0, 0, 0, 0], "goal": [0.0, 0.0]})
    for _ in range(100):
        _, r, terminated, truncated, info = env.step(np.array([1.0, -1.0]))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert abs(info["state"][2]) > math.pi / 2
    assert info["is_success"] is False
    assert r < -1.0  # crash penalty


def test_leaving_the_box_terminates(env):
    env.reset(seed=0, options={"state": [2.99, 0, 0, 3.0, 0, 0], "goal": [0.0, 0.0]})
    _, _, terminated, truncated, _ = env.step(np.zeros(2))
    assert terminated and not truncated


def test_domain_randomisation_reaches_the_fmu(plant_fmu):
    e = PlanarQuadrotorEnv(config={"mass_range": 0.2, "wind_max": 0.3}, fmu_path=plant_fmu)
    try:
        masses = set()
        for seed in range(5):
            _, info = e.reset(seed=seed, options={"state": [0, 0, 0, 0, 0, 0.0001], "goal": [0, 0]})
            assert e.plant.fmu.get(["m"])[0] == info["mass"]
            masses.add(info["mass"])
            fx, fy, _ = e._dist
            for _ in range(25):
                _, _, _, _, info = e.step(np.zeros(2))
            # the wind force pushes the hovering-thrust quadrotor along the wind
            if abs(fx) > 0.05:
                assert np.sign(info["state"][3]) == np.sign(fx)
        assert len(masses) == 5 and all(0.8 * 0.18 <= m <= 1.2 * 0.18 for m in masses)
    finally:
        e.close()


def test_render_draws_the_quadrotor(plant_fmu):
    e = PlanarQuadrotorEnv(fmu_path=plant_fmu, render_mode="rgb_array")
    try:
        e.reset(seed=1)
        e.step(np.array([0.4, -0.4]))
        img = e.render()
        assert img.shape == (400, 400, 3) and img.dtype == np.uint8
        background = np.all(img == 250, axis=-1)
        assert 0.001 < 1 - background.mean() < 0.2  # body, rotors, thrust arrows drawn
        blue = (img[..., 2] > 150) & (img[..., 0] < 80)
        assert blue.sum() > 20  # the two rotors
    finally:
        e.close()


@pytest.mark.parametrize("bad, word", [({"dt": -0.01}, "dt"), ({"thrust_to_weight": 0.9}, "thrust_to_weight"),
                                       ({"nonsense": 1}, "nonsense"), ({"start_box": 5.0}, "start_box"),
                                       ({"episode_time": 5.01}, "episode_time")])
def test_invalid_config_names_the_bad_value(bad, word):
    with pytest.raises(EnvConfigError, match=word) as exc:
        EnvConfig.from_mapping(bad)
    assert isinstance(exc.value, ValueError)


def test_invalid_reset_options_and_plant(env):
    with pytest.raises(EnvConfigError, match="state"):
        env.reset(options={"state": [0, 0, float("nan"), 0, 0, 0]})
    with pytest.raises(EnvConfigError, match="bogus"):
        env.reset(options={"bogus": 1})
    with pytest.raises(EnvConfigError, match="plant"):
        PlanarQuadrotorEnv(plant="twin")


def test_observer_integral_is_conditional_and_clipped():
    cfg = EnvConfig()
    ob = Observer(cfg)
    ob.observe((0, 0, 0, 0, 0, 0), (1.0, 0.0))      # far away: no integration
    o = ob.observe((0, 0, 0, 0, 0, 0), (1.0, 0.0))
    assert o[7] == 0.0
    for _ in range(1000):
        o = ob.observe((0, 0, 0, 0, 0, 0), (0.1, -0.1))
    assert o[7] == pytest.approx(1.0) and o[8] == pytest.approx(-1.0)  # clipped at int_limit
    ob.reset()
    assert ob.observe((0, 0, 0, 0, 0, 0), (0.1, 0.0))[7] == 0.0


def test_native_fmu_env_gives_the_same_episode(plant_fmu, native_fmu):
    """The native C plant FMU (same plant) flies the same episode, so training may use either.
    A native build failure fails the test (the fixture builds it), it is not a skip."""
    native = native_fmu
    a = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    b = PlanarQuadrotorEnv(fmu_path=native)
    try:
        _, sa = rollout(a, seed=11, n=120)
        _, sb = rollout(b, seed=11, n=120)
        _, ra = rollout(a, seed=12, n=30, options={"restore": True})
        _, rb = rollout(b, seed=12, n=30, options={"restore": True})
    finally:
        a.close()
        b.close()
    np.testing.assert_allclose(sa, sb, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ra, rb, rtol=1e-12, atol=1e-12)
