"""The plant model, its parameters and the pythonfmu FMU."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_plant import PlantParameterError, PlantParams, SimulationError, dynamics, step
from fmu_plant.core.integrators import integrate, substeps
from fmu_plant.plant_fmu import PlantFMU

P = PlantParams()
DT = 1e-3


def test_params_defaults_are_the_papers():
    assert (P.m, P.g, P.L, P.J) == (0.18, 9.8, 0.086, 2.5e-4)
    assert PlantParams.paper_mode().g == 9.81
    assert P.hover_thrust == pytest.approx(0.18 * 9.8, rel=1e-15)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [({"m": 0.0}, "m: must be > 0"), ({"m": -1}, "m: must be > 0"), ({"J": float("nan")}, "J: must be finite"),
     ({"L": float("inf")}, "L: must be finite"), ({"g": -9.8}, "g: must be >= 0"), ({"m": "heavy"}, "m: expected a number")],
)
def test_params_reject_bad_values(kwargs, fragment):
    with pytest.raises(PlantParameterError, match=fragment):
        PlantParams(**kwargs)
    with pytest.raises(ValueError):  # rooted in a built-in
        PlantParams(**kwargs)


def test_params_frozen_and_mapping():
    with pytest.raises(AttributeError):
        P.m = 1.0  # type: ignore[misc]
    assert PlantParams.from_mapping({"m": 0.2}).m == 0.2
    with pytest.raises(PlantParameterError, match="unknown plant parameter"):
        PlantParams.from_mapping({"mass": 0.2})


def test_dynamics_equations_with_disturbances():
    x = [0.3, -1.0, 0.4, 0.1, 0.2, -0.5]
    u = [2.0, 0.01, 0.05, -0.03, 1e-4]
    d = dynamics(0.0, x, u, P)
    np.testing.assert_allclose(d[:3], [0.1, 0.2, -0.5])
    assert d[3] == pytest.approx((-2.0 * math.sin(0.4) + 0.05) / 0.18, rel=1e-14)
    assert d[4] == pytest.approx(-9.8 + (2.0 * math.cos(0.4) - 0.03) / 0.18, rel=1e-14)
    assert d[5] == pytest.approx((0.01 + 1e-4) / 2.5e-4, rel=1e-14)
    # two-input form means no disturbances; hover is an equilibrium, phi is not wrapped
    np.testing.assert_array_equal(dynamics(0, [0, 0, 0, 0, 0, 0], [P.m * P.g, 0.0], P), np.zeros(6))
    assert dynamics(0, [0, 0, 7.0, 0, 0, 0], [1.0, 0], P)[3] == pytest.approx(-math.sin(7.0) / P.m)


def test_generated_code_is_current():
    from fmu_plant.codegen import write

    assert write(check=True) == [], "run `quadcosim codegen`"


def test_substeps_rule():
    assert substeps(1e-3, 1e-3) == 1
    assert substeps(1e-2, 1e-3) == 10
    assert substeps(1.5e-3, 1e-3) == 2
    with pytest.raises(PlantParameterError):
        substeps(1e-3, 0.0)


# ----------------------------------------------------------------------------- FMU
def test_fmu_validates(plant_fmu):
    from fmpy.validation import validate_fmu

    assert not validate_fmu(str(plant_fmu))


def test_model_description_is_complete(plant_fmu):
    with zipfile.ZipFile(plant_fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUstate") == "true" and cs.get("canSerializeFMUstate") == "true"
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    assert {"m", "rad", "s", "N", "N.m", "kg", "kg.m2", "m/s", "rad/s"} <= units
    names = {}
    for sv in root.find("ModelVariables"):
        names[sv.get("name")] = sv
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, sv.get("name")
    expected = {"u1": "input", "u2": "input", "wind_fx": "input", "wind_fy": "input", "torque_dist": "input",
                "x": "output", "y": "output", "phi": "output", "vx": "output", "vy": "output", "omega": "output",
                "m": "parameter", "g": "parameter", "L": "parameter", "J": "parameter", "x0": "parameter",
                "y0": "parameter", "phi0": "parameter", "vx0": "parameter", "vy0": "parameter",
                "omega0": "parameter", "max_substep": "parameter", "integrator": "parameter"}
    assert {n: sv.get("causality") for n, sv in names.items()} == expected
    ms = root.find("ModelStructure")
    assert len(ms.find("Outputs")) == 6 and len(ms.find("InitialUnknowns")) == 6
    assert root.find("DefaultExperiment").get("stepSize") == "0.001"


def test_build_is_reproducible(plant_fmu, tmp_path):
    from fmu_plant.build import sha256
    from fmu_plant.python_build import build_fmu

    assert sha256(build_fmu(tmp_path / "again.fmu")) == sha256(plant_fmu)


def _inputs(t):
    """A non-trivial held input: thrust near hover plus a small moment."""
    return [P.m * P.g * (1.0 + 0.05 * math.sin(1.3 * t)), 2e-5 * math.sin(0.7 * t), 0.0, 0.0, 0.0]


def _run_fmu(fmu, n, h=DT, x0=None, **kw):
    xs = []
    for k in range(n):
        t = k * h
        xs.append(fmu.step(_inputs(t), t, h))
    return np.array(xs)


@pytest.mark.e2e  # a whole PPO training / every paper scenario / long runs: not the inner loop
def test_fmu_matches_solve_ivp_and_direct_dynamics(plant_fmu):
    n = 10_000  # 10 s at 1 ms
    with PlantFMU(plant_fmu, params=P) as fmu:
        traj = _run_fmu(fmu, n)
    # independent high-accuracy reference: solve_ivp per held-input interval
    x = np.zeros(6)
    ref = np.empty((n, 6))
    direct = np.empty((n, 6))
    s = (0.0,) * 6
    for k in range(n):
        u = _inputs(k * DT)
        sol = solve_ivp(lambda t, z, u=u: dynamics(t, z, u, P), (k * DT, (k + 1) * DT), x,
                        method="DOP853", rtol=1e-12, atol=1e-14)
        x = sol.y[:, -1]
        ref[k] = x
        s = integrate(s, u, P.as_tuple(), DT, 1e-3, "rk4")
        direct[k] = s
    assert np.abs(traj[:, :2] - ref[:, :2]).max() < 1e-6  # position error, m
    assert np.abs(traj - ref).max() < 1e-5
    assert np.abs(traj[:, 2]).max() > 0.1 and np.abs(traj[:, 0]).max() > 0.1  # the input is not trivial
    np.testing.assert_array_equal(traj, direct)  # the FMU is the same pure function stepped


def test_fmu_euler_and_substeps_and_variable_steps(plant_fmu):
    u = [1.9, 1e-4, 0.01, -0.02, 1e-6]
    with PlantFMU(plant_fmu, params=P, integrator="euler") as fmu:
        y = fmu.step(u, 0.0, DT)
    np.testing.assert_array_equal(y, step(np.zeros(6), u, P, DT, method="euler"))
    # a 10 ms step is ten 1 ms RK4 sub-steps
    with PlantFMU(plant_fmu, params=P) as fmu:
        y = fmu.step(u, 0.0, 0.01)
    ref = (0.0,) * 6
    for _ in range(10):
        ref = integrate(ref, u, P.as_tuple(), 0.001, 1.0, "rk4")
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-15)
    # variable communication steps
    rng = np.random.default_rng(1)
    hs = rng.uniform(1e-4, 5e-3, 200)
    with PlantFMU(plant_fmu, params=P, max_substep=5e-4) as fmu:
        t, s = 0.0, (0.0,) * 6
        for h in hs:
            y = fmu.step(u, t, h)
            s = integrate(s, u, P.as_tuple(), h, 5e-4, "rk4")
            t += h
        np.testing.assert_array_equal(y, s)


def test_initial_state_parameters(plant_fmu):
    x0 = [0.5, 1.0, -0.3, 0.2, -0.1, 0.05]
    with PlantFMU(plant_fmu, x0=x0) as fmu:
        assert fmu.outputs() == x0


def test_fmu_state_save_restore_and_serialise(plant_fmu):
    with PlantFMU(plant_fmu, params=P) as fmu:
        _run_fmu(fmu, 300)
        saved = fmu.get_state()
        blob = fmu.serialize_state(saved)
        a = np.array([fmu.step(_inputs(0.3 + k * DT), 0.3 + k * DT, DT) for k in range(500)])
        fmu.set_state(saved)
        b = np.array([fmu.step(_inputs(0.3 + k * DT), 0.3 + k * DT, DT) for k in range(500)])
        np.testing.assert_array_equal(a, b)
        fmu.free_state(saved)
        restored = fmu.deserialize_state(blob)
        fmu.set_state(restored)
        c = np.array([fmu.step(_inputs(0.3 + k * DT), 0.3 + k * DT, DT) for k in range(500)])
        np.testing.assert_array_equal(a, c)
    with PlantFMU(plant_fmu, params=P, instance_name="other") as other:  # state moves between instances
        other.set_state(other.deserialize_state(blob))
        d = np.array([other.step(_inputs(0.3 + k * DT), 0.3 + k * DT, DT) for k in range(500)])
        np.testing.assert_array_equal(a, d)


def test_two_instances_independent_and_mass_matters(plant_fmu):
    u = [2.0, 0.0, 0.0, 0.0, 0.0]
    with PlantFMU(plant_fmu, params=P, instance_name="heavy") as heavy, \
            PlantFMU(plant_fmu, params=P.replace(m=0.12), instance_name="light") as light:
        for k in range(1000):
            yh = heavy.step(u, k * DT, DT)
            yl = light.step(u, k * DT, DT)
        # after 1 s: y = (u1/m - g) t^2 / 2
        assert yh[1] == pytest.approx((2.0 / 0.18 - 9.8) / 2, rel=1e-9)
        assert yl[1] == pytest.approx((2.0 / 0.12 - 9.8) / 2, rel=1e-9)
        assert yl[1] > yh[1]


def test_reset_reinitialises(plant_fmu):
    with PlantFMU(plant_fmu, params=P) as fmu:
        _run_fmu(fmu, 100)
        fmu.reset({"y0": 2.0, "m": 0.2})
        assert fmu.outputs() == [0.0, 2.0, 0.0, 0.0, 0.0, 0.0]
        assert fmu.get(["m"]) == [0.2]


@pytest.mark.parametrize(
    "name, value, fragment",
    [("m", -1.0, "m: must be > 0 kg, got -1.0"), ("J", 0.0, "J: must be > 0 kg.m2, got 0.0"),
     ("m", float("nan"), "m: must be finite"), ("u1", float("nan"), "input u1 = nan"),
     ("u2", float("inf"), "input u2 = inf"), ("wind_fx", float("-inf"), "input wind_fx = -inf"),
     # fixed parameters: refused after initialisation whatever the value (FMI 2.0; bad values before it: below)
     ("max_substep", 0.0, "max_substep is fixed"), ("integrator", "rk45", "integrator is fixed")],
)
def test_bad_values_give_error_status_with_message(plant_fmu, name, value, fragment):
    fmu = PlantFMU(plant_fmu, params=P, instance_name=f"bad_{name}")
    try:
        fmu.set({name: value})  # refused and logged with status ERROR ...
        assert any(st == "ERROR" and fragment in msg for st, _, msg in fmu.log), fmu.log
        with pytest.raises(SimulationError, match="fmi2DoStep returned DISCARD") as e:
            fmu.step([1.0, 0.0, 0.0, 0.0, 0.0], 0.0, DT)  # ... and the next step fails
        assert fragment in str(e.value)
    finally:
        fmu.close()  # the instance can still be freed


def test_non_finite_state_is_an_error(plant_fmu):
    with PlantFMU(plant_fmu, params=P) as fmu:
        with pytest.raises(SimulationError, match=r"state \w+ became non-finite") as e:
            fmu.step([1e308, 0.0, 0.0, 0.0, 0.0], 0.0, 1.0)
        assert e.value.time == 0.0
        assert all(math.isfinite(v) for v in fmu.outputs())  # kept at its last finite value
        with pytest.raises(SimulationError, match="stays failed"):
            fmu.step([1.0, 0.0, 0.0, 0.0, 0.0], 1.0, DT)
        fmu.reset()
        assert fmu.step([P.m * P.g, 0, 0, 0, 0], 0.0, DT) == [0.0] * 6
