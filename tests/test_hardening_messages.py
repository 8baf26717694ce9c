"""Clear errors (docs/decisions.md, "Hardening: input the project opens"): each bad input of the command line is exit code 2 and one line on stderr
naming the file (or option) and the problem - never a traceback.

Every command runs through :func:`quadcosim.cli.main`, as the console entry point does. The
read-only cases make the folder read-only with chmod; as root (who may write anyway) the
permission check is made to see the folder as read-only instead.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
import yaml

from quadcosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
SCENARIO = PAPER / "open_loop_moment_step.yaml"
QUICK = {"name": "quick", "duration": 0.01, "plant": {"kind": "linear"}, "controller": {"type": "pd"},
         "setpoint": {"x": 1.0, "y": 1.0}}


def _write(path: Path, content) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content, sort_keys=False),
                        encoding="utf-8")
    return path


def _scenario_with_table(d: Path, table) -> Path:
    src = {"type": "table", "signal": "wind_fx", "file": str(table)}
    return _write(d / "table.yaml", {**QUICK, "disturbances": [src]})


def _sweep(d: Path, vary, **extra) -> Path:
    return _write(d / "sweep.yaml", {"name": "s", "base": QUICK, "vary": vary, **extra})


def _huge(path: Path) -> Path:
    """A sparse file of zero bytes, one byte above the table limit (no disk space used)."""
    from controllers.sources import MAX_TABLE_BYTES

    with open(path, "wb") as f:
        f.truncate(MAX_TABLE_BYTES + 1)
    return path


def _sweep_text(d: Path, spec: str) -> Path:
    """A sweep file written as text (YAML's .inf and .nan), its base scenario beside it."""
    _write(d / "base.yaml", QUICK)
    return _write(d / "inf.yaml", f"name: s\nbase: base.yaml\nvary:\n  initial_state.phi: {spec}\n")


def _journal(d: Path, content) -> tuple[Path, Path]:
    out = d / "out"
    out.mkdir()
    if content is None:
        (out / "journal.jsonl").mkdir()
    else:
        _write(out / "journal.jsonl", content)
    return _sweep(d, {"initial_state.phi": {"values": [0.0, 0.1]}}), out


# name -> (argv from the tmp folder, what the one line must say)
CASES = {
    "non-UTF-8 scenario": (lambda d: ["run", str(_write(d / "l1.yaml", "name: caf\xe9\n".encode("latin-1")))],
                           "l1.yaml: line 1: not UTF-8 text (byte 0xe9 at offset 9)"),
    "non-UTF-8 on line 2": (lambda d: ["run", str(_write(d / "l1.yaml", b"name: t\n\xff\n")), "--no-plot"],
                            "l1.yaml: line 2: not UTF-8 text (byte 0xff at offset 8)"),
    "20000-deep nesting": (lambda d: ["run", str(_write(d / "deep.yaml", "a: " + "[" * 20000 + "]" * 20000))],
                           "deep.yaml: line 1, column 53: invalid YAML: nested deeper than 50 levels"),
    "alias bomb": (lambda d: ["run", str(_write(d / "bomb.yaml", "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 10)}]\n" for i in range(8))))],
        "bomb.yaml: line 6, column 4: invalid YAML: more than 200000 values once its aliases are expanded"),
    "a YAML list": (lambda d: ["run", str(_write(d / "list.yaml", "- 1\n- 2\n"))],
                    "list.yaml: (top level): expected a mapping of scenario keys, got list"),
    "a folder as scenario": (lambda d: ["run", str(d)], "cannot read the file: Is a directory"),
    "duration 1e300": (lambda d: ["run", str(_write(d / "long.yaml", {**QUICK, "duration": 1e300,
                                                                     "output": {"record_interval": 1e299}}))],
                       "long.yaml: duration: 1e+300 s / communication_step 0.001 s is 1e+303 steps, above the limit"),
    "Latin-1 CSV table": (
        lambda d: ["run", str(_scenario_with_table(d, _write(d / "t.csv", b"time,wind_fx\n0,1\n1,caf\xe9\n")))],
        "t.csv' line 3: not UTF-8 text (byte 0xe9); save the table as UTF-8"),
    "CSV table /dev/zero": (lambda d: ["run", str(_scenario_with_table(d, "/dev/zero"))],
                            "table.yaml: disturbances[0].file: '/dev/zero' "),
    "CSV table of 64 MiB": (lambda d: ["run", str(_scenario_with_table(d, _huge(d / "zeros.csv")))],
                            "zeros.csv' is larger than 64 MiB (the limit for a table)"),
    "sweep range inf": (lambda d: ["sweep", "--check", str(_sweep_text(d, "{range: [0, .inf, 0.1]}"))],
                        "inf.yaml: vary.initial_state.phi.range[1]: must be a finite number, got inf"),
    "sweep range NaN": (lambda d: ["sweep", "--check", str(_sweep_text(d, "{range: [0, 1, .nan]}"))],
                        "inf.yaml: vary.initial_state.phi.range[2]: must be a finite number, got nan"),
    "sweep of 10^7 points": (lambda d: ["sweep", "--check", str(_sweep(d, {
        "initial_state.phi": {"linspace": [0, 1, 10000]}, "initial_state.omega": {"linspace": [0, 1, 1000]}}))],
        "sweep.yaml: vary: 10000 (initial_state.phi) x 1000 (initial_state.omega) = 10000000 points, above the limit "
        "of 100000 points (raise it with --max-points)"),
    "journal record without status": (
        lambda d: ["sweep", "--workers", "0", "--quiet", "--out", str((s := _journal(d, '{"point_hash": "x"}\n'))[1]),
                   str(s[0])], "journal.jsonl: line 1: a record without a status (ok or failed)"),
    "journal line that is a list": (
        lambda d: ["sweep", "--workers", "0", "--quiet", "--out", str((s := _journal(d, "[1, 2]\n"))[1]), str(s[0])],
        "journal.jsonl: line 1: expected a record (a JSON object), got a list"),
    "journal that is a folder": (
        lambda d: ["sweep", "--workers", "0", "--quiet", "--out", str((s := _journal(d, None))[1]), str(s[0])],
        "journal.jsonl: is a folder, not a sweep journal"),
    "policy config.json not UTF-8": (
        lambda d: ["import-policy", str(_write(d / "p.zip", b"PK")), "--out", str(d / "pol"), "--trust", "--config",
                   str(_write(d / "config.json", b'{"env": "\xe9"}'))], "config.json: not UTF-8 text"),
    "policy config.json a list": (
        lambda d: ["import-policy", str(_write(d / "p.zip", b"PK")), "--out", str(d / "pol"), "--trust", "--config",
                   str(_write(d / "config.json", "[1, 2]"))], "config.json: expected a JSON object"),
    "policy.json not UTF-8": (
        lambda d: ["evaluate", "--policy", str(_write(d / "pol" / "policy.json", b'{"a": "\xe9"}').parent)],
        "policy.json: not UTF-8 text"),
    "policy.json a list": (
        lambda d: ["evaluate", "--policy", str(_write(d / "pol" / "policy.json", "[1]").parent)],
        "policy.json: expected a JSON object"),
    "evaluate --policy /nope.zip": (lambda d: ["evaluate", "--policy", "/nope.zip"], "'/nope.zip' does not exist"),
}
# --out that is a file, for every command that writes a folder or a file
OUT_COMMANDS = {
    "run": lambda out: ["run", str(SCENARIO), "--no-plot", "--out", out],
    "run --all": lambda out: ["run", "--all", str(PAPER), "--no-plot", "--out", out],
    "paper": lambda out: ["paper", "--no-plot", "--out", out],
    "build-fmu": lambda out: ["build-fmu", "--out", out],
    "report": lambda out: ["report", "--out", out],
    "train": lambda out: ["train", "--timesteps", "64", "--out", out],
    "export-crosscheck": lambda out: ["export-crosscheck", "--out", out],
}


def _one_line_error(capsys, argv, expected):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, (rc, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"quadcosim {argv[0]}: error: "), lines[0]
    if expected:
        assert expected in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_and_exit_2(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    build, expected = CASES[name]
    _one_line_error(capsys, build(tmp_path), expected)


def test_check_lists_the_problem_under_the_file(tmp_path, capsys):
    """``check`` (exit 1 for an invalid file) names the file, then each problem with its key."""
    f = _scenario_with_table(tmp_path, _huge(tmp_path / "zeros.csv"))
    assert main(["check", str(f)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.splitlines() == [f"{f}: INVALID", f"  - disturbances[0].file: '{tmp_path / 'zeros.csv'}' is larger "
                                                 "than 64 MiB (the limit for a table)"]


@pytest.mark.parametrize("command", list(OUT_COMMANDS))
def test_out_that_is_a_file_is_one_line(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path / "afile", "x")
    out = "afile/x.fmu" if command == "build-fmu" else "afile"
    line = _one_line_error(capsys, OUT_COMMANDS[command](out), "--out: ")
    assert "'afile" in line and ("is not a folder" in line or "exists and is not a folder" in line)
    assert (tmp_path / "afile").read_text() == "x"


@pytest.fixture
def read_only(tmp_path, monkeypatch):
    """A read-only folder (chmod 555; as root also hidden from os.access, which root passes)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    if os.geteuid() == 0:
        real = os.access

        def access(path, mode, *a, **kw):
            p = Path(path).absolute()
            if (p == ro or ro in p.parents) and mode & os.W_OK:
                return False
            return real(path, mode, *a, **kw)

        monkeypatch.setattr(os, "access", access)
    yield ro
    ro.chmod(stat.S_IRWXU)


@pytest.mark.parametrize("command", list(OUT_COMMANDS))
def test_out_in_a_read_only_folder_is_one_line(command, read_only, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = "ro/x.fmu" if command == "build-fmu" else "ro/sub"
    line = _one_line_error(capsys, OUT_COMMANDS[command](out), "--out: ")
    assert "ro" in line and "not writable" in line


def test_run_all_reports_a_bad_file_and_runs_the_others(tmp_path, capsys):
    folder = tmp_path / "batch"
    _write(folder / "a_bad.yaml", b"name: caf\xe9\n")
    _write(folder / "b_deep.yaml", "a: " + "[" * 20000 + "]" * 20000)
    _write(folder / "c_good.yaml", QUICK)
    rc = main(["run", "--all", str(folder), "--no-plot", "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert rc == 1 and "Traceback" not in captured.err
    assert f"{folder / 'a_bad.yaml'}: error: {folder / 'a_bad.yaml'}: line 1: not UTF-8 text" in captured.err
    assert f"{folder / 'b_deep.yaml'}: error: " in captured.err and "nested deeper than 50" in captured.err
    assert "1 of 3 scenarios ran" in captured.out
    meta = json.loads((tmp_path / "out" / "quick" / "metadata.json").read_text(encoding="utf-8"))
    assert meta and (tmp_path / "out" / "quick" / "result.csv").is_file()
