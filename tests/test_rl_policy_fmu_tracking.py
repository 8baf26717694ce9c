"""The tracking policy as a native policy FMU: the reference velocity as inputs, its previous sample in the
FMU state, outputs equal to the in-process PolicyBlock's to 1e-6 on benchmark-like episodes."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from controllers.policy import PolicyBlock, load_policy

ROOT = Path(__file__).resolve().parents[1]
TRACK = ROOT / "results" / "ppo" / "track" / "policy"
EVALUATION = ROOT / "results" / "ppo" / "evaluation.json"


@pytest.fixture(scope="module")
def policy_fmu(tmp_path_factory):
    from controllers.policy_fmu import export_policy_fmu

    return export_policy_fmu(TRACK, tmp_path_factory.mktemp("track_fmu") / "track.fmu")


def _run_block(sc):
    from cosim.master import run_scenario

    return run_scenario(sc)


def _scenarios():
    eps = json.loads(EVALUATION.read_text())["random_goal"]["ppo"]["per_episode"][:4]
    out = []
    for k, ep in enumerate(eps):
        out.append({"name": f"trk_goal_{k}", "duration": 3.0,
                    "initial_state": dict(zip(("x", "y", "phi", "vx", "vy", "omega"), ep["initial_state"])),
                    "controller": {"type": "policy", "policy": str(TRACK)},
                    "setpoint": {"x": ep["goal"][0], "y": ep["goal"][1]}, "output": {"record_interval": 0.001}})
    for shape, period, size, x0 in (("circle", 4.0, 0.5, 0.5), ("lemniscate", 8.0, 1.0, 0.0)):
        out.append({"name": f"trk_{shape}", "duration": 4.0, "initial_state": {"x": x0, "y": 1.0},
                    "controller": {"type": "policy", "policy": str(TRACK)},
                    "setpoint": {"trajectory": {"type": shape, "period": period, "size": size,
                                                "center": {"x": 0.0, "y": 1.0}, "feed_forward": True}},
                    "output": {"record_interval": 0.001}})
    return out


def test_fmu_declares_the_reference_velocity_inputs(policy_fmu):
    from fmpy.validation import validate_fmu

    assert not validate_fmu(str(policy_fmu))
    with zipfile.ZipFile(policy_fmu) as z:
        md = ET.fromstring(z.read("modelDescription.xml"))
        header = z.read("sources/policy_data.h").decode()
    names = [sv.get("name") for sv in md.find("ModelVariables")]
    assert names == ["x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega", "vx_des", "vy_des",
                     "u1", "u2", "F1", "F2"]
    assert "#define QC_TRACKING 1" in header and "#define QC_OBS_DIM 15" in header


def test_policy_fmu_equals_the_block_on_goals_and_trajectories(policy_fmu):
    """The master's runs with the in-process block give the states and references at every sample; the FMU
    stepped with them (one doStep per sample) gives the block's commands to 1e-6."""
    from fmikit.runtime import FMUInstance

    block = PolicyBlock(TRACK)
    every = round(block.sample_period / 1e-3)
    inputs = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega", "vx_des", "vy_des")
    worst, samples, moving = 0.0, 0, 0
    fmu = FMUInstance(policy_fmu, instance_name="trk", inputs=inputs, outputs=("u1", "u2"))
    try:
        for sc in _scenarios():
            r = _run_block(sc)
            n = len(r.time) - 1
            cols = {k: np.asarray(r[k]) if k in r else np.zeros(n + 1) for k in inputs}
            fmu.reset()
            # the state at t_k is the recorded row k; the master's command held over [t_k, t_k+1) is row k + 1's
            # u (recorded after the block's step)
            for k in range(0, n - every, every):
                u = [float(cols[name][k]) for name in inputs]
                out = fmu.step(u, k * 1e-3, block.sample_period)
                ref = (float(r["u1"][k + 1]), float(r["u2"][k + 1]))
                worst = max(worst, abs(out[0] - ref[0]), abs(out[1] - ref[1]))
                samples += 1
                moving += abs(u[8]) > 0
    finally:
        fmu.close()
    assert samples > 900 and moving > 300, (samples, moving)
    assert worst <= 1e-6, worst


def test_policy_fmu_carries_its_memory_in_the_fmu_state(policy_fmu):
    from fmikit.runtime import FMUInstance

    inputs = ("x_des", "y_des", "x", "y", "phi", "vx", "vy", "omega", "vx_des", "vy_des")
    rng = np.random.default_rng(0)
    seq = rng.uniform(-0.3, 0.3, (40, 10))
    with FMUInstance(policy_fmu, instance_name="trk_state", inputs=inputs, outputs=("u1", "u2")) as fmu:
        for k in range(20):
            fmu.step(seq[k], k * 0.02, 0.02)
        state = fmu.get_state()
        first = [fmu.step(seq[k], k * 0.02, 0.02) for k in range(20, 40)]
        fmu.set_state(state)
        again = [fmu.step(seq[k], k * 0.02, 0.02) for k in range(20, 40)]
        fmu.free_state(state)
    assert first == again
    pol = load_policy(TRACK)
    assert pol.observation.tracking
