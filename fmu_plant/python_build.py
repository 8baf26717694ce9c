"""Build the plant FMU with pythonfmu and complete its modelDescription.

:func:`build_fmu` runs ``pythonfmu build`` (with ``--handle-state --serialize-state``) in a
subprocess on ``fmu/quadcosim_planar_quadrotor.py`` with the dependency-free ``core/``
package staged beside it, completes the modelDescription (units, ModelStructure; see
:mod:`fmikit.fmu_archive`), makes the archive reproducible and validates it with fmpy;
any problem raises :class:`~fmikit.errors.FMUBuildError`.
:func:`build_inputs` lists every file the FMU's bytes depend on (for the stamp of
:func:`fmu_plant.build.ensure_fmu`).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from fmikit import errors as _errors
from fmikit import fmu_archive
from fmikit.fmu_archive import (
    check_fmu_path,
    complete_model_description,
    pythonfmu_build,
    pythonfmu_options,
    reproducible_archive,
    validate_or_remove,
)

from .core._generated import STATE_NAMES, UNITS

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "fmu" / "quadcosim_planar_quadrotor.py"
DEFAULT_OUT = Path("build") / "PlanarQuadrotor.fmu"
CORE_PACKAGE = "quadcosim_plantcore"
#: the error hierarchy the core raises, vendored into the FMU's core package as ``errors.py``
ERRORS_MODULE = Path(_errors.__file__)

#: the unit of every Real of the FMU: the states, inputs and parameters as fmu_plant/symbolic.py gives them (the
#: generated code), the initial states as their states, the sub-step in s
PLANT_UNITS = {**UNITS, **{s + "0": UNITS[s] for s in STATE_NAMES}, "max_substep": "s"}

#: initial unknown -> the parameters it depends on
PLANT_INITIAL_DEPENDENCIES = {s: [s + "0"] for s in STATE_NAMES}


def build_fmu(out: os.PathLike | str = DEFAULT_OUT, check: bool = True) -> Path:
    """Build the plant FMU at ``out`` (validated); return its path."""
    out = check_fmu_path(out)
    with tempfile.TemporaryDirectory(prefix="quadcosim_fmu_") as td:
        raw = pythonfmu_build(SCRIPT, {CORE_PACKAGE: stage_core(Path(td) / "core")}, Path(td) / "raw")
        reproducible_archive(
            raw, out,
            lambda md: complete_model_description(md, PLANT_UNITS, PLANT_INITIAL_DEPENDENCIES),
        )
    if check:
        validate_or_remove(out)
    return out


def core_files() -> list[Path]:
    """The files of the FMU's core package: ``core/*.py`` and the error hierarchy they import."""
    return sorted({*(HERE / "core").glob("*.py"), ERRORS_MODULE})


def stage_core(dest: Path) -> Path:
    """The plant's ``core/`` as the FMU's self-contained package at ``dest``: its modules as they are, with the
    error hierarchy they import (:data:`ERRORS_MODULE`) beside them as ``errors.py`` and their imports of it
    made relative (``from <its module> import`` -> ``from .errors import``), standard library only."""
    dest.mkdir(parents=True)
    absolute = re.compile(rb"^from " + re.escape(_errors.__name__.encode()) + rb" import ", re.M)
    for f in core_files():
        name = "errors.py" if f == ERRORS_MODULE else f.name
        (dest / name).write_bytes(absolute.sub(b"from .errors import ", f.read_bytes()))
    return dest


def build_inputs() -> list[Path]:
    """Every file that goes into the pythonfmu plant FMU (the model, its core, the builders)."""
    return [SCRIPT, *core_files(), Path(__file__), Path(fmu_archive.__file__)]


def build_options() -> dict:
    """The build settings besides the files (pythonfmu's version)."""
    return pythonfmu_options()
