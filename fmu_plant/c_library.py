"""Compile a small C helper on first use and load it with ctypes (one source file, one stamp).

:func:`load_c_library` builds ``source`` with the native FMUs' compile helper
(:func:`fmu_plant.native_build.compile_binary`: the system C compiler, ``$CC`` or ``cc``, with their
flags) into ``<build dir>/<folder>/``, kept up to date by its source-digest stamp
(:func:`fmikit.stamp.ensure_built`), loads it once per process and returns (the library, None) or
(None, why it is not available): a machine without a C compiler runs the caller's Python fallback
instead of failing. Used by :mod:`rl.vec_env` (the compiled vector step).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
import threading
from pathlib import Path

from fmikit.errors import FMUBuildError

_SUFFIX = ".dylib" if sys.platform == "darwin" else (".dll" if sys.platform == "win32" else ".so")
_LOCK = threading.Lock()
_LOADED: dict[tuple[str, str], tuple] = {}


def load_c_library(source: os.PathLike | str, folder: str, build_dir: os.PathLike | str | None = None):
    """(the loaded library, None) or (None, why not) for the C file ``source``, built into
    ``<build dir>/<folder>/`` (default build dir: :func:`fmikit.locations.default_build_dir`)."""
    from fmikit.locations import default_build_dir
    from fmikit.stamp import ensure_built

    from .native_build import CFLAGS, compile_binary

    source = Path(source).resolve()
    base = Path(build_dir) if build_dir is not None else default_build_dir()
    key = (str(base / folder), str(source))
    with _LOCK:
        if key in _LOADED:
            return _LOADED[key]
        cc = os.environ.get("CC") or "cc"
        if shutil.which(cc) is None:
            got = (None, f"no C compiler for {source.name} ({cc!r} is not on PATH)")
        else:
            def build(target: Path) -> None:
                tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
                try:
                    compile_binary(source.parent, tmp, cc, (source.name,))
                    os.replace(tmp, target)
                finally:
                    tmp.unlink(missing_ok=True)

            try:
                (base / folder).mkdir(parents=True, exist_ok=True)
                target = ensure_built(base / folder / (source.stem + _SUFFIX), [source], build,
                                      {"cc": cc, "flags": list(CFLAGS)})
                got = (ctypes.CDLL(str(target)), None)
            except (FMUBuildError, OSError) as e:
                got = (None, f"{source.name} could not be built or loaded: {e}")
        _LOADED[key] = got
        return got


__all__ = ["load_c_library"]
