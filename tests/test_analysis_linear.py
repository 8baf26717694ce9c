"""Linearisation (analytic and FMU black box), H(s), open- and closed-loop linear analysis."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.closed_loop import _jacobian, analyse_closed_loop, closed_loop
from analysis.errors import AnalysisError, ComparisonError
from analysis.linearize import analytic_linearization, fmu_linearization
from analysis.lti import analyse_open_loop, stability
from controllers.pd_law import PAPER_GAINS, PDLaw
from fmikit.errors import QuadcosimError
from fmu_plant.core.params import PlantParams

PARAMS = {
    "paper": PlantParams(),
    "paper_mode": PlantParams.paper_mode(),
    "heavy": PlantParams(m=0.5, g=9.81, J=1e-3),
}


@pytest.mark.parametrize("name", sorted(PARAMS))
@pytest.mark.parametrize("position", [(0.0, 0.0), (1.0, -2.0)])
def test_fmu_and_analytic_linearisations_agree(plant_fmu, name, position):
    p = PARAMS[name]
    x0 = [position[0], position[1], 0, 0, 0, 0]
    a = analytic_linearization(p, x0=x0, outputs="state")
    f = fmu_linearization(plant_fmu, p, x0=x0, outputs="state")
    for M in "ABCD":
        np.testing.assert_allclose(getattr(f, M), getattr(a, M), rtol=1e-5, atol=1e-5, err_msg=M)
    # the physics of the corrected Eqs. 8-10, independent of either computation
    s = {n: i for i, n in enumerate(a.states)}
    assert f.A[s["vx"], s["phi"]] == pytest.approx(-p.g, rel=1e-6)
    assert f.B[s["vy"], 0] == pytest.approx(1 / p.m, rel=1e-6)  # d ydd / d u1 (the paper prints u2)
    assert f.B[s["omega"], 1] == pytest.approx(1 / p.J, rel=1e-6)
    assert f.B[s["vy"], 2] == pytest.approx(-1.0, rel=1e-6)  # gravity as the third input
    assert abs(f.B[s["vy"], 1]) < 1e-5 and abs(f.B[s["vx"], 0]) < 1e-5


def test_fmu_linearisation_sees_the_operating_point(plant_fmu):
    # tilted by 0.3 rad with hover thrust: d xdd / d u1 = -sin(phi)/m must appear
    x0 = [0, 0, 0.3, 0, 0, 0]
    f = fmu_linearization(plant_fmu, x0=x0, h=1e-4, outputs="state")
    assert f.B[3, 0] == pytest.approx(-np.sin(0.3) / 0.18, rel=1e-3)


def test_transfer_matrix_is_the_papers():
    p = PlantParams()
    ol = analyse_open_loop(analytic_linearization(p))
    s = np.array([0.7j, 1.0 + 2.0j, -3.0 + 0.5j, 10.0])
    expected = {("x", "u2"): -p.g / (p.J * s**4), ("y", "u1"): 1 / (p.m * s**2), ("y", "g"): -1 / s**2,
                ("x", "u1"): 0 * s, ("x", "g"): 0 * s, ("y", "u2"): 0 * s}
    for key, value in expected.items():
        np.testing.assert_allclose(ol.tf[key](s), value, rtol=1e-10, atol=1e-12, err_msg=str(key))
    # the paper's numbers: -39200 / s^4 and 50 / (9 s^2), reduced to their minimal order
    xu2, yu1 = ol.tf[("x", "u2")], ol.tf[("y", "u1")]
    np.testing.assert_allclose(xu2.num[0][0], [-39200.0], rtol=1e-12)
    np.testing.assert_allclose(xu2.den[0][0], [1, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(yu1.num[0][0], [50 / 9], rtol=1e-12)
    np.testing.assert_allclose(yu1.den[0][0], [1, 0, 0], atol=1e-12)


def test_open_loop_properties():
    ol = analyse_open_loop(analytic_linearization())
    np.testing.assert_allclose(ol.poles, 0, atol=1e-12)
    assert all(z.size == 0 for z in ol.zeros.values())
    assert ol.controllable and ol.observable
    assert ol.stability.verdict == "unstable"
    assert "Jordan chain of length 4" in ol.stability.reason  # omega -> phi -> vx -> x


def test_stability_verdicts_are_discriminating():
    assert stability([[-1.0, 0], [0, -2.0]]).verdict == "asymptotically stable"
    assert stability([[0.0, 1.0], [-1.0, 0.0]]).verdict == "marginally stable"  # oscillator
    assert stability([[0.0, 0.0], [0.0, 0.0]]).verdict == "marginally stable"  # semi-simple zeros
    assert stability([[0.0, 1.0], [0.0, 0.0]]).verdict == "unstable"  # double integrator
    assert stability([[0.1, 0.0], [0.0, -1.0]]).verdict == "unstable"


def test_closed_loop_with_paper_gains_is_stable_and_meets_spec():
    p = PlantParams()
    r = analyse_closed_loop()
    assert r.stable and np.all(r.poles.real < 0)
    # the y loop is decoupled: s^2 + (kd1/m) s + kp1/m, from the gains alone
    wn_y = np.sqrt(PAPER_GAINS["kp1"] / p.m)
    zeta_y = PAPER_GAINS["kd1"] / p.m / (2 * wn_y)
    i = np.argmin(np.abs(r.wn - wn_y))
    assert r.wn[i] == pytest.approx(wn_y, rel=1e-9) and r.zeta[i] == pytest.approx(zeta_y, rel=1e-9)
    # second-order step overshoot of that pair: exp(-pi zeta / sqrt(1 - zeta^2))
    os_y = 100 * np.exp(-np.pi * zeta_y / np.sqrt(1 - zeta_y**2))
    assert r.step_info["y"]["Overshoot"] == pytest.approx(os_y, abs=0.05)
    # the paper's linear table (Euler, 1 ms, g = 9.81): 11.78 % and 7.78 %, within the
    # discretisation difference of the exact continuous loop
    assert r.step_info["x"]["Overshoot"] == pytest.approx(11.78, abs=0.3)
    assert r.step_info["y"]["Overshoot"] == pytest.approx(7.78, abs=0.3)
    assert r.meets_spec()


def test_printed_sign_and_zero_phidot_are_unstable():
    printed = analyse_closed_loop(law=PDLaw(**PAPER_GAINS, x_loop_sign="printed"))
    assert not printed.stable and printed.stability.verdict == "unstable"
    rhp = printed.poles[printed.poles.real > 0]
    assert rhp.size == 1 and abs(rhp[0].imag) < 1e-9  # one real RHP pole
    assert not printed.meets_spec() and not printed.step_info
    zero = analyse_closed_loop(phidot="zero")
    rhp = zero.poles[zero.poles.real > 0]
    assert not zero.stable and rhp.size == 2 and np.all(np.abs(rhp.imag) > 1)  # oscillatory
    # the reference-derivative path changes zeros, not poles
    np.testing.assert_allclose(np.sort_complex(analyse_closed_loop(phidot="analytic").poles),
                               np.sort_complex(analyse_closed_loop().poles), atol=1e-9)


def test_closed_loop_on_the_fmu_linearisation(plant_fmu):
    a = analyse_closed_loop(analytic_linearization())
    f = analyse_closed_loop(fmu_linearization(plant_fmu))
    np.testing.assert_allclose(np.sort_complex(f.poles), np.sort_complex(a.poles), rtol=1e-5, atol=1e-5)


def test_closed_loop_interface_and_errors():
    cl = closed_loop()
    assert cl.input_labels == ["x_des", "y_des", "x_des_dot"]
    assert cl.output_labels[:6] == ["x", "y", "phi", "vx", "vy", "omega"]
    with pytest.raises(AnalysisError, match="phidot"):
        closed_loop(phidot="bogus")
    with pytest.raises(AnalysisError, match="not affine"):
        _jacobian(lambda v: np.sin(v), 2)


def test_analysis_errors_are_in_the_hierarchy(plant_fmu):
    assert issubclass(AnalysisError, QuadcosimError) and issubclass(AnalysisError, ValueError)
    assert issubclass(ComparisonError, AnalysisError)
    with pytest.raises(AnalysisError, match="unknown output 'z'"):
        analytic_linearization(outputs=("x", "z"))
    with pytest.raises(AnalysisError, match="h and eps"):
        fmu_linearization(plant_fmu, h=0.0)
