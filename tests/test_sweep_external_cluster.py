"""Sweeps on a real Dask cluster (docs/decisions.md, "Sweeps at scale"): ``dask scheduler`` and two ``dask worker`` processes (the
``distributed`` package's own commands) on 127.0.0.1 at a free port, started per test, bounded in time and
cleaned up; ``quadcosim sweep --scheduler tcp://127.0.0.1:PORT`` in a subprocess.

* the table is the in-process one byte for byte, and the same with the FMU instances reused or created
  for every point (``QUADCOSIM_INSTANCE_REUSE=0``), for the pythonfmu and the native plant, on 0, 1 and 2
  embedded workers and on the external cluster;
* a worker killed (SIGKILL) during a 2,000-point sweep: the sweep ends with every point exactly once;
* a scheduler that cannot be reached, or that goes away during the sweep: exit 2 with one line and no
  traceback, the journal intact, and the sweep resumed completes with the table of an uninterrupted run.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("distributed", reason="the cluster tests need the studies extra (Dask)")
pytest.importorskip("pandas", reason="the cluster tests need the studies extra")

from cosim.studies.common import JOURNAL, RESULTS_CSV, RESULTS_PARQUET  # noqa: E402

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[1]
#: the longest a cluster process may take to start, and a sweep to end
START_S, SWEEP_S = 90, 600
PY = sys.executable
DASK = str(Path(PY).with_name("dask"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(**extra) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1",
           "PYTHONHASHSEED": "0", **extra}
    return env


class Cluster:
    """A scheduler and ``n`` single-threaded workers (no nanny: a killed worker stays dead) on 127.0.0.1."""

    def __init__(self, tmp: Path, n: int = 2, **env):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.procs, self.workers = [], []
        self.log = tmp / f"cluster-{self.port}.log"
        log = open(self.log, "ab")
        common = dict(stdout=log, stderr=subprocess.STDOUT, start_new_session=True, cwd=tmp, env=_env(**env))
        self.scheduler = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                           "--no-dashboard", "--no-show"], **common)
        self.procs.append(self.scheduler)
        for _ in range(n):
            w = subprocess.Popen([DASK, "worker", self.address, "--nthreads", "1", "--nworkers", "1", "--no-nanny",
                                  "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"], **common)
            self.procs.append(w)
            self.workers.append(w)
        self.wait_for(n)

    def wait_for(self, n: int):
        from distributed import Client

        deadline = time.monotonic() + START_S
        while True:
            try:
                with Client(self.address, timeout=5) as c:
                    c.wait_for_workers(n, timeout=max(1, deadline - time.monotonic()))
                    return
            except (OSError, TimeoutError):
                if time.monotonic() > deadline or any(p.poll() is not None for p in self.procs):
                    raise AssertionError(f"the cluster did not start: {self.log.read_text()[-2000:]}") from None
                time.sleep(0.5)

    def close(self):
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c
    finally:
        c.close()


def _sweep_file(tmp: Path, name: str, n: int, fmu: str = "native", duration: float = 0.3) -> Path:
    base = yaml.safe_load((ROOT / "scenarios" / "paper" / "recover_phi_1.yaml").read_text())
    base["plant"]["fmu"] = fmu
    base["duration"] = duration
    (tmp / f"{name}-base.yaml").write_text(yaml.safe_dump(base))
    f = tmp / f"{name}.yaml"
    f.write_text(yaml.safe_dump({"name": name, "base": f"{name}-base.yaml",
                                 "vary": {"initial_state.phi": {"linspace": [-1.0, 1.0, n]}},
                                 "success": {"recovery_time": {"max": duration}}}))
    return f


def _sweep(*args, timeout=SWEEP_S, **env) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "quadcosim", "sweep", *map(str, args), "--quiet"], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT, env=_env(**env))


def _tables(out: Path) -> tuple[bytes, bytes]:
    return (out / RESULTS_CSV).read_bytes(), (out / RESULTS_PARQUET).read_bytes()


def _journal_ids(out: Path) -> list[int]:
    return [json.loads(line)["point_id"] for line in (out / JOURNAL).read_text().splitlines()]


@pytest.mark.parametrize("fmu", ["native", "python"])
def test_the_same_table_reused_or_not_on_0_1_2_workers_and_the_external_cluster(tmp_path, cluster, fmu):
    f = _sweep_file(tmp_path, f"same_{fmu}", 6, fmu=fmu)
    runs = {"fresh-0": (["--workers", "0"], {"QUADCOSIM_INSTANCE_REUSE": "0"}),
            "reuse-0": (["--workers", "0"], {}), "reuse-1": (["--workers", "1"], {}),
            "reuse-2": (["--workers", "2"], {}), "fresh-2": (["--workers", "2"], {"QUADCOSIM_INSTANCE_REUSE": "0"}),
            "external": (["--scheduler", cluster.address], {})}
    tables = {}
    for name, (where, env) in runs.items():
        proc = _sweep(f, *where, "--out", tmp_path / name, **env)
        assert proc.returncode == 0, (name, proc.stderr[-2000:])
        tables[name] = _tables(tmp_path / name)
    first = tables["fresh-0"]
    assert first[0].count(b"\n") == 7 and b",ok," in first[0]
    for name, t in tables.items():
        assert t == first, name


def test_a_worker_killed_during_a_2000_point_sweep_loses_no_point_and_runs_none_twice(tmp_path, cluster):
    f = _sweep_file(tmp_path, "kill", 2000, duration=0.05)
    out = tmp_path / "out"
    proc = subprocess.Popen([PY, "-m", "quadcosim", "sweep", str(f), "--scheduler", cluster.address, "--out",
                             str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=_env())
    try:
        deadline = time.monotonic() + SWEEP_S
        while not ((out / JOURNAL).exists() and (out / JOURNAL).read_bytes().count(b"\n") >= 200):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.2)
        victim = cluster.workers[0]
        os.kill(victim.pid, signal.SIGKILL)
        done_at_kill = (out / JOURNAL).read_bytes().count(b"\n")
        _, err = proc.communicate(timeout=SWEEP_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert victim.wait(timeout=30) == -signal.SIGKILL
    assert proc.returncode == 0, err[-2000:]
    assert done_at_kill < 2000  # killed mid-sweep
    ids = _journal_ids(out)
    assert sorted(ids) == list(range(2000))  # every point exactly once
    csv = (out / RESULTS_CSV).read_text().splitlines()
    assert len(csv) == 2001 and all(",ok," in line for line in csv[1:])


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    f = _sweep_file(tmp_path, "nowhere", 3)
    proc = _sweep(f, "--scheduler", f"tcp://127.0.0.1:{_free_port()}", "--out", tmp_path / "out", timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot connect to" in lines[0] and "Traceback" not in proc.stderr, proc.stderr


def test_a_scheduler_gone_mid_sweep_stops_it_cleanly_and_a_resume_completes(tmp_path):
    f = _sweep_file(tmp_path, "gone", 2000, duration=0.05)
    out = tmp_path / "out"
    c = Cluster(tmp_path)
    try:
        proc = subprocess.Popen([PY, "-m", "quadcosim", "sweep", str(f), "--scheduler", c.address, "--out",
                                 str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=ROOT, env=_env())
        deadline = time.monotonic() + SWEEP_S
        while not ((out / JOURNAL).exists() and (out / JOURNAL).read_bytes().count(b"\n") >= 200):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.2)
        os.killpg(c.scheduler.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=SWEEP_S)
    finally:
        c.close()
    assert proc.returncode in (1, 2), err[-2000:]
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
    ids = _journal_ids(out)  # every line a record (nothing cut), no point twice
    assert len(ids) == len(set(ids)) and len(ids) < 2000
    resumed = _sweep(f, "--workers", "0", "--out", out)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resumed: {len(ids)} of 2000 points from the journal" in resumed.stderr
    whole = _sweep(f, "--workers", "0", "--out", tmp_path / "whole")
    assert whole.returncode == 0
    assert _tables(out) == _tables(tmp_path / "whole")
    assert sorted(_journal_ids(out)) == list(range(2000))
