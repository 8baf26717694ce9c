"""Runs per second of ``quadcosim sweep`` on each backend, side by side: in its own process (``--workers 0``),
an embedded cluster of 1 and 2 workers, and an external cluster (``dask scheduler`` + 2 ``dask worker``
processes on 127.0.0.1, started here and timed apart: a cluster a user already has running).

The points are a slice of the fine region-of-attraction study (``scenarios/sweeps/region_of_attraction_fine.yaml``:
native plant, compiled loop, 8 s at 1 ms, the FMU instances reused): ``--side`` x ``--side`` initial states over
the same ranges. Each backend runs the same sweep into a fresh folder as one ``quadcosim sweep`` process, timed
from its start to its exit (start-up, cluster, journal, table included); the figures are runs/s over the
points, with the load average (on a shared machine, compare the backends within one run). The tables must be
byte-identical across backends (checked).

    python benchmarks/sweep_backends.py [--side 20]
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
FINE = ROOT / "scenarios" / "sweeps" / "region_of_attraction_fine.yaml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", "OMP_NUM_THREADS": "1", "PYTHONHASHSEED": "0"}


def start_cluster(tmp: Path, n: int = 2):
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(tmp / "cluster.log", "ab")
    kw = dict(stdout=log, stderr=subprocess.STDOUT, start_new_session=True, cwd=tmp, env=_env())
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                               "--no-show"], **kw)]
    procs += [subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                "--host", "127.0.0.1"], **kw) for _ in range(n)]
    deadline = time.monotonic() + 120
    while True:
        try:
            with Client(address, timeout=5) as c:
                c.wait_for_workers(n, timeout=max(1, deadline - time.monotonic()))
            return address, procs
        except (OSError, TimeoutError):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--side", type=int, default=20, help="points per axis (default 20: 400 points)")
    args = ap.parse_args(argv)
    spec = yaml.safe_load(FINE.read_text())
    spec["name"] = "backends"
    spec["base"] = str((FINE.parent / spec["base"]).resolve())
    spec.pop("plot", None)
    for f in spec["vary"].values():
        f["linspace"][2] = args.side
    n = args.side * args.side
    with tempfile.TemporaryDirectory(prefix="quadcosim_backends_") as td:
        td = Path(td)
        f = td / "backends.yaml"
        f.write_text(yaml.safe_dump(spec))
        address, procs = start_cluster(td)
        try:
            rows = []
            for name, where in (("in its process (--workers 0)", ["--workers", "0"]),
                                ("embedded, 1 worker", ["--workers", "1"]),
                                ("embedded, 2 workers", ["--workers", "2"]),
                                ("external cluster, 2 workers", ["--scheduler", address])):
                out = td / name.split()[0] / str(len(rows))
                load = os.getloadavg()[0]
                t = time.perf_counter()
                proc = subprocess.run([sys.executable, "-m", "quadcosim", "sweep", str(f), *where, "--out", str(out),
                                       "--quiet"], capture_output=True, text=True, cwd=ROOT, env=_env())
                wall = time.perf_counter() - t
                if proc.returncode != 0:
                    print(proc.stderr[-2000:], file=sys.stderr)
                    return 1
                rows.append((name, wall, load, (out / "results.csv").read_bytes()))
        finally:
            for p in procs:
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
    print(f"{n} points of the fine region-of-attraction study (native plant, compiled loop, 8 s at 1 ms), "
          "whole quadcosim sweep processes:")
    for name, wall, load, _ in rows:
        print(f"  {name:30s} {wall:8.1f} s  {n / wall:7.1f} runs/s   (load {load:.1f} at its start)")
    same = all(r[3] == rows[0][3] for r in rows)
    print(f"tables byte-identical across the backends: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
