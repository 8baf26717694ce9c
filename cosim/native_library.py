"""The compiled loop's library: ``cosim/native/fixed_step_loop.c`` compiled on first use with the system C
compiler (``$CC`` or ``cc``, :data:`FLAGS`) into ``<build dir>/native-loop/`` beside a source-digest stamp
(:func:`fmikit.stamp.ensure_built`: trusted only in folders of this user that others cannot write) and loaded
with ctypes, once per process and folder (:func:`library`); :func:`_compile` also builds the sweep points'
metrics (:mod:`cosim.native_metrics`). :mod:`cosim.native_loop` steps runs with it.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

from fmikit.errors import FMUBuildError

LOOP_SOURCE = Path(__file__).resolve().parent / "native" / "fixed_step_loop.c"
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")
_SUFFIX = ".dylib" if sys.platform == "darwin" else (".dll" if sys.platform == "win32" else ".so")




_LOCK = threading.Lock()
# build folder (and the default folder's environment variables) -> (library or None, why not)
_LIBRARY: dict = {}


def _compile(target: Path, cc: str, source: Path = LOOP_SOURCE) -> None:
    """Compile the C file ``source`` (default: the loop's) into the shared library ``target`` (atomically)."""
    tmp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    cmd = [cc, *FLAGS, "-o", str(tmp), str(source), "-lm"]
    shown = " ".join([cc, *FLAGS, source.name, "-lm"])
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise FMUBuildError(f"{shown}: {e.strerror}") from None
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise FMUBuildError(f"{shown} failed (exit {proc.returncode}): {(proc.stderr or proc.stdout).strip()[:300]}")
    os.replace(tmp, target)


def library(build_dir: os.PathLike | str | None = None):
    """(the loaded compiled loop, None) or (None, why it is not available); built once per process."""
    if build_dir is None:  # the default build folder, looked up once while its environment variables stay
        key = ("default build folder", os.environ.get("QUADCOSIM_BUILD_DIR"), os.environ.get("XDG_CACHE_HOME"))
        got = _LIBRARY.get(key)
        if got is None:
            got = _LIBRARY[key] = _library(None)
        return got
    return _library(build_dir)


def _library(build_dir):
    from fmikit.locations import default_build_dir
    from fmikit.stamp import ensure_built
    from fmikit.trust import UntrustedBuildError

    folder = Path(build_dir) if build_dir is not None else default_build_dir()
    with _LOCK:
        if str(folder) in _LIBRARY:
            return _LIBRARY[str(folder)]
        cc = os.environ.get("CC") or "cc"
        if shutil.which(cc) is None:
            got = (None, f"no C compiler for the compiled loop ({cc!r} is not on PATH)")
        else:
            try:
                # trusted only in folders of this user that others cannot write, with its recorded bytes
                target = ensure_built(folder / "native-loop" / f"fixed_step_loop{_SUFFIX}", [LOOP_SOURCE],
                                      lambda t: _compile(t, cc), {"cc": cc, "flags": list(FLAGS)},
                                      executable=True, what="compiled stepping loop")
                lib = ctypes.CDLL(str(target))
                lib.qc_run.restype = ctypes.c_long
                lib.qc_run.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_void_p, ctypes.c_long, ctypes.c_long, ctypes.c_long,
                                       ctypes.c_long, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                                       ctypes.c_void_p, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p,
                                       ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
                # qc_run's arguments with the resumed component and row flag after n_begin (Python blocks)
                lib.qc_run_at.restype = ctypes.c_long
                lib.qc_run_at.argtypes = [*lib.qc_run.argtypes[:7], ctypes.c_long, ctypes.c_long,
                                          *lib.qc_run.argtypes[7:]]
                lib.qc_twin_step.restype = ctypes.c_long
                lib.qc_twin_step.argtypes = [ctypes.c_void_p, ctypes.c_double]
                lib.qc_layout.restype = ctypes.c_long
                lib.qc_layout.argtypes = []
                got = (lib, None)
            except (FMUBuildError, OSError) as e:
                got = (None, f"the compiled loop could not be built or loaded: {e}")
                if isinstance(e, UntrustedBuildError):
                    print(f"warning: {e} (the Python loop runs instead)", file=sys.stderr)
        _LIBRARY[str(folder)] = got
        return got


__all__ = ["FLAGS", "LOOP_SOURCE", "library"]
