"""Ecos (ecospy) as a third SSP engine, beside the project's master and libcosim.

Ecos's fixed-step algorithm is Jacobi (every instance steps from the values transferred after the
previous step, then all connections are transferred), like libcosim's, and it adds up time as
``t += h`` in floats. It applies SSP parameter values only from the one named parameter set given
to ``init`` (``ecos simulate --parameterSet NAME``; without a name no binding at all is applied:
ecos ``simulation::init``), so :func:`run_ssp_ecos` passes the package's set name, read from the
SSD (the project's exports have exactly one, :data:`~.ssp_format.PARAMETER_SET`, on every component).

Setup that ecospy 0.7 needs and that is done here, not by the user:

* its ``libecosc.so`` and ``ecos`` link ``libtbb.so.12`` (the ``tbb`` pip package, a dev
  dependency): the library is preloaded from the ``tbb`` distribution before ``ecospy`` is
  imported, and the CLI gets that folder on ``LD_LIBRARY_PATH``;
* the bundled ``ecos`` and ``proxyfmu`` executables lack the exec bit: they are copied into a
  per-user cache folder and made executable there (the installed package is never changed).

The ``ecos`` CLI has no Python in its process: it runs native FMUs only (a pythonfmu FMU makes it
segfault, rc 139). Its CSV prints values with ``std::to_string`` (six decimals).

Ecos ignores a failed ``fmi2DoStep`` and steps on (a PD FMU refusing a step that jumps over its sample
instant would leave its outputs frozen); it reports FMU log messages only at its debug log level, on
stdout. Both runners therefore run ecos at debug level, read what it printed, and refuse the run when an
FMU logged ``fmi2Error`` or ``fmi2Fatal`` (:class:`EcosFMUError` names the FMU and its message).
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

from fmikit.errors import SimulationError

from .ssp_format import SSPError
from .ssp_load import SSPSystem, load_ssp

ENGINE = "ecos"


class EcosUnavailable(SSPError):
    """ecospy or its tbb runtime is not installed (names what is missing and how to install it)."""


class EcosFMUError(SimulationError):
    """An FMU logged an error during an ecos run (which ecos itself ignores)."""


_FMU_ERROR = re.compile(r"\[([^\]]*\.fmu)\] (fmi2Error|fmi2Fatal) (.*)")


def fmu_errors(log_text: str) -> list[tuple[str, str, str]]:
    """(FMU file name, status, message) of every FMU error in ecos's debug log text."""
    return [(Path(m.group(1)).name, m.group(2), m.group(3).strip()) for m in _FMU_ERROR.finditer(log_text)]


def _raise_fmu_errors(log_text: str, source: str) -> None:
    errors = fmu_errors(log_text)
    if errors:
        fmu, status, msg = errors[0]
        more = f" (and {len(errors) - 1} more FMU errors)" if len(errors) > 1 else ""
        raise EcosFMUError(f"ecos run of {source}: {fmu} returned {status}: {msg}{more}; ecos steps on after an "
                           "FMU error, so the run is refused")


@contextlib.contextmanager
def _captured_stdout():
    """Capture what native code writes to file descriptor 1 (ecos's log); yields a list that receives the text."""
    out: list[str] = []
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as tf:
        os.dup2(tf.fileno(), 1)
        try:
            yield out
        finally:
            ctypes.CDLL(None).fflush(None)
            os.dup2(saved, 1)
            os.close(saved)
            tf.seek(0)
            out.append(tf.read().decode("utf-8", errors="replace"))


def tbb_missing() -> str | None:
    """None when the ``tbb`` distribution holds ``libtbb.so.12``; else ``"not installed"`` or what is wrong."""
    try:
        files = metadata.files("tbb") or []
    except metadata.PackageNotFoundError:
        return "not installed"
    return None if any(f.name == "libtbb.so.12" for f in files) else "it holds no libtbb.so.12"


def tbb_library_dir() -> Path:
    """Folder holding ``libtbb.so.12`` from the ``tbb`` pip distribution."""
    why = tbb_missing()
    if why == "not installed":
        raise EcosUnavailable(["the ecos engine needs the 'tbb' package (pip install 'quadcosim[ecos]')"], "ecos")
    if why is not None:
        raise EcosUnavailable([f"the ecos engine needs the 'tbb' package: {why} (pip install --force-reinstall "
                               "tbb)"], "ecos")
    return next(Path(f.locate()).resolve().parent for f in metadata.files("tbb") if f.name == "libtbb.so.12")


_LOADED = {}


def ecospy():
    """The ``ecospy`` module, importable once ``libtbb.so.12`` is preloaded."""
    if "ecospy" not in _LOADED:
        import importlib.util

        # each requirement in order, the first missing one named with the extra that installs it
        if importlib.util.find_spec("ecospy") is None:
            raise EcosUnavailable(["the ecos engine needs ecospy (pip install 'quadcosim[ecos]')"], "ecos")
        ctypes.CDLL(str(tbb_library_dir() / "libtbb.so.12"), mode=ctypes.RTLD_GLOBAL)
        try:
            import ecospy as module
        except ImportError as e:
            raise EcosUnavailable([f"the ecos engine needs ecospy (pip install 'quadcosim[ecos]'): {e}"],
                                  "ecos") from None
        _LOADED["ecospy"] = module
    return _LOADED["ecospy"]


def _binaries_dir() -> Path:
    import importlib.util

    spec = importlib.util.find_spec("ecospy")
    if spec is None or not spec.origin:
        raise EcosUnavailable(["the ecos engine needs ecospy (pip install 'quadcosim[ecos]')"], "ecos")
    return Path(spec.origin).resolve().parent / "binaries"


def ecos_cli() -> Path:
    """An executable copy of ecospy's bundled ``ecos`` CLI (with ``proxyfmu`` beside it)."""
    src = _binaries_dir()
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadcosim" / "ecos"
    cache.mkdir(parents=True, exist_ok=True)
    for name in ("ecos", "proxyfmu"):
        dst = cache / name
        if not dst.exists() or dst.stat().st_size != (src / name).stat().st_size:
            tmp = cache / f"{name}.{os.getpid()}.tmp"
            shutil.copyfile(src / name, tmp)
            tmp.chmod(tmp.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
            os.replace(tmp, dst)
    return cache / "ecos"


def cli_environment() -> dict:
    """A minimal environment for the ``ecos`` CLI: tbb on LD_LIBRARY_PATH, nothing of Python's."""
    return {"PATH": f"{ecos_cli().parent}:/usr/bin:/bin", "LD_LIBRARY_PATH": str(tbb_library_dir()),
            "HOME": str(Path.home())}


def parameter_set_name(system: SSPSystem) -> str | None:
    """The one set name ecos must be given to apply what the loader resolved (None: the package binds nothing);
    an :class:`SSPError` naming why ecos cannot apply the package's values as resolved (ecos applies one named
    set of the components' own bindings, without prefixes, and no binding of the ssd:System element)."""
    problems, names = [], set()
    if system.system_bindings:
        problems.append(f"{len(system.system_bindings)} parameter(s) are bound on the ssd:System element "
                        f"({', '.join(f'{c}.{v}' for c, v in list(system.system_bindings)[:4])}...); ecos applies "
                        "no binding of the system: bind them on the components or use another engine")
    for comp in system.components.values():
        for b in comp.bindings:
            if b.prefix:
                problems.append(f"component {comp.name!r}: {b.where} has prefix {b.prefix!r}, which ecos ignores")
            names.add(b.set_name or "")
        if len({b.set_name or "" for b in comp.bindings}) > 1:
            problems.append(f"component {comp.name!r}: bindings of {len(comp.bindings)} parameter sets; ecos "
                            "applies one named set per run")
    if len(names) > 1:
        problems.append(f"ecos applies one named parameter set per run; the components bind {len(names)}: "
                        f"{', '.join(repr(s) for s in sorted(names))}")
    if problems:
        raise SSPError(problems, system.source)
    return next(iter(names), None)


def _recorded(system: SSPSystem) -> dict[str, list[str]]:
    """``{component: [variables]}`` recorded: every output connector and connection start."""
    record = {}
    for comp, var in system.recorded_outputs():
        record.setdefault(comp, []).append(var)
    return record


def _steps(system: SSPSystem, step_size, stop_time):
    from .ssp_run import _step_and_stop

    h, stop = _step_and_stop(system, step_size, stop_time)
    return h, max(1, int(round((stop - system.start_time) / h)))


def _folder(system: SSPSystem) -> str:
    """The folder holding SystemStructure.ssd: ecos loads the one load_ssp extracted and checked (it
    never extracts the archive itself), or the folder given."""
    if system._tmp:
        return str(system._tmp)
    src = Path(system.source)
    return str(src if src.is_dir() else src.parent)


def run_ssp_ecos(ssp, step_size: float | None = None, stop_time: float | None = None,
                 record: bool = True, parameter_set: str | None | bool = True) -> dict[str, np.ndarray]:
    """Run an SSP package (path or :class:`SSPSystem`) in ecospy, in this process.

    Returns ``{"time": t_1..t_n, "<component>.<var>": ...}`` for every connected output (the keys of
    :func:`~.ssp_run.run_ssp_libcosim`); with ``record=False`` only the last values (one row).
    ``parameter_set``: the set name given to ecos (True: the package's one set, :func:`parameter_set_name`;
    None: none, so ecos applies no binding).
    """
    system = ssp if isinstance(ssp, SSPSystem) else load_ssp(ssp)
    try:
        return _run(system, step_size, stop_time, record, parameter_set)
    finally:
        if system is not ssp:
            system.close()


def _run(system: SSPSystem, step_size, stop_time, record: bool, pset) -> dict[str, np.ndarray]:
    if system.start_time != 0.0:
        raise SSPError([f"startTime = {system.start_time!r}: the ecos engine runs from t = 0 only"], system.source)
    eco = ecospy()
    h, n = _steps(system, step_size, stop_time)
    names = [f"{comp}::{var}" for comp, vars_ in _recorded(system).items() for var in vars_]
    keys = [n_.replace("::", ".") for n_ in names]
    kinds = [system.components[k.split(".", 1)[0]].type_of(k.split(".", 1)[1]) for k in keys]
    rows = n if record else 1
    data = np.empty((rows, len(names)))
    times = np.empty(rows)
    if pset is True:
        pset = parameter_set_name(system)
    eco.EcosLib.set_log_level("debug")  # the only level at which ecos reports FMU errors
    with contextlib.ExitStack() as stack:
        stack.callback(eco.EcosLib.set_log_level, "warn")
        log = stack.enter_context(_captured_stdout())
        with eco.EcosSimulation(step_size=h, ssp_path=_folder(system)) as sim:
            if not sim.init(0, pset):
                raise SSPError([f"ecos could not initialise the system: {eco.EcosLib.get_last_error()}"],
                               system.source)
            getters = [{"Integer": sim.get_integer, "Boolean": sim.get_bool}.get(t, sim.get_real) for t in kinds]
            pairs = list(zip(getters, names))
            if record:
                for k in range(n):
                    times[k] = sim.step(1)
                    data[k] = [get(v) for get, v in pairs]
            else:
                times[0] = sim.step(n)
                data[0] = [get(v) for get, v in pairs]
            sim.terminate()
    _raise_fmu_errors(log[0], system.source)
    return {"time": times, **{k: data[:, i] for i, k in enumerate(keys)}}


def run_ssp_ecos_cli(ssp_path, workdir, step_size: float, stop_time: float,
                     parameter_set: str | None = None, timeout: float = 600.0):
    """Run ``ecos simulate`` (a separate process without Python) on an SSP; return
    ``(completed process, {"time": ..., "<component>.<var>": ...} or None)`` read from its CSV.

    None also when an FMU logged an error (ecos's debug log on stdout; :func:`fmu_errors` lists them)."""
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    # ecos adds t += h in floats and stops once t + h would pass the stop time: at 5 s of 1 ms steps it
    # ends after 4999 steps; half a step more makes it take exactly round(stop / h) steps
    stop = float(stop_time) + 0.5 * float(step_size)
    cmd = [str(ecos_cli()), "simulate", "--path", str(Path(ssp_path).resolve()), "--stepSize", repr(float(step_size)),
           "--stopTime", repr(stop), "--noParallel", "-l", "debug"]
    if parameter_set:
        cmd += ["--parameterSet", parameter_set]
    proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=cli_environment(), timeout=timeout)
    csv_files = sorted(work.glob("*.csv"))
    if proc.returncode != 0 or not csv_files or fmu_errors(proc.stdout):
        return proc, None
    with open(csv_files[0], newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    out = {}
    body = rows[2:]  # rows[1] is the state after initialisation (t = 0)
    for i, name in enumerate(header):
        if name.endswith("[REAL]") or name == "time":
            key = "time" if name == "time" else name[:-len("[REAL]")].replace("::", ".")
            out[key] = np.array([float(r[i]) for r in body])
    return proc, out
