"""The FMUs as an FMPy user meets them (docs/decisions.md, "The newcomer's path"): the default experiment shows the model, and a
refused value is seen without debug logging.

Expected values come from the physics, not from the project: with u1 = m g and phi held at
phi0 (u2 = 0, omega0 = 0), the accelerations are constant, ax = -g sin(phi0) and
ay = g (cos(phi0) - 1), so x = ax t^2 / 2 and y = ay t^2 / 2 (RK4 is exact for these).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import fmpy
import pytest

from fmikit.errors import SimulationError
from fmikit.runtime import FMUInstance
from fmu_plant.core.slave_support import STDERR_ENV

M, G = 0.18, 9.8  # Table I (the paper's plant): kg, m/s^2
STATES = ("x", "y", "phi", "vx", "vy", "omega")


def _starts(path):
    md = fmpy.read_model_description(str(path))
    return md, {v.name: v.start for v in md.modelVariables}


@pytest.mark.parametrize("kind", ["plant_fmu", "native_fmu"])
def test_default_experiment_hovers(kind, request):
    path = request.getfixturevalue(kind)
    md, start = _starts(path)
    assert float(start["u1"]) == pytest.approx(M * G, rel=1e-15)
    assert float(md.defaultExperiment.stopTime) == 5.0
    res = fmpy.simulate_fmu(str(path))  # every default: start values, default experiment
    assert res["time"][-1] == pytest.approx(5.0)
    for name in STATES:
        assert abs(res[name]).max() < 1e-9, name  # hovers at rest: no free fall


@pytest.mark.parametrize("kind", ["plant_fmu", "native_fmu"])
def test_a_tilted_default_run_drifts_and_sinks(kind, request):
    path = request.getfixturevalue(kind)
    phi0, t = 0.1, 5.0
    res = fmpy.simulate_fmu(str(path), start_values={"phi0": phi0})
    assert res["time"][-1] == pytest.approx(t)
    assert res["x"][-1] == pytest.approx(-G * math.sin(phi0) * t * t / 2, rel=1e-9)   # -12.23 m
    assert res["y"][-1] == pytest.approx(G * (math.cos(phi0) - 1) * t * t / 2, rel=1e-9)  # -0.61 m
    assert res["phi"][-1] == pytest.approx(phi0, abs=1e-12)


def _simulate_in_fresh_process(path, start_values, stop_time):
    code = ("import json, sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], start_values=json.loads(sys.argv[2]), "
            "stop_time=float(sys.argv[3])); print(len(r))")
    env = {k: v for k, v in os.environ.items() if k != STDERR_ENV}
    return subprocess.run([sys.executable, "-c", code, str(path), json.dumps(start_values), repr(stop_time)],
                          capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.parametrize("kind, values, message", [
    ("plant_fmu", {"m": -1.0}, "PlanarQuadrotor [error]: parameter m: must be > 0 kg, got -1.0; value refused"),
    ("plant_fmu", {"J": float("nan")}, "parameter J: "),
    ("pd_fmu", {"sample_period": -1.0}, "PDController [error]: parameter sample_period: must be > 0, got -1.0"),
])
def test_a_refused_value_is_seen_with_fmpy_defaults(kind, values, message, request):
    """fmpy.simulate_fmu without debug_logging: pythonfmu's wrapper drops the log, the FMU says it on stderr."""
    proc = _simulate_in_fresh_process(request.getfixturevalue(kind), values, 0.1)
    assert proc.returncode == 0, proc.stderr
    assert message in proc.stderr
    assert proc.stderr.count("[error]") == 1  # the first error only, not one per refused step
    assert proc.stdout.strip() == "2"  # fmpy still ends the run at the failed step (fmi2Discard)


def test_the_project_runtime_reads_the_log_itself(plant_fmu, capfd):
    """The project's runtime forwards the FMU log into its errors: no second copy on stderr."""
    with pytest.raises(SimulationError, match="parameter m: must be > 0 kg, got -1.0"):
        with FMUInstance(plant_fmu, "plant", inputs=("u1",), outputs=("y",), parameters={"m": -1.0}) as fmu:
            fmu.step([M * G], 0.0, 1e-3)
    assert "[error]" not in capfd.readouterr().err
    assert STDERR_ENV not in os.environ  # set only while instantiating


def test_logging_off_in_the_runtime_keeps_the_stderr_copy(plant_fmu, capfd):
    with pytest.raises(SimulationError):
        with FMUInstance(plant_fmu, "plant", inputs=("u1",), outputs=("y",), parameters={"m": -1.0},
                         logging_on=False) as fmu:
            fmu.step([M * G], 0.0, 1e-3)
    assert "plant [error]: parameter m: must be > 0 kg, got -1.0" in capfd.readouterr().err
