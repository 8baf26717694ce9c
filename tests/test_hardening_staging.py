"""A ``kill -9`` of a native FMU build (``quadcosim export-policy-fmu``, ``build-fmu --native``) leaves its
staging folder beside the output (nothing can run after SIGKILL); the next build of that output removes it,
and only the stagings of dead builds (fmu_plant/staging.py: each holds a lock its builder keeps while it lives)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from fmu_plant.staging import LOCK, remove_stale_stagings, staging_folder

ROOT = Path(__file__).resolve().parent.parent


def _env(**extra):
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg", **extra}


def _stagings(out: Path) -> list[Path]:
    return sorted(p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.stage-"))


_EXPORT_THEN_HANG = """\
import sys, time
from pathlib import Path
import fmu_plant.native_build as nb

def compile_and_hang(*a, **k):  # the compiler 'runs' until the test kills this process
    Path(sys.argv[3]).write_text("compiling")
    time.sleep(600)

nb.compile_for = compile_and_hang
from quadcosim.cli import main
sys.exit(main(["export-policy-fmu", "--policy", sys.argv[1], "--out", sys.argv[2]]))
"""


@pytest.mark.e2e
def test_a_killed_export_policy_fmu_leaves_a_staging_folder_the_next_run_removes(tmp_path):
    out = tmp_path / "dist" / "Policy.fmu"
    marker = tmp_path / "compiling"
    policy = str(ROOT / "results" / "ppo" / "policy")
    proc = subprocess.Popen([sys.executable, "-c", _EXPORT_THEN_HANG, policy, str(out), str(marker)], cwd=ROOT,
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 240
        while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert marker.exists(), proc.stderr.read() if proc.poll() is not None else "no compile after 240 s"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    left = _stagings(out)
    assert len(left) == 1 and (left[0] / "sources").is_dir() and (left[0] / LOCK).is_file(), left
    foreign = out.parent / f".{out.name}.stage-mine"  # the same name pattern, not a staging of ours: kept
    foreign.mkdir()
    (foreign / "notes.txt").write_text("a user's")

    p = subprocess.run([sys.executable, "-m", "quadcosim", "export-policy-fmu", "--policy", policy, "--out",
                        str(out)], cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert out.is_file()
    assert _stagings(out) == [foreign] and (foreign / "notes.txt").read_text() == "a user's"


def test_the_staging_of_a_running_build_is_kept_and_a_dead_ones_removed(tmp_path):
    out = tmp_path / "X.fmu"
    code = textwrap.dedent(f"""
        import sys, time
        from fmu_plant.staging import staging_folder
        with staging_folder({str(out)!r}) as stage:
            print(stage, flush=True)
            sys.stdin.readline()  # held until the test answers
    """)
    live = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=_env(), stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        held = Path(live.stdout.readline().strip())
        assert held.is_dir() and (held / LOCK).is_file()
        assert remove_stale_stagings(out) == [] and held.is_dir()  # alive: its lock is held
        with staging_folder(out) as mine:  # another build of the same output meanwhile: both coexist
            assert held.is_dir() and mine.is_dir() and mine != held
        assert not mine.exists() and held.is_dir()
        live.kill()  # dies without cleaning up, like kill -9
        live.wait(timeout=30)
    finally:
        if live.poll() is None:
            live.kill()
        live.stdin.close()
        live.stdout.close()
    assert held.is_dir()
    assert remove_stale_stagings(out) == [held] and not held.exists()


def test_only_our_stagings_are_ever_removed(tmp_path):
    out = tmp_path / "X.fmu"
    no_lock = tmp_path / ".X.fmu.stage-abc"  # the pattern without our lock file (a user's, or one being made)
    no_lock.mkdir()
    other_output = tmp_path / ".Y.fmu.stage-abc"  # another output's staging (dead): not this build's business
    other_output.mkdir()
    (other_output / LOCK).write_text("")
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / LOCK).write_text("")
    link = tmp_path / ".X.fmu.stage-link"  # a symlink to a folder with a lock file: never followed
    link.symlink_to(target, target_is_directory=True)
    file_ = tmp_path / ".X.fmu.stage-file"
    file_.write_text("")
    assert remove_stale_stagings(out) == []
    assert all(p.exists() for p in (no_lock, other_output, target / LOCK, link, file_))
    dead = tmp_path / ".X.fmu.stage-dead"
    dead.mkdir()
    (dead / LOCK).write_text("")  # a lock file nobody holds: its builder is gone
    assert remove_stale_stagings(out) == [dead] and not dead.exists()
