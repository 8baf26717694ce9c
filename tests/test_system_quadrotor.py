"""The quadrotor as a system of FMUs (docs/decisions.md, "Systems and registries"): scenarios/systems/quadrotor_pd_fmus.yaml (the native plant FMU
flown by the native PD FMU) gives the trajectory of scenarios/paper/step_xy.yaml on the native plant with the
in-process PD block, bit for bit; the PD FMU's columns are its values at each communication point (the
command applied over the step that just ended), one row after the block's (computed at t, applied from t)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "scenarios" / "systems" / "quadrotor_pd_fmus.yaml"


@pytest.fixture(scope="module")
def native_pd_fmu(tmp_path_factory):
    from controllers.native_build import build_native_pd_fmu

    return build_native_pd_fmu(tmp_path_factory.mktemp("native_pd") / "PDControllerNative.fmu")


def test_the_example_system_flies_the_scenario_trajectory(native_fmu, native_pd_fmu):
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario
    from cosim.system import load_system, run_system

    sc = load_system(EXAMPLE).with_changes({"components.plant.fmu": str(native_fmu),
                                            "components.pd.fmu": str(native_pd_fmu), "stop_time": 3.0})
    assert sc.system.order == ("x_des", "y_des", "pd", "plant")
    r = run_system(sc)
    ref = run_scenario(load_scenario(ROOT / "scenarios" / "paper" / "step_xy.yaml").with_changes(
        {"plant.fmu": "native", "duration": 3.0}), fmu_path=native_fmu)
    for s in ("x", "y", "phi", "vx", "vy", "omega"):
        np.testing.assert_array_equal(r[f"plant.{s}"], ref[s])
    for s in ("u1", "u2"):
        np.testing.assert_array_equal(r[f"pd.{s}"][1:], ref[s][:-1])
    assert r.metadata["components"]["plant"]["sha256"] and r.metadata["units"]["plant.x"] == "m"


def test_the_example_system_file_is_checked_with_the_project_fmus():
    from cosim.system import check_system

    problems = check_system(EXAMPLE)
    # in a checkout where the FMUs were not built yet, the only problems are the two missing files
    assert all("does not exist" in p for p in problems), problems
