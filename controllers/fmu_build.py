"""Build the cascaded PD controller as an FMI 2.0 co-simulation FMU (pythonfmu).

The FMU runs the in-process block's own code: ``controllers/base.py``, ``pd.py`` and
``pd_law.py`` (standard library only, relative imports) are copied verbatim into the FMU's
resources as the package ``quadcosim_pdcore``, beside the model script
``controllers/fmu/quadcosim_pd_controller.py``. The modelDescription is completed (units,
ModelStructure) and the archive made reproducible with the plant builder's helpers, then
validated with fmpy; any problem raises :class:`FMUBuildError`.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from fmu_plant.build import (
    complete_model_description,
    pythonfmu_build,
    reproducible_archive,
    validate_or_remove,
)
from fmu_plant.core.errors import FMUBuildError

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
    out = Path(out)
    if out.suffix != ".fmu":
        raise FMUBuildError(f"PD FMU output must name a .fmu file, got {str(out)!r}")
    with tempfile.TemporaryDirectory(prefix="quadcosim_pdfmu_") as td:
        td = Path(td)
        pkg = _stage_package(td)
        raw = pythonfmu_build(SCRIPT, {PACKAGE: pkg}, td / "raw")
        reproducible_archive(raw, out, lambda md: complete_model_description(md, PD_UNITS, {}))
    if check:
        validate_or_remove(out, "PD controller FMU")
    return out


def pd_source_digest() -> str:
    """Hash of every source file that goes into the PD controller FMU."""
    import fmu_plant.build as plant_build

    h = hashlib.sha256()
    for f in (SCRIPT, *(HERE / n for n in PACKAGE_MODULES), SLAVE_SUPPORT, Path(__file__),
              Path(plant_build.__file__)):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def ensure_pd_fmu(build_dir: os.PathLike | str = "build") -> Path:
    """Path of an up-to-date PD controller FMU in ``build_dir``, (re)built when its sources changed."""
    path = Path(build_dir) / DEFAULT_OUT.name
    stamp = path.with_name(path.name + ".src-sha256")
    digest = pd_source_digest()
    if not (path.exists() and stamp.exists() and stamp.read_text().strip() == digest):
        build_pd_fmu(path)
        tmp = stamp.with_name(stamp.name + ".tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)
    return path
