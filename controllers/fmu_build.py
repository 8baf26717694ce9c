"""Build the cascaded PD controller as an FMI 2.0 co-simulation FMU (pythonfmu).

The FMU runs the in-process block's own code: ``controllers/base.py``, ``pd.py`` and
``pd_law.py`` (standard library only, relative imports) are copied verbatim into the FMU's
resources as the package ``quadcosim_pdcore``, beside the model script
``controllers/fmu/quadcosim_pd_controller.py``. The modelDescription is completed (units,
ModelStructure) and the archive made reproducible with the shared helpers of
:mod:`fmikit.fmu_archive`, then validated with fmpy; any problem raises :class:`FMUBuildError`.
:func:`ensure_pd_fmu` rebuilds it through :func:`fmikit.stamp.ensure_built` when its inputs change.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from fmikit import fmu_archive
from fmikit.fmu_archive import (
    check_fmu_path,
    complete_model_description,
    pythonfmu_build,
    pythonfmu_options,
    reproducible_archive,
    validate_or_remove,
)
from fmikit.stamp import ensure_built

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "fmu" / "quadcosim_pd_controller.py"
PACKAGE = "quadcosim_pdcore"
#: the modules of this package that travel inside the FMU (verbatim)
PACKAGE_MODULES = ("base.py", "pd.py", "pd_law.py")
#: the pythonfmu slave helpers shared with the plant FMU (verbatim)
SLAVE_SUPPORT = HERE.parent / "fmu_plant" / "core" / "slave_support.py"
DEFAULT_OUT = Path("build") / "PDController.fmu"

PD_UNITS = {
    "x_des": "m", "y_des": "m", "x": "m", "y": "m", "phi": "rad", "vx": "m/s", "vy": "m/s", "omega": "rad/s",
    "u1": "N", "u2": "N.m",
    "kp1": "N/m", "kd1": "N.s/m", "kp2": "rad/m", "kd2": "rad.s/m", "kp3": "N.m/rad", "kd3": "N.m.s/rad",
    "m": "kg", "g": "m/s2", "sample_period": "s",
}

_INIT = ('"""Copies of controllers/{base,pd,pd_law}.py and fmu_plant/core/slave_support.py made by '
         'controllers/fmu_build.py (do not edit)."""\n')


def _stage_package(dest: Path) -> Path:
    pkg = dest / PACKAGE
    pkg.mkdir()
    (pkg / "__init__.py").write_text(_INIT)
    for name in PACKAGE_MODULES:
        (pkg / name).write_bytes((HERE / name).read_bytes())
    (pkg / SLAVE_SUPPORT.name).write_bytes(SLAVE_SUPPORT.read_bytes())
    return pkg


def build_pd_fmu(out: os.PathLike | str = DEFAULT_OUT, check: bool = True) -> Path:
    """Build the PD controller FMU at ``out`` (validated); return its path."""
    out = check_fmu_path(out, "PD FMU output")
    with tempfile.TemporaryDirectory(prefix="quadcosim_pdfmu_") as td:
        td = Path(td)
        pkg = _stage_package(td)
        raw = pythonfmu_build(SCRIPT, {PACKAGE: pkg}, td / "raw")
        reproducible_archive(raw, out, lambda md: complete_model_description(md, PD_UNITS, {}))
    if check:
        validate_or_remove(out, "PD controller FMU")
    return out


def build_inputs() -> list[Path]:
    """Every file that goes into the PD controller FMU (the model, the block code, the builders)."""
    return [SCRIPT, *(HERE / n for n in PACKAGE_MODULES), SLAVE_SUPPORT, Path(__file__), Path(fmu_archive.__file__)]


def ensure_pd_fmu(build_dir: os.PathLike | str | None = None) -> Path:
    """Path of an up-to-date PD controller FMU in ``build_dir`` (default
    :func:`fmikit.locations.default_build_dir`), (re)built when its sources changed."""
    if build_dir is None:
        from fmikit.locations import default_build_dir

        build_dir = default_build_dir()
    return ensure_built(Path(build_dir) / DEFAULT_OUT.name, build_inputs(), build_pd_fmu, pythonfmu_options())
