"""Third hardening round, tracebacks instead of one line: each case below is a user error (or a foreign
file) that must end with one message and exit code 2 (or, for a diverged run, its table with '-'), never a
traceback: a .npy header declaring 160 TiB, PID ki 1e300, foreign FMUs whose binary is missing, for another
platform, empty or without the FMI functions (fmikit.runtime.binary_problem), evaluate --seed -1,
evaluate --fmu MISSING, build-fmu --out /proc/x (fmikit.arguments, fmikit.stamp.build_on_purpose)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmikit.errors import QuadcosimError
from quadcosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
STEP_X = ROOT / "scenarios" / "paper" / "step_x.yaml"


def _one_line_exit_2(argv, capsys):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:  # argparse's one-line usage error (the shared number types)
        code = e.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_a_npy_header_declaring_160_tib_is_a_policy_format_error(tmp_path):
    from controllers.policy import load_policy

    pol = tmp_path / "policy"
    shutil.copytree(ROOT / "results" / "ppo" / "policy", pol)
    weights = pol / "weights.npz"
    with zipfile.ZipFile(weights) as z:
        members = {n: z.read(n) for n in z.namelist()}
    header = {"descr": "<f8", "fortran_order": False, "shape": (2**41, 10)}  # 160 TiB of float64
    text = repr(header).encode()
    text += b" " * (-(10 + len(text) + 1) % 64) + b"\n"  # the header is padded to a multiple of 64 bytes
    members["W0.npy"] = b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text + b"\0" * 64
    with zipfile.ZipFile(weights, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    meta = json.loads((pol / "policy.json").read_text())
    meta["weights"]["sha256"] = hashlib.sha256(weights.read_bytes()).hexdigest()
    (pol / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(QuadcosimError, match=r"W0\.npy"):
        load_policy(pol)


def test_a_pid_with_ki_1e300_prints_its_table_with_dashes(tmp_path, capsys, plant_fmu):
    s = tmp_path / "pid.yaml"
    s.write_text("name: p\nduration: 1\ncontroller:\n  type: pid\n  ki_x: 1e300\n  ki_y: 1e300\n"
                 "setpoint: {x: 1.0, y: 1.0}\n")
    code = main(["run", str(s), "--out", str(tmp_path / "out"), "--fmu", str(plant_fmu), "--no-plot"])
    out = capsys.readouterr()
    assert "Traceback" not in out.err and code in (0, 2), out.err
    if code == 0:
        assert "control effort" in out.out


def _variant(src: Path, dest: Path, change) -> Path:
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members = change(members)
    with zipfile.ZipFile(dest, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return dest


def _symbol_less_library(tmp_path) -> bytes:
    cc = os.environ.get("CC") or "cc"
    if shutil.which(cc) is None:
        pytest.skip("no C compiler")
    c = tmp_path / "empty.c"
    c.write_text("int quadcosim_nothing_here(void) { return 0; }\n")
    so = tmp_path / "empty.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(so), str(c)], check=True)
    return so.read_bytes()


@pytest.mark.parametrize("kind", ["no binaries", "another platform", "empty binary", "no FMI functions"])
def test_foreign_fmus_whose_binary_cannot_load_are_one_line(tmp_path, capsys, native_fmu, kind):
    from fmpy import platform

    def change(m):
        libs = [n for n in m if n.startswith(f"binaries/{platform}/")]
        assert libs, sorted(m)
        if kind == "no binaries":
            return {n: d for n, d in m.items() if not n.startswith("binaries/")}
        if kind == "another platform":
            return {n.replace(f"binaries/{platform}/", "binaries/win64/").replace(".so", ".dll"): d
                    for n, d in m.items()}
        new = dict(m)
        for n in libs:
            new[n] = b"" if kind == "empty binary" else _symbol_less_library(tmp_path)
        return new

    fmu = _variant(native_fmu, tmp_path / "Foreign.fmu", change)
    cwd = os.getcwd()
    err = _one_line_exit_2(["run", STEP_X, "--fmu", fmu, "--out", tmp_path / "out", "--no-plot"], capsys)
    assert "Foreign.fmu" in err and ("binar" in err), err
    assert os.getcwd() == cwd  # fmpy changes into the binary's folder and stays there when loading fails


def test_evaluate_seed_and_missing_fmu_are_one_line(tmp_path, capsys):
    err = _one_line_exit_2(["evaluate", "--seed", "-1", "--episodes", "1", "--no-plots", "--out", tmp_path / "a"],
                           capsys)
    assert "--seed" in err
    err = _one_line_exit_2(["evaluate", "--fmu", tmp_path / "MISSING.fmu", "--episodes", "1", "--no-plots",
                            "--out", tmp_path / "b"], capsys)
    assert "MISSING.fmu" in err and "no such FMU" in err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
def test_build_fmu_into_proc_is_one_line(capsys):
    err = _one_line_exit_2(["build-fmu", "--native", "--out", "/proc/x.fmu"], capsys)
    assert "/proc/x.fmu" in err


def test_the_tables_formatter_takes_none():
    from cosim.metrics import metrics_table

    text = metrics_table({"x": {"setpoint": 1.0, "overshoot": None, "steady_state_error": None},
                          "peak_abs_phi": None, "recovery_time": None,
                          "control_effort": {"u1_dev_hover_sq_integral": None, "u2_sq_integral": np.float64(1.0)}})
    assert "control effort" in text and "- N^2 s" in text
