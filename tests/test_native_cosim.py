"""The co-simulation results do not depend on which plant FMU (pythonfmu or native) runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.cli import PAPER_DIR
from cosim.master import run_scenario
from cosim.metrics import compute_metrics
from cosim.scenario import load_scenario

#: the published Tables II/III (ERRATA table, rise times in seconds), typed here independently of
#: fmu_plant.paper: (paper-mode scenario, axis, overshoot %, rise s (paper definition), accurate scenario)
PAPER_TABLE = (
    ("table2_x_linear", "x", 11.78, 0.315, "step_x_linear"),
    ("table2_y_linear", "y", 7.78, 0.321, "step_y_linear"),
    ("table3_xy_nonlinear", "x", 20.83, 0.289, "step_xy"),
    ("table3_xy_nonlinear", "y", 3.16, 0.400, "step_xy"),
)

#: the closed-loop paper scenarios on the nonlinear plant FMU
CLOSED_LOOP = ("step_x", "step_y", "step_xy", "table3_xy_nonlinear", "recover_phi_1", "recover_phi_-0.5")


def _flat(metrics, prefix=""):
    """{dotted key: number} of a (nested) metrics mapping."""
    out = {}
    for k, v in metrics.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        elif isinstance(v, (list, tuple)):
            out.update({f"{prefix}{k}[{i}]": x for i, x in enumerate(v)})
        else:
            out[f"{prefix}{k}"] = v
    return out


@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_paper_scenarios_give_the_same_metrics_with_either_fmu(name, plant_fmu, native_fmu):
    sc = load_scenario(PAPER_DIR / f"{name}.yaml")
    assert sc.plant.kind == "fmu" and sc.controller.type == "pd"
    py = run_scenario(sc.with_changes({"plant.fmu": "python"}), fmu_path=plant_fmu)
    nat = run_scenario(sc.with_changes({"plant.fmu": "native"}), fmu_path=native_fmu)
    assert nat.metadata["plant"]["model_name"] == "PlanarQuadrotorNative"
    assert py.metadata["plant"]["model_name"] == "PlanarQuadrotor"
    m_py, m_nat = _flat(compute_metrics(py, sc)), _flat(compute_metrics(nat, sc))
    assert m_py.keys() == m_nat.keys() and len(m_py) >= 3
    numbers = [k for k, v in m_py.items() if isinstance(v, float)]
    assert numbers and any(m_py[k] != 0.0 for k in numbers)  # real metrics, not all zeros
    for k, v in m_py.items():
        if isinstance(v, float) and math.isfinite(v):
            assert m_nat[k] == pytest.approx(v, rel=1e-12, abs=1e-12), k
        else:
            assert m_nat[k] == v or (v != v and m_nat[k] != m_nat[k]), k  # same None / nan / text
    for signal in ("x", "y", "phi", "u1", "u2"):  # and the very same closed-loop trajectories
        a, b = np.asarray(py[signal]), np.asarray(nat[signal])
        assert a.shape == b.shape and np.abs(a - b).max() <= 1e-12, signal


def test_paper_table3_is_reproduced_through_the_native_fmu(native_fmu):
    for name, axis, overshoot, rise, *_ in PAPER_TABLE:  # (scenario, axis, published %, published s, ...)
        sc = load_scenario(PAPER_DIR / f"{name}.yaml")
        if sc.plant.kind != "fmu":
            continue
        m = compute_metrics(run_scenario(sc.with_changes({"plant.fmu": "native"}), fmu_path=native_fmu), sc)[axis]
        assert m["overshoot"] == pytest.approx(overshoot, abs=0.05)
        assert m["rise_time_paper"] == pytest.approx(rise, abs=2e-3)


def test_scenario_key_plant_fmu_native_builds_and_uses_the_native_fmu(tmp_path, monkeypatch):
    """``plant.fmu: native`` with no explicit path: ensure_fmu builds the native FMU and the master runs it."""
    monkeypatch.setenv("QUADCOSIM_BUILD_DIR", str(tmp_path))
    sc = load_scenario(PAPER_DIR / "open_loop_thrust_step.yaml").with_changes({"plant.fmu": "native"})
    result = run_scenario(sc)
    assert result.metadata["plant"]["model_name"] == "PlanarQuadrotorNative"
    assert (tmp_path / "PlanarQuadrotorNative.fmu").exists()
    # open loop u1 = 1 N from rest: y = (u1/m - g) t^2 / 2 (RK4 is exact for this quadratic)
    t, y = np.asarray(result["time"]), np.asarray(result["y"])
    p = sc.plant_params()
    np.testing.assert_allclose(y, (1.0 / p.m - p.g) * t**2 / 2, rtol=1e-9, atol=1e-12)
    from fmu_plant.native_build import native_source_digest

    stamp = tmp_path / "PlanarQuadrotorNative.fmu.src-sha256"
    assert stamp.read_text().strip() == native_source_digest()
