"""Controller blocks: the PD law, the PD block, motor limits and sources."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.actuator import MotorLimits
from controllers.pd import CascadedPD
from controllers.pd_law import PAPER_GAINS, PDLaw, PDLawError
from controllers.sources import Constant, Gust, SetpointSteps, Sine, Step, Sum, Table, Waypoints
from fmikit.errors import ScenarioError
from fmu_plant.dynamics import hover_input, jacobians

M, G, L, J = 0.18, 9.8, 0.086, 2.5e-4


def test_pd_law_is_stdlib_only_with_relative_imports():
    """pd_law.py is copied verbatim into the PD FMU: only standard-library imports."""
    tree = ast.parse(Path(__import__("controllers.pd_law").pd_law.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            assert all(a.name in ("math",) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level > 0, node.module


def test_law_model_defaults_are_the_plants_paper_values():
    from controllers.pd_law import MODEL_DEFAULTS
    from fmu_plant.core.params import PAPER_VALUES

    assert (MODEL_DEFAULTS["m"], MODEL_DEFAULTS["g"]) == (PAPER_VALUES["m"], PAPER_VALUES["g"])


def test_hover_gives_hover_thrust_and_no_moment():
    law = PDLaw(m=M, g=G)
    assert law(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx((M * G, 0.0), abs=1e-15)


def test_loops_signs_and_gains():
    law = PDLaw(**PAPER_GAINS, m=M, g=G, sample_period=1e-3)
    # altitude: 0.1 m below the setpoint, at rest -> thrust above hover by kp1 * 0.1
    u1, _ = law(0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert u1 == pytest.approx(M * G + 7.0 * 0.1, rel=1e-12)
    # x: a positive x error needs a negative tilt (xdd = -g phi), corrected sign (ERRATA 3)
    assert law.phi_des(1.0, 0.0, 0.0) == pytest.approx(-2.5)
    printed = PDLaw(**PAPER_GAINS, x_loop_sign="printed")
    assert printed.phi_des(1.0, 0.0, 0.0) == pytest.approx(2.5)


def test_finite_difference_kick_and_memory():
    T = 1e-3
    law = PDLaw(**PAPER_GAINS, m=M, g=G, sample_period=T)
    _, u2 = law(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # first sample: phidot_des = (-2.5 - 0) / T (previous phi_des starts at 0): the kick
    assert u2 == pytest.approx(0.04 * -2.5 + 0.008 * (-2.5 / T), rel=1e-12)
    _, u2 = law(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert u2 == pytest.approx(0.04 * -2.5, rel=1e-12)  # unchanged phi_des: no derivative
    law.reset()
    _, u2 = law(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert u2 == pytest.approx(0.04 * -2.5 + 0.008 * (-2.5 / T), rel=1e-12)


def test_analytic_phidot_des_has_no_kick_and_is_the_derivative():
    law = PDLaw(**PAPER_GAINS, m=M, g=G, phidot_des="analytic")
    _, u2 = law(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert u2 == pytest.approx(0.04 * -2.5, rel=1e-12)
    # moving and tilted: phidot_des = kp2 vx + kd2 ax with the model's ax = -u1 sin(phi) / m
    x, y, phi, vx, vy, om = 0.2, 0.0, 0.3, 0.5, 0.0, 0.0
    u1, u2 = law(1.0, 0.0, x, y, phi, vx, vy, om)
    ax = -u1 * math.sin(phi) / M
    phi_des = -2.5 * (1.0 - x) + 0.56 * vx
    assert u2 == pytest.approx(0.04 * (phi_des - phi) + 0.008 * (2.5 * vx + 0.56 * ax - om), rel=1e-12)
    # and a measured acceleration is used when given
    _, u2m = law(1.0, 0.0, x, y, phi, vx, vy, om, ax=0.0)
    assert u2m == pytest.approx(0.04 * (phi_des - phi) + 0.008 * (2.5 * vx - om), rel=1e-12)


def _closed_loop_eigs(law):
    """Eigenvalues of the linearised plant with the law (analytic phidot_des) linearised too."""
    A, B, _ = jacobians(np.zeros(6), np.r_[hover_input({"m": M, "g": G, "L": L, "J": J}), 0, 0, 0],
                        {"m": M, "g": G, "L": L, "J": J})
    K = np.zeros((2, 6))
    u0 = np.array(law(0.0, 0.0, *np.zeros(6)))
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1e-7
        K[:, i] = (np.array(law(0.0, 0.0, *e)) - u0) / 1e-7
    return np.linalg.eigvals(A + B[:, :2] @ K)


def test_corrected_sign_is_stable_printed_sign_is_not():
    good = _closed_loop_eigs(PDLaw(**PAPER_GAINS, m=M, g=G, phidot_des="analytic"))
    bad = _closed_loop_eigs(PDLaw(**PAPER_GAINS, m=M, g=G, phidot_des="analytic", x_loop_sign="printed"))
    assert good.real.max() < -0.5
    assert bad.real.max() > 0.1


@pytest.mark.parametrize("kw, fragment", [({"kp1": "fast"}, "kp1: expected a number, got 'fast'"),
                                           ({"m": 0.0}, "m: must be > 0"), ({"sample_period": -1}, "sample_period"),
                                           ({"kd3": float("nan")}, "kd3: must be finite"),
                                           ({"phidot_des": "zero"}, "phidot_des: expected one of"),
                                           ({"x_loop_sign": "plus"}, "x_loop_sign: expected one of")])
def test_pd_law_rejects_bad_settings(kw, fragment):
    with pytest.raises(PDLawError, match=fragment):
        PDLaw(**kw)


def test_cascaded_pd_block_first_sample_modes():
    law = PDLaw(**PAPER_GAINS, m=M, g=G)
    state = (1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    zero = CascadedPD(law, first_sample="zero")
    zero.reset(0.0)
    assert zero.step(0.0, state) == (0.0, 0.0)
    u1, u2 = zero.step(1e-3, state)
    assert u1 == pytest.approx(M * G + 7.0) and u2 < -0.5  # the kick comes one sample later
    compute = CascadedPD(PDLaw(**PAPER_GAINS, m=M, g=G), outputs=("u1_cmd", "u2_cmd"))
    compute.reset(0.0)
    assert compute.step(0.0, state) == pytest.approx((u1, u2))
    assert compute.outputs == ("u1_cmd", "u2_cmd") and compute.sample_period == 1e-3
    with pytest.raises(ValueError, match="first_sample"):
        CascadedPD(law, first_sample="late")


def test_motor_limits():
    ml = MotorLimits(L=L, f_max=1.0)
    # inside the limits: unchanged, F1 - F2 = 2 u2 / L
    u1, u2, f1, f2 = ml.step(0.0, (1.5, 0.01))
    assert (u1, u2) == pytest.approx((1.5, 0.01), rel=1e-12)
    assert f1 + f2 == pytest.approx(1.5) and f1 - f2 == pytest.approx(2 * 0.01 / L)
    # too much thrust: both motors at f_max
    assert ml.step(0.0, (5.0, 0.0)) == pytest.approx((2.0, 0.0, 1.0, 1.0))
    # rotors cannot pull: a large moment with little thrust saturates at 0
    u1, u2, f1, f2 = ml.step(0.0, (0.2, 0.05))
    assert f2 == 0.0 and f1 == pytest.approx(min(1.0, 0.1 + 0.05 / L))
    assert u1 == pytest.approx(f1) and u2 == pytest.approx(L / 2 * f1)
    with pytest.raises(ValueError, match="f_min < f_max"):
        MotorLimits(L=L, f_max=1.0, f_min=1.0)


def test_sources_on_the_time_grid():
    h = 1e-3
    t = [n * h for n in range(1001)]
    step = Step("u1", 0.5, 2.0, before=1.0)
    vals = [step.value(x) for x in t]
    assert vals.index(2.0) == 500  # 500 * 1e-3 != 0.5 exactly, still fires at n = 500
    sine = Sine("u1", amplitude=2.0, frequency=1.0, offset=1.0)
    assert sine.value(0.25) == pytest.approx(3.0) and sine.value(0.0) == 1.0
    gust = Gust("wind_fx", 0.2, 0.4, 1.0, shape="one_minus_cosine")
    assert gust.value(0.1) == 0.0 and gust.value(0.3) == pytest.approx(1.0) and gust.value(0.4) == 0.0
    rect = Gust("wind_fx", 0.2, 0.4, 1.0)
    assert [rect.value(x) for x in (0.1999, 0.2, 0.3999, 0.4)] == [0.0, 1.0, 1.0, 0.0]
    total = Sum("wind_fx", [Constant("wind_fx", 0.5), rect])
    assert total.step(0.3, ()) == (1.5,)


def test_table_source(tmp_path):
    tab = Table("u1", [0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    assert [tab.value(x) for x in (-1.0, 0.5, 1.5, 3.0)] == pytest.approx([0.0, 0.5, 0.5, 0.0])
    held = Table("u1", [0.0, 1.0], [1.0, 2.0], interpolation="previous")
    assert [held.value(x) for x in (0.999, 1.0, 5.0)] == [1.0, 2.0, 2.0]
    f = tmp_path / "u.csv"
    f.write_text("time, u1\n0, 1\n1, 3\n")
    assert Table.from_csv(f, "u1").value(0.5) == pytest.approx(2.0)
    with pytest.raises(ScenarioError, match="no column 'u2'"):
        Table.from_csv(f, "u2")
    with pytest.raises(ScenarioError, match="cannot read"):
        Table.from_csv(tmp_path / "missing.csv", "u1")


def test_setpoint_steps_and_waypoints():
    sp = SetpointSteps([(1.0, 1.0, 0.0), (2.0, 1.0, 1.0)], initial=(0.0, 0.5))
    sp.reset(0.0)
    assert [sp.step(t, ()) for t in (0.0, 0.999, 1.0, 2.5)] == [(0.0, 0.5), (0.0, 0.5), (1.0, 0.0), (1.0, 1.0)]
    sp.reset(0.0)
    assert sp.step(0.0, ()) == (0.0, 0.5)  # reset rewinds the schedule
    wp = Waypoints([(0.0, 0.0), (1.0, 0.0)], tolerance=0.1, hold=0.5)
    wp.reset(0.0)
    assert wp.step(0.0, (0.0, 0.0)) == (0.0, 0.0)
    assert wp.step(0.4, (0.05, 0.0)) == (0.0, 0.0)  # within, but not yet held 0.5 s
    assert wp.step(0.5, (0.0, 0.0)) == (1.0, 0.0)  # held: next waypoint
    assert wp.step(9.0, (1.0, 0.0)) == (1.0, 0.0)
    assert wp.step(9.5, (1.0, 0.0)) == (1.0, 0.0)  # the last one stays
    assert wp.reached_times == [0.5, 9.5]
