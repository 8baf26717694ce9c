"""The plant FMU in a second, independent FMI master: libcosim (libcosimpy) against fmpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from cosim.interop.libcosim import LibcosimSystem, run_fmu_open_loop, to_nanoseconds  # noqa: E402
from fmikit.errors import SimulationError  # noqa: E402
from fmu_plant.core.params import PlantParams  # noqa: E402
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU  # noqa: E402

H = 1e-3
N = 2000  # 2 s


def _inputs(params):
    """A non-trivial input: thrust around hover, a small alternating moment, a gust."""
    t = np.arange(N) * H
    return {
        "u1": params.hover_thrust * (1.0 + 0.2 * np.sin(2 * math.pi * 0.7 * t)),
        "u2": 2e-5 * np.sin(2 * math.pi * 1.3 * t),
        "wind_fx": np.where(t > 1.0, 0.05, 0.0),
        "wind_fy": np.zeros(N),
        "torque_dist": np.where((t > 0.5) & (t < 0.6), 1e-5, 0.0),
    }


def _fmpy_run(fmu, inputs, start):
    params = PlantParams(m=start["m"])
    with PlantFMU(fmu, params=params, x0=[start[n + "0"] for n in PLANT_OUTPUTS]) as p:
        table = np.column_stack([inputs[n] for n in PLANT_INPUTS])
        out = np.array([p.step(table[k], k * H, H) for k in range(N)])
    return out


def test_libcosim_matches_fmpy(plant_fmu):
    start = {"m": 0.2, "x0": 0.1, "y0": -0.2, "phi0": 0.05, "vx0": 0.0, "vy0": 0.3, "omega0": -0.1}
    inputs = _inputs(PlantParams(m=start["m"]))
    ref = _fmpy_run(plant_fmu, inputs, start)
    res = run_fmu_open_loop(plant_fmu, inputs, H, PLANT_OUTPUTS, start_values=start, instance="plant")
    got = np.column_stack([res[n] for n in PLANT_OUTPUTS])
    np.testing.assert_allclose(res["time"], (np.arange(N) + 1) * H, rtol=0, atol=1e-12)
    # the trajectory moves (the comparison is not trivially between zeros)
    assert np.ptp(got[:, 0]) > 1e-3 and np.ptp(got[:, 1]) > 0.1 and np.ptp(got[:, 2]) > 1e-3
    err = np.max(np.abs(got - ref))
    assert err < 1e-9, f"libcosim vs fmpy max |difference| = {err:.3e}"


def test_libcosim_start_values_take_effect(plant_fmu):
    """The start values reach the FMU in libcosim: a lighter quadrotor climbs faster."""
    climb = {}
    for m in (0.18, 0.15):
        res = run_fmu_open_loop(plant_fmu, {"u1": [1.8] * 200}, H, ["y"], start_values={"m": m})
        climb[m] = res["y"][-1]
    assert climb[0.15] > climb[0.18] > 0.0


def test_libcosim_errors_are_clear(plant_fmu, tmp_path):
    with pytest.raises(SimulationError, match="not a whole number of nanoseconds"):
        to_nanoseconds(1e-10 / 3)
    system = LibcosimSystem.from_step_size(H)
    with pytest.raises(SimulationError, match="no such FMU"):
        system.add_fmu(tmp_path / "missing.fmu", "plant")
    system.add_fmu(plant_fmu, "plant")
    with pytest.raises(SimulationError, match="has no variable 'thrust'"):
        system.set_start("plant", {"thrust": 1.0})
    with pytest.raises(SimulationError, match="no instance named 'ctrl'"):
        system.reader("ctrl", ["u1"])
