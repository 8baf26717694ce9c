"""The FMU infrastructure below the plant: what the plant FMU vendors from it, and the names both sides share."""

from __future__ import annotations

import subprocess
import sys

from fmu_plant import python_build


def test_core_stage_is_the_core_with_its_errors_vendored(tmp_path):
    """The FMU's core package is core/*.py byte for byte but for the import of the error hierarchy, made
    relative, and that hierarchy's own file beside it: the FMU's bytes do not depend on where it lives."""
    stage = python_build.stage_core(tmp_path / "core")
    staged = {p.name: p.read_bytes() for p in stage.iterdir()}
    sources = {("errors.py" if f == python_build.ERRORS_MODULE else f.name): f.read_bytes()
               for f in python_build.core_files()}
    assert sorted(staged) == sorted(sources)
    assert "errors.py" in staged and staged["errors.py"] == python_build.ERRORS_MODULE.read_bytes()
    absolute = f"from {python_build._errors.__name__} import ".encode()
    for name, data in staged.items():
        assert absolute not in data, name
        src = sources[name].splitlines()
        out = data.splitlines()
        assert len(src) == len(out), name
        changed = [(a, b) for a, b in zip(src, out) if a != b]
        assert all(a.startswith(absolute) and b.startswith(b"from .errors import ") for a, b in changed), name


def test_core_stage_imports_with_the_standard_library_only(tmp_path):
    """The staged package runs in an interpreter that sees nothing of this project (as inside the FMU)."""
    python_build.stage_core(tmp_path / python_build.CORE_PACKAGE)
    code = (f"import sys; sys.path[:] = [p for p in sys.path if 'site-packages' not in p and p != '']; "
            f"sys.path.insert(0, {str(tmp_path)!r}); import {python_build.CORE_PACKAGE} as c; "
            "p = c.PlantParams(); print(issubclass(c.PlantParameterError, c.QuadcosimError), p.m > 0, "
            "sorted(m for m in sys.modules if m.split('.')[0] in ('fmu_plant', 'fmikit', 'cosim')))")
    out = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         check=True).stdout.split()
    assert out == ["True", "True", "[]"]


def test_the_stderr_switch_has_one_name_on_both_sides():
    """The host sets the variable the project's pythonfmu slaves read (slave_support travels inside the FMUs
    with the standard library only, so it spells the name itself)."""
    from fmikit.runtime import STDERR_ENV as HOST_SIDE
    from fmu_plant.core.slave_support import STDERR_ENV

    assert HOST_SIDE == STDERR_ENV


MOVED = ("archive", "arguments", "cross", "fmi3_slave", "fmu_archive", "fmu_loading", "instance_pool", "locations",
         "out_paths", "runtime", "runtime_guard", "stamp", "trust")


def test_the_infrastructure_has_one_home():
    """The FMU infrastructure lives in fmikit only: no module at its old paths forwards to it."""
    import importlib.util

    for name in MOVED:
        assert importlib.util.find_spec(f"fmikit.{name}") is not None, name
        assert importlib.util.find_spec(f"fmu_plant.{name}") is None, f"fmu_plant.{name} is back"
    assert importlib.util.find_spec("fmu_plant.core.errors") is None
    for name in ("keypath", "scenario_errors"):
        assert importlib.util.find_spec(f"cosim.{name}") is None, f"cosim.{name} is back"


def test_the_plant_names_stay_with_the_plant():
    """fmikit.runtime knows no model: the quadrotor's exchanged variables are fmu_plant.plant_fmu's, from the
    generated code."""
    import fmikit.runtime as runtime
    from fmu_plant.core import _generated
    from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU

    assert PLANT_INPUTS == _generated.INPUT_NAMES and PLANT_OUTPUTS == _generated.STATE_NAMES
    assert issubclass(PlantFMU, runtime.FMUInstance)
    assert not any(hasattr(runtime, n) for n in ("PlantFMU", "PLANT_INPUTS", "PLANT_OUTPUTS", "plant_parameters"))
