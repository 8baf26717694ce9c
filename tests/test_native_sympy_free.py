"""Checking and using the native plant FMU does not import SymPy.

SymPy is the one definition of the equations (fmu_plant/symbolic.py); what the native FMU's check and use need
of it (the variable names) is in the module generated from it (fmu_plant/core/_generated.py), so a process that
only checks the FMU's stamp and runs it -- the sweep client, each Dask worker, ``quadcosim evaluate`` -- never
pays SymPy's import (about 0.8 s of CPU). SymPy is imported only when something is generated: the FMU's
description (its Derivatives' dependencies) at a build, and ``quadcosim codegen``. The stamp check does not import
fmpy either (it locates fmpy's FMI headers, which the stamp hashes, without importing it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e  # python processes that run the FMU; a build of it

ROOT = Path(__file__).resolve().parent.parent

#: the use path of a process that runs the native plant: the stamp check of its build, then a short run of it
USE = """
import json, sys
from fmu_plant.build import ensure_fmu
from fmu_plant import example_host, native_build, native_fmi3, native_header  # the C side's modules
path = ensure_fmu("native")
loaded_after_check = "sympy" in sys.modules
fmpy_after_check = "fmpy" in sys.modules
from cosim import run_scenario
scenario = {"name": "sympy_free", "plant": {"kind": "fmu", "fmu": "native", "integrator": "rk4"},
            "duration": 0.05, "communication_step": 0.001, "controller": {"type": "pd"},
            "setpoint": {"x": 1.0, "y": 1.0}}
result = run_scenario(scenario)
print(json.dumps({"path": str(path), "after_check": loaded_after_check, "fmpy_after_check": fmpy_after_check, "after_run": "sympy" in sys.modules,
                  "sympy_modules": sorted(m for m in sys.modules if m.split(".")[0] == "sympy")[:5],
                  "rows": len(result.time), "x_end": float(result["x"][-1])}))
"""


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory):
    """A build folder holding an up-to-date native plant FMU (built here, in this process: SymPy is loaded)."""
    from fmu_plant.build import ensure_fmu

    folder = tmp_path_factory.mktemp("sympy_free_build")
    os.chmod(folder, 0o700)
    ensure_fmu("native", folder)
    return folder


def _run(code: str, build_dir: Path) -> dict:
    env = {**os.environ, "QUADCOSIM_BUILD_DIR": str(build_dir), "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=build_dir, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_checking_and_running_the_native_fmu_does_not_import_sympy(build_dir):
    fmu = build_dir / "PlanarQuadrotorNative.fmu"
    before = fmu.stat().st_mtime_ns
    out = _run(USE, build_dir)
    assert Path(out["path"]) == fmu
    assert fmu.stat().st_mtime_ns == before, "the up-to-date FMU was rebuilt: the check path is not the one tested"
    assert not out["after_check"], f"ensure_fmu('native') on a built FMU imported {out['sympy_modules']}"
    # the stamp hashes fmpy's FMI headers: found without importing fmpy (which loads numpy, ~0.5 s of CPU)
    assert not out["fmpy_after_check"], "the stamp check of the native FMU imported fmpy"
    assert not out["after_run"], f"running the native FMU imported {out['sympy_modules']}"
    # the run did run the plant: 0.05 s at 1 ms steps, x moving towards the setpoint from rest
    assert out["rows"] >= 2 and 0.0 < out["x_end"] < 0.1


def test_the_builders_names_are_the_symbolic_models(build_dir):
    """The names the native builders take from the generated module are fmu_plant/symbolic.py's (one source;
    ``quadcosim codegen --check`` keeps the generated module current)."""
    from fmu_plant import native_build, native_header, symbolic

    assert native_header.STATE_NAMES == native_build.STATE_NAMES == symbolic.STATE_NAMES
    assert native_header.INPUT_NAMES == symbolic.INPUT_NAMES and native_header.PARAM_NAMES == symbolic.PARAM_NAMES


def test_a_build_still_reads_the_dependencies_off_the_symbolic_jacobians():
    """Building a description is what imports SymPy (in a fresh process): the ModelStructure's dependencies."""
    code = ("import json, sys\nfrom fmu_plant.native_build import derivative_dependencies\n"
            "assert 'sympy' not in sys.modules\n"
            "deps = dict(derivative_dependencies())\n"
            "print(json.dumps(['sympy' in sys.modules, deps['vx'], deps['omega']]))")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    loaded, vx, omega = json.loads(proc.stdout.strip())
    assert loaded
    assert vx == ["phi", "u1", "wind_fx"]  # d(vx)/dt = (-u1 sin(phi) + wind_fx) / m
    assert omega == ["u2", "torque_dist"]  # d(omega)/dt = (u2 + torque_dist) / J
