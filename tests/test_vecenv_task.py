"""rl.vec_task: the quadrotor task stepped on the whole batch by FMUVecEnv, bit for bit N single envs.

Each comparison steps a vector env of N PlanarQuadrotorEnv (``venv.task == "batched"``) and N single envs
seeded alike over seeded random actions with episodes ending inside, and compares every observation,
reward, termination, truncation and every info entry (state, goal, t, thrusts, mass, is_success; in
same-step autoreset final_obs and final_info) with np.array_equal / ==: bit for bit. The configurations
switch on each law the batch repeats: moving references with the tracking observation, gusts, wind and
disturbance torque, mass and inertia randomisation, the integral (goals within reach), the success count
and the overshoot penalty.
"""

from __future__ import annotations

import numpy as np
import pytest

from rl.config import EnvConfigError
from rl.env import PlanarQuadrotorEnv
from rl.vec_env import FMUVecEnv

pytestmark = pytest.mark.e2e

CONFIGS = {
    "tracking": {"tracking_obs": True, "track_prob": 0.5, "gust_prob": 0.5, "mass_range": 0.3,
                 "inertia_range": 0.3, "episode_time": 1.0},
    "wind": {"wind_max": 0.1, "torque_dist_max": 1e-4, "episode_time": 0.6, "success_time": 0.2,
             "success_radius": 0.5, "success_tilt": 0.5, "goal_box": 0.2, "start_box": 0.2},
    "overshoot": {"w_overshoot": 0.5, "track_prob": 0.5, "tracking_obs": True, "episode_time": 1.0},
}


@pytest.fixture(scope="module")
def fmu(native_fmu):
    return native_fmu


def _same_info(got: dict, ref: dict, where):
    """An env's row of the batched infos equals its single twin's info dict (numbers as Gymnasium's arrays
    hold them: np.float64 for a float, np.bool_ for a bool)."""
    assert set(got) == set(ref), (where, set(got) ^ set(ref))
    for k, v in ref.items():
        if isinstance(v, dict):
            _same_info(got[k], v, (where, k))
        elif isinstance(v, np.ndarray):
            assert np.array_equal(got[k], v) and got[k].dtype == v.dtype, (where, k, got[k], v)
        else:
            assert got[k] == v and np.asarray(got[k]).dtype == np.asarray(v).dtype, (where, k, got[k], v)


def _run(fmu, cfg, n, steps, mode, seed=3, action_scale=1.0):
    venv = FMUVecEnv(lambda: PlanarQuadrotorEnv(config=cfg, fmu_path=fmu), n, autoreset_mode=mode)
    singles = [PlanarQuadrotorEnv(config=cfg, fmu_path=fmu) for _ in range(n)]
    try:
        assert venv.task == "batched", venv.task_reason
        rng = np.random.default_rng(seed)
        obs, _ = venv.reset(seed=seed)
        assert np.array_equal(obs, np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]))
        done = np.zeros(n, dtype=bool)
        ends = successes = 0
        for step in range(steps):
            a = (action_scale * rng.uniform(-1, 1, (n, 2))).astype(np.float32)
            obs, rew, term, trunc, infos = venv.step(a)
            for i, e in enumerate(singles):
                if mode == "next_step" and done[i]:
                    o, info = e.reset()
                    r, te, tr = 0.0, False, False
                else:
                    o, r, te, tr, info = e.step(a[i])
                    successes += bool(info.get("is_success"))
                row = venv._last_info(infos, i)
                if mode == "same_step" and (te or tr):
                    assert np.array_equal(row.pop("final_obs"), o)
                    _same_info(row.pop("final_info"), info, (step, i, "final_info"))
                    o, info = e.reset()
                assert np.array_equal(obs[i], o), (step, i, obs[i], o)
                assert rew[i] == r and term[i] == te and trunc[i] == tr, (step, i)
                _same_info(row, info, (step, i))
                done[i] = te or tr
            ends += int((term | trunc).sum())
        return venv, singles, ends, successes
    except BaseException:
        venv.close()
        for e in singles:
            e.close()
        raise


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_batched_task_bit_identical_with_infos(fmu, name, mode):
    venv, singles, ends, successes = _run(fmu, CONFIGS[name], 8, 300, mode,
                                          action_scale=0.15 if name == "wind" else 1.0)
    venv.close()
    for e in singles:
        e.close()
    assert ends >= 8 * 2
    if name == "wind":
        assert successes > 0  # the success count and is_success are exercised


def test_attributes_are_written_back_and_read_again(fmu):
    """get_attr / call see each env as its own steps leave it; set_attr's values are stepped on."""
    venv, singles, _, _ = _run(fmu, CONFIGS["tracking"], 4, 37, "next_step")
    try:
        for name in ("state", "goal", "ref_velocity", "thrusts", "_prev", "_recent_ok", "t", "steps",
                     "actions_taken", "values"):
            for i, (got, e) in enumerate(zip(venv.get_attr(name), singles)):
                ref = getattr(e, name)
                assert np.array_equal(np.asarray(got), np.asarray(ref)) and type(got) is type(ref), (name, i, got, ref)
        for name in ("integral", "prev_action", "prev_ref_velocity", "_first"):
            for got, e in zip(venv.get_attr("observer"), singles):
                assert getattr(got, name) == getattr(e.observer, name), name
        for got, e in zip(venv.call("step_info"), singles):  # a method call sees them too
            _same_info(got, e.step_info(), "step_info")
        pending = venv._autoreset.copy()  # envs whose episode ended in the last step: reset by the next one
        venv.set_attr("goal", [(0.25, -0.5)] * 4)
        for e in singles:
            e.goal = (0.25, -0.5)
        a = np.full((4, 2), 0.1, dtype=np.float32)
        for _ in range(3):
            obs, rew, term, trunc, _ = venv.step(a)
            for i, e in enumerate(singles):
                o, r = (e.reset()[0], 0.0) if pending[i] else e.step(a[i])[:2]
                assert np.array_equal(obs[i], o) and rew[i] == r, i
            pending = term | trunc
    finally:
        venv.close()
        for e in singles:
            e.close()


def test_non_finite_action_is_refused_as_the_single_env_refuses_it(fmu):
    venv = FMUVecEnv(lambda: PlanarQuadrotorEnv(fmu_path=fmu), 3)
    single = PlanarQuadrotorEnv(fmu_path=fmu)
    try:
        venv.reset(seed=0)
        single.reset(seed=0)
        a = np.zeros((3, 2), dtype=np.float32)
        a[1, 0] = np.nan
        with pytest.raises(EnvConfigError) as got:
            venv.step(a)
        with pytest.raises(EnvConfigError) as ref:
            single.step(a[1])
        assert str(got.value) == str(ref.value)
    finally:
        venv.close()
        single.close()


def test_envs_the_batch_does_not_repeat_keep_their_own_hooks(fmu, monkeypatch):
    import rl.vec_task

    class Custom(PlanarQuadrotorEnv):
        def step_reward(self, obs, a, info, terminated):
            return 1.0

    venv = FMUVecEnv(lambda: Custom(fmu_path=fmu), 2)
    assert venv.task == "per-env" and "Custom" in venv.task_reason
    venv.close()
    venv = FMUVecEnv([lambda: PlanarQuadrotorEnv(fmu_path=fmu),
                      lambda: PlanarQuadrotorEnv(config={"w_tilt": 2.0}, fmu_path=fmu)])
    assert venv.task == "per-env" and "another config" in venv.task_reason
    venv.close()
    # a config field the batch does not know (a new law) away from its default: the per-env hooks
    monkeypatch.setattr(rl.vec_task, "KNOWN_FIELDS", rl.vec_task.KNOWN_FIELDS - {"w_overshoot"})
    venv = FMUVecEnv(lambda: PlanarQuadrotorEnv(config={"w_overshoot": 0.5}, fmu_path=fmu), 2)
    assert venv.task == "per-env" and "w_overshoot" in venv.task_reason
    venv.close()
    venv = FMUVecEnv(lambda: PlanarQuadrotorEnv(fmu_path=fmu), 2)
    assert venv.task == "batched"
    venv.close()
