"""Records name their input files without absolute paths (cosim.resources.recorded_path): a shipped scenario or
committed policy by the name the documented commands give it, anything else relative to the working folder;
``quadcosim sweep`` run from another folder (README's line from an empty folder, as from the wheel) records its
sweep file and base scenario that way."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from cosim.resources import policy_dir, recorded_path, resolve_input, scenario_root

ROOT = Path(__file__).resolve().parents[1]


def test_recorded_path_names_shipped_files_as_the_commands_do(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert recorded_path(scenario_root() / "sweeps" / "robustness.yaml") == "scenarios/sweeps/robustness.yaml"
    assert recorded_path(scenario_root() / "sweeps" / ".." / "paper" / "step_xy.yaml") == \
        "scenarios/paper/step_xy.yaml"
    assert recorded_path(policy_dir("results/ppo/policy")) == "results/ppo/policy"
    assert recorded_path(policy_dir("results/ppo/robust/policy")) == "results/ppo/robust/policy"
    assert recorded_path(policy_dir("results/ppo/policy") / "policy.json") == "results/ppo/policy/policy.json"
    # the inverse of resolve_input for the names the documented commands use
    for name in ("scenarios/sweeps/gain_tuning.yaml", "results/ppo/policy"):
        assert recorded_path(resolve_input(name)) == name
    # anything else: relative to the working folder, '..' where it lies outside
    (tmp_path / "mine.yaml").write_text("{}")
    assert recorded_path(tmp_path / "mine.yaml") == "mine.yaml" == recorded_path("mine.yaml")
    outside = tmp_path.parent / "elsewhere.fmu"
    assert recorded_path(outside) == "../elsewhere.fmu"
    assert not any(os.path.isabs(recorded_path(p)) for p in ("/", "/etc/passwd", str(tmp_path)))


@pytest.mark.e2e
def test_a_sweep_from_another_folder_records_no_absolute_path(tmp_path, monkeypatch):
    import yaml

    from quadcosim.cli import main

    # a 2-point sweep beside a shipped base scenario, named as README names files: from the working folder
    spec = yaml.safe_load((ROOT / "scenarios" / "sweeps" / "region_of_attraction.yaml").read_text())
    spec["base"] = os.path.relpath(ROOT / "scenarios" / "paper" / "recover_phi_1.yaml", tmp_path / "sweeps")
    spec["set"]["duration"] = 1.0
    spec["vary"] = {"initial_state.phi": {"values": [0.1, 0.2]}}
    spec.pop("plot")
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "mine.yaml").write_text(yaml.safe_dump(spec))
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", "sweeps/mine.yaml", "--workers", "0", "--quiet", "--out", "out"]) == 0
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert meta["source"] == "sweeps/mine.yaml"
    assert meta["base_scenario"] == "scenarios/paper/recover_phi_1.yaml"  # a shipped scenario: by its name
    for f in ("metadata.json", "results.csv"):
        text = (tmp_path / "out" / f).read_text()
        assert str(tmp_path) not in text and str(ROOT) not in text, f
