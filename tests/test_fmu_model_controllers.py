"""LQR and MPC designed on A, B linearised from the plant FMU (``controller.model.linearization: fmu``).

Tolerances, from the physics of the hover model and cosim.controller_model's step sizes:

* pythonfmu FMU (central differences, eps = FD_EPS = 1e-4): at hover the only nonlinearity a
  perturbation meets is vx' = -u1 sin(phi) / m, whose central difference is g sin(eps)/eps =
  g (1 - eps^2/6): A[vx, phi] is off by g eps^2 / 6 = 1.6e-8; every other entry depends linearly on
  its perturbation (rounding only: machine eps |y| / (eps h) of about 1e-10 per unit). The relative
  model error is eps^2 / 6 = 1.7e-9; the LQR gains and the closed-loop trajectories move in proportion.
* native FMU (directional derivatives): the C Jacobians generated from the same sympy model: equal to
  rounding (1e-12).
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.lqr import LQR, lqr_design
from controllers.mpc import MPC
from cosim.blocks import build_blocks
from cosim.controller_model import FD_EPS, fmu_hover_model
from cosim.master import run_scenario
from cosim.scenario import check_scenario, load_scenario
from fmikit.errors import ScenarioError
from fmu_plant.core.params import PlantParams

M, G, J = 0.18, 9.8, 0.00025
A_ERR = G * FD_EPS**2 / 6  # the central difference of sin(phi) at phi = 0
REL_ERR = FD_EPS**2 / 6
LQR_STEP = "scenarios/controllers/lqr_step_xy.yaml"
MPC_STEP = "scenarios/controllers/mpc_step_xy.yaml"


def hand_model(m=M, g=G, J=J):
    """The hover model written from Eqs. 8-10 (corrected): x'' = -g phi, y'' = u1/m - g, phi'' = u2/J."""
    A = np.zeros((6, 6))
    A[0, 3] = A[1, 4] = A[2, 5] = 1.0
    A[3, 2] = -g
    B = np.zeros((6, 2))
    B[4, 0] = 1.0 / m
    B[5, 1] = 1.0 / J
    return A, B


def _rel(K, K_ref):
    """Largest difference relative to the largest gain of its row."""
    return float(np.max(np.abs(K - K_ref) / np.abs(K_ref).max(axis=1, keepdims=True)))


def test_fmu_models_equal_the_analytic_hover_model(plant_fmu, native_fmu):
    A0, B0 = hand_model()
    A, B, info = fmu_hover_model(plant_fmu, PlantParams())
    assert info["method"].startswith("central differences") and info["eps"] == FD_EPS
    assert np.max(np.abs(A - A0)) <= 1.5 * A_ERR
    assert abs(A[3, 2] - A0[3, 2]) == pytest.approx(A_ERR, rel=0.2)  # the truncation is what is left
    np.testing.assert_allclose(B, B0, rtol=1e-9, atol=1e-9)
    An, Bn, info = fmu_hover_model(native_fmu, PlantParams())
    assert info["method"].startswith("directional derivatives")
    assert np.max(np.abs(An - A0)) <= 1e-12 and np.max(np.abs(Bn - B0)) <= 1e-12 * np.max(B0)


@pytest.mark.parametrize("T, integral", [(0.001, True), (0.02, False)])
def test_lqr_gain_from_the_fmu_model_equals_the_analytic_gain(plant_fmu, T, integral):
    A, B, _ = fmu_hover_model(plant_fmu, PlantParams())
    K_fmu = lqr_design(PlantParams(), T, integral=integral, A=A, B=B)[0]
    K_ref = lqr_design(PlantParams(), T, integral=integral, A=hand_model()[0], B=hand_model()[1])[0]
    assert _rel(K_fmu, K_ref) <= 10 * REL_ERR


@pytest.mark.parametrize("path", [LQR_STEP, MPC_STEP])
def test_step_xy_with_the_fmu_model_matches_the_analytic_run(plant_fmu, path):
    sc = load_scenario(path)
    analytic = run_scenario(sc, fmu_path=plant_fmu)
    fmu = run_scenario(sc.with_changes({"controller.model.linearization": "fmu"}), fmu_path=plant_fmu)
    (name, info), = fmu.metadata["controller_model"].items()
    assert info["linearization"] == "fmu" and info["fmu"] == str(plant_fmu) and info["h"] == 1e-2
    assert analytic.metadata["controller_model"][name]["linearization"] == "analytic"
    # a 1.7e-9 relative model error: the unit step's trajectories agree far below 1e-7 (m, rad, N, N m)
    for s in ("x", "y", "phi", "u1", "u2"):
        assert np.max(np.abs(np.subtract(fmu[s], analytic[s]))) <= 1e-7, s
    assert abs(fmu["x"][-1] - 1.0) < 0.02 and abs(fmu["y"][-1] - 1.0) < 0.02  # and it does reach the goal


def test_native_plant_gives_the_analytic_blocks(native_fmu):
    sc = load_scenario(MPC_STEP).with_changes({"plant.fmu": "native", "controller.model.linearization": "fmu"})
    mpc = build_blocks(sc, plant_fmu=native_fmu)[-2]
    assert isinstance(mpc, MPC) and mpc.model_info["method"].startswith("directional derivatives")
    ref = MPC(PlantParams(), 0.02, 20, A=hand_model()[0], B=hand_model()[1])
    np.testing.assert_allclose(mpc.Ad, ref.Ad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(mpc.Bd, ref.Bd, rtol=1e-12, atol=1e-15)


def test_the_fmu_model_uses_the_plants_mass(plant_fmu):
    """Plant m + 30 %, the controller assuming the nominal m (its feed-forward): the FMU's B has the
    plant's 1 / m, so the altitude gains are those of the heavy plant, not the nominal analytic ones."""
    heavy = PlantParams(m=1.3 * M)
    sc = load_scenario(LQR_STEP).with_changes({"plant.params.m": 1.3 * M, "controller.model.m": M,
                                               "controller.model.linearization": "fmu"})
    lqr = next(b for b in build_blocks(sc, plant_fmu=plant_fmu) if isinstance(b, LQR))
    assert lqr.model_info["params"]["m"] == pytest.approx(1.3 * M)
    assert lqr.u_hover[0] == pytest.approx(M * G)  # the feed-forward is the controller's assumption
    K_heavy = lqr_design(heavy, 0.001, sc.controller.Q, sc.controller.R, True, *hand_model(m=1.3 * M))[0]
    assert _rel(lqr.K, K_heavy) <= 10 * REL_ERR
    K_nominal = LQR(PlantParams(), 0.001, sc.controller.Q, sc.controller.R, integral=True).K
    assert lqr.K[0, 4] / K_nominal[0, 4] > 1.05  # a heavier plant: more thrust per m/s of climb rate
    assert lqr.K[1] == pytest.approx(K_nominal[1], rel=10 * REL_ERR, abs=1e-12)  # x, phi: m is not in them


def test_bad_linearization_values_are_reported_with_the_other_problems():
    base = {"name": "t", "duration": 1.0, "setpoint": {"x": 1.0, "y": 1.0}}
    problems = check_scenario({**base, "controller": {"type": "lqr", "model": {"linearization": "magic"},
                                                      "R": [1.0]}})
    assert any(p.startswith("controller.model.linearization:") and "magic" in p for p in problems), problems
    assert any(p.startswith("controller.R:") for p in problems), problems
    with pytest.raises(ScenarioError) as e:
        load_scenario({**base, "controller": {"type": "mpc", "horizon": 0, "model": {"linearization": "magic"}}})
    assert {p.split(":")[0] for p in e.value.problems} == {"controller.model.linearization", "controller.horizon"}
    problems = check_scenario({**base, "plant": {"kind": "linear"},
                               "controller": {"type": "mpc", "model": {"linearization": "fmu", "J": 3e-4}}})
    assert problems == [
        "controller.model.linearization: 'fmu' linearises the plant FMU, but plant.kind is 'linear'",
        "controller.model.J: not used with linearization 'fmu' (A and B are the plant FMU's, at plant.params.J); "
        "remove it or use linearization 'analytic'"]
    problems = check_scenario({**base, "controller": {"type": "pd", "model": {"linearization": "fmu"}}})
    assert problems and problems[0].startswith("controller.model.linearization: unknown key"), problems


def test_default_stays_the_analytic_design():
    sc = load_scenario(LQR_STEP)
    assert sc.controller.model.linearization == "analytic"
    lqr = next(b for b in build_blocks(sc) if isinstance(b, LQR))
    ref = LQR(PlantParams(), 0.001, sc.controller.Q, sc.controller.R, integral=True)
    np.testing.assert_array_equal(lqr.K, ref.K)  # the same computation: bit for bit
    assert lqr.model_info["linearization"] == "analytic"
