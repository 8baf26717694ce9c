"""An exported SSP as one container FMU of fmu-manipulation-toolbox (``fmucontainer``).

The toolbox's SSP import ignores parameter bindings (a container built from the ``.ssp`` keeps every
FMU at its start values: the vehicle stays at the origin). :func:`container_description` therefore
writes the toolbox's JSON description from the checked package instead: the FMUs (copied beside it),
the SSP's connections as ``link``, every output connector as a container output named
``<component>.<variable>``, and the package's one parameter set as ``start`` values.
:func:`build_container` runs ``fmucontainer -container NAME.json`` on it. The container steps its FMUs
in parallel mode (Jacobi, like libcosim and ecos); fmpy then simulates the container as one FMU.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .ssp_format import SSPError
from .ssp_load import load_ssp


def container_description(ssp, out_dir: os.PathLike | str, name: str = "closed_loop",
                          step_size: float | None = None) -> Path:
    """Write ``<name>.json`` and the package's FMUs into ``out_dir``; return the JSON path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with load_ssp(ssp) as system:
        h = step_size if step_size is not None else system.step_size
        if h is None:
            raise SSPError(["no communication step: give step_size or an osp:FixedStepAlgorithm annotation"],
                           system.source)
        files = {}
        for comp in system.components.values():
            files[comp.name] = comp.fmu.name
            shutil.copyfile(comp.fmu, out / comp.fmu.name)
        if len(set(files.values())) != len(files):
            raise SSPError([f"two components share an FMU file name: {sorted(files.values())}"], system.source)
        outputs = [[files[comp], var, f"{comp}.{var}"] for comp, var in system.recorded_outputs()]
        doc = {
            "name": f"{name}.fmu", "step_size": h, "auto_input": False, "auto_output": False, "auto_link": False,
            "fmu": list(files.values()),
            "link": [[files[c.start[0]], c.start[1], files[c.end[0]], c.end[1]] for c in system.connections],
            "output": outputs,
            "start": [[files[comp.name], key, _text(value)]
                      for comp in system.components.values() for key, value in comp.parameters.items()],
        }
    path = out / f"{name}.json"
    path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return path


#: what the child process runs: the container simulated by fmpy, the rows saved to an .npy file
_CHILD = """
import sys
import numpy as np
from fmpy import simulate_fmu
fmu, start, stop, h, out = sys.argv[1], *map(float, sys.argv[2:5]), sys.argv[5]
log = []
rows = simulate_fmu(fmu, start_time=start, stop_time=stop, step_size=h, output_interval=h,
                    logger=lambda *args: log.append(args))
np.save(out, rows, allow_pickle=False)
"""


def simulate_container(fmu, start_time: float, stop_time: float, step_size: float, timeout: float = 600.0):
    """The container FMU simulated by fmpy in a child process (structured array, ``time`` first).

    A process of its own: a second container instantiated in a process that ran one before crashes the process
    (a segfault in ``fmi2Instantiate``, measured with fmu-manipulation-toolbox 2.0), and the container's own
    log lines ("[ERROR] Solver configure") stay out of the caller's output."""
    import numpy as np

    out = Path(fmu).with_suffix(".rows.npy")
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(fmu), repr(float(start_time)), repr(float(stop_time)),
                           repr(float(step_size)), str(out)], capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0 or not out.is_file():
        lines = [ln for ln in (proc.stderr or proc.stdout).strip().splitlines() if ln.strip()]
        raise SSPError([f"the container's run failed (rc {proc.returncode}): {lines[-1] if lines else 'no output'}"],
                       str(fmu))
    return np.load(out, allow_pickle=False)


def _text(value) -> str:
    """A start value as the toolbox's JSON takes it (the modelDescription's notation)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, str)):
        return str(value)
    return repr(float(value))


def build_container(ssp, out_dir: os.PathLike | str, name: str = "closed_loop", step_size: float | None = None) -> Path:
    """The container FMU ``<out_dir>/<name>.fmu`` built by ``fmucontainer`` from the package."""
    desc = container_description(ssp, out_dir, name, step_size)
    exe = Path(sys.executable).with_name("fmucontainer")
    cmd = [str(exe) if exe.exists() else "fmucontainer", "-container", desc.name]
    proc = subprocess.run(cmd, cwd=desc.parent, capture_output=True, text=True)
    fmu = desc.parent / f"{name}.fmu"
    if proc.returncode != 0 or not fmu.exists():
        raise SSPError([f"fmucontainer failed (rc {proc.returncode}): {(proc.stdout + proc.stderr)[-500:]}"],
                       str(ssp))
    return fmu
