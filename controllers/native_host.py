"""A plain C FMI 2.0 host for the closed loop (``controllers/native/closed_loop_host.c``).

:func:`compile_host` builds it with the system C compiler (only libdl, no Python);
:func:`run_closed_loop` runs a plant FMU and a controller FMU (native ones: the process has no
Python interpreter) through it, Gauss-Seidel with the controller first, as the project's master,
and returns the recorded rows. Used by tests/test_native_loop.py and benchmarks/closed_loop_hosts.py.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path

from fmikit.archive import parse_xml, read_member, safe_extract
from fmikit.errors import FMUBuildError
from fmu_plant.native_build import NATIVE_DIR, _platform, fmi_include_dir

HOST_SOURCE = Path(__file__).resolve().parent / "native" / "closed_loop_host.c"
STATE = ("x", "y", "phi", "vx", "vy", "omega")
COMMANDS = ("u1", "u2")


def compile_host(out_dir: os.PathLike | str, cc: str | None = None) -> Path:
    """Compile the closed-loop host into ``out_dir``; return the executable."""
    cc = cc or os.environ.get("CC") or "cc"
    exe = Path(out_dir) / "closed_loop_host"
    exe.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-O2", "-Wall", "-Wextra", "-Werror",
           "-I", str(fmi_include_dir()), "-I", str(NATIVE_DIR), "-o", str(exe), str(HOST_SOURCE), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FMUBuildError(f"compiling the closed-loop host failed ({' '.join(cmd)}):\n{proc.stdout}{proc.stderr}")
    return exe


class Unpacked:
    """An FMU extracted (safely) for the C host: binary, GUID, resource URI, value references."""

    def __init__(self, fmu: os.PathLike | str, workdir: os.PathLike | str):
        fmu = Path(fmu)
        self.dir = Path(workdir).resolve() / fmu.stem
        if not self.dir.exists():
            safe_extract(fmu, self.dir)
        root = parse_xml(read_member(fmu, "modelDescription.xml"), fmu, "modelDescription.xml")
        ident = root.find("CoSimulation").get("modelIdentifier")
        platform_dir, suffix = _platform()
        self.binary = self.dir / "binaries" / platform_dir / (ident + suffix)
        self.guid = root.get("guid")
        self.resources = (self.dir / "resources").as_uri()
        self.vr = {sv.get("name"): int(sv.get("valueReference")) for sv in root.find("ModelVariables")}

    def vrs(self, names: Sequence[str]) -> str:
        return ",".join(str(self.vr[n]) for n in names)

    def assignments(self, values: Mapping[str, object]) -> str:
        items = [f"{self.vr[k]}={v!r}" if not isinstance(v, str) else f"{self.vr[k]}={v}"
                 for k, v in values.items()]
        return ",".join(items) or "-"


def run_closed_loop(host: Path, plant_fmu, controller_fmu, steps: int, step_size: float, workdir,
                    plant_values: Mapping[str, object] | None = None,
                    controller_values: Mapping[str, object] | None = None, accumulate: bool = False,
                    state: Sequence[str] = STATE, commands: Sequence[str] = COMMANDS):
    """Run the loop in the C host (minimal environment). Returns ``(completed process, rows, seconds)``;
    ``rows`` (None on failure) is an array with columns t, ``state``..., ``commands``... after each step."""
    import numpy as np

    work = Path(workdir).resolve()
    work.mkdir(parents=True, exist_ok=True)
    host = Path(host).resolve()
    plant, ctrl = Unpacked(plant_fmu, work), Unpacked(controller_fmu, work)
    reals = {k: float(v) for k, v in (controller_values or {}).items() if not isinstance(v, str)}
    strings = {k: v for k, v in (controller_values or {}).items() if isinstance(v, str)}
    p_reals = {k: float(v) for k, v in (plant_values or {}).items() if not isinstance(v, str)}
    p_strings = {k: v for k, v in (plant_values or {}).items() if isinstance(v, str)}
    out = work / "loop.bin"
    cmd = [str(host), str(plant.binary), plant.guid, plant.resources, str(ctrl.binary), ctrl.guid, ctrl.resources,
           str(int(steps)), repr(float(step_size)), "1" if accumulate else "0", str(out),
           plant.vrs(commands), plant.vrs(state), ctrl.vrs(state), ctrl.vrs(commands),
           plant.assignments(p_reals), ctrl.assignments(reals), plant.assignments(p_strings),
           ctrl.assignments(strings)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"})
    if proc.returncode != 0:
        return proc, None, None
    rows = np.fromfile(out, dtype="<f8").reshape(-1, 1 + len(state) + len(commands))
    seconds = float(re.search(r" in ([0-9.]+) s", proc.stdout).group(1))
    return proc, rows, seconds
