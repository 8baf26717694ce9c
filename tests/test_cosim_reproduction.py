"""The paper's tables (paper mode) and the accurate mode against independent references.

Paper mode must reproduce the published Tables II/III (ERRATA table) within 0.05
percentage points of overshoot and 2 ms of (paper-definition) rise time, through the plant
FMU and the linear plant. Accurate mode (RK4, g = 9.8, PD sampled at 1 ms and held) must
agree with a reference of the same sampled-data loop written here (the PD evaluated at each
sample and held, the plant integrated by ``solve_ivp`` per sample interval), and must
converge to the continuous-time loop as the sample period shrinks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.cli import PAPER_DIR
from cosim.master import run_scenario
from cosim.metrics import compute_metrics, step_metrics
from cosim.scenario import load_scenario
from fmu_plant.core._generated import rhs  # the one generated model (no second copy)

#: the published Tables II/III (ERRATA table, rise times in seconds), typed here independently of
#: fmu_plant.paper: (paper-mode scenario, axis, overshoot %, rise s (paper definition), accurate scenario)
PAPER_TABLE = (
    ("table2_x_linear", "x", 11.78, 0.315, "step_x_linear"),
    ("table2_y_linear", "y", 7.78, 0.321, "step_y_linear"),
    ("table3_xy_nonlinear", "x", 20.83, 0.289, "step_xy"),
    ("table3_xy_nonlinear", "y", 3.16, 0.400, "step_xy"),
)

DT = 1e-3
P = dict(m=0.18, g=9.8, L=0.086, J=2.5e-4)
K = dict(kp1=7.0, kd1=1.42, kp2=2.5, kd2=0.56, kp3=0.04, kd3=0.008)


def _paper(name):
    return load_scenario(PAPER_DIR / f"{name}.yaml")


# ------------------------------------------------------------ paper mode
@pytest.mark.parametrize("name, axis, overshoot, rise, accurate", PAPER_TABLE)
def test_paper_mode_reproduces_published_tables(plant_fmu, name, axis, overshoot, rise, accurate):
    sc = _paper(name)
    assert sc.plant.integrator == "euler" and sc.plant.params.g == 9.81
    assert sc.controller.first_sample == "zero"
    result = run_scenario(sc, fmu_path=plant_fmu)
    m = compute_metrics(result, sc)[axis]
    assert m["overshoot"] == pytest.approx(overshoot, abs=0.05)
    assert m["rise_time_paper"] == pytest.approx(rise, abs=2e-3)
    # the first step has zero input (paper mode), later ones the PD law
    assert result["u1"][0] == 0.0 and result["u1"][1] != 0.0


@pytest.mark.parametrize("name", ["table2_x_linear", "table2_y_linear"])
def test_table2_scenarios_on_the_fmu_plant(plant_fmu, name):
    """Table II needs the linear plant for x (the tilt-thrust coupling changes the x step);
    a pure y step never tilts, so there the nonlinear plant is exactly the linear one."""
    sc = _paper(name)
    axis = "x" if "_x_" in name else "y"
    lin = compute_metrics(run_scenario(sc), sc)[axis]["overshoot"]
    fmu = sc.with_changes({"plant": {"kind": "fmu", "integrator": "euler", "max_substep": 1e-3,
                                     "params": sc.plant.params.model_dump()}})
    nonlin = compute_metrics(run_scenario(fmu, fmu_path=plant_fmu), fmu)[axis]["overshoot"]
    if axis == "x":
        assert abs(lin - nonlin) > 0.5
    else:
        assert nonlin == pytest.approx(lin, abs=1e-9)


def test_table3_linear_gives_table2_numbers():
    """ERRATA item 7: the linear loops decouple, so the combined (1, 1) step gives Table II."""
    sc = _paper("table3_xy_nonlinear")
    lin = sc.with_changes({"plant": {"kind": "linear", "linear_method": "integrator", "integrator": "euler",
                                     "params": sc.plant.params.model_dump()}})
    m = compute_metrics(run_scenario(lin), lin)
    assert m["x"]["overshoot"] == pytest.approx(11.78, abs=0.05)
    assert m["y"]["overshoot"] == pytest.approx(7.78, abs=0.05)


# ------------------------------------------------- independent references
def _pd_sample(s, xd, yd, prev, T):
    """The corrected cascaded PD (ERRATA items 3-5), written out here for the reference."""
    x, y, phi, vx, vy, om = s
    u1 = P["m"] * P["g"] + K["kp1"] * (yd - y) - K["kd1"] * vy
    phi_des = -K["kp2"] * (xd - x) + K["kd2"] * vx
    u2 = K["kp3"] * (phi_des - phi) + K["kd3"] * ((phi_des - prev) / T - om)
    return u1, u2, phi_des


def sampled_reference(xd, yd, duration, T=DT, s0=(0.0,) * 6):
    """PD evaluated at each sample and held; the plant integrated by solve_ivp per interval."""
    p = tuple(P.values())
    s = np.array(s0, dtype=float)
    prev = 0.0
    n = int(round(duration / T))
    out = [s.copy()]
    for k in range(n):
        u1, u2, prev = _pd_sample(s, xd, yd, prev, T)
        sol = solve_ivp(lambda t, z, u1=u1, u2=u2: rhs(*z, u1, u2, 0.0, 0.0, 0.0, *p), (k * T, (k + 1) * T), s,
                        method="DOP853", rtol=1e-11, atol=1e-12)
        s = sol.y[:, -1]
        out.append(s.copy())
    return np.arange(n + 1) * T, np.array(out)


def continuous_reference(xd, yd, duration, impulse=True):
    """The continuous-time loop: PD inside the right-hand side of one solve_ivp.

    phidot_des is the exact derivative of phi_des. With ``impulse`` the derivative of the
    phi_des step at t = 0 (what the finite difference tends to as T -> 0: one sample of
    kd3 * delta phi_des / T) enters as the angular-rate jump kd3 * phi_des(0) / J.
    """
    p = tuple(P.values())

    def f(t, s):
        x, y, phi, vx, vy, om = s
        u1 = P["m"] * P["g"] + K["kp1"] * (yd - y) - K["kd1"] * vy
        phi_des = -K["kp2"] * (xd - x) + K["kd2"] * vx
        ax = -u1 * math.sin(phi) / P["m"]
        u2 = K["kp3"] * (phi_des - phi) + K["kd3"] * (K["kp2"] * vx + K["kd2"] * ax - om)
        return rhs(*s, u1, u2, 0.0, 0.0, 0.0, *p)

    s0 = np.zeros(6)
    if impulse:
        s0[5] = K["kd3"] * (-K["kp2"] * xd) / P["J"]
    t = np.linspace(0.0, duration, int(round(duration / 1e-4)) + 1)
    sol = solve_ivp(f, (0.0, duration), s0, method="DOP853", rtol=1e-11, atol=1e-12, t_eval=t)
    return t, sol.y.T


def _metrics(t, X, xd, yd):
    return {ax: step_metrics(t, X[:, i], sp, 0.0) for ax, i, sp in (("x", 0, xd), ("y", 1, yd)) if sp != 0.0}


@pytest.mark.parametrize("name, xd, yd", [("step_x", 1.0, 0.0), ("step_y", 0.0, 1.0), ("step_xy", 1.0, 1.0)])
def test_accurate_mode_matches_sampled_data_reference(plant_fmu, name, xd, yd):
    sc = _paper(name)
    assert sc.plant.integrator == "rk4" and sc.plant.params.g == 9.8 and sc.sample_period == DT
    result = run_scenario(sc, fmu_path=plant_fmu)
    t, X = sampled_reference(xd, yd, sc.duration)
    np.testing.assert_allclose(result.time, t, rtol=0, atol=1e-12)
    # RK4 at 1 ms on the same held inputs: trajectories agree far below the metrics' resolution
    for i, s in enumerate(("x", "y", "phi")):
        np.testing.assert_allclose(result[s], X[:, i], rtol=0, atol=1e-5, err_msg=s)
    ours, ref = compute_metrics(result, sc), _metrics(t, X, xd, yd)
    for ax, m in ref.items():
        assert ours[ax]["overshoot"] == pytest.approx(m["overshoot"], abs=0.1)
        for key in ("rise_time_10_90", "rise_time_paper", "settling_time_2pct"):
            assert ours[ax][key] == pytest.approx(m[key], abs=DT), (ax, key)


def test_sampling_converges_to_continuous_time_loop(plant_fmu):
    """1 ms -> 0.1 ms: the (1, 1) x overshoot approaches the continuous loop's (first order)."""
    duration = 3.0
    t, X = continuous_reference(1.0, 1.0, duration)
    cont = _metrics(t, X, 1.0, 1.0)
    sc = _paper("step_xy")
    errors = {}
    for T in (1e-3, 1e-4):
        s = sc.with_changes({"duration": duration, "communication_step": T, "controller.sample_period": T,
                             "plant.max_substep": T})
        m = compute_metrics(run_scenario(s, fmu_path=plant_fmu), s)
        errors[T] = {ax: m[ax]["overshoot"] - cont[ax]["overshoot"] for ax in ("x", "y")}
    # sampling at 1 ms alone moves the x overshoot by about half a percentage point ...
    assert 0.3 < abs(errors[1e-3]["x"]) < 0.8
    # ... and ten times faster sampling removes about 90 % of that
    for ax in ("x", "y"):
        assert abs(errors[1e-4][ax]) < 0.2 * abs(errors[1e-3][ax]), (ax, errors)


def test_analytic_phidot_des_converges_to_loop_without_kick(plant_fmu):
    """With phidot_des = d/dt phi_des computed analytically there is no kick to converge to."""
    duration = 3.0
    t, X = continuous_reference(1.0, 1.0, duration, impulse=False)
    cont = _metrics(t, X, 1.0, 1.0)
    sc = _paper("step_xy").with_changes({"duration": duration, "controller.phidot_des": "analytic"})
    m = compute_metrics(run_scenario(sc, fmu_path=plant_fmu), sc)
    assert m["x"]["overshoot"] == pytest.approx(cont["x"]["overshoot"], abs=0.15)
    assert m["x"]["overshoot"] < 10.0  # the kick is what pushes the x overshoot past 20 %


# --------------------------------------------------------------- recovery
@pytest.mark.parametrize("name, phi0", [("recover_phi_-0.5", -0.5), ("recover_phi_1", 1.0)])
def test_recovery_returns_to_origin_and_stays(plant_fmu, name, phi0):
    sc = _paper(name)
    assert sc.initial_state.phi == phi0
    result = run_scenario(sc, fmu_path=plant_fmu)
    assert result["phi"][0] == phi0
    late = result.time >= sc.duration - 5.0  # the last 5 s: back and staying
    assert np.all(np.abs(result["x"][late]) < 0.02)
    assert np.all(np.abs(result["y"][late]) < 0.02)
    assert np.all(np.abs(result["phi"][late]) < 0.02)
    m = compute_metrics(result, sc)
    assert m["recovery_time"] is not None and m["recovery_time"] < sc.duration - 5.0
    assert m["peak_abs_phi"] >= abs(phi0)
