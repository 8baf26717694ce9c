"""Third hardening round, SIGTERM (what kill, systemd, CI runners and Dask send) is taken as Ctrl-C by the
command line (quadcosim/cli.py): the run stops between two steps and keeps its partial result, the command
exits 143 with a line; a terminated export-policy-fmu leaves no staging folder (it stages beside its output,
not in the temp folder, and cleans up on the signal)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

LONG = """\
name: long_run
plant: {kind: fmu, fmu: python}
initial_state: {phi: 0.3}
duration: 5000.0
communication_step: 0.001
controller: {type: pd}
setpoint: {x: 1.0, y: 1.0}
output: {record_interval: 0.1}
"""


def _env(**extra):
    return {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1", **extra}


@pytest.mark.e2e
@pytest.mark.parametrize("sigint", ["default", "ignored"])  # ignored: a shell's background job
def test_sigterm_stops_a_run_keeps_the_partial_result_and_exits_143(tmp_path, plant_fmu, sigint):
    sc = tmp_path / "long.yaml"
    sc.write_text(LONG)
    out = tmp_path / "out"

    def preexec():
        if sigint == "ignored":
            signal.signal(signal.SIGINT, signal.SIG_IGN)

    proc = subprocess.Popen([sys.executable, "-m", "quadcosim", "run", str(sc), "--out", str(out), "--fmu",
                             str(plant_fmu), "--no-plot"], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=preexec)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        if any(p.name.startswith("out.tmp-") for p in tmp_path.iterdir()) or time.monotonic() > deadline - 110:
            break  # (well inside the 5 000 000 steps after ~10 s)
    time.sleep(3)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == 143, err[-2000:]
    assert "terminated (SIGTERM)" in err and "Traceback" not in err, err[-2000:]
    partial = [p for p in tmp_path.iterdir() if p.name.startswith("out.interrupted-")]
    assert len(partial) == 1 and (partial[0] / "result.csv").is_file(), (sorted(tmp_path.iterdir()), err)
    assert not out.exists()


_KILLED_EXPORT = """\
import os, signal, sys, time
import fmikit.cross as cross
import fmu_plant.native_build as nb

def compile_then_sigterm(*a, **k):  # SIGTERM while the compiler runs (the main thread waits for it)
    time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(1)
    return cross.compile_for(*a, **k)

nb.compile_for = compile_then_sigterm
from quadcosim.cli import main
sys.exit(main(["export-policy-fmu", "--policy", sys.argv[1], "--out", sys.argv[2]]))
"""


@pytest.mark.e2e
def test_a_terminated_export_policy_fmu_leaves_no_staging_folder(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "dist" / "Policy.fmu"
    p = subprocess.run([sys.executable, "-c", _KILLED_EXPORT, str(ROOT / "results" / "ppo" / "policy"), str(out)],
                       cwd=ROOT, env=_env(TMPDIR=str(tmp)), capture_output=True, text=True, timeout=300)
    assert p.returncode == 143, p.stderr[-2000:]
    assert "terminated (SIGTERM)" in p.stderr and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert not out.exists()
    assert sorted(tmp.iterdir()) == [], sorted(tmp.iterdir())  # nothing staged in the temp folder
    left = sorted(out.parent.iterdir()) if out.parent.exists() else []
    assert left == [], left  # and nothing left beside the output
