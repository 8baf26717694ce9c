"""A sweep point's cheap run (cosim.system.prepared): one translated system, its units and the compiled loop's
table serve every point of one structure, only the values written per point. Its records equal, field for
field, those of runs that translate, build and create everything anew (``QUADCOSIM_INSTANCE_REUSE=0``),
for points that differ in values (initial states, gains, setpoints), in structure (motor limits added, a
disturbance) and for bad or diverging points, in any order."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from cosim.native_rebind import Restructured
from cosim.studies.run import plant_path, run_point
from cosim.system import prepared

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
JOURNAL_ONLY = ("wall_s", "cpu_s", "pid", "rss_mb")


@pytest.fixture(scope="module")
def base():
    doc = yaml.safe_load((PAPER / "step_xy.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    doc["duration"] = 1.5
    return doc


@pytest.fixture(scope="module")
def fmu():
    return str(plant_path("native"))


def _records(base, points, fmu):
    return [{k: v for k, v in run_point(base, p, fmu, str(PAPER)).items() if k not in JOURNAL_ONLY}
            for p in points]


def _same(a, b):
    """Records equal, NaN-safe (a diverged metric is None in both, never NaN; checked anyway)."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


POINTS = [
    {"initial_state.phi": 0.1}, {"initial_state.phi": 0.25, "initial_state.x": 0.5},
    {"controller.gains.kp_x": 1.5}, {"controller.gains.kd_phi": 0.0},  # unstable: diverges or fails
    {"setpoint.x": 2.0, "setpoint.y": -0.5}, {"initial_state.phi": float("nan")},  # a bad value
    {"initial_state.omega": "fast"}, {"controller.motor_limits": {"f_max": 1.2}},  # another structure
    {"initial_state.phi": 2.8}, {"initial_state.phi": 0.1}, {"controller.gains.kp_y": 9.0},
    {"controller.motor_limits": {"f_max": 1.5}}, {"initial_state.vx": 1e300},
]


def test_records_equal_those_of_fresh_runs_for_values_structures_and_bad_points(base, fmu, monkeypatch):
    prepared.close_prepared()
    reused = _records(base, POINTS, fmu)
    tables = [p.table for p in prepared._prepared().values() if isinstance(p, prepared.PreparedPreset)]
    assert tables and all(t is not None for t in tables)  # the cheap path ran (a table was kept)
    statuses = [r["status"] for r in reused]
    assert "ok" in statuses and "failed" in statuses
    monkeypatch.setenv("QUADCOSIM_INSTANCE_REUSE", "0")
    fresh = _records(base, POINTS, fmu)
    for p, a, b in zip(POINTS, reused, fresh):
        assert _same(a, b), (p, a, b)
    prepared.close_prepared()


def test_one_table_serves_every_point_of_a_structure(base, fmu):
    prepared.close_prepared()
    for phi in (0.0, 0.05, 0.1):
        assert run_point(base, {"initial_state.phi": phi}, fmu, str(PAPER))["status"] == "ok"
    (p,) = [p for p in prepared._prepared().values() if isinstance(p, prepared.PreparedPreset)]
    table = p.table
    run_point(base, {"initial_state.phi": 0.2, "controller.gains.kp_x": 2.0}, fmu, str(PAPER))
    assert p.table is table and not p.closed
    prepared.close_prepared()
    assert p.closed


def test_rebind_refuses_another_structure(base, fmu):
    from cosim.studies.spec import validate_scenario
    from fmikit.keypath import apply_values

    prepared.close_prepared()
    sc = validate_scenario(base, str(PAPER))
    limited = validate_scenario(apply_values(base, {"controller.motor_limits": {"f_max": 1.5}}), str(PAPER))
    for _ in range(2):
        prepared.run_reused(sc, fmu)
    (p,) = [p for p in prepared._prepared().values() if isinstance(p, prepared.PreparedPreset)]
    from cosim.blocks import build_blocks

    with pytest.raises(Restructured):  # a block more: its table is not this one
        p.run(limited, build_blocks(limited, plant_fmu=fmu))
    prepared.close_prepared()


def test_a_result_of_the_cheap_run_has_the_columns_of_run_scenario(base, fmu):
    import numpy as np

    from cosim.master import run_scenario
    from cosim.studies.spec import validate_scenario
    from fmikit.keypath import apply_values

    prepared.close_prepared()
    for phi in (0.3, 0.1):
        sc = validate_scenario(apply_values(base, {"initial_state.phi": phi}), str(PAPER))
        got = prepared.run_reused(sc, fmu)
    ref = run_scenario(sc, fmu_path=fmu)
    assert got.metadata["loop"] == "compiled" and list(got.columns) == list(ref.columns)
    assert np.array_equal(got.time, ref.time)
    for k in ref.columns:
        assert np.array_equal(got[k], ref[k]), k
    prepared.close_prepared()


def test_a_sum_of_disturbances_keeps_its_table_and_equals_fresh_runs(fmu, monkeypatch):
    """Every twin kind with values of its own (native_twins.VALUE_KINDS: here the Sum of a constant headwind
    and a gust on wind_fx, and the single gust on wind_fy) is rebound, not rebuilt, point after point."""
    doc = yaml.safe_load((ROOT / "scenarios" / "wind_gust_hover.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    doc["duration"] = 3.0
    where = str(ROOT / "scenarios")
    points = [{"disturbances[1].value": v, "plant.params.m": m}
              for v, m in ((0.1, 0.18), (0.37, 0.2), (0.0, 0.15), (0.25, 0.22))]
    prepared.close_prepared()
    reused, tables = [], []
    for p in points:  # (a structure's first run is a plain one: its table is made on the second)
        reused.append({k: v for k, v in run_point(doc, p, fmu, where).items() if k not in JOURNAL_ONLY})
        tables += [q.table for q in prepared._prepared().values() if isinstance(q, prepared.PreparedPreset)]
    assert len(tables) == 3 and tables[0] is tables[1] is tables[2], "the table was rebuilt"
    assert all(r["status"] == "ok" for r in reused)
    prepared.close_prepared()
    monkeypatch.setenv("QUADCOSIM_INSTANCE_REUSE", "0")
    fresh = [{k: v for k, v in run_point(doc, p, fmu, where).items() if k not in JOURNAL_ONLY} for p in points]
    for p, a, b in zip(points, reused, fresh):
        assert _same(a, b), (p, a, b)
