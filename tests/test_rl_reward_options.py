"""Reward options of the quadrotor task added for the step response (``w_overshoot``); defaults unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rl import EnvConfig, EnvConfigError, PlanarQuadrotorEnv

HOVER = np.zeros(2, dtype=np.float32)


def one_step(config, state, goal):
    """Reward and the state after one hover step from ``state`` to a fixed ``goal`` (the direct integrator)."""
    env = PlanarQuadrotorEnv(config=config, plant="direct")
    try:
        env.reset(seed=0, options={"state": state, "goal": goal})
        _, r, _, _, info = env.step(HOVER)
        return r, info["state"]
    finally:
        env.close()


@pytest.mark.parametrize("state, goal", [
    ([1.1, 0.5, 0.0, 0.8, -0.3, 0.0], [1.0, 1.0]),    # past the goal in x, moving on: x penalised, y approaching
    ([0.0, 1.2, 0.0, 0.4, 0.5, 0.0], [1.0, 1.0]),     # x approaching, y past and moving away
    ([0.0, 0.0, 0.0, -0.5, -0.7, 0.0], [1.0, 1.0]),   # moving away in both axes
    ([0.0, 0.0, 0.0, 0.6, 0.9, 0.0], [1.0, 1.0]),     # approaching in both: no penalty
])
def test_overshoot_penalty_is_the_speed_away_from_the_goal_per_axis(state, goal):
    w = 2.0
    r0, s = one_step({}, state, goal)
    r1, s1 = one_step({"w_overshoot": w}, state, goal)
    assert np.array_equal(s, s1)  # the option changes the reward only
    ex, ey = goal[0] - s[0], goal[1] - s[1]
    away = [max(0.0, -v * math.copysign(1.0, e)) for e, v in ((ex, s[3]), (ey, s[4]))]
    expected = -EnvConfig().reward_scale * w * (away[0] ** 2 + away[1] ** 2)
    assert r1 - r0 == pytest.approx(expected, rel=1e-9, abs=1e-15)
    approaching = all(v * e > 0 for e, v in ((ex, s[3]), (ey, s[4])))
    assert (r1 == r0) == approaching


def test_overshoot_penalty_is_relative_to_the_reference_velocity():
    # a moving reference: moving with the reference is not moving away from it
    cfg = {"track_prob": 1.0, "tracking_obs": True, "w_overshoot": 5.0}
    env = PlanarQuadrotorEnv(config=cfg, plant="direct")
    ref_env = PlanarQuadrotorEnv(config={**cfg, "w_overshoot": 0.0}, plant="direct")
    try:
        for seed in range(5):
            env.reset(seed=seed)
            ref_env.reset(seed=seed)
            for _ in range(20):
                _, r, *_ = env.step(HOVER)
                _, r0, *_ = ref_env.step(HOVER)
                x, y, _, vx, vy, _ = env.state
                ex, ey = env.goal[0] - x, env.goal[1] - y
                evx, evy = vx - env.ref_velocity[0], vy - env.ref_velocity[1]
                away = [max(0.0, -v * math.copysign(1.0, e)) for e, v in ((ex, evx), (ey, evy))]
                assert r - r0 == pytest.approx(-0.1 * 5.0 * (away[0] ** 2 + away[1] ** 2), rel=1e-9, abs=1e-15)
    finally:
        env.close()
        ref_env.close()


def test_overshoot_weight_is_checked_and_off_by_default():
    assert EnvConfig().w_overshoot == 0.0
    with pytest.raises(EnvConfigError, match="w_overshoot"):
        EnvConfig(w_overshoot=-1.0)
