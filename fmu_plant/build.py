"""The plant FMUs in a build folder, built when missing or stale.

:func:`ensure_fmu` returns an up-to-date plant FMU of each kind: ``python`` (pythonfmu,
:mod:`fmu_plant.python_build`), ``native`` (C, :mod:`fmu_plant.native_build`) or ``native-fmi3``
(the same C as FMI 3.0, :mod:`fmu_plant.native_fmi3`), each
(re)built through :func:`fmikit.stamp.ensure_built` when the digest of its inputs no
longer matches the ``.src-sha256`` stamp beside it. :func:`sha256` is the checksum results
record of the FMU they ran.
"""

from __future__ import annotations

import os
from pathlib import Path

from fmikit.errors import FMUBuildError
from fmikit.stamp import build_on_purpose, ensure_built, file_sha256

#: FMU file name in the build folder of each kind
FMU_NAMES = {"python": "PlanarQuadrotor.fmu", "native": "PlanarQuadrotorNative.fmu",
             "native-fmi3": "PlanarQuadrotorNative3.fmu"}


#: the checksum results record of the FMU they ran
sha256 = file_sha256


def _builder(kind: str):
    """(build function, inputs, options) of the plant FMU of ``kind``."""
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
    return build, build_inputs(), build_options()


def ensure_fmu(kind: str = "python", build_dir: os.PathLike | str | None = None, platforms=None) -> Path:
    """Path of an up-to-date plant FMU of ``kind`` ('python' or 'native') in ``build_dir``
    (default :func:`fmikit.locations.default_build_dir`), building it if missing, built from other sources,
    or not the bytes recorded at its build; refused in a folder another user can write."""
    if build_dir is None:
        from fmikit.locations import default_build_dir

        build_dir = default_build_dir()
    build, inputs, options = _builder(kind)
    if platforms is not None:  # a native FMU with a binary per platform (fmikit.cross), in its own folder
        from fmikit.cross import with_platforms

        build, options, build_dir = with_platforms(build, options, platforms, build_dir)
    return ensure_built(Path(build_dir) / FMU_NAMES[kind], inputs, build, options, what="plant FMU")


def build_fmu_now(kind: str, out: os.PathLike | str | None = None, platforms: str | None = None) -> Path:
    """Build the plant FMU of ``kind`` now (``quadcosim build-fmu``): at ``out``, or by default in the build
    folder the runs use, stamped so that they use it; a native FMU with a binary per platform of
    ``platforms`` (``--platforms``: comma-separated names or 'all'; None: this machine's)."""
    build, inputs, options = _builder(kind)
    if platforms is not None:
        from fmikit.cross import with_platforms

        build, options, _ = with_platforms(build, options, platforms)
    return build_on_purpose(out, FMU_NAMES[kind], inputs, build, options, what="plant FMU")
