"""rl.FMUEnv: a Gymnasium env over any FMI 2.0 co-simulation FMU (docs/decisions.md, "Gymnasium environments over any FMU").

The second FMU is a damped pendulum (tests/fmus/quadcosim_test_pendulum.py) built with pythonfmu
in the test session twice: with FMU state get/set and without (canGetAndSetFMUstate false).
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym  # a core dependency: imported, never skipped
import numpy as np
import pytest

from rl import EnvConfigError, FMUEnv, PlanarQuadrotorEnv

HERE = Path(__file__).resolve().parent
PENDULUM_SCRIPT = HERE / "fmus" / "quadcosim_test_pendulum.py"
REFERENCE = HERE / "data" / "rl_env_reference.npz"


def _build_pendulum(out_dir: Path, handle_state: bool) -> Path:
    stage = out_dir / "stage"
    stage.mkdir(parents=True)
    shutil.copy2(PENDULUM_SCRIPT, stage / PENDULUM_SCRIPT.name)
    cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", PENDULUM_SCRIPT.name, "-d", str(out_dir)]
    if handle_state:
        cmd.append("--handle-state")
    subprocess.run(cmd, cwd=stage, check=True, capture_output=True)
    return out_dir / "Pendulum.fmu"


@pytest.fixture(scope="session")
def pendulum_fmu(tmp_path_factory):
    """The pendulum FMU with FMU state get/set."""
    return _build_pendulum(tmp_path_factory.mktemp("pendulum"), handle_state=True)


@pytest.fixture(scope="session")
def pendulum_fmu_stateless(tmp_path_factory):
    """The same pendulum without FMU state get/set (canGetAndSetFMUstate false)."""
    return _build_pendulum(tmp_path_factory.mktemp("pendulum_nostate"), handle_state=False)


PENDULUM = dict(actions=[{"name": "u", "low": -5.0, "high": 5.0, "normalized": True}],
                observations=["theta", "omega"], step_size=0.01, steps_per_action=5, episode_time=2.0,
                base_start_values={"max_substep": 0.005},
                start_values={"theta0": {"uniform": [-0.5, 0.5]}, "omega0": 0.0})


def pendulum_env(path, **kw):
    return FMUEnv(path, **{**PENDULUM, **kw})


def pendulum_reference(theta0, omega0, torques, h=0.01, steps_per_action=5, max_substep=0.005,
                       m=1.0, length=1.0, g=9.81, damping=0.1):
    """The pendulum integrated here: RK4 sub-steps, the torque held over each action."""
    def rate(th, om, u):
        return om, (u - damping * om - m * g * length * math.sin(th)) / (m * length * length)

    n = max(1, math.ceil(h / max_substep - 1e-9))
    dt = h / n
    th, om, out = theta0, omega0, []
    for u in torques:
        for _ in range(steps_per_action * n):
            k1 = rate(th, om, u)
            k2 = rate(th + 0.5 * dt * k1[0], om + 0.5 * dt * k1[1], u)
            k3 = rate(th + 0.5 * dt * k2[0], om + 0.5 * dt * k2[1], u)
            k4 = rate(th + dt * k3[0], om + dt * k3[1], u)
            th += dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            om += dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out.append((th, om))
    return np.array(out)


def rollout(env, seed, n=40, options=None, actions_seed=1):
    rng = np.random.default_rng(actions_seed)
    obs, info = env.reset(seed=seed, options=options)
    out, rewards, ends = [obs], [], []
    for _ in range(n):
        obs, r, te, tr, _ = env.step(rng.uniform(-1, 1, size=env.action_space.shape).astype(np.float32))
        out.append(obs)
        rewards.append(r)
        ends.append((te, tr))
        if te or tr:
            break
    info["ends"] = ends
    return np.array(out), np.array(rewards), info


# ------------------------------------------------------------------ the quadrotor task on FMUEnv
# The reference file was recorded with the pre-split PlanarQuadrotorEnv (rl/env.py at commit
# 89c74f3, before it became a task on FMUEnv) by the function below.
REF_CONFIGS = ({}, {"mass_range": 0.2, "inertia_range": 0.1, "wind_max": 0.3, "torque_dist_max": 0.002,
                    "episode_time": 1.0}, {"episode_time": 1.0, "success_time": 0.5})
REF_STEPS = (500, 350, 150)  # 1,000 steps


def _options(k, episode):
    if k == 2:  # start near the goal, hover: truncated episodes, most of them successful
        return {"state": [0.2, 0.1, 0.0, 0.01 * episode, 0.0, 0.0], "goal": [0.2, 0.1]}
    return {"restore": True, "goal": [0.3, -0.2]} if episode % 3 == 0 else None


def reference_run(make_env):
    out = {}
    for k, (cfg, n) in enumerate(zip(REF_CONFIGS, REF_STEPS)):
        env = make_env(cfg)
        try:
            rng = np.random.default_rng(100 + k)
            obs_l, rew, term, trunc, succ, states, reset_obs = [], [], [], [], [], [], []
            obs, info = env.reset(seed=1000 + k, options=_options(k, 0))
            reset_obs.append(obs)
            episode = 0
            for _ in range(n):
                scale = 0.02 if k == 2 else (0.25 if episode % 2 else 0.6)
                a = rng.uniform(-1.0, 1.0, size=2).astype(np.float32) * scale
                obs, r, te, tr, info = env.step(a)
                obs_l.append(obs)
                rew.append(r)
                term.append(te)
                trunc.append(tr)
                states.append(info["state"])
                succ.append(info.get("is_success", False))
                if te or tr:
                    episode += 1
                    obs, info = env.reset(options=_options(k, episode))
                    reset_obs.append(obs)
            out[f"obs{k}"] = np.array(obs_l)
            out[f"reward{k}"] = np.array(rew)
            out[f"terminated{k}"] = np.array(term)
            out[f"truncated{k}"] = np.array(trunc)
            out[f"success{k}"] = np.array(succ)
            out[f"state{k}"] = np.array(states)
            out[f"reset_obs{k}"] = np.array(reset_obs)
        finally:
            env.close()
    return out


def policy_returns(env, policy, seeds=range(10)):
    """(return, steps, success) of the committed policy's deterministic episodes, one per seed."""
    out = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, n, done = 0.0, 0, False
        while not done:
            obs, r, te, tr, info = env.step(policy.act(obs))
            total += r
            n += 1
            done = te or tr
        out.append((total, n, float(info["is_success"])))
    return np.array(out)


def test_quadrotor_task_is_bit_equal_to_the_pre_split_env(plant_fmu):
    ref = np.load(REFERENCE)
    out = reference_run(lambda cfg: PlanarQuadrotorEnv(config=cfg, fmu_path=plant_fmu))
    assert sum(len(out[f"reward{k}"]) for k in range(3)) == 1000
    ends = sum(int(out[f"terminated{k}"].sum() + out[f"truncated{k}"].sum()) for k in range(3))
    assert ends == 29 and out["success2"].sum() == 1  # terminations, truncations and a success covered
    for key, value in out.items():
        assert value.dtype == ref[key].dtype, key
        np.testing.assert_array_equal(value, ref[key], err_msg=key)


def test_committed_policy_scores_the_same(plant_fmu):
    from controllers.policy import load_policy

    env = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    try:
        got = policy_returns(env, load_policy(HERE.parent / "results" / "ppo" / "policy"))
    finally:
        env.close()
    np.testing.assert_array_equal(got, np.load(REFERENCE)["policy_returns"])
    assert got[:, 2].all()  # every episode a success


def test_quadrotor_task_runs_on_fmu_env(plant_fmu):
    env = PlanarQuadrotorEnv(fmu_path=plant_fmu)
    try:
        assert isinstance(env, FMUEnv)
        _, info = env.reset(seed=0, options={"restore": True})
        assert info["fmu_reset"] == "restore"
        _, info = env.reset(seed=0, options={"state": [0.1, 0, 0, 0, 0, 0]})
        assert info["fmu_reset"] == "reset" and info["fmu_resets"]["reset"] >= 1
    finally:
        env.close()


# ------------------------------------------------------------------ FMUEnv over two FMUs
def quadrotor_fmu_env(plant_fmu, **kw):
    """FMUEnv on the plant FMU's own variables (no task): thrust and moment, the state."""
    return FMUEnv(plant_fmu, actions=[{"name": "u1", "low": 0.0, "high": 3.6, "normalized": True},
                                      {"name": "u2", "low": -0.05, "high": 0.05, "normalized": True}],
                  observations=["x", "y", "phi", "vx", "vy", "omega"], step_size=0.02, episode_time=2.0,
                  start_values={"x0": {"uniform": [-1, 1]}, "y0": {"uniform": [-1, 1]}},
                  terminated=lambda obs, a, info: abs(obs[2]) > 1.5,
                  reward=lambda obs, a, info: -float(obs[0] ** 2 + obs[1] ** 2), **kw)


def test_gymnasium_and_sb3_checkers_pass_on_both_fmus(plant_fmu, pendulum_fmu, pendulum_fmu_stateless):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for make in (lambda: quadrotor_fmu_env(plant_fmu), lambda: pendulum_env(pendulum_fmu),
                 lambda: pendulum_env(pendulum_fmu_stateless)):
        env = make()
        try:
            check_env(env, skip_render_check=True)
            sb3_check_env(env, warn=True)
        finally:
            env.close()


def test_actions_are_scaled_held_and_stepped_as_configured(pendulum_fmu):
    env = pendulum_env(pendulum_fmu)
    try:
        obs, info = env.reset(seed=3, options={"start_values": {"theta0": 0.25}})
        np.testing.assert_array_equal(obs, np.float32([0.25, 0.0]))
        actions = [0.5, -1.0, 2.0, 0.0]          # normalized: u = 2.5, -5, 5 (clipped), 0
        got = [env.step(np.array([a], dtype=np.float32))[0] for a in actions]
        assert env.t == pytest.approx(4 * 5 * 0.01) and env.steps == 20
        assert env.plant.fmu.get(["u"]) == [0.0]
    finally:
        env.close()
    ref = pendulum_reference(0.25, 0.0, [2.5, -5.0, 5.0, 0.0])
    np.testing.assert_allclose(np.array(got, dtype=np.float64), ref, rtol=2e-7, atol=1e-7)  # float32 obs


def test_reset_ways_are_exact_and_reported(pendulum_fmu, pendulum_fmu_stateless):
    """restore (state get/set), restore + tunable parameter, fmi2Reset, re-instantiation: the same episodes."""
    same = {"theta0": 0.0, "omega0": 0.0}
    runs = {}
    for label, path, mode in (("auto", pendulum_fmu, "auto"), ("reset", pendulum_fmu, "reset"),
                              ("stateless", pendulum_fmu_stateless, "auto"),
                              ("reinstantiate", pendulum_fmu, "reinstantiate")):
        env = pendulum_env(path, reset_mode=mode)
        try:
            ways = []
            trajs = []
            for seed, opts in ((1, None), (2, {"start_values": same}),
                               (3, {"start_values": {**same, "damping": 0.3}}), (4, {"start_values": same})):
                obs, rew, info = rollout(env, seed, n=15, options=opts)
                ways.append(info["fmu_reset"])
                trajs.append(obs)
            if label == "auto":
                assert env.plant.fmu.get(["damping"]) == [0.1]  # the last episode restored the base value
            counts = info["fmu_resets"]
        finally:
            env.close()
        runs[label] = (ways, trajs, counts)
    assert runs["auto"][0] == ["reset", "restore", "restore", "restore"]
    assert runs["reset"][0] == ["reset"] * 4
    assert runs["stateless"][0] == ["reset"] * 4            # canGetAndSetFMUstate false: fmi2Reset
    assert runs["reinstantiate"][0] == ["reinstantiate"] * 4
    assert runs["reinstantiate"][2] == {"restore": 0, "reset": 0, "reinstantiate": 4}
    assert runs["stateless"][2] == {"restore": 0, "reset": 4, "reinstantiate": 0}
    for label in ("reset", "stateless", "reinstantiate"):
        for a, b in zip(runs["auto"][1], runs[label][1]):
            np.testing.assert_array_equal(a, b, err_msg=label)
    # the damping of episode 3 reached the FMU: that episode differs from episode 2's start
    assert not np.array_equal(runs["auto"][1][1], runs["auto"][1][2])
    np.testing.assert_array_equal(runs["auto"][1][1][0], runs["auto"][1][2][0])


@pytest.mark.parametrize("fmu", ["pendulum_fmu", "pendulum_fmu_stateless"])
def test_a_failing_fmi2reset_falls_back_to_reinstantiation(request, fmu):
    """fmi2Reset returning an error (made to here) -> a new instance, counted; the episode is the same."""
    from fmpy.fmi1 import FMICallException

    path = request.getfixturevalue(fmu)
    ref_env = pendulum_env(path)
    env = pendulum_env(path)
    try:
        ref = [rollout(ref_env, seed, n=15)[0] for seed in (1, 2, 3)]

        def broken_reset():
            raise FMICallException("fmi2Reset", 3)

        env.plant.fmu.slave.reset = broken_reset
        got, ways = [], []
        for seed in (1, 2, 3):
            obs, _, info = rollout(env, seed, n=15)
            got.append(obs)
            ways.append(info["fmu_reset"])
        assert ways == ["reinstantiate"] * 3
        assert env.plant.counts == {"restore": 0, "reset": 0, "reinstantiate": 3}
        assert "fmi2Reset returned status 3" in env.plant.reset_failure
    finally:
        ref_env.close()
        env.close()
    for a, b in zip(ref, got):
        np.testing.assert_array_equal(a, b)


def test_restore_is_refused_without_state_get_set(pendulum_fmu_stateless):
    with pytest.raises(EnvConfigError, match="canGetAndSetFMUstate"):
        pendulum_env(pendulum_fmu_stateless, reset_mode="restore")


@pytest.mark.parametrize("change, words", [
    ({"actions": [{"name": "torque", "low": -1, "high": 1}]}, ["torque", "no variable"]),
    ({"actions": [{"name": "damping", "low": 0, "high": 1}]}, ["damping", "parameter", "not an input"]),
    ({"actions": [{"name": "theta", "low": 0, "high": 1}]}, ["theta", "output", "not an input"]),
    ({"actions": [{"name": "u", "low": -1, "high": math.inf}]}, ["'u'", "high", "finite"]),
    ({"actions": [{"name": "u", "low": float("nan"), "high": 1}]}, ["'u'", "low", "finite"]),
    ({"actions": [{"name": "u", "low": 1, "high": -1}]}, ["'u'", "below"]),
    ({"observations": ["theta", "Omega"]}, ["Omega", "did you mean 'omega'"]),
    ({"start_values": {"theta": 0.1}}, ["theta", "output"]),
    ({"start_values": {"l": {"uniform": [1, float("inf")]}}}, ["start_values.l.uniform"]),
    ({"start_values": {"m": {"gauss": [1, 0.1]}}}, ["start_values.m", "gauss"]),
    ({"episode_time": 0.123}, ["episode_time", "whole number"]),
    ({"steps_per_action": 0}, ["steps_per_action"]),
    ({"step_size": -0.01}, ["step_size"]),
    ({"reward": 3.0}, ["reward", "callable"]),
    ({"reset_mode": "fast"}, ["reset_mode", "fast"]),
])
def test_bad_configuration_names_the_variable(pendulum_fmu, change, words):
    with pytest.raises(EnvConfigError) as exc:
        pendulum_env(pendulum_fmu, **change)
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))
    assert isinstance(exc.value, ValueError)


def test_unknown_fmu_and_bad_reset_options(pendulum_fmu, tmp_path):
    with pytest.raises(EnvConfigError, match="no such FMU"):
        pendulum_env(tmp_path / "missing.fmu")
    env = pendulum_env(pendulum_fmu)
    try:
        with pytest.raises(EnvConfigError, match="bogus"):
            env.reset(options={"bogus": 1})
        with pytest.raises(EnvConfigError, match="thetaO"):
            env.reset(options={"start_values": {"thetaO": 1.0}})
        with pytest.raises(EnvConfigError, match="'theta0': expected a finite Real value .* got nan"):
            env.reset(options={"start_values": {"theta0": float("nan")}})
        with pytest.raises(EnvConfigError, match="'damping': expected a finite Real value .* got 'high'"):
            env.reset(options={"start_values": {"damping": "high"}})
        env.reset(seed=0)
        with pytest.raises(EnvConfigError, match="finite"):
            env.step(np.array([np.nan], dtype=np.float32))
    finally:
        env.close()


def test_thousands_of_resets_do_not_grow_memory(pendulum_fmu):
    """1,000 resets of FMUEnv over a pythonfmu FMU (every other one a state restore, the others
    fmi2Reset with new start values) after a warm-up of 1,000: RSS grows < 400 kB (a ~1 kB leak per reset
    would add ~1 MB), no re-instantiation."""
    import gc

    import psutil  # the dev extra

    env = pendulum_env(pendulum_fmu)
    proc = psutil.Process()
    same = {"start_values": {"theta0": 0.0, "omega0": 0.0}}
    zero = np.zeros(1, dtype=np.float32)

    def resets(n):
        for i in range(n // 2):
            env.reset(seed=i)
            env.step(zero)
            env.reset(seed=i, options=same)
            env.step(zero)

    try:
        resets(1000)
        gc.collect()
        rss0 = proc.memory_info().rss
        n_path = len(sys.path)
        resets(1000)
        gc.collect()
        growth = proc.memory_info().rss - rss0
        counts = env.plant.counts
    finally:
        env.close()
    assert len(sys.path) == n_path
    assert counts["reinstantiate"] == 0 and counts["restore"] == counts["reset"] == 1000
    assert growth < 400_000, f"RSS grew by {growth / 1e6:.2f} MB over 1000 resets"


# ------------------------------------------------------------------ YAML form, make_vec
PENDULUM_YAML = """\
fmu: {fmu}
step_size: 0.01
steps_per_action: 5
episode_time: 2.0
actions:
  - {{name: u, low: -5.0, high: 5.0, normalized: true}}
observations: [theta, {{name: omega, low: -50, high: 50}}]
start_values:
  max_substep: 0.005
  theta0: {{uniform: [-0.5, 0.5]}}
  omega0: 0.0
reward:
  constant: 1.0
  observations: {{theta: {{target: 0.3, weight: 2.0}}, omega: {{weight: 0.01}}}}
  actions: {{u: 0.001}}
termination:
  bounds: {{theta: [-1.0, 1.5]}}
  penalty: 10.0
"""


@pytest.fixture()
def pendulum_yaml(tmp_path, pendulum_fmu):
    shutil.copy2(pendulum_fmu, tmp_path / "Pendulum.fmu")
    p = tmp_path / "pendulum.yaml"
    p.write_text(PENDULUM_YAML.format(fmu="Pendulum.fmu"))
    return p


def test_yaml_config_gives_the_same_env_as_code(pendulum_yaml, pendulum_fmu):
    def reward(obs, a, info):
        return 1.0 - 2.0 * (float(obs[0]) - 0.3) ** 2 - 0.01 * float(obs[1]) ** 2 - 0.001 * float(a[0]) ** 2

    def terminated(obs, a, info):
        return not -1.0 <= obs[0] <= 1.5

    code = FMUEnv(pendulum_fmu, actions=PENDULUM["actions"], observations=["theta", "omega"], step_size=0.01,
                  steps_per_action=5, episode_time=2.0,
                  start_values={"max_substep": 0.005, "theta0": {"uniform": [-0.5, 0.5]}, "omega0": 0.0},
                  reward=reward, terminated=terminated)
    yaml_env = gym.make("quadcosim/FMU-v0", config=str(pendulum_yaml)).unwrapped
    try:
        assert yaml_env.observation_space.high.tolist() == [np.inf, 50.0]
        for seed in (0, 1):
            a_obs, a_rew, a_info = rollout(code, seed, n=200, actions_seed=seed)
            b_obs, b_rew, b_info = rollout(yaml_env, seed, n=200, actions_seed=seed)
            np.testing.assert_array_equal(a_obs, b_obs)
            assert a_info["ends"] == b_info["ends"]
            np.testing.assert_allclose(a_rew[:-1], b_rew[:-1], rtol=1e-12)
            penalty = 10.0 if b_info["ends"][-1][0] else 0.0  # left the interval: the penalty on the last step
            assert b_rew[-1] == pytest.approx(a_rew[-1] - penalty, rel=1e-12)
    finally:
        code.close()
        yaml_env.close()


def test_yaml_config_errors_name_the_key(tmp_path, pendulum_fmu):
    text = PENDULUM_YAML.format(fmu=str(pendulum_fmu))
    for old, new, words in (("episode_time: 2.0", "episode_tim: 2.0", ["episode_tim"]),
                            ("weight: 2.0", "weight: .inf", ["reward.observations.theta.weight"]),
                            ("theta: [-1.0, 1.5]", "phi: [-1.0, 1.5]", ["termination.bounds.phi"]),
                            ("actions: {u: 0.001}", "actions: {v: 0.001}", ["reward.actions.v"])):
        p = tmp_path / "bad.yaml"
        p.write_text(text.replace(old, new))
        with pytest.raises(EnvConfigError) as exc:
            FMUEnv(config=p)
        for w in words:
            assert w in str(exc.value)


def test_make_vec_async_works(pendulum_yaml):
    envs = gym.make_vec("quadcosim/FMU-v0", num_envs=2, vectorization_mode="async", config=str(pendulum_yaml))
    single = FMUEnv(config=pendulum_yaml)
    try:
        obs, infos = envs.reset(seed=[5, 6])
        assert list(infos["fmu_reset"]) == ["reset", "reset"]
        acts = np.array([[0.3], [-0.2]], dtype=np.float32)
        for _ in range(10):
            obs, rew, term, trunc, _ = envs.step(acts)
        ref, _ = single.reset(seed=6)
        for _ in range(10):
            ref, r, _, _, _ = single.step(acts[1])
        np.testing.assert_array_equal(obs[1], ref)
        assert rew[1] == r
    finally:
        envs.close()
        single.close()


@pytest.mark.e2e  # a whole PPO training / every paper scenario / long runs: not the inner loop
def test_ppo_learns_to_hold_the_pendulum_at_an_angle(pendulum_yaml):
    """A few thousand PPO steps on the pendulum FMU (YAML env): the policy holds theta near 0.3 rad
    (needs a torque of m g l sin 0.3 = 2.9 N m) and beats doing nothing."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = FMUEnv(config=pendulum_yaml)
    try:
        model = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=10, learning_rate=3e-3,
                    seed=0, device="cpu")
        model.learn(4096)

        def episode_return(act):
            obs, _ = env.reset(seed=123, options={"start_values": {"theta0": 0.0}})
            total, done = 0.0, False
            while not done:
                obs, r, te, tr, _ = env.step(act(obs))
                total += r
                done = te or tr
            return total, float(obs[0])

        trained, theta_end = episode_return(lambda o: model.predict(o, deterministic=True)[0])
        idle, _ = episode_return(lambda o: np.zeros(1, dtype=np.float32))
    finally:
        env.close()
    assert trained > idle + 2.0, (trained, idle)
    assert abs(theta_end - 0.3) < 0.15, theta_end


def test_face_package_exports_fmu_env():
    import quadcosim
    import rl.fmu_env

    assert quadcosim.FMUEnv is rl.fmu_env.FMUEnv is FMUEnv
