"""The project's own C test FMUs (tests/fmus/testmodels.py): each valid, each model's physics against an
independent reference (closed form or scipy's solve_ivp at tight tolerance), FMI 2.0 and FMI 3.0 alike."""

from __future__ import annotations

import math
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from tests.fmus.testmodels import MODELS, TABLE

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")
FMI = (2, 3)


@pytest.mark.parametrize("fmi", FMI)
@pytest.mark.parametrize("model", MODELS)
def test_valid_and_described_by_its_table(test_fmu, model, fmi):
    path = test_fmu(model, fmi)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == f"{fmi}.0"
    assert md.coSimulation.modelIdentifier == TABLE[model].identifier
    names = {v.name: v for v in md.modelVariables}
    for var in TABLE[model].variables:
        assert names[var.name].causality == var.causality
        assert names[var.name].variability == var.variability
        assert (names[var.name].unit or "") == var.unit
    if fmi == 2:
        import xml.etree.ElementTree as ET

        with zipfile.ZipFile(path) as z:
            assert ET.fromstring(z.read("modelDescription.xml")).get("numberOfEventIndicators") == "0"


def _run(path, stop, step, start_values=None):
    return simulate_fmu(str(path), start_values=start_values or {}, stop_time=stop, output_interval=step,
                        step_size=step)


@pytest.mark.parametrize("fmi", FMI)
def test_msd_is_the_damped_oscillator(test_fmu, fmi):
    """x'' = (F - k x - c x') / m with constant F against the closed form, to 1e-9 over 10 s (RK4, 1 ms)."""
    m, k, c, F, x0, v0 = 2.0, 10.0, 0.5, 0.5, 1.0, -0.3
    r = _run(test_fmu("msd", fmi), 10.0, 0.01, {"m": m, "k": k, "c": c, "F": F, "x_init": x0, "v_init": v0})
    t = r["time"]
    a, wd = c / (2 * m), math.sqrt(k / m - (c / (2 * m)) ** 2)
    A = x0 - F / k
    B = (v0 + a * A) / wd
    x = F / k + np.exp(-a * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))
    v = np.exp(-a * t) * ((B * wd - a * A) * np.cos(wd * t) - (A * wd + a * B) * np.sin(wd * t))
    assert len(t) == 1001
    assert np.max(np.abs(r["x"] - x)) < 1e-9
    assert np.max(np.abs(r["v"] - v)) < 1e-9


@pytest.mark.parametrize("fmi", FMI)
def test_vanderpol_against_solve_ivp(test_fmu, fmi):
    from scipy.integrate import solve_ivp

    mu, u = 1.5, 0.2
    r = _run(test_fmu("vanderpol", fmi), 10.0, 0.01, {"mu": mu, "u": u, "x0_init": 2.0, "x1_init": -0.5})
    ref = solve_ivp(lambda t, x: [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0] + u], (0, 10), [2.0, -0.5],
                    method="DOP853", rtol=1e-13, atol=1e-13, t_eval=r["time"])
    assert np.max(np.abs(r["x0"] - ref.y[0])) < 1e-8
    assert np.max(np.abs(r["x1"] - ref.y[1])) < 1e-8
    # the same trajectory whatever the communication step (it is cut into 1 ms sub-steps)
    r2 = _run(test_fmu("vanderpol", fmi), 10.0, 0.001, {"mu": mu, "u": u, "x0_init": 2.0, "x1_init": -0.5})
    assert np.max(np.abs(r2["x0"][::10] - r["x0"])) < 1e-9


def _ball(t, h0, g, e, v_rest=1e-6):
    """Closed form: height and velocity of the ball at times t (bounces at t1, t1 + 2 v1 / g, ...)."""
    h, v = np.zeros_like(t), np.zeros_like(t)
    t_b, v_b = math.sqrt(2 * h0 / g), None
    fall = t <= t_b
    h[fall], v[fall] = h0 - 0.5 * g * t[fall] ** 2, -g * t[fall]
    v_b = e * g * t_b
    bounces = [t_b]
    while v_b >= v_rest:
        t_next = t_b + 2 * v_b / g
        s = (t > t_b) & (t <= t_next)
        h[s], v[s] = v_b * (t[s] - t_b) - 0.5 * g * (t[s] - t_b) ** 2, v_b - g * (t[s] - t_b)
        t_b, v_b = t_next, e * v_b
        bounces.append(t_b)
    return h, v, np.array(bounces)


@pytest.mark.parametrize("fmi", FMI)
@pytest.mark.parametrize("step", [0.01, 0.013])
def test_bouncing_ball_bounces_at_the_closed_form_times(test_fmu, fmi, step):
    """h(t) and v(t) at every communication point equal the closed form: each bounce happened at its exact
    time inside the step (0.013 s: bounces fall anywhere in a step); at rest after the last one."""
    h0, g, e = 1.5, 9.81, 0.8
    r = _run(test_fmu("bouncing_ball", fmi), 6.0, step, {"h_init": h0, "e": e})
    h, v, bounces = _ball(r["time"], h0, g, e)
    assert np.max(np.abs(r["h"] - h)) < 1e-9
    assert np.max(np.abs(r["v"] - v)) < 1e-8
    assert r["h"].min() >= 0.0
    # bounce times seen in the output: v jumps up between two points; one per closed-form bounce seen
    ups = r["time"][1:][np.diff(r["v"]) > 0]
    seen = [b for b in bounces if b < r["time"][-1] and e ** list(bounces).index(b) * g * math.sqrt(2 * h0 / g) > g * step]
    assert len(ups) >= len(seen) - 1
    assert r["h"][-1] == 0.0 and r["v"][-1] == 0.0  # at rest: t_rest = t1 (1 + 2 e / (1 - e)) = 4.97 s


def _slave(path, fmi):
    md = read_model_description(str(path))
    unzipped = path.parent / f"unzipped_{path.stem}_{fmi}"
    if not unzipped.exists():
        from fmpy import extract

        extract(str(path), str(unzipped))
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    kw = {"guid": md.guid} if fmi == 2 else {"guid": md.instantiationToken}
    s = cls(**kw, unzipDirectory=str(unzipped), modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="t")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.instantiate()
    if fmi == 2:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    else:
        s.enterInitializationMode(startTime=0.0)
    return s, vr


def _io(s, fmi):
    get_real = s.getReal if fmi == 2 else s.getFloat64
    set_real = s.setReal if fmi == 2 else s.setFloat64
    get_int = s.getInteger if fmi == 2 else s.getInt32
    set_int = s.setInteger if fmi == 2 else s.setInt32
    return get_real, set_real, get_int, set_int


def _step(s, fmi, t, h):
    if fmi == 2:
        s.doStep(t, h)
    else:
        s.doStep(t, h)


@pytest.mark.parametrize("fmi", FMI)
def test_feedthrough_of_all_three_types(test_fmu, fmi):
    s, vr = _slave(test_fmu("feedthrough", fmi), fmi)
    get_real, set_real, get_int, set_int = _io(s, fmi)
    try:
        set_real([vr["real_in"]], [1.25])
        set_int([vr["int_in"]], [-7])
        s.setBoolean([vr["bool_in"]], [True])
        s.exitInitializationMode()
        assert get_real([vr["real_out"]]) == [1.25]  # after exitInitializationMode
        assert get_int([vr["int_out"]]) == [-7]
        assert s.getBoolean([vr["bool_out"]]) == [True]
        for k, (x, n, b) in enumerate([(3.5, 2**31 - 1, False), (-0.0, -(2**31), True), (1e300, 0, False)]):
            set_real([vr["real_in"]], [x])
            set_int([vr["int_in"]], [n])
            s.setBoolean([vr["bool_in"]], [b])
            assert get_real([vr["real_out"]]) == [x]  # direct feedthrough: before the step too
            _step(s, fmi, k * 0.1, 0.1)
            assert get_real([vr["real_out"]]) == [x]
            assert get_int([vr["int_out"]]) == [n]
            assert s.getBoolean([vr["bool_out"]]) == [b]
        s.terminate()
    finally:
        s.freeInstance()


@pytest.mark.parametrize("fmi", FMI)
def test_params_tunable_b_changes_after_init_fixed_a_refused(test_fmu, fmi, capfd):
    from fmpy.fmi1 import FMICallException

    s, vr = _slave(test_fmu("params", fmi), fmi)
    get_real, set_real, _, _ = _io(s, fmi)
    try:
        set_real([vr["a"]], [3.0])  # fixed: settable during initialization
        set_real([vr["u"]], [2.0])
        s.exitInitializationMode()
        assert get_real([vr["y"]]) == [3.0 * 2.0 + 0.5]
        _step(s, fmi, 0.0, 0.1)
        set_real([vr["b"]], [-1.0])  # tunable
        assert get_real([vr["y"]]) == [3.0 * 2.0 - 1.0]
        _step(s, fmi, 0.1, 0.1)
        assert get_real([vr["y"]]) == [5.0]
        with pytest.raises(FMICallException):
            set_real([vr["a"]], [4.0])
        assert "parameter a is fixed and cannot be set after initialization (value 4.0 refused)" in \
            capfd.readouterr().out
        assert get_real([vr["a"]]) == [3.0]
    finally:
        s.freeInstance()


def test_unknown_model_and_version_refused(tmp_path):
    from tests.fmus.testmodels import build_test_fmu

    with pytest.raises(ValueError, match="unknown test model 'nope'"):
        build_test_fmu("nope", tmp_path)
    with pytest.raises(ValueError, match="fmi must be 2 or 3"):
        build_test_fmu("msd", tmp_path, fmi=1)
