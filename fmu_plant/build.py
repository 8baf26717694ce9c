"""The plant FMUs in a build folder, built when missing or stale.

:func:`ensure_fmu` returns an up-to-date plant FMU of each kind: ``python`` (pythonfmu,
:mod:`fmu_plant.python_build`), ``native`` (C, :mod:`fmu_plant.native_build`) or ``native-fmi3``
(the same C as FMI 3.0, :mod:`fmu_plant.native_fmi3`), each
(re)built through :func:`fmu_plant.stamp.ensure_built` when the digest of its inputs no
longer matches the ``.src-sha256`` stamp beside it. :func:`sha256` is the checksum results
record of the FMU they ran.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from .core.errors import FMUBuildError
from .stamp import ensure_built

#: FMU file name in the build folder of each kind
FMU_NAMES = {"python": "PlanarQuadrotor.fmu", "native": "PlanarQuadrotorNative.fmu",
             "native-fmi3": "PlanarQuadrotorNative3.fmu"}


def sha256(path: os.PathLike | str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def ensure_fmu(kind: str = "python", build_dir: os.PathLike | str | None = None) -> Path:
    """Path of an up-to-date plant FMU of ``kind`` ('python' or 'native') in ``build_dir``
    (default :func:`fmu_plant.locations.default_build_dir`), building it if missing or built from other sources."""
    if build_dir is None:
        from .locations import default_build_dir

        build_dir = default_build_dir()
    if kind == "python":
        from .python_build import build_fmu as build
        from .python_build import build_inputs, build_options
    elif kind == "native":
        from .native_build import build_inputs, build_options
        from .native_build import build_native_fmu as build
    elif kind == "native-fmi3":
        from .native_fmi3 import build_inputs, build_options
        from .native_fmi3 import build_native_fmi3_fmu as build
    else:
        raise FMUBuildError(f"fmu: expected 'python', 'native' or 'native-fmi3', got {kind!r}")
    return ensure_built(Path(build_dir) / FMU_NAMES[kind], build_inputs(), build, build_options())
