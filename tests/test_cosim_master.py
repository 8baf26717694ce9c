"""The master: time grid, sample periods, routing, recording, failures, results, plants, CLI."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from controllers.base import Block
from controllers.sources import Constant
from cosim.cli import PAPER_DIR, SCENARIO_DIR
from cosim.master import Master, WiringError, run_scenario
from cosim.metrics import compute_metrics
from cosim.plants import LinearPlant, acquire_plant
from cosim.result import Result, ResultError
from cosim.scenario import load_scenario
from fmikit.errors import ScenarioError, SimulationError
from fmu_plant.build import sha256
from fmu_plant.core.params import PlantParams
from quadcosim.cli import main

DT = 1e-3
P = PlantParams()
BASE = {"name": "base", "duration": 1.0, "controller": {"type": "pd"}, "setpoint": {"x": 1.0, "y": 1.0}}


def _sc(**changes):
    return load_scenario(BASE).with_changes(changes)


class Bomb(Block):
    """Writes u1 = hover thrust, then a bad value from ``t_bad`` on."""

    inputs = ()
    outputs = ("u1",)

    def __init__(self, t_bad, bad=float("nan"), name="bomb"):
        self.name, self.t_bad, self.bad = name, t_bad, bad

    def step(self, t, u):
        return (self.bad if t >= self.t_bad - 1e-12 else P.hover_thrust,)


class Recorder(Block):
    """Records the times it is called at and the inputs it sees."""

    def __init__(self, inputs, period, name="rec"):
        self.inputs, self.outputs, self.sample_period, self.name = tuple(inputs), ("probe",), period, name
        self.calls = []

    def step(self, t, u):
        self.calls.append((t, tuple(u)))
        return (float(len(self.calls)),)


# ----------------------------------------------------------------- grid
def test_time_grid_from_integer_counter_and_recording():
    sc = _sc(duration=2.0, **{"output.record_interval": 0.007})  # 2.0 is not a multiple of 7 ms
    with pytest.raises(ScenarioError, match="record_interval"):
        load_scenario(sc.to_dict() | {"output": {"record_interval": 0.0075}})
    r = run_scenario(sc.with_changes({"plant": {"kind": "linear"}}))
    n = np.r_[np.arange(0, 2000, 7), 2000]
    np.testing.assert_array_equal(r.time, 0.0 + n * DT)  # t = t0 + n h, last point always recorded
    assert r.time[-1] == 2.0 and r.complete and r.metadata["steps"] == 2000


def test_sample_periods_hold_outputs_between_samples(plant_fmu):
    sc = _sc(**{"controller.sample_period": 0.005})
    r = run_scenario(sc, fmu_path=plant_fmu)
    u1 = r["u1"]
    for k in range(0, 995, 5):
        assert np.all(u1[k:k + 5] == u1[k]), k  # held for 5 communication steps
    assert np.count_nonzero(np.diff(u1)) > 150  # and recomputed at the samples


def test_blocks_see_plant_outputs_at_their_sample_times():
    plant = LinearPlant(P, x0=[0, 0, 0, 0, 0, 0])
    rec = Recorder(("y", "u1"), 0.004)
    m = Master(plant, [Constant("u1", P.hover_thrust + 0.18), rec], DT, 20)
    r = m.run()
    assert [t for t, _ in rec.calls] == pytest.approx([0.0, 0.004, 0.008, 0.012, 0.016, 0.020], abs=1e-15)
    # u1 = m (g + 1): y = t^2 / 2 exactly (ZOH of a constant input), seen by the block at t
    for t, (y, u1) in rec.calls:
        assert y == pytest.approx(t * t / 2, rel=1e-9, abs=1e-15) and u1 == pytest.approx(P.hover_thrust + 0.18)
    assert r["probe"][4] == 2.0 and r["probe"][3] == 1.0


@pytest.mark.parametrize(
    "blocks, fragment",
    [([Recorder(("speed",), None)], "reads signal 'speed', which no block or the plant writes"),
     ([Constant("u1", 1.0, name="a"), Constant("u1", 2.0, name="b")], "'u1' is written by both"),
     ([Constant("x", 1.0)], "'x' is written by both 'plant'"),
     ([Recorder((), 0.0015)], "sample period 0.0015 s is not a multiple"),
     ([Constant("u1", 1.0, name="a"), Constant("u2", 1.0, name="a")], "block names must be unique")],
)
def test_wiring_errors(blocks, fragment):
    with pytest.raises(WiringError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        Master(LinearPlant(P), blocks, DT, 10)


def test_algebraic_loop_is_refused():
    a, b = Recorder(("probe_b",), None, name="a"), Recorder(("probe",), None, name="b")
    b.outputs = ("probe_b",)
    with pytest.raises(WiringError, match="algebraic loop"):
        Master(LinearPlant(P), [a, b], DT, 10)


# -------------------------------------------------------------- failures
def test_non_finite_block_output_stops_with_time_signal_and_partial_result():
    m = Master(LinearPlant(P), [Bomb(0.25)], DT, 1000)
    with pytest.raises(SimulationError) as e:
        m.run()
    err = e.value
    assert err.signal == "u1" and err.time == pytest.approx(0.25, abs=1e-12)
    assert "plant input u1 = nan is not finite at t = 0.25 s (written by bomb)" in str(err)
    res = err.result
    assert not res.complete and res.error == str(err)
    assert res.time[-1] == pytest.approx(0.25) and len(res) == 251
    assert np.all(np.isfinite(res["y"]))


def test_fmu_error_stops_with_time_signal_and_partial_result(plant_fmu):
    """A state overflow inside the FMU: its error names the state; the master adds the time."""
    plant, release = acquire_plant(plant_fmu, P, [0.0] * 6, "rk4", 1e-3)
    try:
        m = Master(plant, [Bomb(0.1, bad=1e307)], DT, 1000)
        with pytest.raises(SimulationError) as e:
            m.run()
    finally:
        release(plant, False)
    err = e.value
    assert "fmi2DoStep returned DISCARD" in str(err) and "became non-finite" in str(err)
    assert err.time == pytest.approx(0.1, abs=1e-12) and err.signal in ("vy", "y")
    assert not err.result.complete and err.result.time[-1] == pytest.approx(0.1)
    # the pooled instance is reset for the next run and works again
    r = run_scenario(_sc(), fmu_path=plant_fmu)
    assert r.complete and np.all(np.isfinite(r["x"]))


def test_block_exception_names_the_block():
    class Broken(Block):
        name, outputs = "broken", ("u2",)

        def step(self, t, u):
            if t > 0.01:
                raise ZeroDivisionError("division by zero")
            return (0.0,)

    with pytest.raises(SimulationError, match=r"block 'broken' failed at t = 0.011 s: ZeroDivisionError") as e:
        Master(LinearPlant(P), [Broken()], DT, 100).run()
    assert len(e.value.result) == 11


def test_cli_run_failure_saves_incomplete_result(tmp_path, plant_fmu, capsys):
    f = tmp_path / "falls.yaml"
    f.write_text("name: falls\nduration: 1.0\ncontroller:\n  type: open_loop\n"
                 "  inputs: {u1: {type: step, time: 0.2, value: 1.0e307}}\n")
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--fmu", str(plant_fmu), "--no-plot"]) == 2
    assert "became non-finite" in capsys.readouterr().err
    res = Result.load(out)
    assert not res.complete and "non-finite" in res.error and res.time[-1] == pytest.approx(0.2)
    assert json.loads((out / "metrics.json").read_text())["complete"] is False


# --------------------------------------------------------------- results
def test_result_save_load_and_interrupted_save(tmp_path):
    r = Result([0.0, 0.1], {"x": [1.0, 2.0 / 3.0], "u1": [0.0, 1e-300]}, {"scenario_name": "s"})
    d = r.save(tmp_path / "r")
    back = Result.load(d)
    assert back.names == ("x", "u1") and back.complete
    np.testing.assert_array_equal(back["x"], r["x"])  # full precision through the CSV
    assert (d / "result.csv").read_text().splitlines()[0] == '"time","x","u1"'

    def crash(p):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        Result([0.0], {"x": [5.0]}).save(d, {"plot.png": crash})
    back = Result.load(d)  # an interrupted save leaves the older result whole
    np.testing.assert_array_equal(back["x"], r["x"])
    assert not list(d.parent.glob("r.tmp-*")) and not list(d.glob(".*.tmp"))
    r.save(d, {"plot.png": lambda p: p.write_bytes(b"png")})
    r.save(d)
    assert not (d / "plot.png").exists()  # a stale artifact of the earlier save is removed
    (d / "result.csv").write_text('"time","x","u1"\n0,9,9\n')
    with pytest.raises(ResultError, match="does not match the checksum"):
        Result.load(d)


def test_cli_run_writes_result_folder(tmp_path, plant_fmu, capsys):
    out = tmp_path / "xy"
    assert main(["run", str(PAPER_DIR / "step_xy.yaml"), "--out", str(out), "--fmu", str(plant_fmu)]) == 0
    printed = capsys.readouterr().out
    assert "overshoot" in printed and "rise (paper)" in printed
    header = (out / "result.csv").read_text().splitlines()[0].split(",")
    assert header[:9] == ['"time"', '"x"', '"y"', '"phi"', '"vx"', '"vy"', '"omega"', '"u1"', '"u2"']
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["complete"] is True and meta["error"] is None
    assert meta["plant"]["sha256"] == sha256(plant_fmu)
    assert set(meta["versions"]) >= {"quadcosim", "fmpy", "pythonfmu", "numpy"} and meta["versions"]["fmpy"]
    assert meta["wall_time_s"] > 0 and meta["scenario"]["name"] == "step_xy"
    assert load_scenario(meta["scenario"]).model_dump() == load_scenario(PAPER_DIR / "step_xy.yaml").model_dump()
    assert set(meta["files"]) == {"result.csv", "metrics.json", "plot.png"}
    assert (out / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    metrics = json.loads((out / "metrics.json").read_text())
    res = Result.load(out)
    assert metrics == json.loads(json.dumps(compute_metrics(res, load_scenario(PAPER_DIR / "step_xy.yaml"))))


def test_cli_run_all(tmp_path, plant_fmu):
    folder = tmp_path / "many"
    folder.mkdir()
    for name in ("a", "b"):
        (folder / f"{name}.yaml").write_text(f"name: {name}\nduration: 0.2\ncontroller: {{type: pd}}\n"
                                             "setpoint: {x: 0.1, y: 0.1}\n")
    assert main(["run", "--all", str(folder), "--out", str(tmp_path / "res"), "--fmu", str(plant_fmu),
                 "--no-plot"]) == 0
    assert Result.load(tmp_path / "res" / "a").complete and Result.load(tmp_path / "res" / "b").complete


# ---------------------------------------------------------------- plants
def test_linear_plant_matches_fmu_for_small_steps(plant_fmu):
    """Near hover the linearisation is the FMU to second order in the step size."""
    sc = _sc(duration=3.0, setpoint={"x": 0.01, "y": 0.01})
    fmu = run_scenario(sc, fmu_path=plant_fmu)
    lin = run_scenario(sc.with_changes({"plant": {"kind": "linear"}}))
    for s in ("x", "y"):
        err = np.max(np.abs(fmu[s] - lin[s]))
        assert err < 0.01 * 0.01 * 2, (s, err)  # relative 2 % of the 1 cm step
    np.testing.assert_allclose(fmu["u1"], lin["u1"], rtol=1e-2)


def test_linear_exact_and_integrator_methods_agree():
    sc = _sc(duration=2.0, plant={"kind": "linear", "linear_method": "exact"})
    exact = run_scenario(sc)
    rk4 = run_scenario(sc.with_changes({"plant.linear_method": "integrator", "plant.integrator": "rk4"}))
    euler = run_scenario(sc.with_changes({"plant.linear_method": "integrator", "plant.integrator": "euler"}))
    d_rk4 = np.max(np.abs(exact["x"] - rk4["x"]))
    d_euler = np.max(np.abs(exact["x"] - euler["x"]))
    assert d_rk4 < 1e-6 and d_euler > 100 * d_rk4  # RK4 is near-exact, Euler first order


def test_plant_instance_is_reused_across_runs(plant_fmu):
    run_scenario(_sc(), fmu_path=plant_fmu)
    before = len(sys.path)
    first, rel = acquire_plant(plant_fmu, P, [0.0] * 6, "rk4", 1e-3)
    rel(first, True)
    for _ in range(3):
        run_scenario(_sc(), fmu_path=plant_fmu)
    again, rel = acquire_plant(plant_fmu, P, [0.0] * 6, "rk4", 1e-3)
    rel(again, True)
    assert again is first and len(sys.path) == before


def test_runs_are_repeatable_and_parameters_reach_the_fmu(plant_fmu):
    a = run_scenario(_sc(), fmu_path=plant_fmu)
    heavy = run_scenario(_sc(plant={"params": {"m": 0.25}, "integrator": "euler"}), fmu_path=plant_fmu)
    b = run_scenario(_sc(), fmu_path=plant_fmu)
    np.testing.assert_array_equal(a["x"], b["x"])  # the reset restored every parameter
    assert not np.allclose(a["y"], heavy["y"])


def test_native_fmu_gives_the_same_run(plant_fmu, native_fmu):
    sc = load_scenario(PAPER_DIR / "step_xy.yaml").with_changes({"plant.fmu": "native", "duration": 2.0})
    nat = run_scenario(sc, fmu_path=native_fmu)
    py = run_scenario(sc, fmu_path=plant_fmu)
    np.testing.assert_allclose(nat["x"], py["x"], rtol=0, atol=1e-12)
    assert nat.metadata["plant"]["sha256"] == sha256(native_fmu)


# ------------------------------------------------------------- scenarios
def test_open_loop_scenarios_follow_the_physics(plant_fmu):
    r = run_scenario(PAPER_DIR / "open_loop_thrust_step.yaml", fmu_path=plant_fmu)
    np.testing.assert_allclose(r["y"], (1.0 / P.m - P.g) * r.time ** 2 / 2, rtol=1e-9, atol=1e-12)
    r = run_scenario(PAPER_DIR / "open_loop_moment_step.yaml", fmu_path=plant_fmu)
    t_pi = r.time[np.argmax(r["phi"] >= math.pi)]
    assert t_pi == pytest.approx(math.sqrt(2 * math.pi * P.J / 1.0), abs=DT)  # about 0.04 s (paper)
    r = run_scenario(SCENARIO_DIR / "open_loop_hover_thrust_step.yaml", fmu_path=plant_fmu)
    late = r.time >= 0.5
    np.testing.assert_allclose(r["y"][late], 0.1 / P.m * (r.time[late] - 0.5) ** 2 / 2, rtol=1e-6, atol=1e-9)
    r = run_scenario(SCENARIO_DIR / "open_loop_table.yaml", fmu_path=plant_fmu)
    assert r["u1"][250] == pytest.approx(1.864) and r["u2"][1600] == 2e-6 and r["u2"][2100] == -2e-6


def test_thrust_limited_step_respects_motor_limits(plant_fmu):
    sc = load_scenario(SCENARIO_DIR / "thrust_limited_step.yaml")
    r = run_scenario(sc, fmu_path=plant_fmu)
    f1, f2 = r["F1"], r["F2"]
    assert f1.min() >= 0.0 and f2.min() >= 0.0 and f1.max() <= 1.2 and f2.max() <= 1.2
    assert np.any(f1 == 1.2) or np.any(f2 == 1.2)  # the limits are active ...
    np.testing.assert_allclose(r["u1"], f1 + f2, rtol=1e-12)
    np.testing.assert_allclose(r["u2"], P.L / 2 * (f1 - f2), rtol=1e-12, atol=1e-18)
    assert np.any(np.abs(r["u1_cmd"] - r["u1"]) > 0.1)  # ... and change the commands
    m = compute_metrics(r, sc)
    assert abs(m["x"]["steady_state_error"]) < 0.01 and abs(m["y"]["steady_state_error"]) < 0.01


def test_wind_gust_hover_offset_and_rejection(plant_fmu):
    sc = load_scenario(SCENARIO_DIR / "wind_gust_hover.yaml")
    r = run_scenario(sc, fmu_path=plant_fmu)
    before = (r.time > 1.8) & (r.time < 2.0)
    # steady headwind w, no integral action: phi = w / (m g) at x = phi / kp_x
    x_ss = 0.02 / (P.m * P.g) / 2.5
    np.testing.assert_allclose(r["x"][before], x_ss, rtol=0.02)
    gust = (r.time > 2.0) & (r.time < 4.0)
    assert np.max(r["x"][gust]) > 5 * x_ss  # the gust pushes it away ...
    back = (r.time > 4.5) & (r.time < 5.0)
    np.testing.assert_allclose(r["x"][back], x_ss, rtol=0.05)  # ... and it returns
    assert r["wind_fx"][2500] == pytest.approx(0.02 + 0.15) and r["wind_fy"][5200] == 0.1


def test_waypoints_scenario_visits_every_point(plant_fmu):
    r = run_scenario(SCENARIO_DIR / "waypoints.yaml", fmu_path=plant_fmu)
    seen = {(round(a, 3), round(b, 3)) for a, b in zip(r["x_des"], r["y_des"])}
    assert seen == {(0.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)}
    assert abs(r["x"][-1]) < 0.02 and abs(r["y"][-1] - 2.0) < 0.02


def test_step_metrics_on_any_signal():
    """A signal without a setpoint is measured against its final value (as step_info does)."""
    sc = load_scenario(SCENARIO_DIR / "open_loop_hover_thrust_step.yaml").with_changes(
        {"plant": {"kind": "linear"}, "metrics": {"signals": ["u1", "y"]}})
    r = run_scenario(sc)
    m = compute_metrics(r, sc)
    assert m["u1"]["setpoint"] == pytest.approx(1.864) and m["u1"]["overshoot"] == 0.0
    # u1 steps at 0.5 s; 10 % and 90 % are crossed in the same sample: zero rise time
    assert m["u1"]["rise_time_10_90"] == pytest.approx(0.0, abs=DT)
    assert m["u1"]["settling_time_2pct"] == pytest.approx(0.5, abs=DT)
    assert "final value" in m["y"]["note"]


@pytest.mark.e2e  # a whole PPO training / every paper scenario / long runs: not the inner loop
def test_paper_command_runs_every_paper_scenario(regenerated):
    """`quadcosim paper`: every scenario of scenarios/paper/ saved complete, plus the comparison (README's
    command, run once a session from the wheel: tests/session_builds.py ``REGENERATED``)."""
    run = regenerated("paper")["paper"]
    out = Path(run["out"])
    assert "table3_xy_nonlinear | x | 20.83 | 20.83" in run["stdout"]
    names = sorted(p.stem for p in PAPER_DIR.glob("*.yaml"))
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == names
    for name in names:
        assert Result.load(out / name).complete
    summary = json.loads((out / "summary.json").read_text())
    for row in summary["paper_tables"]:
        assert row["overshoot"] == pytest.approx(row["published_overshoot"], abs=0.05)
        assert row["rise_time_paper"] == pytest.approx(row["published_rise_time_paper"], abs=2e-3)
        assert row["accurate_overshoot"] is not None
