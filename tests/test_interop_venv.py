"""The plant FMU is self-contained: it runs in a fresh virtual environment that has only fmpy.

Neither this project nor pythonfmu is installed there; everything the model script imports
(pythonfmu's runtime part and the plant core ``quadcosim_plantcore``) travels inside the FMU's
``resources/`` folder. The test is skipped (with the reason) only when the virtual
environment cannot be created or fmpy cannot be installed from the package registry.

By default the venv is made from the interpreter running the tests; set
``QUADCOSIM_VENV_PYTHONS`` to more interpreters (separated by ``os.pathsep``) to repeat the
test with each (verified here with CPython 3.10, 3.11, 3.12 and 3.13).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from fmu_plant.core.params import PlantParams
from fmu_plant.dynamics import step as plant_step
from fmu_plant.plant_fmu import PLANT_OUTPUTS

H = 1e-3
STOP = 1.0
START = {"m": 0.2, "x0": 0.0, "y0": 1.0, "phi0": 0.02, "vx0": 0.1, "vy0": 0.0, "omega0": 0.0}

# Runs inside the fresh venv: proves the project and pythonfmu are absent, simulates with
# fmpy.simulate_fmu (the plain user path) and reports where the FMU's modules came from.
VENV_SCRIPT = textwrap.dedent(
    """
    import importlib.util, json, sys
    import numpy as np
    import fmpy
    absent = [m for m in ("pythonfmu", "fmu_plant", "quadcosim_plantcore", "cosim")
              if importlib.util.find_spec(m) is not None]
    fmu, out, h, stop, start = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), json.loads(sys.argv[5])
    n = int(round(stop / h))
    t = np.arange(n + 1) * h
    names = ("time", "u1", "u2", "wind_fx", "wind_fy", "torque_dist")
    sig = np.zeros(n + 1, dtype=[(c, float) for c in names])
    sig["time"] = t
    sig["u1"] = 0.2 * 9.8 * (1.0 + 0.3 * np.sin(3.0 * t))
    sig["u2"] = 1e-5 * np.cos(5.0 * t)
    res = fmpy.simulate_fmu(fmu, start_time=0.0, stop_time=stop, step_size=h, output_interval=h,
                            start_values=start, input=sig,
                            output=["x", "y", "phi", "vx", "vy", "omega"])
    mods = {m: getattr(sys.modules.get(m), "__file__", None) for m in ("pythonfmu", "quadcosim_plantcore")}
    json.dump({"importable_before": absent, "modules": mods, "fmpy": fmpy.__version__,
               "python": sys.version.split()[0], "prefix": sys.prefix,
               "names": list(res.dtype.names), "rows": [list(map(float, r)) for r in res]}, open(out, "w"))
    """
)


def _run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, **kw)


PYTHONS = [sys.executable] + [p for p in os.environ.get("QUADCOSIM_VENV_PYTHONS", "").split(os.pathsep) if p]


@pytest.fixture(scope="module", params=PYTHONS)
def fmpy_only_venv(request, tmp_path_factory):
    root = tmp_path_factory.mktemp("venv")
    venv = root / "fmpy-only"
    proc = _run([request.param, "-m", "venv", "--without-pip", str(venv)])  # this pip installs into it
    if proc.returncode != 0:
        pytest.skip(f"cannot create a virtual environment: {proc.stderr.strip()[-300:]}")
    py = venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    import fmpy

    # no pip bootstrapped into the venv and no .pyc compiled at install: seconds each, and the venv holds the
    # same packages (what the FMU's run imports is compiled when it is imported)
    proc = _run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-compile",
                 "--disable-pip-version-check", f"fmpy=={fmpy.__version__}"])
    if proc.returncode != 0:
        pytest.skip(f"cannot pip install fmpy into a fresh venv: {proc.stderr.strip()[-300:]}")
    return py


def test_fmu_runs_in_fresh_venv_with_only_fmpy(plant_fmu, fmpy_only_venv, tmp_path):
    out = tmp_path / "result.json"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    proc = _run([str(fmpy_only_venv), "-c", VENV_SCRIPT, str(plant_fmu), str(out), repr(H), repr(STOP),
                 json.dumps(START)], env=env, cwd=tmp_path)
    assert proc.returncode == 0, f"simulation in the fmpy-only venv failed:\n{proc.stdout}\n{proc.stderr}"
    rep = json.loads(out.read_text())
    assert rep["importable_before"] == [], f"the venv is not clean: {rep['importable_before']} importable"
    # the FMU brought its own modules: both were loaded from the extracted FMU's resources/
    for mod, path in rep["modules"].items():
        assert path is not None and f"{os.sep}resources{os.sep}" in path, f"{mod} loaded from {path!r}"
    assert rep["prefix"] != sys.prefix

    rows = np.array(rep["rows"])
    names = rep["names"]
    n = int(round(STOP / H))
    assert rows.shape == (n + 1, 7) and names[0] == "time"
    np.testing.assert_allclose(rows[:, 0], np.arange(n + 1) * H, atol=1e-12)

    # reference: the FMU's own integrator called directly with the same held inputs
    params = PlantParams(m=START["m"])
    x = np.array([START[s + "0"] for s in PLANT_OUTPUTS])
    ref = [x]
    for k in range(n):
        t = k * H
        u = (0.2 * 9.8 * (1.0 + 0.3 * np.sin(3.0 * t)), 1e-5 * np.cos(5.0 * t))
        x = plant_step(x, u, params, dt=H)
        ref.append(x)
    ref = np.array(ref)
    got = rows[:, [names.index(s) for s in PLANT_OUTPUTS]]
    assert np.ptp(got[:, 1]) > 0.1  # it really climbs
    err = np.max(np.abs(got - ref))
    assert err < 1e-9, f"fresh-venv FMU vs direct dynamics: max |difference| = {err:.3e}"
