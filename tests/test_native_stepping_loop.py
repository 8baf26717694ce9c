"""The master's compiled stepping loop (cosim/native_loop.py, cosim/native/fixed_step_loop.c; docs/decisions.md, "Without Python").

The reference is the master's own Python loop on the same components (``loop="python"``): every column,
the time, the metadata, the error (message, time, signal) and the partial result must be identical, bit
for bit, Gauss-Seidel and Jacobi.
"""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import pytest
import yaml

from controllers.native_build import PD_IDENTIFIER, build_native_pd_fmu
from cosim import native_library, native_loop
from cosim.blocks import FMUBlock, OneStepDelay
from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_load import load_ssp
from cosim.interop.ssp_run import run_ssp
from cosim.master import Master, RunInterrupted, WiringError, run_scenario
from cosim.scenario import load_scenario
from fmikit.errors import SimulationError
from fmikit.stamp import source_digest, stamp_path
from fmu_plant.plant_fmu import PlantFMU

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
EXCHANGES = ("gauss-seidel", "jacobi")
#: metadata that differs between two runs of the same loop (or names the loop)
VOLATILE = {"wall_time_s", "loop", "loop_reason"}


@pytest.fixture(scope="session")
def native_pd_fmu(tmp_path_factory):
    return build_native_pd_fmu(tmp_path_factory.mktemp("native_pd") / f"{PD_IDENTIFIER}.fmu")


def _step_xy(native=True):
    doc = yaml.safe_load((ROOT / "scenarios" / "paper" / "step_xy.yaml").read_text())
    doc["plant"]["fmu"] = "native" if native else "python"
    return load_scenario(doc)


@pytest.fixture(scope="session")
def native_ssp(tmp_path_factory, native_fmu, native_pd_fmu):
    out = tmp_path_factory.mktemp("ssp") / "step_xy_native.ssp"
    return export_ssp(_step_xy(), out, plant_fmu=native_fmu, pd_fmu=native_pd_fmu, fmu="native")


def _run(ssp, exchange, loop, plant=None, pd=None, **kw):
    """(error or None, result) of run_ssp with the components' parameters changed."""
    with load_ssp(ssp) as system:
        system.components["plant"].parameters.update(plant or {})
        system.components["pd"].parameters.update(pd or {})
        try:
            return None, run_ssp(system, exchange=exchange, loop=loop, **kw)
        except SimulationError as e:
            return e, e.result


def _assert_identical(a, b, rows=None):
    assert a.names == b.names
    assert np.array_equal(a.time[:rows], b.time[:rows])
    for name in a.names:
        assert a[name][:rows].tobytes() == b[name][:rows].tobytes(), name


def _meta(res):
    return {k: v for k, v in res.metadata.items() if k not in VOLATILE}


@pytest.mark.parametrize("exchange", EXCHANGES)
def test_compiled_loop_is_bit_identical_to_the_python_loop(native_ssp, exchange):
    err_c, fast = _run(native_ssp, exchange, "auto")
    err_p, slow = _run(native_ssp, exchange, "python")
    assert err_c is None and err_p is None
    assert fast.metadata["loop"] == "compiled" and "loop_reason" not in fast.metadata
    assert slow.metadata["loop"] == "python" and "loop='python'" in slow.metadata["loop_reason"]
    assert len(fast) == 10_001 and abs(fast["x"][-1] - 1.0) < 0.01 and abs(fast["y"][-1] - 1.0) < 0.01
    _assert_identical(fast, slow)
    assert _meta(fast) == _meta(slow)


def test_the_two_exchange_orders_differ_and_the_env_var_selects_the_python_loop(native_ssp, monkeypatch):
    _, gs = _run(native_ssp, "gauss-seidel", "auto")
    _, jac = _run(native_ssp, "jacobi", "auto")
    assert not np.array_equal(gs["u1"], jac["u1"])  # the Jacobi outputs are one step late
    assert jac["u1"][1] == gs["u1"][0]
    monkeypatch.setenv(native_loop.LOOP_ENV, "python")
    _, slow = _run(native_ssp, "jacobi", "auto")
    assert slow.metadata["loop"] == "python" and "QUADCOSIM_LOOP='python'" in slow.metadata["loop_reason"]
    _assert_identical(jac, slow)


@pytest.mark.parametrize("exchange", EXCHANGES)
@pytest.mark.parametrize("case", ["plant_mid_run", "controller_first_step"])
def test_a_failing_run_gives_the_same_error_and_partial_result(native_ssp, exchange, case):
    change = {"plant_mid_run": {"plant": {"J": 1e-9}},  # the state blows up after ~0.08 s
              "controller_first_step": {"pd": {"kp3": 1e306, "x_des": 1e3}}}[case]  # u2 = -inf: fmi2Error
    err_c, fast = _run(native_ssp, exchange, "auto", **change)
    err_p, slow = _run(native_ssp, exchange, "python", **change)
    assert isinstance(err_c, SimulationError) and isinstance(err_p, SimulationError)
    assert fast.metadata["loop"] == "compiled"
    assert str(err_c) == str(err_p) and err_c.time == err_p.time and err_c.signal == err_p.signal
    assert "fmi2DoStep returned ERROR" in str(err_c)
    assert ("PlanarQuadrotorNative.fmu" if case == "plant_mid_run" else "PDControllerNative.fmu") in str(err_c)
    if case == "plant_mid_run":
        assert 10 < fast.metadata["steps_done"] < 1000 and err_c.signal == "x"
    assert not fast.complete and fast.metadata["error"] == str(err_c)
    _assert_identical(fast, slow)
    assert _meta(fast) == _meta(slow)


@pytest.mark.parametrize("exchange", EXCHANGES)
def test_a_slower_controller_and_a_record_interval_that_does_not_divide_the_run(native_ssp, exchange):
    """The PD FMU sampled every 3rd step (held in between), every 7th step recorded (and the last)."""
    with load_ssp(native_ssp) as system:
        pv, cv = system.components["plant"].parameters, system.components["pd"].parameters
        fmus = system.components["plant"].fmu, system.components["pd"].fmu
        got = []
        for loop in ("auto", "python"):
            plant = PlantFMU(fmus[0], x0=[0.0] * 6, integrator=pv.get("integrator", "rk4"))  # (a String: the FMU's start)
            pd = FMUBlock(fmus[1], "pd", {s: s for s in ("x", "y", "phi", "vx", "vy", "omega")},
                          {"u1": "u1", "u2": "u2"}, {**cv, "sample_period": 3e-3}, 3e-3)
            block = OneStepDelay(pd, pd.initial_outputs()) if exchange == "jacobi" else pd
            try:
                got.append(Master(plant, [block], 1e-3, 2000, record_every=7, loop=loop).run())
            finally:
                pd.close()
                plant.close()
    fast, slow = got
    assert fast.metadata["loop"] == "compiled" and slow.metadata["loop"] == "python"
    assert np.array_equal(fast.time, [k * 1e-3 for k in [*range(0, 2000, 7), 2000]])
    u1 = fast["u1"]
    assert u1[0] != u1[1] and fast["x"][-1] > 0.5  # held 3 steps, recorded every 7: changes between rows
    _assert_identical(fast, slow)
    assert _meta(fast) == _meta(slow)


def _source_master(native_fmu, x0, loop, n_steps=200):
    """The native plant fed by a second native plant instance used as a source block (its x, y drive
    the plant's u1, u2): huge finite inputs whose sum overflows, then a plant failure."""
    plant = PlantFMU(native_fmu, x0=[0.0] * 6)
    src = FMUBlock(native_fmu, "src", {}, {"x": "u1", "y": "u2"},
                   {**dict(zip(("x0", "y0", "phi0", "vx0", "vy0", "omega0"), x0))}, 1e-3)
    return plant, src, Master(plant, [src], 1e-3, n_steps, loop=loop)


def test_overflowing_finite_plant_inputs_and_a_block_without_inputs(native_fmu):
    got = []
    for loop in ("auto", "python"):
        plant, src, master = _source_master(native_fmu, (1e308, 1e308, 0, 0, 0, 0), loop)
        try:
            with pytest.raises(SimulationError) as info:
                master.run()
        finally:
            src.close()
            plant.close()
        got.append(info.value)
    fast, slow = got
    assert fast.result.metadata["loop"] == "compiled" and slow.result.metadata["loop"] == "python"
    # u1 + u2 = inf but both finite: no input error; the plant's own step fails on the torque 1e308
    assert "PlanarQuadrotorNative.fmu: fmi2DoStep returned ERROR at t = 0 s: state" in str(fast)
    assert str(fast) == str(slow) and fast.time == slow.time and fast.signal == slow.signal
    _assert_identical(fast.result, slow.result)


def test_python_blocks_and_pythonfmu_fmus_keep_the_python_loop(tmp_path, native_fmu, pd_fmu):
    doc = yaml.safe_load((ROOT / "scenarios" / "wind_gust_hover.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    doc["duration"] = 0.05
    # (a Sum of Constant and Gust parts has a C twin, tests/test_native_sum_twin.py; a sine part has none)
    doc["disturbances"].append({"signal": "wind_fx", "type": "sine", "amplitude": 0.01, "frequency": 1.0})
    res = run_scenario(load_scenario(doc), fmu_path=native_fmu)
    assert res.metadata["loop"] == "python"
    assert "block 'disturbance_wind_fx' (Sum) is neither an FMU nor one of SetpointSteps, MotorLimits, CascadedPD, " \
        "Constant, Step" in res.metadata["loop_reason"]
    ssp = export_ssp(_step_xy(), tmp_path / "mixed.ssp", plant_fmu=native_fmu, pd_fmu=pd_fmu, fmu="native")
    err, mixed = _run(ssp, "gauss-seidel", "auto", stop_time=0.05)
    assert err is None and mixed.metadata["loop"] == "python"
    assert mixed.metadata["loop_reason"] == "block 'pd': PDController.fmu is a pythonfmu FMU"
    with pytest.raises(WiringError, match="loop: expected one of auto, python, got 'C'"):
        Master(None, [], 1e-3, 10, loop="C")


def test_no_compiler_falls_back_to_the_python_loop_and_says_why(native_ssp, monkeypatch):
    monkeypatch.setattr(native_library, "_LIBRARY", {})
    monkeypatch.setenv("CC", "no-such-cc-here")
    err, res = _run(native_ssp, "gauss-seidel", "auto", stop_time=0.1)
    assert err is None and res.metadata["loop"] == "python"
    assert res.metadata["loop_reason"] == "no C compiler for the compiled loop ('no-such-cc-here' is not on PATH)"
    monkeypatch.setattr(native_library, "_LIBRARY", {})
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails
    err, res = _run(native_ssp, "gauss-seidel", "auto", stop_time=0.1)
    assert err is None and res.metadata["loop"] == "python"
    assert res.metadata["loop_reason"].startswith("the compiled loop could not be built or loaded: false -std=c99")


def test_a_library_of_another_layout_falls_back_to_the_python_loop_and_says_why(native_ssp, monkeypatch):
    """A loaded library whose structures differ from native_loop's ctypes mirrors (a tree changed while a
    process ran) is not called: the run takes the Python loop and names both layouts, no crash."""
    lib, why = native_library.library()
    assert why is None and lib.qc_layout() == native_loop.LAYOUT  # the real pair agrees

    class OtherLayout:
        def __getattr__(self, name):
            return getattr(lib, name)

        @staticmethod
        def qc_layout():
            return native_loop.LAYOUT + 8000000  # one more pointer in qc_component

    monkeypatch.setattr(native_loop, "library", lambda: (OtherLayout(), None))
    err, res = _run(native_ssp, "gauss-seidel", "auto", stop_time=0.1)
    assert err is None and res.metadata["loop"] == "python"
    assert "lays out its structures as" in res.metadata["loop_reason"]
    assert "different versions" in res.metadata["loop_reason"]


def test_the_library_is_built_once_beside_a_source_digest_stamp(tmp_path, monkeypatch):
    monkeypatch.setattr(native_library, "_LIBRARY", {})
    lib, why = native_loop.library(tmp_path)
    assert why is None and lib is not None
    so = tmp_path / "native-loop" / f"fixed_step_loop{native_loop._SUFFIX}"
    digest = source_digest([native_loop.LOOP_SOURCE], {"cc": os.environ.get("CC") or "cc",
                                                       "flags": list(native_loop.FLAGS)})
    assert so.is_file() and stamp_path(so).read_text().strip() == digest
    assert not list((tmp_path / "native-loop").glob("*.tmp"))
    mtime = so.stat().st_mtime_ns
    monkeypatch.setattr(native_library, "_LIBRARY", {})
    assert native_loop.library(tmp_path)[1] is None and so.stat().st_mtime_ns == mtime  # stamp current


def test_sigint_stops_the_compiled_loop_between_chunks_with_the_partial_result(native_ssp, monkeypatch):
    timers = []
    run = native_loop.CompiledLoop.run

    def run_and_interrupt(self, sig, intr):  # SIGINT 0.1 s into the compiled loop
        timers.append(threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)))
        timers[-1].start()
        return run(self, sig, intr)

    monkeypatch.setattr(native_loop.CompiledLoop, "run", run_and_interrupt)
    try:
        with pytest.raises(RunInterrupted) as info:
            _run(native_ssp, "gauss-seidel", "auto", stop_time=1000.0)
    finally:
        for t in timers:
            t.cancel()
    res = info.value.result
    done = res.metadata["steps_done"]
    assert res.metadata["loop"] == "compiled" and res.metadata["interrupted"] and not res.complete
    assert 0 < done < 1_000_000 and done % native_loop.CHUNK == 0 and len(res) == done
    _, ref = _run(native_ssp, "gauss-seidel", "python", stop_time=done * 1e-3)
    _assert_identical(res, ref, rows=done)


def test_run_ssp_command_chooses_the_loop(native_ssp, capsys):
    """``quadcosim run-ssp --loop``: the same final values from both loops, the table says which ran,
    and another engine refuses the flag (exit 2, naming it)."""
    import json

    from quadcosim.cli import main

    finals = {}
    for loop in ("auto", "python"):
        assert main(["run-ssp", str(native_ssp), "--loop", loop, "--stop", "2", "--json"]) == 0
        finals[loop] = json.loads(capsys.readouterr().out)
    assert finals["auto"] == finals["python"] and abs(finals["auto"]["x"] - 1.0) < 0.2
    assert main(["run-ssp", str(native_ssp), "--stop", "2"]) == 0
    assert "(gauss-seidel exchange, compiled loop): final values" in capsys.readouterr().out
    assert main(["run-ssp", str(native_ssp), "--loop", "python", "--stop", "2"]) == 0
    assert "(gauss-seidel exchange, python loop)" in capsys.readouterr().out
    assert main(["run-ssp", str(native_ssp), "--engine", "libcosim", "--loop", "python"]) == 2
    assert "--loop python: only the master has" in capsys.readouterr().err


# ------------------------------------------------------------ scenarios: the blocks' C twins
def _scenario(name="paper/step_xy.yaml", fmi=2, **changes):
    doc = yaml.safe_load((ROOT / "scenarios" / name).read_text())
    doc["plant"]["fmu"] = "native"
    doc["plant"]["fmi"] = fmi
    for path, value in changes.items():
        node = doc
        *head, last = path.split("__")
        for k in head:
            node = node.setdefault(k, {})
        node[last] = value
    return load_scenario(doc)


def _both_loops(sc, monkeypatch, fmu=None):
    """(error, result) of the scenario in the compiled loop, then in the Python loop."""
    got = []
    for loop in ("auto", "python"):
        if loop == "python":
            monkeypatch.setenv(native_loop.LOOP_ENV, "python")
        try:
            got.append((None, run_scenario(sc, fmu_path=fmu)))
        except SimulationError as e:
            got.append((e, e.result))
    monkeypatch.delenv(native_loop.LOOP_ENV, raising=False)
    return got


CASES = {
    "step_xy": {},
    "motor_limits": {"controller__motor_limits": {"f_max": 1.0, "f_min": 0.1}},
    "slow_pd_and_record_interval": {"controller__sample_period": 0.003, "output__record_interval": 0.007},
    "analytic_phidot_first_sample_zero": {"controller__phidot_des": "analytic", "controller__first_sample": "zero"},
    "setpoint_schedule": {"setpoint": {"steps": [{"time": 0.0, "x": 0.5, "y": 0.2}, {"time": 2.0005, "x": 0.3,
                                                                                       "y": 0.8}]}},
    "gains": {"controller__gains": {"kp_y": 10.0, "kd_y": 2.0, "kp_x": 1.5, "kd_x": 0.56}},
}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("case", sorted(CASES))
def test_scenarios_with_twins_run_compiled_bit_identical_to_the_python_blocks(case, fmi, monkeypatch):
    (err_c, fast), (err_p, slow) = _both_loops(_scenario(fmi=fmi, **CASES[case]), monkeypatch)
    assert err_c is None and err_p is None
    assert fast.metadata["loop"] == "compiled" and slow.metadata["loop"] == "python"
    _assert_identical(fast, slow)
    assert _meta(fast) == {k: v for k, v in _meta(slow).items() if k != "started_utc"} | \
        {"started_utc": fast.metadata["started_utc"]}
    assert abs(fast["x"][-1] - fast["x_des"][-1]) < 0.05  # and it flies: the step is reached


def test_a_diverging_pd_and_a_pd_twin_that_refuses_give_the_python_loops_error(monkeypatch):
    # the printed x-loop sign is unstable: the vehicle leaves, the same way in both loops
    (err_c, fast), (err_p, slow) = _both_loops(_scenario(controller__x_loop_sign="printed"), monkeypatch)
    assert err_c is None and err_p is None and np.max(np.abs(fast["x"])) > 5.0
    _assert_identical(fast, slow)
    # gains so large that the law's output overflows: the PD FMU refuses it, the Python block writes inf and
    # the master stops at the plant's input; the compiled run then gives the Python loop's error exactly
    (err_c, fast), (err_p, slow) = _both_loops(_scenario(controller__gains={"kp_y": 1e308, "kd_y": 1e308},
                                                         initial_state={"y": -10.0, "vy": -10.0},
                                                         duration=0.01), monkeypatch)
    assert err_p is not None and "plant input u1" in str(err_p), err_p
    assert str(err_c) == str(err_p) and err_c.time == err_p.time and err_c.signal == err_p.signal
    _assert_identical(fast, slow)


def test_the_pd_twin_comes_from_the_instance_pool(monkeypatch):
    from fmikit.instance_pool import POOL

    sc = _scenario(duration=0.05)
    run_scenario(sc)
    before = dict(POOL.counts)
    for _ in range(3):
        assert run_scenario(sc).metadata["loop"] == "compiled"
    assert POOL.counts["created"] == before["created"]  # the plant and the PD twin: reused, not created
    assert POOL.counts["reused"] == before["reused"] + 6


# ------------------------------------------------------------ any native FMUs, FMI 2.0 and 3.0
@pytest.mark.parametrize("fmi_plant, fmi_block", [(2, 2), (3, 3), (2, 3)])
@pytest.mark.parametrize("exchange", EXCHANGES)
def test_two_test_fmus_in_a_loop_run_compiled_bit_identical_to_the_python_loop(test_fmu, fmi_plant, fmi_block,
                                                                                exchange):
    """Not the quadrotor: the project's C test FMUs (Van der Pol driven by a gain FMU y = a u + b fed with
    its own x0), connected by name and stepped by value reference, FMI 2.0 and 3.0 mixed."""
    from fmikit.runtime import FMUInstance

    got = {}
    for loop in ("auto", "python"):
        plant = FMUInstance(test_fmu("vanderpol", fmi_plant), instance_name="vdp", inputs=("u",),
                            outputs=("x0", "x1"), parameters={"mu": 1.5})
        block = FMUBlock(test_fmu("params", fmi_block), "gain", {"u": "x0"}, {"y": "u"}, {"a": -0.8, "b": 0.1},
                         0.01)
        blocks = [block if exchange == "gauss-seidel" else OneStepDelay(block, block.initial_outputs())]
        try:
            got[loop] = Master(plant, blocks, 0.01, 2000, loop=loop).run()
        finally:
            block.close()
            plant.close()
    fast, slow = got["auto"], got["python"]
    assert fast.metadata["loop"] == "compiled" and slow.metadata["loop"] == "python"
    _assert_identical(fast, slow)
    assert fast.names == ("x0", "x1", "u") and np.all(np.isfinite(fast["x0"])) and np.ptp(fast["x0"]) > 0.5


# ------------------------------------------------------------ systems of native FMUs (Master.of_units)
def _system_file(tmp_path, name, **keys):
    data = {"kind": "system", "name": name, "step": 1e-3, "stop_time": 2.0, **keys}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _system_both_loops(path, **changes):
    """(error, result) of the system file run compiled (loop auto), then in the Python loop."""
    from cosim.system import load_system, run_system

    got = []
    for loop in ("auto", "python"):
        sc = load_system(path)
        if changes:
            sc = sc.with_changes(changes)
        try:
            got.append((None, run_system(sc, loop=loop)))
        except SimulationError as e:
            got.append((e, e.result))
    return got


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("exchange", EXCHANGES)
def test_a_system_of_native_test_fmus_runs_compiled_bit_identical_to_the_python_loop(test_fmu, tmp_path, fmi,
                                                                                      exchange):
    """Three of the project's C test FMUs in a loop (a Van der Pol oscillator drives a mass-spring-damper
    through a gain FMU y = a u + b, the mass's position feeds the oscillator back), FMI 2.0 and 3.0 mixed,
    the oscillator at twice the base step, the motor limits' C twin between the gain and the mass (its moment
    command from a step source, a constant source beside: their C twins too), every 7th step recorded:
    columns, times and metadata equal bit for bit."""
    other = 3 if fmi == 2 else 2
    path = _system_file(tmp_path, f"loop_{exchange}", exchange=exchange, record_interval=7e-3, components={
        "osc": {"fmu": str(test_fmu("vanderpol", fmi)), "parameters": {"mu": 1.5}, "step": 2e-3},
        "gain": {"fmu": str(test_fmu("params", other)), "parameters": {"a": 0.8, "b": 0.1}},
        "motors": {"block": "actuator", "config": {"f_max": 0.6, "f_min": 0.0, "L": 0.5}},
        "kick": {"block": "step", "config": {"time": 0.5005, "value": 0.2, "before": -0.1}},
        "level": {"block": "constant", "config": {"value": 0.25}},
        "mass": {"fmu": str(test_fmu("msd", fmi)), "parameters": {"k": 20.0, "c": 0.3}}},
        connections=["osc.x0 -> gain.u", "gain.y -> motors.u1_cmd", "kick.y -> motors.u2_cmd",
                     "motors.u1 -> mass.F", "mass.x -> osc.u"])
    (err_c, fast), (err_p, slow) = _system_both_loops(path)
    assert err_c is None and err_p is None
    assert fast.metadata["loop"] == "compiled" and slow.metadata["loop"] == "python"
    assert np.array_equal(fast.time, [k * 1e-3 for k in [*range(0, 2000, 7), 2000]])
    _assert_identical(fast, slow)
    assert _meta(fast) == {**_meta(slow), "started_utc": fast.metadata["started_utc"]}
    # it moved, and the motor limits clipped the command (u1 = F1 + F2 <= 2 f_max)
    assert np.ptp(fast["mass.x"]) > 1e-3 and np.ptp(fast["osc.x0"]) > 1.0
    assert np.max(fast["motors.u1"]) <= 1.2 + 1e-12 and np.max(fast["gain.y"]) > 1.2
    assert set(fast["kick.y"]) == {-0.1, 0.2} and set(fast["level.y"]) == {0.25}


@pytest.mark.parametrize("exchange", EXCHANGES)
def test_a_failing_system_gives_the_same_error_in_both_loops(test_fmu, tmp_path, exchange):
    """The oscillator's state explodes (mu = 1e6): the same error (message naming the component, time,
    signal) and the same partial result from the compiled loop as from the Python loop."""
    path = _system_file(tmp_path, f"fail_{exchange}", exchange=exchange, components={
        "osc": {"fmu": str(test_fmu("vanderpol", 2)), "parameters": {"mu": 1e6}},
        "mass": {"fmu": str(test_fmu("msd", 3))}},
        connections=["osc.x0 -> mass.F", "mass.x -> osc.u"])
    (err_c, fast), (err_p, slow) = _system_both_loops(path)
    assert isinstance(err_c, SimulationError) and isinstance(err_p, SimulationError)
    assert fast.metadata["loop"] == "compiled"
    assert str(err_c) == str(err_p) and err_c.time == err_p.time and err_c.signal == err_p.signal
    assert "component 'osc'" in str(err_c) or "component 'mass'" in str(err_c)
    assert not fast.complete and 0 < len(fast) < 2000
    _assert_identical(fast, slow)


def test_a_system_the_compiled_loop_cannot_step_says_why(test_fmu, tmp_path):
    """Integer and Boolean variables, and a Python block without a C twin, keep the Python loop."""
    from cosim.system import run_system

    path = _system_file(tmp_path, "typed", stop_time=0.01, components={
        "a": {"fmu": str(test_fmu("feedthrough", 2)), "start": {"real_in": 2.5, "int_in": 7, "bool_in": True}}})
    r = run_system(path)
    assert r.metadata["loop"] == "python"
    assert r.metadata["loop_reason"].startswith("component 'a': Feedthrough") and "Integer" in \
        r.metadata["loop_reason"]
    path = _system_file(tmp_path, "source", stop_time=0.01, components={
        "push": {"block": "sine", "config": {"amplitude": 1.0, "frequency": 2.0}},
        "mass": {"fmu": str(test_fmu("msd", 2))}}, connections=["push.y -> mass.F"])
    r = run_system(path)
    assert r.metadata["loop"] == "python"
    assert r.metadata["loop_reason"] == "block 'push' (Sine) is neither an FMU nor one of SetpointSteps, " \
        "MotorLimits, CascadedPD, Constant, Step, Gust, CascadedPID, LQR, Sum (of Constant, Step, Gust) nor a block " \
        "sampling every 2 or more steps"
