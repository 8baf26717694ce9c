"""rl.vec_env.FMUVecEnv: N FMUs stepped together, bit for bit the episodes of N single envs.

Each comparison runs the vector env and N independent envs built the same way, seeded the same way
(env i with seed + i), over 1,000 vector steps of random actions with episodes ending inside (resets
by FMU state restore or fmi2Reset), and asserts equal observations, rewards, terminations and
truncations (np.array_equal: bit for bit). The reference of the autoreset semantics is Gymnasium's own
SyncVectorEnv over the same envs.
"""

from __future__ import annotations

import numpy as np
import pytest

from rl.config import EnvConfigError
from rl.env import PlanarQuadrotorEnv
from rl.fmu_env import FMUEnv
from rl.vec_env import FMUVecEnv, sb3_vec_env

PLANT_ACTIONS = [{"name": "u1", "low": 1.2, "high": 2.4, "normalized": True},
                 {"name": "u2", "low": -2e-3, "high": 2e-3, "normalized": True}]
PLANT_OBS = ["x", "y", "phi", "vx", "vy", "omega"]


@pytest.fixture(scope="module")
def native_fmu():
    from fmu_plant.build import ensure_fmu

    return ensure_fmu("native")


def plant_env(fmu, i=0, **kw):
    """A plain FMUEnv over the plant FMU: 1 s episodes, terminated beyond |y| > 0.3 m (resets inside)."""
    from rl.fmu_env_config import BoundsTermination, QuadraticReward

    kw = {"step_size": 0.02, "episode_time": 1.0, **kw}
    return FMUEnv(fmu, actions=PLANT_ACTIONS, observations=PLANT_OBS,
                  start_values={"y0": {"uniform": [-0.1, 0.1]}, "vx0": {"uniform": [-0.2, 0.2]}},
                  reward=QuadraticReward({"constant": 1.0, "observations": {"y": {"weight": 2.0}, "vy": {"weight": 0.1}},
                                          "actions": {"u1": 0.01}}),
                  terminated=BoundsTermination({"bounds": {"y": [-0.3, 0.3]}, "penalty": 5.0}),
                  instance_name=f"vec_test_{i}", **kw)


def msd_env(fmu, i=0):
    """A plain FMUEnv over the mass-spring-damper test FMU; x_init is fixed, so episodes start by fmi2Reset."""
    from rl.fmu_env_config import BoundsTermination, QuadraticReward

    return FMUEnv(fmu, actions=[{"name": "F", "low": -5.0, "high": 5.0, "normalized": True}], observations=["x", "v"],
                  step_size=0.01, steps_per_action=3, episode_time=0.6,
                  start_values={"x_init": {"uniform": [-0.5, 0.5]}, "m": {"uniform": [0.8, 1.2]}},
                  reward=QuadraticReward({"observations": {"x": {"target": 0.2, "weight": 1.0}}}),
                  terminated=BoundsTermination({"bounds": {"x": [-0.8, 0.8]}}), instance_name=f"msd_{i}")


def run_pair(make, n, steps=1000, seed=3, mode="next_step", action_scale=1.0):
    """(how the vector env stepped, the episodes ended) over ``steps`` vector steps, every result compared."""
    venv = FMUVecEnv([lambda i=i: make(i) for i in range(n)], autoreset_mode=mode)
    singles = [make(100 + i) for i in range(n)]
    try:
        rng = np.random.default_rng(seed)
        obs, _ = venv.reset(seed=seed)
        ref = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
        assert np.array_equal(obs, ref)
        done = np.zeros(n, dtype=bool)
        ends = 0
        for _ in range(steps):
            a = (action_scale * rng.uniform(-1, 1, (n, *venv.single_action_space.shape))).astype(np.float32)
            obs, rew, term, trunc, info = venv.step(a)
            for i, e in enumerate(singles):
                if mode == "next_step" and done[i]:
                    o, r, te, tr = (*e.reset()[:1], 0.0, False, False)
                else:
                    o, r, te, tr, _ = e.step(a[i])
                    if mode == "same_step" and (te or tr):
                        assert np.array_equal(info["final_obs"][i], o)
                        o = e.reset()[0]
                assert np.array_equal(obs[i], o), (i, obs[i], o)
                assert rew[i] == r and term[i] == te and trunc[i] == tr
                done[i] = te or tr
            ends += int((term | trunc).sum())
        plant = venv.envs[0].plant
        return {"stepper": venv.stepper, "reason": venv.stepper_reason, "plain": venv.plain,
                "counts": dict(getattr(plant, "counts", {}))}, ends
    finally:
        venv.close()
        for e in singles:
            e.close()


@pytest.mark.parametrize("n", [1, 8, pytest.param(64, marks=pytest.mark.slow)])
def test_plain_plant_envs_bit_identical(native_fmu, n):
    venv, ends = run_pair(lambda i: plant_env(native_fmu, i), n)
    assert venv["stepper"] == "compiled" and venv["plain"]
    assert ends >= n * 10  # 1 s episodes and early terminations: many resets inside


@pytest.mark.parametrize("n", [1, 8, pytest.param(64, marks=pytest.mark.slow)])
def test_quadrotor_task_bit_identical(native_fmu, n):
    cfg = {"tracking_obs": True, "track_prob": 0.5, "gust_prob": 0.5, "mass_range": 0.3, "inertia_range": 0.3,
           "episode_time": 1.0}
    steps = 1000 if n < 64 else 300
    venv, ends = run_pair(lambda i: PlanarQuadrotorEnv(config=cfg, fmu_path=native_fmu), n, steps=steps)
    assert venv["stepper"] == "compiled" and not venv["plain"]
    assert ends >= n * 5


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("n", [1, 8, pytest.param(64, marks=pytest.mark.slow)])
def test_msd_test_fmu_bit_identical(test_fmu, n, fmi):
    fmu = test_fmu("msd", fmi)
    venv, ends = run_pair(lambda i: msd_env(fmu, i), n, mode="same_step")
    assert venv["stepper"] == "compiled", venv["reason"]
    assert ends >= n * 20
    assert venv["counts"]["reset"] > 0  # x_init is fixed: episodes start by fmi2Reset


def test_pythonfmu_falls_back_to_the_python_loop():
    from fmu_plant.build import ensure_fmu

    fmu = ensure_fmu("python")
    venv, ends = run_pair(lambda i: plant_env(fmu, i), 2, steps=120)
    assert venv["stepper"] == "python" and "pythonfmu" in venv["reason"]
    assert ends > 0


def test_python_loop_asked_for_is_bit_identical_to_compiled(native_fmu):
    a = FMUVecEnv([lambda i=i: plant_env(native_fmu, i) for i in range(4)])
    b = FMUVecEnv([lambda i=i: plant_env(native_fmu, 10 + i) for i in range(4)], compiled="python")
    assert (a.stepper, b.stepper) == ("compiled", "python")
    rng = np.random.default_rng(0)
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    for _ in range(200):
        act = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        ra, rb = a.step(act), b.step(act)
        for x, y in zip(ra[:4], rb[:4]):
            assert np.array_equal(x, y)
        assert np.array_equal(ra[4]["t"], rb[4]["t"])
    a.close()
    b.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_same_results_and_infos_as_gymnasium_sync_vector_env(native_fmu, mode):
    """Gymnasium's own SyncVectorEnv over the same envs is the reference of the vector API."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    n = 4
    for task in ("plain", "quadrotor"):
        def make(i, task=task):
            return plant_env(native_fmu, i) if task == "plain" else \
                PlanarQuadrotorEnv(config={"episode_time": 0.5, "success_time": 0.2}, fmu_path=native_fmu)
        venv = FMUVecEnv([lambda i=i: make(i) for i in range(n)], autoreset_mode=mode)
        sync = SyncVectorEnv([lambda i=i: make(50 + i) for i in range(n)],
                             autoreset_mode=getattr(AutoresetMode, mode.upper()))
        assert venv.metadata["autoreset_mode"] == sync.metadata["autoreset_mode"]
        assert venv.observation_space == sync.observation_space and venv.action_space == sync.action_space
        rng = np.random.default_rng(5)
        o1, i1 = venv.reset(seed=9)
        o2, i2 = sync.reset(seed=9)
        assert np.array_equal(o1, o2) and set(i1) == set(i2)
        for _ in range(60):
            act = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
            r1, r2 = venv.step(act), sync.step(act)
            for x, y in zip(r1[:4], r2[:4]):
                assert np.array_equal(x, y)
                assert x.dtype == y.dtype
            assert r1[0] in venv.observation_space
            inf1, inf2 = r1[4], r2[4]
            assert set(inf1) == set(inf2), (set(inf1) ^ set(inf2))
            for key in ("t", "_t", "final_obs", "_final_obs", "is_success", "_is_success"):
                if key in inf2:
                    if inf2[key].dtype == object:
                        for p, q, m in zip(inf1[key], inf2[key], inf2.get("_" + key, np.ones(n, bool))):
                            if m:
                                assert np.array_equal(p, q)
                    else:
                        assert np.array_equal(inf1[key], inf2[key]), key
        venv.close()
        sync.close()


def test_disabled_autoreset_and_reset_mask(native_fmu):
    venv = FMUVecEnv([lambda i=i: plant_env(native_fmu, i) for i in range(3)], autoreset_mode="disabled")
    venv.reset(seed=0)
    for _ in range(50):
        _, _, term, trunc, _ = venv.step(np.zeros((3, 2), np.float32))
        if (term | trunc).any():
            break
    done = term | trunc
    assert done.any()
    with pytest.raises(ValueError, match="reset them first"):
        venv.step(np.zeros((3, 2), np.float32))
    obs, info = venv.reset(options={"reset_mask": done})
    assert np.array_equal(info["_t"], done)
    venv.step(np.zeros((3, 2), np.float32))
    venv.close()


def test_bad_arguments(native_fmu):
    with pytest.raises(EnvConfigError, match="autoreset_mode"):
        FMUVecEnv(lambda: plant_env(native_fmu), 2, autoreset_mode="sometimes")
    with pytest.raises(EnvConfigError, match="num_envs"):
        FMUVecEnv(lambda: plant_env(native_fmu), 0)
    with pytest.raises(EnvConfigError, match="step_size"):
        FMUVecEnv([lambda: plant_env(native_fmu, 0), lambda: plant_env(native_fmu, 1, step_size=0.01)])
    venv = FMUVecEnv(lambda: plant_env(native_fmu), 2)
    venv.reset(seed=0)
    with pytest.raises(EnvConfigError, match="finite"):
        venv.step(np.array([[0.0, 0.0], [np.nan, 0.0]], np.float32))
    venv.close()


def test_fmu_error_is_raised_as_the_single_env_raises_it(test_fmu):
    """A failing doStep in one env raises SimulationError naming the FMU's call (as FMUEnv.step does)."""
    from fmikit.errors import SimulationError

    fmu = test_fmu("msd")
    venv = FMUVecEnv([lambda i=i: msd_env(fmu, i) for i in range(3)])
    venv.reset(seed=0)
    venv._h = -0.01  # a negative communication step: the FMU refuses the doStep
    with pytest.raises(SimulationError, match="DoStep"):
        venv.step(np.zeros((3, 1), np.float32))
    venv.close()


def test_make_vec_entry_point(native_fmu):
    import gymnasium

    import rl  # noqa: F401 (registers the envs)

    venv = gymnasium.make_vec("quadcosim/PlanarQuadrotor-v0", num_envs=3, vectorization_mode="vector_entry_point",
                              fmu_path=native_fmu)
    assert isinstance(venv, FMUVecEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 11)
    venv.close()


def test_sb3_adapter_infos_and_check(native_fmu):
    from stable_baselines3.common.vec_env import VecEnv

    venv = sb3_vec_env(FMUVecEnv(lambda: PlanarQuadrotorEnv(config={"episode_time": 0.5, "success_time": 0.2}, fmu_path=native_fmu), 3,
                                 autoreset_mode="same_step"))
    assert isinstance(venv, VecEnv)
    venv.seed(4)
    obs = venv.reset()
    assert obs.shape == (3, 11)
    ends = []
    for _ in range(30):
        obs, rew, done, infos = venv.step(np.zeros((3, 2), np.float32))
        assert rew.dtype == np.float32 and len(infos) == 3
        for d, info in zip(done, infos):
            if d:
                ends.append(info)
    assert len(ends) == 3 * 1  # 25 steps per episode: each env ended once
    for info in ends:
        assert info["TimeLimit.truncated"] and "terminal_observation" in info and "is_success" in info
        assert info["episode"]["l"] == 25
    with pytest.raises(EnvConfigError, match="same_step"):
        sb3_vec_env(FMUVecEnv(lambda: plant_env(native_fmu), 1))
    venv.close()


def test_sb3_learns_on_the_vector_env(native_fmu):
    """A short PPO run (seconds) on the vector env of an altitude-hold task improves the return."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    from rl.fmu_env_config import QuadraticReward

    torch.set_num_threads(1)

    def make(i):
        return FMUEnv(native_fmu, actions=[{"name": "u1", "low": 1.2, "high": 2.4, "normalized": True}],
                      inputs=None, observations=["y", "vy"], step_size=0.05, episode_time=2.0,
                      start_values={"y0": {"uniform": [-0.5, 0.5]}},
                      reward=QuadraticReward({"constant": 1.0, "observations": {"y": {"weight": 4.0},
                                                                                "vy": {"weight": 0.5}}}),
                      instance_name=f"learn_{i}")

    venv = sb3_vec_env(FMUVecEnv([lambda i=i: make(i) for i in range(8)], autoreset_mode="same_step"))
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=10, learning_rate=1e-3, seed=0,
                device="cpu", policy_kwargs={"net_arch": [32, 32]})
    before, _ = evaluate_policy(model, venv, n_eval_episodes=16, deterministic=True, warn=False)
    model.learn(12_288)
    after, _ = evaluate_policy(model, venv, n_eval_episodes=16, deterministic=True, warn=False)
    venv.close()
    # the return is at most 40 (1 per step): the trained policy holds the altitude far better
    assert after > before + 5.0 and after > 25.0, (before, after)
