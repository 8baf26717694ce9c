"""Run FMUs in libcosim (the Open Simulation Platform's C++ co-simulation engine) via libcosimpy.

libcosim is an FMI master independent of fmpy and of this project's master; running the
same FMUs in it is the interoperability check of the plant and of the closed loop.

Facts this module relies on (measured with libcosimpy 0.0.6):

* time is an integer number of nanoseconds, so the communication step must be a whole
  number of nanoseconds (1 ms = 1_000_000 ns);
* the fixed-step algorithm is Jacobi: every slave steps from ``t_k`` with the inputs
  transferred after the previous step, then outputs are transferred. A value crossing a
  connection therefore arrives one communication step later than in a Gauss-Seidel master;
* values written through an *override manipulator* before ``step()`` are set on the slave
  before its ``fmi2DoStep`` of that step (used to drive inputs exactly like fmpy does);
* the library logs at INFO level by default; :func:`quiet` turns it down.

Failures of libcosimpy (which reports them as ``False``/``-1`` or ``assert``) become
:class:`~fmikit.errors.SimulationError` naming the FMU, instance or variable and
libcosim's own last error message.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import weakref
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from fmikit.archive import (
    ArchiveError,
    check_archive,
    check_xml,
    new_extraction_dir,
    parse_xml,
    read_member,
    read_xml_file,
    safe_extract,
)
from fmikit.errors import SimulationError

NS_PER_S = 1_000_000_000


def _lib():
    try:
        from libcosimpy import CosimExecution, CosimLogging, CosimManipulator, CosimObserver, CosimSlave
        from libcosimpy._internal import get_last_error_message
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise SimulationError(
            "libcosimpy is not installed (pip install 'quadcosim[cosim]' or pip install libcosimpy)"
        ) from e
    return CosimExecution, CosimLogging, CosimManipulator, CosimObserver, CosimSlave, get_last_error_message


def quiet(level: str = "ERROR") -> None:
    """Set libcosim's log output level (TRACE, DEBUG, INFO, WARNING, ERROR, FATAL)."""
    logging = _lib()[1]
    try:
        lvl = logging.CosimLogLevel[level.upper()]
    except KeyError:
        raise SimulationError(
            f"libcosim log level {level!r} is not one of {', '.join(m.name for m in logging.CosimLogLevel)}"
        ) from None
    logging.log_output_level(lvl)


def to_nanoseconds(seconds: float, what: str = "step size") -> int:
    """Seconds as a whole number of nanoseconds; anything else is an error naming ``what``."""
    s = float(seconds)
    if not (math.isfinite(s) and s > 0.0):
        raise SimulationError(f"libcosim {what} = {seconds!r} s must be a finite number > 0")
    ns = round(s * NS_PER_S)
    if ns < 1 or abs(ns - s * NS_PER_S) > 1e-3:
        raise SimulationError(f"libcosim {what} = {seconds!r} s is not a whole number of nanoseconds")
    return ns


def _check_fmu(fmu: Path, source: str | None = None) -> None:
    """Refuse an FMU archive libcosim would extract unsafely (see :func:`fmikit.archive.check_archive`)."""
    where = f"{source + ': ' if source else ''}"
    try:
        check_archive(fmu)
        md = read_member(fmu, "modelDescription.xml")
        check_xml(md, fmu, "modelDescription.xml")
    except ArchiveError as e:
        raise SimulationError(f"{where}FMU {e}") from None
    import xml.etree.ElementTree as ET  # the XML was checked above: no DTD, no entities

    try:
        version = ET.fromstring(md).get("fmiVersion", "")
    except ET.ParseError as e:
        raise SimulationError(f"{where}FMU {fmu}: modelDescription.xml is not well-formed XML ({e})") from None
    if not version.startswith("2."):
        # libcosimpy 0.0.6 segfaults when it is handed an FMI 3.0 FMU: refuse it first
        raise SimulationError(f"{where}FMU {Path(fmu).name}: fmiVersion {version!r}; libcosim runs FMI 2.0 FMUs "
                              "only (use --engine master or --engine ecos for FMI 3.0)")


def _checked_ssp(path: Path) -> tuple[Path, str | None]:
    """(what libcosim loads, folder to remove afterwards) for an SSP archive, folder or ``.ssd``.

    libcosim extracts archives itself without refusing traversal or bombs: an ``.ssp`` archive is
    extracted by :func:`fmikit.archive.safe_extract` instead and libcosim gets the folder; its
    ``SystemStructure.ssd`` is read without DTD and every FMU it names inside the folder is
    checked (member names, links, sizes) before libcosim extracts it.
    """
    from .ssp_format import NS, SSD_NAME

    tmp = None
    try:
        if path.is_file() and path.suffix == ".ssp":
            tmp = str(safe_extract(path, kind="ssp"))
            folder, ssd = Path(tmp), Path(tmp) / SSD_NAME
        elif path.is_dir():
            folder, ssd = path, path / SSD_NAME
        else:
            folder, ssd = path, path
        if ssd.is_file():
            root = parse_xml(read_xml_file(ssd), path, SSD_NAME)
            base = ssd.parent.resolve()
            for el in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NS):
                src = el.get("source") or ""
                fmu = (base / src).resolve()
                if base not in fmu.parents:
                    raise SimulationError(f"{path}: component {el.get('name')!r}: source {src!r} leaves the "
                                          "SSP's folder")
                if fmu.is_file():
                    _check_fmu(fmu, str(path))
    except ArchiveError as e:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        raise SimulationError(f"SSP {e}") from None
    except BaseException:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder, tmp


@contextlib.contextmanager
def _safe_tmpdir():
    """TMPDIR pointed at a new folder under the project's extraction root (a path safe for
    pythonfmu's resource URI) while libcosim extracts FMUs; yields the folder (the caller
    removes it when the execution is gone: :func:`_remove_with`)."""
    folder = new_extraction_dir("libcosim")
    old = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = str(folder)
    try:
        yield folder
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    finally:
        if old is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = old


def _remove_with(obj, folder) -> None:
    """Remove ``folder`` when ``obj`` is collected or the interpreter exits."""
    weakref.finalize(obj, shutil.rmtree, str(folder), True)


class LibcosimSystem:
    """A libcosim execution: slaves, start values, connections, input overrides and a recorder.

    Build it with :meth:`from_step_size` (add FMUs and connections yourself) or
    :meth:`from_ssp` (an SSP 1.0 package or folder, or a ``SystemStructure.ssd``).
    Variables are addressed as ``(instance, variable name)``.
    """

    def __init__(self, execution, step_size: float, source: str):
        (_, _, self._Manip, self._Obs, self._Slave, self._last_error) = _lib()
        self.execution = execution
        self.step_size = float(step_size)
        self.step_ns = to_nanoseconds(step_size)
        self.source = source
        self._slaves = []  # keep CosimLocalSlave objects alive
        self._manipulator = self._Manip.CosimManipulator.create_override()
        self._observer = self._Obs.CosimObserver.create_last_value()
        if not execution.add_manipulator(self._manipulator):
            raise SimulationError(f"{source}: libcosim refused the override manipulator: {self._last_error()}")
        if not execution.add_observer(self._observer):
            raise SimulationError(f"{source}: libcosim refused the observer: {self._last_error()}")
        self._vars = {}
        self._refresh()

    # ------------------------------------------------------------ creation
    @classmethod
    def from_step_size(cls, step_size: float, log_level: str = "ERROR") -> LibcosimSystem:
        quiet(log_level)
        CosimExecution = _lib()[0]
        ex = CosimExecution.CosimExecution.from_step_size(to_nanoseconds(step_size))
        return cls(ex, step_size, "libcosim execution")

    @classmethod
    def from_ssp(cls, path: os.PathLike | str, step_size: float, log_level: str = "ERROR") -> LibcosimSystem:
        """Load an SSP (``.ssp`` archive, folder with ``SystemStructure.ssd`` or the ``.ssd``) at a fixed step."""
        quiet(log_level)
        lib = _lib()
        path = Path(path)
        if not path.exists():
            raise SimulationError(f"{path}: no such SSP file or folder")
        step_ns = to_nanoseconds(step_size)
        folder, tmp = _checked_ssp(path)
        try:
            with _safe_tmpdir() as cache:
                ex = lib[0].CosimExecution.from_ssp_file(str(folder), step_size=step_ns)
                _remove_with(ex, cache)
        except AssertionError:
            raise SimulationError(f"{path}: libcosim could not load the SSP: {lib[5]()}") from None
        finally:
            if tmp is not None:
                shutil.rmtree(tmp, ignore_errors=True)
        return cls(ex, step_size, str(path))

    def _refresh(self):
        self._vars = {}
        for info in self.execution.slave_infos():
            name = info.name.decode()
            self._vars[name] = (info.index, {v.name.decode(): v for v in self.execution.slave_variables(info.index)})

    def add_fmu(self, fmu: os.PathLike | str, instance: str) -> int:
        fmu = Path(fmu)
        if not fmu.exists():
            raise SimulationError(f"{fmu}: no such FMU (instance {instance!r})")
        _check_fmu(fmu)
        with _safe_tmpdir() as cache:
            slave = self._Slave.CosimLocalSlave(fmu_path=str(fmu.resolve()), instance_name=instance)
            index = self.execution.add_local_slave(slave)
            _remove_with(self.execution, cache)
        if index < 0:
            raise SimulationError(f"{fmu}: libcosim could not load the FMU as {instance!r}: {self._last_error()}")
        self._slaves.append(slave)
        self._refresh()
        return index

    # ------------------------------------------------------------ variables
    @property
    def instances(self) -> list[str]:
        return list(self._vars)

    def variable(self, instance: str, name: str):
        """(slave index, variable description) of ``instance.name``."""
        try:
            index, variables = self._vars[instance]
        except KeyError:
            raise SimulationError(
                f"{self.source}: no instance named {instance!r} (has: {', '.join(self._vars) or 'none'})"
            ) from None
        try:
            return index, variables[name]
        except KeyError:
            raise SimulationError(
                f"{self.source}: instance {instance!r} has no variable {name!r} (has: {', '.join(variables)})"
            ) from None

    def set_start(self, instance: str, values: Mapping[str, object]) -> None:
        """Initial (start) values, applied when the execution initialises."""
        setters = {0: ("real_initial_value", float), 1: ("integer_initial_value", int),
                   2: ("string_initial_value", str), 3: ("boolean_initial_value", bool)}
        for name, value in values.items():
            index, var = self.variable(instance, name)
            method, conv = setters[var.type]
            if not getattr(self.execution, method)(index, var.reference, conv(value)):
                raise SimulationError(
                    f"{self.source}: libcosim refused start value {instance}.{name} = {value!r}: {self._last_error()}"
                )

    def connect(self, src: tuple[str, str], dst: tuple[str, str]) -> None:
        """Connect the Real output ``src`` = (instance, name) to the Real input ``dst``."""
        si, sv = self.variable(*src)
        di, dv = self.variable(*dst)
        # libcosimpy returns libcosimc's raw status here (0 = success, -1 = failure)
        if self.execution.connect_real_variables(si, sv.reference, di, dv.reference) != 0:
            raise SimulationError(
                f"{self.source}: libcosim refused the connection {src[0]}.{src[1]} -> {dst[0]}.{dst[1]}: "
                f"{self._last_error()}"
            )

    def _refs(self, instance: str, names: Sequence[str], what: str) -> tuple[int, list[int]]:
        if not names:
            raise SimulationError(f"{self.source}: {what} of {instance!r}: no variable names given")
        pairs = [self.variable(instance, n) for n in names]
        return pairs[0][0], [v.reference for _, v in pairs]

    def override(self, instance: str, names: Sequence[str]) -> Callable[[Sequence[float]], None]:
        """A function ``f(values)`` setting Real ``names`` of ``instance`` before the next step."""
        index, refs = self._refs(instance, names, "override")
        man = self._manipulator

        def apply(values):
            if not man.slave_real_values(index, refs, [float(v) for v in values]):
                raise SimulationError(f"{self.source}: libcosim override of {instance}.{names} failed: "
                                      f"{self._last_error()}")
        return apply

    def reader(self, instance: str, names: Sequence[str]) -> Callable[[], list[float]]:
        """A function returning the last values of Real ``names`` of ``instance``."""
        index, refs = self._refs(instance, names, "reader")
        obs = self._observer
        return lambda: obs.last_real_values(index, refs)

    # ------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        return self.execution.status().current_time / NS_PER_S

    def step(self) -> None:
        if not self.execution.step():
            raise SimulationError(f"{self.source}: libcosim step from t = {self.time:.6g} s failed: "
                                  f"{self._last_error()}", time=self.time)

    def run(self, n_steps: int, record: Mapping[str, Sequence[str]],
            before_step: Callable[[int, float], None] | None = None) -> dict[str, np.ndarray]:
        """Do ``n_steps`` steps, recording ``{instance: [names]}`` after each.

        ``before_step(k, t_k)`` may set overrides for step ``k``. Returns ``{"time": t_1..t_n,
        "instance.name": values}``.
        """
        readers = [(inst, list(names), self.reader(inst, names)) for inst, names in record.items()]
        rows = np.empty((n_steps, sum(len(n) for _, n, _ in readers)))
        times = np.empty(n_steps)
        h_ns = self.step_ns
        t0_ns = self.execution.status().current_time
        for k in range(n_steps):
            if before_step is not None:
                before_step(k, (t0_ns + k * h_ns) / NS_PER_S)
            self.step()
            times[k] = (t0_ns + (k + 1) * h_ns) / NS_PER_S
            j = 0
            for _, names, read in readers:
                rows[k, j:j + len(names)] = read()
                j += len(names)
        out = {"time": times}
        j = 0
        for inst, names, _ in readers:
            for n in names:
                out[f"{inst}.{n}"] = rows[:, j].copy()
                j += 1
        return out


def run_fmu_open_loop(fmu: os.PathLike | str, inputs: Mapping[str, Sequence[float]], step_size: float,
                      outputs: Sequence[str], start_values: Mapping[str, object] | None = None,
                      instance: str = "fmu") -> dict[str, np.ndarray]:
    """Simulate one FMU in libcosim with ``inputs[name][k]`` held over step ``k``.

    Returns the outputs after each step (``time`` = t_1..t_n) keyed by variable name.
    """
    names = list(inputs)
    table = np.column_stack([np.asarray(inputs[n], dtype=float) for n in names]) if names else None
    n_steps = len(table) if table is not None else 0
    if n_steps == 0:
        raise SimulationError("run_fmu_open_loop: inputs must give at least one step of values")
    system = LibcosimSystem.from_step_size(step_size)
    system.add_fmu(fmu, instance)
    if start_values:
        system.set_start(instance, start_values)
    drive = system.override(instance, names)
    result = system.run(n_steps, {instance: list(outputs)}, before_step=lambda k, t: drive(table[k]))
    return {"time": result["time"], **{n: result[f"{instance}.{n}"] for n in outputs}}
