"""FMI Cross-Check artefacts for the plant FMU, so another tool's user can verify their import.

:func:`export_crosscheck` writes, in the layout of https://github.com/modelica/fmi-cross-check
(``fmus/2.0/cs/<platform>/<tool>/<version>/<model>/``), for the platform the reference was
actually simulated on (fmpy's, here linux64) and only if the FMU has binaries for it: a reference
of another platform's binary (the pythonfmu FMU also ships win64) would be a claim nobody ran. The
ReadMe names the FMU's other binaries as not run.

* ``<model>.fmu`` - the plant FMU;
* ``<model>_in.csv`` - the inputs, one row at every communication point (so holding each row
  over the step and interpolating linearly give the same input at the communication points);
* ``<model>_ref.opt`` - ``StartTime``, ``StopTime``, ``StepSize``, ``RelTol`` (one ``key,value`` a line);
* ``<model>_ref.csv`` - the reference outputs, simulated with fmpy under those options;
* ``ReadMe.md`` - what the test is and how to run and compare it.

CSV files follow the cross-check rules: a header with quoted names, ``time`` first,
comma-separated, under 1 MB. Every file is written atomically.
"""

from __future__ import annotations

import math
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np

from fmikit.archive import read_model_description, safe_extract
from fmikit.errors import SimulationError
from fmu_plant.core.params import PlantParams
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS

from ..result import atomic_write, atomic_write_text

TOOL = "quadcosim"
MAX_CSV_BYTES = 1_000_000
#: the test case: 10 s at a 10 ms communication step (RK4 sub-steps of at most 1 ms inside the FMU)
START_TIME, STOP_TIME, STEP_SIZE, REL_TOL = 0.0, 10.0, 0.01, 1e-4


def input_signals(params: PlantParams | None = None) -> np.ndarray:
    """The test input at every communication point (structured array, ``time`` first).

    Thrust around hover with a slow sine (climb and sink), a moment doublet that tilts the
    quadrotor (so x moves), a horizontal gust and a short disturbance torque. Values are
    rounded to 1e-9 so that the CSV text holds them exactly.
    """
    p = params or PlantParams()
    n = int(round((STOP_TIME - START_TIME) / STEP_SIZE))
    t = np.round(START_TIME + np.arange(n + 1) * STEP_SIZE, 9)
    sig = np.zeros(n + 1, dtype=[("time", float)] + [(name, float) for name in PLANT_INPUTS])
    sig["time"] = t
    sig["u1"] = p.hover_thrust * (1.0 + 0.1 * np.sin(2 * math.pi * 0.2 * t))
    sig["u2"] = np.where((t >= 1.0) & (t < 1.5), 2e-5, 0.0) - np.where((t >= 1.5) & (t < 2.0), 2e-5, 0.0)
    sig["wind_fx"] = np.where((t >= 4.0) & (t < 6.0), 0.02, 0.0)
    sig["torque_dist"] = np.where((t >= 7.0) & (t < 7.2), -1e-5, 0.0)
    for name in PLANT_INPUTS:
        sig[name] = np.round(sig[name], 9)
    return sig


def csv_text(table: np.ndarray) -> str:
    """Cross-check CSV: quoted header, ``time`` first, shortest round-trip numbers."""
    names = table.dtype.names
    lines = [",".join(f'"{n}"' for n in names)]
    cols = [table[n].tolist() for n in names]
    for row in zip(*cols):
        lines.append(",".join(repr(float(v)) for v in row))
    return "\n".join(lines) + "\n"


def opt_text() -> str:
    return f"StartTime,{START_TIME!r}\nStopTime,{STOP_TIME!r}\nStepSize,{STEP_SIZE!r}\nRelTol,{REL_TOL!r}\n"


def simulate_reference(fmu: os.PathLike | str, signals: np.ndarray) -> np.ndarray:
    """The FMU simulated by fmpy with ``signals`` under the _ref.opt settings (fmpy gets the folder
    :func:`fmikit.archive.safe_extract` extracted, never the archive)."""
    import fmpy

    folder = safe_extract(fmu, kind="fmu")
    try:
        return fmpy.simulate_fmu(str(folder), start_time=START_TIME, stop_time=STOP_TIME, step_size=STEP_SIZE,
                                 output_interval=STEP_SIZE, relative_tolerance=REL_TOL, input=signals,
                                 output=list(PLANT_OUTPUTS))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _platforms(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as z:
        return sorted({n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") >= 2})


README = """# {model}: FMI 2.0 co-simulation cross-check

Exported by quadcosim {version} (pythonfmu 0.7.0). The planar quadrotor of "Analysis and Control of a
Planar Quadrotor" (corrected): inputs `u1` (N), `u2` (N.m), `wind_fx`, `wind_fy` (N), `torque_dist`
(N.m); outputs the state `x, y, phi, vx, vy, omega`; parameters at their start values.

## Needs
A Python 3 interpreter inside the importing process (pythonfmu FMU, `needsExecutionTool="true"`);
the reference was simulated on {platform}; the FMU's other binaries ({others}) were not run for
this test. Tools without an embedded Python can preload `libpython3.x.so` (see the
project's docs/using-the-fmu-in-other-tools.md).

## Test
- `{model}_ref.opt`: StartTime {start!r} s, StopTime {stop!r} s, StepSize {step!r} s (fixed
  communication step; the FMU integrates with RK4 sub-steps of at most 1 ms), RelTol {rtol!r}
  (unused by the fixed-step FMU).
- `{model}_in.csv`: the inputs at every communication point; hold each value over the step that
  starts at its time (linear interpolation gives the same values at the communication points).
- `{model}_ref.csv`: the outputs after each step, simulated with fmpy {fmpy_version}.

Reproduce with fmpy:

    fmpy simulate {model}.fmu --input-file {model}_in.csv --start-time {start!r} --stop-time {stop!r} \\
        --step-size {step!r} --output-interval {step!r} --output-file out.csv

and compare `out.csv` with `{model}_ref.csv`: an import that holds the inputs and uses the fixed step
agrees to about 1e-12 (the test of this project asserts 1e-9).
"""


def export_crosscheck(out_dir: os.PathLike | str, fmu: os.PathLike | str | None = None) -> list[Path]:
    """Write the cross-check artefacts under ``out_dir``; return the model folders written."""
    from fmpy import __version__ as fmpy_version

    from fmu_plant import __version__
    from fmu_plant.build import ensure_fmu

    fmu = Path(fmu) if fmu is not None else ensure_fmu("python")
    if not fmu.exists():
        raise SimulationError(f"{fmu}: no such FMU")
    md = read_model_description(fmu)
    model = md.coSimulation.modelIdentifier
    signals = input_signals()
    ref = simulate_reference(fmu, signals)
    files = {
        f"{model}_in.csv": csv_text(signals),
        f"{model}_ref.csv": csv_text(ref),
        f"{model}_ref.opt": opt_text(),
    }
    for name, text in files.items():
        if name.endswith(".csv") and len(text.encode()) >= MAX_CSV_BYTES:
            raise SimulationError(f"{name}: {len(text.encode())} bytes, the cross-check rules allow < 1 MB")
    import fmpy

    platforms = _platforms(fmu)
    if fmpy.platform not in platforms:
        raise SimulationError(f"{fmu}: no {fmpy.platform} binary, the platform the reference is simulated on "
                              f"(it has {', '.join(platforms) or 'none'})")
    others = [p for p in platforms if p != fmpy.platform]
    readme = README.format(model=model, version=__version__, platform=fmpy.platform,
                           others=", ".join(others) or "none", start=START_TIME,
                           stop=STOP_TIME, step=STEP_SIZE, rtol=REL_TOL, fmpy_version=fmpy_version)
    written = []
    for platform in [fmpy.platform]:  # only the platform that was run
        d = Path(out_dir) / "fmus" / "2.0" / "cs" / platform / TOOL / __version__ / model
        d.mkdir(parents=True, exist_ok=True)
        atomic_write(d / f"{model}.fmu", lambda tmp: shutil.copyfile(fmu, tmp))
        for name, text in {**files, "ReadMe.md": readme}.items():
            atomic_write_text(d / name, text)
        written.append(d)
    return written


def read_ref_opt(path: os.PathLike | str) -> dict[str, float]:
    """The ``key,value`` lines of a ``_ref.opt`` file (errors name the file and the line)."""
    opts = {}
    for i, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line.strip():
            continue
        key, sep, value = line.partition(",")
        try:
            opts[key.strip()] = float(value)
        except ValueError:
            raise SimulationError(f"{path}:{i}: expected 'Key,number', got {line!r}") from None
        if not sep:
            raise SimulationError(f"{path}:{i}: expected 'Key,number', got {line!r}")
    missing = [k for k in ("StartTime", "StopTime", "StepSize", "RelTol") if k not in opts]
    if missing:
        raise SimulationError(f"{path}: missing {', '.join(missing)}")
    return opts
