"""``quadcosim evaluate`` runs on the native plant FMU (rl.evaluate.PLANT_FMU): its records are the pythonfmu plant
FMU's bit for bit (the same generated equations and RK4), so the committed evaluation stays what the pythonfmu
plant computes (docs/decisions.md, "The main job's cost"); and a record names its inputs without absolute paths."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cosim.master import plant_fmu_path

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "results" / "ppo" / "policy"


@pytest.mark.e2e
def test_the_evaluation_is_the_pythonfmu_plants_bit_for_bit(tmp_path, monkeypatch):
    import rl.evaluate as ev

    assert ev.PLANT_FMU == "native"
    # three of the step scenarios: the criterion's, the gust (every controller in the Python loop), the heavy plant
    monkeypatch.setattr(ev, "STEP_SCENARIOS", {k: ev.STEP_SCENARIOS[k] for k in ("step_1_1", "gust", "heavy")})
    kw = dict(episodes=3, seed=12345, plots=False, episode_env={"mass_range": 0.2, "inertia_range": 0.2,
                                                                "wind_max": 0.2})
    native = ev.evaluate(POLICY, out_dir=tmp_path / "native", **kw)
    python = ev.evaluate(POLICY, out_dir=tmp_path / "python", fmu_path=plant_fmu_path("python"), **kw)
    assert native["fmu"] == "PlanarQuadrotorNative.fmu" and native["fmu_sha256"] != python["fmu_sha256"]
    for key in ("random_goal", "step_metrics", "verdicts", "criteria", "summary_text"):
        assert native[key] == python[key], key
    assert len(native["random_goal"]["ppo"]["per_episode"]) == 3


@pytest.mark.e2e
def test_an_evaluation_from_another_folder_records_no_absolute_path(tmp_path, monkeypatch):
    """README's command line from an empty folder (the policy is the checkout's or the wheel's copy)."""
    import rl.evaluate as ev
    from quadcosim.cli import main

    monkeypatch.setattr(ev, "STEP_SCENARIOS", {"step_1_1": ev.STEP_SCENARIOS["step_1_1"]})
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--policy", "results/ppo/policy", "--episodes", "1", "--seed", "1", "--no-plots",
                 "--out", "runs/ev"]) == 0
    record = json.loads((tmp_path / "runs" / "ev" / "evaluation.json").read_text())
    assert record["policy"] == "results/ppo/policy"
    assert record["fmu"] == "PlanarQuadrotorNative.fmu"
    assert str(tmp_path) not in json.dumps(record) and str(ROOT) not in json.dumps(record)
    # a user's FMU by its path relative to the working folder
    fmu = plant_fmu_path("native")
    assert main(["evaluate", "--policy", str(POLICY), "--episodes", "1", "--seed", "1", "--no-plots",
                 "--out", "runs/ev2", "--fmu", str(fmu)]) == 0
    record = json.loads((tmp_path / "runs" / "ev2" / "evaluation.json").read_text())
    assert record["policy"] == "results/ppo/policy" and not Path(record["fmu"]).is_absolute()
    assert (tmp_path / record["fmu"]).resolve() == fmu.resolve()
