"""The plain C host (``native/example_host.c``): a Python-free FMI 2.0 host that steps a plant FMU.

:func:`compile_example_host` compiles it, :func:`run_example_host` runs an FMU in it with a table of
inputs held over each step (tests and benchmarks compare its outputs with fmpy's bit for bit).
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

from fmikit.errors import FMUBuildError

from .core._generated import INPUT_NAMES, STATE_NAMES  # fmu_plant/symbolic.py's names, without SymPy
from .native_build import NATIVE_DIR, _platform, fmi_include_dir

EXAMPLE_HOST = NATIVE_DIR / "example_host.c"


def compile_example_host(out_dir: os.PathLike | str, cc: str | None = None) -> Path:
    """Compile ``native/example_host.c``, a Python-free FMI 2.0 host, into ``out_dir``."""
    cc = cc or os.environ.get("CC") or "cc"
    exe = Path(out_dir) / "example_host"
    exe.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, "-O2", "-Wall", "-Wextra", "-Werror", "-I", str(fmi_include_dir()), "-o", str(exe),
           str(EXAMPLE_HOST), "-ldl"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FMUBuildError(f"compiling the example host failed ({' '.join(cmd)}):\n{proc.stdout}{proc.stderr}")
    return exe


def run_example_host(host: Path, fmu: os.PathLike | str, inputs, step_size: float, workdir: os.PathLike | str,
                     input_names=INPUT_NAMES, output_names=STATE_NAMES):
    """Run ``fmu`` (any plant FMU) in the C host with ``inputs[k]`` held over step ``k``.

    Returns ``(completed process, outputs as a list of rows or None, seconds of stepping or None)``;
    the process runs with a minimal environment (no Python anywhere near it).
    """
    import numpy as np

    fmu, work = Path(fmu), Path(workdir)
    unzipped = work / fmu.stem
    from fmikit.archive import parse_xml, read_member, safe_extract

    safe_extract(fmu, unzipped)
    root = parse_xml(read_member(fmu, "modelDescription.xml"), fmu, "modelDescription.xml")
    ident = root.find("CoSimulation").get("modelIdentifier")
    vr = {sv.get("name"): sv.get("valueReference") for sv in root.find("ModelVariables")}
    table = np.ascontiguousarray(inputs, dtype="<f8")
    table.tofile(work / "in.bin")
    platform_dir, suffix = _platform()
    proc = subprocess.run(
        [str(host), str(unzipped / "binaries" / platform_dir / (ident + suffix)), root.get("guid"),
         (unzipped / "resources").as_uri(), str(work / "in.bin"), str(work / "out.bin"), str(len(table)),
         repr(float(step_size)), *(vr[n] for n in input_names), *(vr[n] for n in output_names)],
        capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
    )
    if proc.returncode != 0:
        return proc, None, None
    out = np.fromfile(work / "out.bin", dtype="<f8").reshape(-1, len(output_names))
    seconds = float(re.search(r" in ([0-9.]+) s", proc.stdout).group(1))
    return proc, out, seconds
