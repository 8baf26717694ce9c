"""Nothing lost (docs/decisions.md, "Hardening: input the project opens"): result folders, interrupted runs and sweeps, the sweep journal's lock.

* a save replaces only a folder holding this project's own result, switched in atomically: kill -9
  or SIGINT at random moments during saves always leaves the old or the new complete result (also
  with the rename-aside fallback used where RENAME_EXCHANGE is missing); foreign files are refused
  and kept; files get the umask's mode;
* Ctrl-C during ``quadcosim run`` (both FMUs): exit 130, the older result intact, the partial one
  marked incomplete in DIR.interrupted-<time>;
* a sweep interrupted after k points (in the master's loop, and by a real Ctrl-C to the process
  group on 0 and 2 workers) journals no interrupt and resumes to the uninterrupted table;
* one sweep per output folder: a second one is refused (exit 2, the PID named), a stale lock taken over.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from cosim.result import METADATA_JSON, RESULT_FORMAT, Result, ResultError
from cosim.studies.common import JOURNAL, RESULTS_CSV, SweepError
from cosim.studies.journal import LOCK, JournalLock
from cosim.studies.run import run_point, run_sweep
from cosim.studies.spec import load_sweep
from quadcosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
STEP_X = ROOT / "scenarios" / "paper" / "step_x.yaml"


def _env(**extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", MPLBACKEND="Agg", PYTHONHASHSEED="0")
    env.update(extra)
    return env


def _digests(d: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())}


def _scenario(tmp_path, name="quick", duration=0.5, **extra) -> Path:
    sc = yaml.safe_load(STEP_X.read_text())
    sc.update(name=name, duration=duration, **extra)
    f = tmp_path / f"{name}.yaml"
    f.write_text(yaml.safe_dump(sc))
    return f


# ------------------------------------------------------------------ folders
def test_a_foreign_metadata_folder_is_refused_before_the_run_and_kept(tmp_path, plant_fmu, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "metadata.json").write_text(json.dumps({"files": ["thesis.tex", "data.csv"]}))
    (out / "thesis.tex").write_text("years of work")
    (out / "data.csv").write_text("1,2,3\n")
    before = _digests(out)
    t0 = time.perf_counter()
    assert main(["run", str(_scenario(tmp_path, duration=20.0)), "--out", str(out), "--fmu", str(plant_fmu)]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 10  # refused before the 20 000 steps, not after them
    assert err.count("\n") == 1 and str(out) in err and "not written by quadcosim" in err, err
    assert _digests(out) == before and not list(tmp_path.glob("out.*"))


def test_files_beside_our_result_or_changed_ones_are_refused_and_kept(tmp_path, capsys):
    d = tmp_path / "r"
    Result([0.0, 1.0], {"x": [1.0, 2.0]}).save(d)
    (d / "notes.txt").write_text("mine")
    before = _digests(d)
    with pytest.raises(ResultError, match=r"does not list \(notes.txt\)"):
        Result([0.0], {"x": [3.0]}).save(d)
    assert _digests(d) == before
    (d / "notes.txt").unlink()
    (d / "result.csv").write_text('"time","x"\n0,7\n')  # edited by hand after the save
    with pytest.raises(ResultError, match="result.csv was changed after quadcosim wrote it"):
        Result([0.0], {"x": [3.0]}).save(d)
    assert (d / "result.csv").read_text() == '"time","x"\n0,7\n'
    plain = tmp_path / "plain"  # a folder of someone's files without any metadata
    plain.mkdir()
    (plain / "a.txt").write_text("a")
    with pytest.raises(ResultError, match=r"not a quadcosim result \(a.txt"):
        Result([0.0], {"x": [3.0]}).save(plain)
    assert (plain / "a.txt").read_text() == "a"
    # via the CLI: exit 2 and one line, before the run
    sc = _scenario(tmp_path)
    assert main(["run", str(sc), "--out", str(plain), "--no-plot"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_a_save_replaces_its_own_result_whole_and_marks_it(tmp_path):
    d = tmp_path / "r"
    Result([0.0, 1.0], {"x": [1.0, 2.0]}, {"scenario_name": "a"}).save(d, {"plot.png": lambda p: p.write_bytes(b"p")})
    meta = json.loads((d / METADATA_JSON).read_text())
    assert meta["format"] == RESULT_FORMAT and meta["format_version"] == 1
    assert set(meta["files"]) == {"result.csv", "plot.png"}
    Result([0.0], {"y": [5.0]}, {"scenario_name": "b"}).save(d)
    assert sorted(p.name for p in d.iterdir()) == ["metadata.json", "result.csv"]
    back = Result.load(d)
    assert back.names == ("y",) and back.metadata["scenario_name"] == "b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # no temporary sibling left
    empty = tmp_path / "empty"  # an empty folder is taken
    empty.mkdir()
    Result([0.0], {"x": [1.0]}).save(empty)
    assert Result.load(empty)["x"][0] == 1.0
    # a result saved by an earlier version (no marker, metadata removed-first saves) is still replaced
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "result.csv").write_text('"time","x"\n0.0,1.0\n')
    digest = hashlib.sha256((legacy / "result.csv").read_bytes()).hexdigest()
    (legacy / METADATA_JSON).write_text(json.dumps({"complete": True, "error": None, "files": {"result.csv": digest}}))
    Result([0.0], {"x": [2.0]}).save(legacy)
    assert Result.load(legacy)["x"][0] == 2.0


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o002, 0o077])
def test_result_files_get_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        d = Result([0.0], {"x": [1.0]}).save(tmp_path / "r", {"plot.png": lambda p: p.write_bytes(b"p")})
        from cosim.result import atomic_write_text

        atomic_write_text(tmp_path / "summary.json", "{}")
    finally:
        os.umask(old)
    for f in ("result.csv", "plot.png", METADATA_JSON):
        assert stat.S_IMODE((d / f).stat().st_mode) == 0o666 & ~mask, f
    assert stat.S_IMODE(d.stat().st_mode) == 0o777 & ~mask
    assert stat.S_IMODE((tmp_path / "summary.json").stat().st_mode) == 0o666 & ~mask


#: saves two different results (A: 50 000 samples and a plot, B: 20 000) into DIR in a loop
SAVER = """
    import sys, numpy as np
    import cosim.result_folder as R
    from cosim.result import Result
    if sys.argv[2] == "no-exchange":
        R.exchange = lambda a, b: False  # the fallback: old folder renamed aside, new one renamed in
    t = np.arange(50000) * 1e-3
    a = Result(t, {"x": np.sin(t), "y": np.cos(t)}, {"scenario_name": "A"})
    b = Result(t[:20000], {"x": t[:20000] * 2}, {"scenario_name": "B"})
    a.save(sys.argv[1], {"plot.png": lambda p: p.write_bytes(b"png" * 100000)})
    print("ready", flush=True)
    while True:
        b.save(sys.argv[1])
        a.save(sys.argv[1], {"plot.png": lambda p: p.write_bytes(b"png" * 100000)})
"""


@pytest.mark.parametrize("mode", ["exchange", "no-exchange"])
def test_kill_9_or_ctrl_c_at_random_moments_of_saves_leaves_a_whole_result(tmp_path, mode):
    d = tmp_path / "r"
    rng = random.Random(12)
    seen = set()
    for i in range(8):
        sig = signal.SIGKILL if i % 2 == 0 else signal.SIGINT
        proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(SAVER), str(d), mode], cwd=ROOT, env=_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready", proc.communicate()[1][-2000:]
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode in (-sig, 1, 130), (proc.returncode, err[-1500:])
        if sig == signal.SIGINT:
            assert "KeyboardInterrupt" in err or proc.returncode == -sig
        res = Result.load(d)  # always one whole result (the fallback's killed switch is put back here)
        name = res.metadata["scenario_name"]
        assert len(res) == {"A": 50000, "B": 20000}[name]
        assert sorted(p.name for p in d.iterdir()) == sorted(["result.csv", METADATA_JSON]
                                                               + (["plot.png"] if name == "A" else []))
        seen.add(name)
        Result.load(d).save(d)  # the next save removes what the killed one left beside
        assert sorted(p.name for p in tmp_path.iterdir()) == ["r"], list(tmp_path.iterdir())
    assert seen  # (which of A and B was hit depends on the timing)


# ------------------------------------------------------------- interrupted run
@pytest.mark.parametrize("kind", ["python", "native"])
def test_ctrl_c_during_run_keeps_the_older_result_and_puts_the_partial_one_beside(tmp_path, plant_fmu,
                                                                                   native_fmu, kind):
    fmu = plant_fmu if kind == "python" else native_fmu
    plant = {"plant": {**yaml.safe_load(STEP_X.read_text())["plant"], "fmu": kind}}
    out = tmp_path / "out"
    quick = _scenario(tmp_path, "quick", 0.5, **plant)
    assert main(["run", str(quick), "--out", str(out), "--fmu", str(fmu), "--no-plot"]) == 0
    before = _digests(out)
    # still running at 8 s on a loaded machine too: the native plant's compiled loop does 5 000 000 steps in ~2 s,
    # so it takes the most steps a run may have (10^7) with 100 RK4 substeps each (~100 s)
    duration, record = (5000.0, 0.01) if kind == "python" else (10000.0, 1.0)
    if kind == "native":
        plant["plant"]["max_substep"] = 1e-5
    long = _scenario(tmp_path, "long", duration, **plant, output={"record_interval": record})
    proc = subprocess.Popen([sys.executable, "-m", "quadcosim", "run", str(long), "--out", str(out), "--fmu", str(fmu)],
                            cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8)  # imports, instantiation, then inside the run
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "Fatal" not in err, err[-2000:]
    assert _digests(out) == before  # the older result, untouched
    found = list(tmp_path.glob("out.interrupted-*"))
    assert len(found) == 1, (found, err[-3000:])
    [where] = found
    assert str(where) in err and "unchanged" in err
    res = Result.load(where)
    assert not res.complete and res.metadata["interrupted"] is True
    assert 0 < res.metadata["steps_done"] < res.metadata["steps"]
    every = round(record / 0.001)  # steps between two recorded rows
    assert len(res) == res.metadata["steps_done"] // every + (res.metadata["steps_done"] % every > 0)
    assert "interrupted (SIGINT)" in res.error
    assert json.loads((where / "metrics.json").read_text())["complete"] is False
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("out")) == ["out", where.name]


@pytest.mark.parametrize("when", ["before the first step", "after the last step"])
def test_ctrl_c_at_either_end_of_a_run_keeps_the_older_result_and_loses_nothing(tmp_path, plant_fmu, capsys,
                                                                               monkeypatch, when):
    """Ctrl-C before the first step (nothing recorded: no folder, no metrics of an empty result) or just after the
    last one, while the FMUs are given back (the whole result goes beside the output, not a bare 'interrupted')."""
    from cosim.master import Master

    out = tmp_path / "out"
    quick = _scenario(tmp_path, "quick", 0.3)
    assert main(["run", str(quick), "--out", str(out), "--fmu", str(plant_fmu), "--no-plot"]) == 0
    before = _digests(out)
    run = Master.run

    def run_with_ctrl_c(self, metadata=None):
        if when == "before the first step":
            os.kill(os.getpid(), signal.SIGINT)
            return run(self, metadata)
        result = run(self, metadata)
        os.kill(os.getpid(), signal.SIGINT)
        return result

    monkeypatch.setattr(Master, "run", run_with_ctrl_c)
    capsys.readouterr()
    assert main(["run", str(quick), "--out", str(out), "--fmu", str(plant_fmu), "--no-plot"]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and f"{out} is unchanged" in err, err
    assert _digests(out) == before
    found = list(tmp_path.glob("out.interrupted-*"))
    if when == "before the first step":
        assert found == [] and "nothing was recorded" in err, (found, err)
        return
    [where] = found
    res = Result.load(where)
    assert res.complete and res.metadata["interrupted"] is True and len(res) == 301
    assert "the whole result" in err and str(where) in err


def test_output_signals_passes_check_and_run_draws_what_was_recorded(tmp_path, plant_fmu, capsys):
    for signals in (["x"], [], ["phi", "u2"]):
        f = _scenario(tmp_path, "rec", 0.3, output={"signals": signals})
        assert main(["check", str(f)]) == 0
        out = tmp_path / f"out{len(signals)}"
        assert main(["run", str(f), "--out", str(out), "--fmu", str(plant_fmu)]) == 0, capsys.readouterr().err
        res = Result.load(out)
        assert res.names == tuple(signals) and len(res) == 301
        assert (out / "plot.png").read_bytes()[:4] == b"\x89PNG"
    bad = _scenario(tmp_path, "bad", 0.3, output={"signals": ["nope"]})
    assert main(["check", str(bad)]) == 1
    assert "output.signals[0]: unknown signal 'nope'" in capsys.readouterr().err


# ----------------------------------------------------------------------- sweeps
BASE = {"name": "sweep_base", "duration": 1.0, "communication_step": 0.001,
        "controller": {"type": "pd", "sample_period": 0.001}, "setpoint": {"x": 0.0, "y": 0.0},
        "initial_state": {"phi": 1.0},
        "metrics": {"wanted": ["recovery_time", "peak_abs_phi", "control_effort", "final_state"]}}
#: 48 points, a third of them failing (an exploding gain, an invalid mass)
SWEEP = {"name": "lossless", "base": "base.yaml",
         "vary": {"initial_state.phi": {"linspace": [0.1, 2.0, 12]},
                  "controller.gains.kp_phi": {"values": [0.04, 1.0e4]},
                  "plant.params.m": {"values": [0.18, -0.1]}}}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweepdef")
    (d / "base.yaml").write_text(yaml.safe_dump(BASE))
    (d / "s.yaml").write_text(yaml.safe_dump(SWEEP))
    return d / "s.yaml"


@pytest.fixture(scope="module")
def reference(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("reference")
    df = run_sweep(load_sweep(sweep_file), out, workers=0, progress=False, plot=False)
    return df, (out / RESULTS_CSV).read_bytes()


def _no_interrupt_records(out: Path) -> list:
    recs = [json.loads(line) for line in (out / JOURNAL).read_text().splitlines()]
    for r in recs:
        assert "nterrupt" not in r["error"] and "SIGINT" not in r["error"], r
        assert r["error_type"] in ("", "ScenarioError", "SimulationError"), r
    return recs


@pytest.mark.parametrize("k", [1, 7, 20])
def test_ctrl_c_inside_a_point_stops_the_sweep_and_the_resume_equals_an_uninterrupted_run(
        sweep_file, reference, tmp_path, k):
    sweep = load_sweep(sweep_file)
    calls = []

    def ctrl_c_in_point_k(base, values, fmu_path, base_dir):
        calls.append(values)
        if len(calls) == k + 1:  # a Ctrl-C that lands inside the master's loop of this point
            threading.Timer(0.02, os.kill, (os.getpid(), signal.SIGINT)).start()
            time.sleep(0.001)
            rec = run_point(base, values, fmu_path, base_dir)
            time.sleep(0.2)
            return rec
        return run_point(base, values, fmu_path, base_dir)

    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep, tmp_path, workers=0, progress=False, plot=False, run_fn=ctrl_c_in_point_k)
    recs = _no_interrupt_records(tmp_path)
    assert len(recs) == k  # the point the signal hit is not journaled (wherever it landed in it)
    assert [r["values"] for r in recs] == calls[:k]
    assert not (tmp_path / RESULTS_CSV).exists() and not (tmp_path / LOCK).exists()
    df = run_sweep(sweep, tmp_path, workers=0, progress=False, plot=False)
    pd.testing.assert_frame_equal(df, reference[0], check_exact=True)
    assert (tmp_path / RESULTS_CSV).read_bytes() == reference[1]


@pytest.mark.parametrize("workers", [0, 2])
def test_a_real_ctrl_c_to_the_process_group_then_resume_gives_the_uninterrupted_table(
        sweep_file, reference, tmp_path, workers):
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "quadcosim", "sweep", str(sweep_file), "--workers", str(workers), "--out", str(out),
           "--quiet"]
    k = random.Random(workers).randint(3, 30)
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 240 and proc.poll() is None:
        with_lines = (out / JOURNAL).exists() and len((out / JOURNAL).read_bytes().splitlines()) >= k
        if with_lines:
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the sweep and its workers
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err, err[-3000:]
    recs = _no_interrupt_records(out)
    assert k <= len(recs) <= 48
    resumed = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resumed: {len(recs)} of 48 points" in resumed.stderr
    assert (out / RESULTS_CSV).read_bytes() == reference[1]


def test_one_sweep_per_output_folder(sweep_file, reference, tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    with JournalLock(out):  # a sweep of this process holds the folder
        assert (out / LOCK).read_text().split() == [str(os.getpid())]
        with pytest.raises(SweepError, match=rf"another sweep \(PID {os.getpid()}\) is running"):
            JournalLock(out).acquire()
        r = subprocess.run([sys.executable, "-m", "quadcosim", "sweep", str(sweep_file), "--workers", "0",
                            "--out", str(out), "--quiet"], cwd=ROOT, env=_env(), capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 2, r.stderr[-2000:]
        assert r.stderr.count("\n") == 1 and f"PID {os.getpid()}" in r.stderr and "another sweep" in r.stderr
        assert sorted(p.name for p in out.iterdir()) == [LOCK]  # nothing read or written
    assert not (out / LOCK).exists()
    # a lock file left by a process that is gone (kill -9) is taken over
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / LOCK).write_text(f"{dead.pid}\n")
    df = run_sweep(load_sweep(sweep_file), out, workers=0, progress=False, plot=False)
    pd.testing.assert_frame_equal(df, reference[0], check_exact=True)
    assert not (out / LOCK).exists()


def test_two_sweeps_at_once_on_one_folder_the_second_is_refused_the_first_completes(sweep_file, tmp_path):
    slow = dict(SWEEP, name="slow", base=str(sweep_file.parent / "base.yaml"))
    slow["vary"] = dict(SWEEP["vary"], **{"initial_state.phi": {"linspace": [0.1, 2.0, 60]}})  # 240 points
    (tmp_path / "slow.yaml").write_text(yaml.safe_dump(slow))
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "quadcosim", "sweep", str(tmp_path / "slow.yaml"), "--workers", "0", "--out",
           str(out), "--quiet"]
    first = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not (out / JOURNAL).exists() or not (out / JOURNAL).read_bytes():
        assert time.monotonic() - t0 < 120 and first.poll() is None, first.communicate()
        time.sleep(0.02)
    second = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert second.returncode == 2 and f"another sweep (PID {first.pid})" in second.stderr, second.stderr[-2000:]
    _, err = first.communicate(timeout=240)
    assert first.returncode == 0, err[-2000:]
    recs = [json.loads(line) for line in (out / JOURNAL).read_text().splitlines()]
    assert len(recs) == 240 and len({r["point_hash"] for r in recs}) == 240  # no point computed twice
    assert len(pd.read_csv(out / RESULTS_CSV)) == 240 and not (out / LOCK).exists()


def test_exchange_swaps_two_folders_in_one_step(tmp_path):
    from cosim.result_folder import exchange

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "1").write_text("a")
    (b / "2").write_text("b")
    if not exchange(a, b):
        pytest.skip("no renameat2(RENAME_EXCHANGE) here (the rename-aside fallback is tested above)")
    assert [p.name for p in a.iterdir()] == ["2"] and [p.name for p in b.iterdir()] == ["1"]


def test_a_killed_run_leaves_no_extraction_folder_after_the_next_run(tmp_path, plant_fmu, wait_until_fmu_loaded):
    """FMUs are extracted under one per-user root (fmikit.archive); what a kill -9 left is removed
    by the next process (its owner's lock is free), not left as quadcosim_fmu_* folders in the temp dir."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = _env(TMPDIR=str(tmp))
    long = _scenario(tmp_path, "long", 500.0, output={"record_interval": 0.01})
    proc = subprocess.Popen([sys.executable, "-m", "quadcosim", "run", str(long), "--out", str(tmp_path / "o"),
                             "--fmu", str(plant_fmu)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    root = tmp / f"quadcosim-{os.getuid()}"
    t0 = time.monotonic()
    while not (root.is_dir() and any(p.is_dir() for p in root.iterdir())):
        assert time.monotonic() - t0 < 60 and proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    wait_until_fmu_loaded(proc)  # the extraction is complete: its binary is loaded
    proc.kill()
    proc.wait()
    left = {p.name for p in root.iterdir() if p.is_dir()}
    assert left  # the killed run's extraction is still there
    quick = _scenario(tmp_path, "quick", 0.2)
    r = subprocess.run([sys.executable, "-m", "quadcosim", "run", str(quick), "--out", str(tmp_path / "q"), "--fmu",
                        str(plant_fmu), "--no-plot"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert not left & {p.name for p in root.iterdir()}
    assert not list(tmp.glob("quadcosim_fmu_*")) and not list(tmp_path.glob("o*"))
