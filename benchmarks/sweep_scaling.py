"""Sweep throughput on Dask: runs per second of a 200-point sweep on 1 and 2 workers, and the
per-run overhead of Dask against calling the run function in a plain loop.

Every point is a closed-loop PD co-simulation through the plant FMU, 10 s at a 1 ms
communication step (the paper's recovery scenario, the initial angle varied). Measured side
by side in one process:

* ``loop``: :func:`cosim.sweep.run_point` called for each point in a plain Python loop (one
  warm FMU instance in this process);
* ``sweep, in process``: :func:`cosim.sweep.run_sweep` with ``workers=0`` (journal, table);
* ``sweep, Dask N workers``: :func:`run_sweep` on a LocalCluster of N worker processes (1
  thread each), started and warmed up (modules imported, FMU instantiated) before the clock
  starts; cluster start-up is printed separately.

Targets (issue 7): 2 workers >= 1.7x one worker; Dask overhead per run < 10 % of the run.
The machine is shared: the load average is printed with the figures.

    python benchmarks/sweep_scaling.py [--points 200] [--duration 10]
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _warm():
    """Import and run one short scenario in a worker (FMU instance created and cached)."""
    from cosim.sweep import run_point

    run_point({"name": "warm", "duration": 0.1, "controller": {"type": "pd"},
               "setpoint": {"x": 0.0, "y": 0.0}}, {})
    return os.getpid()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (1 ms steps)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)

    from distributed import Client, LocalCluster

    from cosim.sweep import load_sweep, run_point, run_sweep

    n = args.points
    sweep = load_sweep({
        "name": "scaling",
        "base": str(ROOT / "scenarios" / "paper" / "recover_phi_1.yaml"),
        "set": {"duration": args.duration},
        "vary": {"initial_state.phi": {"linspace": [-1.5, 1.5, n]}},
    })
    points = sweep.points()
    base_dir = str(ROOT / "scenarios" / "paper")
    print(f"{n} points, each {args.duration:g} s at 1 ms ({int(args.duration / 1e-3)} steps) "
          f"through the plant FMU with the PD; {os.cpu_count()} cores, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")

    _warm()
    import pandas  # noqa: F401  imported before the clock starts (the table is written with them)
    import pyarrow.parquet  # noqa: F401

    t0 = time.perf_counter()
    for p in points:
        rec = run_point(sweep.base, p.values, None, base_dir)
        if rec["status"] != "ok":
            raise SystemExit(f"point {p.id} failed: {rec['error']}")
    t_loop = time.perf_counter() - t0
    per_run = t_loop / n
    rows = [("plain loop of run_point", t_loop, 1)]

    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        t0 = time.perf_counter()
        run_sweep(sweep, Path(td) / "inproc", workers=0, progress=False, plot=False)
        rows.append(("run_sweep, in process", time.perf_counter() - t0, 1))
        dask_times = {}
        for w in args.workers:
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
            client = Client(cluster)
            pids = set(client.run(_warm).values())
            startup = time.perf_counter() - t0
            try:
                t0 = time.perf_counter()
                df = run_sweep(sweep, Path(td) / f"dask{w}", client=client, progress=False, plot=False)
                dt = time.perf_counter() - t0
            finally:
                client.close()
                cluster.close()
            if not (df["status"] == "ok").all() or len(df) != n:
                raise SystemExit(f"dask sweep on {w} workers: {(df['status'] != 'ok').sum()} failed points")
            dask_times[w] = dt
            rows.append((f"run_sweep, Dask {w} worker{'s' if w > 1 else ''} ({len(pids)} pids; "
                         f"start-up {startup:.1f} s)", dt, w))

    print(f"\n{'':58} {'wall s':>8} {'runs/s':>8} {'per run ms':>11}")
    for name, dt, _ in rows:
        print(f"{name:58} {dt:8.2f} {n / dt:8.2f} {1e3 * dt / n:11.1f}")
    print()
    print(f"one run ({args.duration:g} s at 1 ms) in the plain loop: {1e3 * per_run:.1f} ms")
    if 1 in dask_times:
        over = (dask_times[1] - t_loop) / n
        print(f"Dask overhead per run (1 worker vs plain loop): {1e3 * over:+.2f} ms = "
              f"{100 * over / per_run:+.1f} % of a run   (target < 10 %)")
    if 1 in dask_times and 2 in dask_times:
        print(f"speed-up 2 workers / 1 worker: {dask_times[1] / dask_times[2]:.2f}x   (target >= 1.7x)")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
