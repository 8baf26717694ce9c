"""FMUEnv's restore path: base_start_values in the YAML form (the shipped example restores), and the
once-only check that fmi2SetFMUstate restores every state (a model with an unregistered state falls back
to fmi2Reset with a warning)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from rl import FMUEnv
from tests.test_rl_fmu_env import _build_pendulum

HERE = Path(__file__).resolve().parent
EXAMPLE = HERE.parent / "docs" / "examples" / "pendulum_env.yaml"
HIDDEN = HERE / "fmus" / "quadcosim_test_hidden_state.py"


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    return _build_pendulum(tmp_path_factory.mktemp("pend_restore"), handle_state=True)


@pytest.fixture(scope="module")
def hidden_fmu(tmp_path_factory):
    out = tmp_path_factory.mktemp("hidden")
    stage = out / "stage"
    stage.mkdir()
    shutil.copy2(HIDDEN, stage / HIDDEN.name)
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", HIDDEN.name, "-d", str(out), "--handle-state"],
                   cwd=stage, check=True, capture_output=True)
    return out / "HiddenState.fmu"


def episodes(env, n=3, seed=4):
    out, ways = [], []
    rng = np.random.default_rng(seed)
    for k in range(n):
        obs, info = env.reset(seed=seed + k)
        ways.append(info["fmu_reset"])
        traj = [obs]
        for _ in range(20):
            obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            traj.append(obs)
            if term or trunc:
                break
        out.append(np.array(traj))
    return out, ways


def test_shipped_example_restores_and_equals_resets(pendulum):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the pendulum's FMU state holds all of its state: no warning
        env = FMUEnv(config=EXAMPLE, fmu_path=str(pendulum))
    assert env.base_start_values == {"max_substep": 0.005, "theta0": 0.2, "omega0": 0.0}
    assert env.plant.restore_check["restores"] is True
    got, ways = episodes(env)
    assert ways == ["restore"] * 3
    ref_env = FMUEnv(config=EXAMPLE, fmu_path=str(pendulum), reset_mode="reset")
    ref, ref_ways = episodes(ref_env)
    assert ref_ways == ["reset"] * 3
    for a, b in zip(got, ref):
        assert np.array_equal(a, b)
    env.close()
    ref_env.close()


def test_unregistered_state_is_found_and_reset_used(hidden_fmu):
    kw = dict(actions=[{"name": "u", "low": 0.0, "high": 2.0}], observations=["y"], step_size=0.01,
              episode_time=0.5, start_values={"tau": {"uniform": [0.4, 0.6]}})
    with pytest.warns(RuntimeWarning, match="does not restore every state"):
        env = FMUEnv(hidden_fmu, **kw)
    check = env.plant.restore_check
    assert check["restores"] is False and check["max_abs_diff"] > 0
    _, ways = episodes(env)
    assert ways == ["reset"] * 3
    env.close()
    # a restore asked for explicitly is given up the same way, with the warning
    with pytest.warns(RuntimeWarning, match="fmi2Reset instead"):
        env = FMUEnv(hidden_fmu, reset_mode="restore", **kw)
    assert env.plant.mode == "reset"
    env.close()
