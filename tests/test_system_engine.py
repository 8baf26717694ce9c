"""Systems of FMUs from YAML (docs/decisions.md, "Systems and registries"): the project's own C test FMUs (tests/fmus/testmodels.py), each alone
against fmpy's ``simulate_fmu``, and connected in loops (Gauss-Seidel and Jacobi as defined in
:class:`cosim.master.Master`), with Real, Integer and Boolean exchange and FMI 2.0 and 3.0 mixed.

Open loop, the engine and fmpy agree to 1e-12 (measured: 0 for Params and Feedthrough, ~1e-15 for Van der Pol
and the mass-spring-damper, ~3e-14 for the bouncing ball). The one difference between the two hosts: fmpy
passes ``doStep`` the step size ``t_{n+1} - t_n`` computed in floats, the engine passes h itself; both put
the communication points on t0 + n h, so the times are equal exactly. The ball's bounce times are roots of a
quadratic, which turn the 1e-16 step difference into 3e-14.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from cosim.system import load_system, run_system

H, T = 1e-3, 2.0


def write_system(tmp_path, name="sys", **keys):
    data = {"kind": "system", "name": name, "step": H, "stop_time": T, **keys}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def alone(tmp_path, fmu, params=None, start=None, step_input=None):
    """A system of one FMU ``m`` (its input ``var`` from a step source block, if given)."""
    comps = {"m": {"fmu": str(fmu), "parameters": params or {}, "start": start or {}}}
    conns = []
    if step_input is not None:
        var, t, v = step_input
        comps["src"] = {"block": "step", "config": {"time": t, "value": v}}
        conns.append(f"src.y -> m.{var}")
    return write_system(tmp_path, components=comps, connections=conns)


CASES = {
    "vanderpol": ({"mu": 1.5}, {}, ("u", 0.5, 1.0), 1e-12),
    "msd": ({"k": 20.0, "c": 0.3}, {}, ("F", 0.5, 2.0), 1e-12),
    "bouncing_ball": ({"e": 0.8}, {}, None, 1e-12),
    "params": ({"a": 3.0, "b": 0.25}, {}, ("u", 0.5, 2.0), 0.0),
    "feedthrough": ({}, {"real_in": 1.5, "int_in": 3, "bool_in": True}, None, 0.0),
}


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("model", list(CASES))
def test_each_test_fmu_alone_equals_fmpy_simulate_fmu(test_fmu, tmp_path, model, fmi):
    from fmpy import simulate_fmu

    params, start, step_input, tol = CASES[model]
    fmu = test_fmu(model, fmi)
    r = run_system(alone(tmp_path, fmu, params, start, step_input))
    signal = None
    if step_input is not None:
        var, t, v = step_input
        signal = np.array([(0.0, 0.0), (t, 0.0), (t, v), (T, v)], dtype=[("time", float), (var, float)])
    ref = simulate_fmu(str(fmu), start_time=0.0, stop_time=T, output_interval=H, step_size=H,
                       start_values={**params, **start}, input=signal, fmi_type="CoSimulation")
    assert r.complete and len(r) == len(ref) == round(T / H) + 1
    np.testing.assert_array_equal(r.time, ref["time"])  # the same grid t0 + n h, exactly
    outputs = [n for n in ref.dtype.names if n != "time"]
    assert outputs and set(f"m.{n}" for n in outputs) <= set(r.names)
    for n in outputs:
        assert np.max(np.abs(r[f"m.{n}"] - ref[n].astype(float))) <= tol, n
    if model == "bouncing_ball":  # it bounced (events inside the steps) and lost height each time
        h = r["m.h"]
        assert np.min(h) >= -1e-12 and np.any(np.diff(np.sign(r["m.v"])) > 0)
    if model == "feedthrough":
        assert r["m.int_out"][-1] == 3 and r["m.bool_out"][-1] == 1.0 and r["m.real_out"][-1] == 1.5


def _loop_file(tmp_path, msd, gain, exchange, order=None, name="loop"):
    keys = {"exchange": exchange, "components": {
        "plant": {"fmu": str(msd), "parameters": {"k": 20.0, "x_init": 0.1}},
        "damper": {"fmu": str(gain), "parameters": {"a": -4.0, "b": 0.0}}},
        "connections": ["plant.v -> damper.u", "damper.y -> plant.F"]}
    if order:
        keys["order"] = order
    return write_system(tmp_path, name, **keys)


def _by_hand(msd, gain, exchange):
    """The same loop stepped directly on FMUInstance: the definition of the two exchange orders."""
    from fmikit.runtime import FMUInstance

    n = round(T / H)
    p = FMUInstance(msd, "plant", inputs=("F",), outputs=("x", "v"), parameters={"k": 20.0, "x_init": 0.1})
    d = FMUInstance(gain, "damper", inputs=("u",), outputs=("y",), parameters={"a": -4.0, "b": 0.0})
    try:
        (x, v), (y,) = p.outputs(), d.outputs()
        xs = [x]
        for k in range(n):
            t = k * H
            if exchange == "gauss-seidel":  # damper first, from v(t_k); the plant then takes its new output
                (y,) = d.step([v], t, H)
                x, v = p.step([y], t, H)
            else:  # Jacobi: both from the values at t_k
                y_new = d.step([v], t, H)[0]
                x, v = p.step([y], t, H)
                y = y_new
            xs.append(x)
        return np.array(xs)
    finally:
        p.close()
        d.close()


@pytest.mark.parametrize("fmi", [2, 3])
def test_closed_loop_gauss_seidel_and_jacobi_are_the_defined_orders(test_fmu, tmp_path, fmi):
    msd, gain = test_fmu("msd", fmi), test_fmu("params", 2)
    gs = run_system(_loop_file(tmp_path, msd, gain, "gauss-seidel", name="gs"))
    assert gs.metadata["order"] == ["damper", "plant"]  # derived: the feedthrough FMU before the one it feeds
    jac = run_system(_loop_file(tmp_path, msd, gain, "jacobi", name="jac"))
    np.testing.assert_array_equal(gs["plant.x"], _by_hand(msd, gain, "gauss-seidel"))
    np.testing.assert_array_equal(jac["plant.x"], _by_hand(msd, gain, "jacobi"))
    # both damp the spring (open loop, c = 0.5 keeps most of the 0.1 m amplitude after 2 s) and differ by
    # the one-step delay of Jacobi, small at h = 1 ms
    for r in (gs, jac):
        assert np.max(np.abs(r["plant.x"][-500:])) < 0.01
    diff = np.max(np.abs(gs["plant.x"] - jac["plant.x"]))
    assert 0 < diff < 1e-3
    # a given order the other way round: the plant first, then the damper from v(t_{k+1}); the stateless
    # damper's output is then what it computes at the start of the next step in the derived order, and
    # its start output (b = 0) what it computes from v(0) = 0: the same run, bit for bit
    other = run_system(_loop_file(tmp_path, msd, gain, "gauss-seidel", ["plant", "damper"], name="gs2"))
    assert other.metadata["order"] == ["plant", "damper"]
    np.testing.assert_array_equal(other["plant.x"], gs["plant.x"])


def test_integer_and_boolean_cross_fmi_versions_in_a_chain(test_fmu, tmp_path):
    f2, f3 = test_fmu("feedthrough", 2), test_fmu("feedthrough", 3)
    path = write_system(tmp_path, components={
        "a": {"fmu": str(f2), "start": {"real_in": 2.5, "int_in": 7, "bool_in": True}},
        "b": {"fmu": str(f3)}},
        connections=["a.real_out -> b.real_in", "a.int_out -> b.int_in", "a.bool_out -> b.bool_in"],
        record=["a.int_out", "b.int_out", "b.bool_out", "b.real_out", "b.int_in"])
    r = run_system(path)
    assert r.names == ("a.int_out", "b.int_out", "b.bool_out", "b.real_out", "b.int_in")
    assert r["b.int_out"][-1] == 7 and r["b.bool_out"][-1] == 1.0 and r["b.real_out"][-1] == 2.5
    np.testing.assert_array_equal(r["b.int_in"], r["a.int_out"])  # a recorded input is the value it reads


def test_step_multiples_equal_the_fmu_run_at_its_own_step(test_fmu, tmp_path):
    """A component with ``step: 2 h`` takes 2 h steps every other base step: its samples at the even steps are
    those of the FMU run alone with step 2 h; in between it holds its last output."""
    from fmpy import simulate_fmu

    fmu = test_fmu("vanderpol", 2)
    path = write_system(tmp_path, components={"v": {"fmu": str(fmu), "step": 2 * H}, "w": {"fmu": str(fmu)}})
    r = run_system(path)
    ref = simulate_fmu(str(fmu), stop_time=T, output_interval=2 * H, step_size=2 * H, fmi_type="CoSimulation")
    assert np.max(np.abs(r["v.x0"][::2] - ref["x0"])) < 1e-12
    np.testing.assert_array_equal(r["v.x0"][1::2], r["v.x0"][2::2])  # held: the value at the end of its step
    assert r.metadata["components"]["v"]["step"] == 2 * H


def test_blocks_are_components_and_sweep_key_paths_change_parameters(test_fmu, tmp_path):
    """A source block of the project drives the mass-spring-damper; an FMU parameter changed by a sweep's
    key path ``components.NAME.parameters.VAR``."""
    fmu = test_fmu("msd", 2)
    path = write_system(tmp_path, components={
        "plant": {"fmu": str(fmu), "parameters": {"k": 10.0}},
        "push": {"block": "step", "config": {"time": 0.0, "value": 1.0}}},
        connections=["push.y -> plant.F"], metrics=[{"signal": "plant.x"}])
    sc = load_system(path)
    stiff = sc.with_changes({"components.plant.parameters.k": 40.0})
    assert stiff.system.component("plant").parameters == {"k": 40.0}
    assert sc.system.component("plant").parameters == {"k": 10.0}
    a, b = run_system(sc), run_system(stiff)
    # a step of 1 N from rest: the peak of the underdamped response lies between F/k and 2 F/k
    for r, k in ((a, 10.0), (b, 40.0)):
        assert 1.0 / k < np.max(r["plant.x"]) < 2.0 / k
    assert np.all(a["push.y"] == 1.0)


def test_failure_keeps_the_partial_result_and_names_the_component(test_fmu, tmp_path):
    from fmikit.errors import SimulationError

    fmu = test_fmu("vanderpol", 2)  # mu = 1e6 with x0 = 2: the state explodes within a few steps
    path = write_system(tmp_path, components={"vdp": {"fmu": str(fmu), "parameters": {"mu": 1e6}}})
    with pytest.raises(SimulationError) as info:
        run_system(path)
    err = info.value
    assert "component 'vdp'" in str(err)
    partial = err.result
    assert partial is not None and not partial.complete and 1 <= len(partial) < round(T / H)
    assert partial.metadata["components"]["vdp"]["sha256"]


@pytest.mark.e2e
def test_cli_check_and_run_a_system_file(test_fmu, tmp_path):
    import json
    import subprocess
    import sys

    path = _loop_file(tmp_path, test_fmu("msd", 2), test_fmu("params", 2), "jacobi")
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "quadcosim", "check", str(path)], capture_output=True, text=True)
    assert p.returncode == 0 and "system of 2 components" in p.stdout, p.stderr
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", str(path), "--out", str(out)],
                       capture_output=True, text=True, env={**__import__("os").environ, "MPLBACKEND": "Agg"})
    assert p.returncode == 0, p.stderr
    header = (out / "result.csv").read_text().splitlines()[0]
    assert header == '"time","plant.x","plant.v","damper.y"'
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["exchange"] == "jacobi" and meta["units"]["plant.x"] == "m" and (out / "plot.png").exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("plant.v -> damper.u", "plant.vv -> damper.u"))
    p = subprocess.run([sys.executable, "-m", "quadcosim", "run", str(bad)], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "component 'plant' has no output 'vv'; did you mean 'v'?" in p.stderr


def test_instances_are_reused_across_runs_with_the_same_results(test_fmu, tmp_path, monkeypatch):
    from fmikit.instance_pool import POOL, REUSE_ENV

    path = write_system(tmp_path, "reuse", exchange="jacobi", components={
        "plant": {"fmu": str(test_fmu("msd", 2)), "parameters": {"x_init": 0.1}},
        "osc": {"fmu": str(test_fmu("vanderpol", 3)), "parameters": {"mu": 0.5}}},
        connections=["plant.x -> osc.u", "osc.x0 -> plant.F"])
    first = run_system(path)
    reused = POOL.counts["reused"]
    again = run_system(load_system(path).with_changes({"components.osc.parameters.mu": 0.5}))
    assert POOL.counts["reused"] >= reused + 2  # both FMUs restarted (fmi2Reset/fmi3Reset), not re-created
    monkeypatch.setenv(REUSE_ENV, "0")
    fresh = run_system(path)
    for n in first.names:
        np.testing.assert_array_equal(first[n], again[n])
        np.testing.assert_array_equal(first[n], fresh[n])
    other = run_system(load_system(path).with_changes({"components.osc.parameters.mu": 2.0}))
    assert not np.array_equal(other["plant.x"], first["plant.x"])  # a restarted instance takes the new value
