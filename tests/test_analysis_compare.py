"""FMU versus linear model: agreement where the theory says so, disagreement by the predicted amount."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import quad

from analysis.compare import (
    amplitude_error,
    crossing_time,
    linear_response,
    pi_crossing_time,
    predicted_relative_x_error,
    tf_response,
    uniform_step,
)
from analysis.errors import ComparisonError
from analysis.linearize import analytic_linearization
from analysis.lti import analyse_open_loop
from cosim.master import run_scenario
from fmu_plant.core.params import PlantParams

P = PlantParams()
H = 1e-3


def open_loop(plant_fmu, u2, duration=0.1, u1=None, kind="fmu"):
    u1_src = {"type": "hover"} if u1 is None else u1
    sc = {"name": "ol", "duration": duration, "plant": {"kind": kind},
          "controller": {"type": "open_loop", "inputs": {"u1": u1_src, "u2": u2}}}
    return run_scenario(sc, fmu_path=plant_fmu)


def signals(result, names):
    return {n: np.asarray(result[n]) for n in names}


MODEL = analytic_linearization(P, outputs="state")


@pytest.mark.parametrize("u2", [1e-3, 1e-2])
def test_small_torque_step_agrees_to_second_order(plant_fmu, u2):
    r = open_loop(plant_fmu, {"type": "constant", "value": u2})
    t = np.asarray(r.time)
    e = amplitude_error(MODEL, u2, t, signals(r, ("u1", "u2")), signals(r, MODEL.states))
    # phi = u2 t^2 / (2 J) exactly; the only neglected term is sin(phi) - phi = -phi^3/6,
    # giving a relative x error phi_max^2 / 28 (1.4e-5 and 1.4e-3 here). Agreement with the
    # theory to 1 % of that (the next term is O(phi^4)), and the error itself is that small.
    assert e.phi_max == pytest.approx(u2 * t[-1] ** 2 / (2 * P.J), rel=1e-9)
    assert e.rel_error_x == pytest.approx(e.predicted, rel=0.01)
    assert e.rel_error_x < 2e-3
    # the vertical motion the linear model misses: ydd = g (cos phi - 1) -> y = -g k^2 t^6 / 60
    k = u2 / (2 * P.J)
    assert e.abs_error_y == pytest.approx(P.g * k**2 * t[-1] ** 6 / 60, rel=0.01)
    assert predicted_relative_x_error(e.phi_max) == pytest.approx(-e.predicted)


def test_large_torque_step_disagrees_as_the_physics_predicts(plant_fmu):
    r = open_loop(plant_fmu, {"type": "constant", "value": 1.0})
    t = np.asarray(r.time)
    # phi passes pi at sqrt(2 pi J / u2) = 0.0396 s (the paper's "0.04 s")
    tc = crossing_time(t, r["phi"], np.pi)
    assert tc == pytest.approx(pi_crossing_time(1.0, P.J), abs=H)
    assert pi_crossing_time(1.0, P.J) == pytest.approx(0.04, abs=0.001)
    # independent reference: xdd = -g sin(k t^2) integrated by quadrature
    k = 1.0 / (2 * P.J)
    T = t[-1]
    x_exact = -P.g * quad(lambda s: (T - s) * np.sin(k * s * s), 0, T, limit=400)[0]
    x_lin = linear_response(MODEL, t, signals(r, ("u1", "u2")))["x"][-1]
    assert x_lin == pytest.approx(-P.g * k * T**4 / 12, rel=1e-9)
    assert r["x"][-1] == pytest.approx(x_exact, abs=1e-6)
    # the linear model is off by |x_lin - x_exact|, more than 90 % of its own prediction
    assert abs(r["x"][-1] - x_lin) == pytest.approx(abs(x_exact - x_lin), rel=1e-4)
    assert abs(r["x"][-1] - x_lin) > 0.9 * abs(x_lin)


def test_a_slightly_wrong_linearisation_is_caught(plant_fmu):
    r = open_loop(plant_fmu, {"type": "constant", "value": 1e-3})
    t = np.asarray(r.time)
    A = MODEL.A.copy()
    A[3, 2] *= 1.01  # -9.898 instead of -9.8: 1 % error in d xdd / d phi
    wrong = dataclasses.replace(MODEL, A=A)
    e = amplitude_error(wrong, 1e-3, t, signals(r, ("u1", "u2")), signals(r, MODEL.states))
    assert e.rel_error_x > 100 * e.predicted  # 1e-2 versus the 1.4e-5 of the true model


def test_sinusoidal_thrust_is_exact_in_y_and_matches_the_transfer_function(plant_fmu):
    # phi stays 0, so y is exactly linear in u1: FMU, state space and H(s) agree to RK4 rounding
    u1 = {"type": "sine", "amplitude": 0.5, "frequency": 1.0, "offset": P.m * P.g}
    r = open_loop(plant_fmu, {"type": "constant", "value": 0.0}, duration=2.0, u1=u1)
    t = np.asarray(r.time)
    ins = signals(r, ("u1", "u2"))
    lin = linear_response(MODEL, t, ins)
    ol = analyse_open_loop(analytic_linearization(P))
    y_tf = tf_response(ol.tf, "y", t, ins, u0={"u1": P.m * P.g})
    scale = np.max(np.abs(r["y"]))
    assert scale > 0.01
    np.testing.assert_allclose(r["y"], lin["y"], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(y_tf, lin["y"], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(r["x"], 0.0, atol=1e-15)


def test_closed_loop_linear_and_fmu_from_the_same_scenario(plant_fmu):
    def run(kind, step):
        sc = {"name": "cl", "duration": 3.0, "plant": {"kind": kind},
              "controller": {"type": "pd"}, "setpoint": {"x": step, "y": step}}
        return run_scenario(sc, fmu_path=plant_fmu)

    # The neglected terms are second order in the step a: the thrust-tilt coupling
    # -du1 dphi / m in xdd (du1 <= kp1 a) and -g dphi^2 / 2 in ydd. So the FMU-linear
    # difference relative to a is below du1 / (m g) <= kp1 a / (m g) and doubles with a.
    errs = {}
    for a in (0.005, 0.01):
        lin, fmu = run("linear", a), run("fmu", a)
        assert np.max(np.abs(fmu["phi"])) < 0.03
        errs[a] = {s: np.max(np.abs(fmu[s] - lin[s])) for s in ("x", "y")}
        for s in ("x", "y"):
            assert errs[a][s] / a < 7.0 * a / (P.m * P.g)
    for s in ("x", "y"):
        assert errs[0.01][s] / errs[0.005][s] == pytest.approx(4.0, rel=0.05)  # quadratic in a
    # a 1 m step tilts the FMU past 1.5 rad: the responses differ by tens of percent
    lin, fmu = run("linear", 1.0), run("fmu", 1.0)
    assert np.max(np.abs(fmu["phi"])) > 1.5
    assert np.max(np.abs(fmu["x"] - lin["x"])) > 0.05


def test_comparison_input_errors():
    with pytest.raises(ComparisonError, match="uniform"):
        uniform_step([0.0, 0.1, 0.3])
    with pytest.raises(ComparisonError, match="u2"):
        linear_response(MODEL, [0.0, 0.1], {"u1": [1.0, 1.0]})
    assert crossing_time([0, 1, 2], [0, 1, 2], 5.0) is None
    assert crossing_time([0, 1, 2], [0, 2, 4], 3.0) == pytest.approx(1.5)
