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


def _chunk_sweep(load_sweep, root, duration, values, name):
    return load_sweep({
        "name": name,
        "base": str(root / "scenarios" / "paper" / "recover_phi_1.yaml"),
        "set": {"duration": duration},
        "vary": {"initial_state.phi": {"values": [float(v) for v in values]}},
    })


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (1 ms steps)")
    ap.add_argument("--rounds", type=int, default=4,
                    help="the points are split into this many chunks, each run by every method in turn "
                         "(so a change of the machine's load hits all methods alike)")
    ap.add_argument("--in-process", action="store_true", help="also time run_sweep without Dask")
    args = ap.parse_args(argv)

    import numpy as np
    from distributed import Client, LocalCluster

    from cosim.sweep import Journal, load_sweep, run_point, run_sweep

    n = args.points
    values = np.linspace(-1.5, 1.5, n)
    chunks = np.array_split(values, args.rounds)
    base_dir = str(ROOT / "scenarios" / "paper")
    print(f"{n} points, each {args.duration:g} s at 1 ms ({int(round(args.duration / 1e-3))} steps) "
          f"through the plant FMU with the PD; {os.cpu_count()} cores, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}")

    _warm()
    import pandas  # noqa: F401  imported before the clock starts (the table is written with them)
    import pyarrow.parquet  # noqa: F401

    clusters = {}
    for w in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        client = Client(cluster, set_as_default=False)
        pids = set(client.run(_warm).values())
        clusters[w] = (cluster, client, time.perf_counter() - t0, len(pids))

    methods = ["loop", "dask1", "dask2"] + (["inproc"] if args.in_process else [])
    wall = dict.fromkeys(methods, 0.0)
    in_worker = {"dask1": 0.0, "dask2": 0.0}
    cpu_worker = {"dask1": 0.0, "dask2": 0.0}
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        try:
            for k, chunk in enumerate(chunks):
                sweep = _chunk_sweep(load_sweep, ROOT, args.duration, chunk, f"scaling{k}")
                for m in methods:
                    out = Path(td) / f"{m}-{k}"
                    t0 = time.perf_counter()
                    if m == "loop":
                        for p in sweep.points():
                            rec = run_point(sweep.base, p.values, None, base_dir)
                            if rec["status"] != "ok":
                                raise SystemExit(f"point {p.id} failed: {rec['error']}")
                    elif m == "inproc":
                        run_sweep(sweep, out, workers=0, progress=False, plot=False)
                    else:
                        df = run_sweep(sweep, out, client=clusters[int(m[-1])][1], progress=False, plot=False)
                        if not (df["status"] == "ok").all():
                            raise SystemExit(f"{m}: {(df['status'] != 'ok').sum()} failed points")
                    wall[m] += time.perf_counter() - t0
                    if m in in_worker:
                        recs = Journal(out / "journal.jsonl").load().values()
                        in_worker[m] += sum(r["wall_s"] for r in recs)
                        cpu_worker[m] += sum(r["cpu_s"] for r in recs)
        finally:
            for cluster, client, _, _ in clusters.values():
                client.close()
                cluster.close()

    names = {"loop": "plain loop of run_point (this process)", "inproc": "run_sweep, in process (workers=0)"}
    for w in (1, 2):
        _, _, startup, npid = clusters[w]
        names[f"dask{w}"] = f"run_sweep, Dask {w} worker{'s' if w > 1 else ''} ({npid} pids, start-up {startup:.1f} s)"
    print(f"\n{'':58} {'wall s':>8} {'runs/s':>8} {'per run ms':>11}")
    for m in methods:
        print(f"{names[m]:58} {wall[m]:8.2f} {n / wall[m]:8.2f} {1e3 * wall[m] / n:11.1f}")
    per_run = wall["loop"] / n
    print()
    print(f"one run ({args.duration:g} s at 1 ms) in the plain loop: {1e3 * per_run:.1f} ms")
    over = (wall["dask1"] - wall["loop"]) / n
    print(f"Dask overhead per run, 1 worker vs plain loop:        {1e3 * over:+7.2f} ms = "
          f"{100 * over / per_run:+5.1f} % of a run   (target < 10 %)")
    over_w = (wall["dask1"] - in_worker["dask1"]) / n
    print(f"Dask overhead per run, sweep wall - run time in the worker: {1e3 * over_w:+7.2f} ms = "
          f"{100 * over_w / (in_worker['dask1'] / n):+5.1f} % of a run")
    print(f"speed-up 2 workers / 1 worker: {wall['dask1'] / wall['dask2']:.2f}x   (target >= 1.7x)")
    # where a missing speed-up goes: if the workers are busy all the time but each run takes longer
    # with 2 workers, the cores were shared with other processes (CPU contention), not idle in Dask
    for w in (1, 2):
        m = f"dask{w}"
        print(f"  {w} worker{'s' if w > 1 else ' '}: mean run time inside a worker {1e3 * in_worker[m] / n:6.1f} ms, "
              f"(CPU {1e3 * cpu_worker[m] / n:6.1f} ms), workers busy {100 * in_worker[m] / (w * wall[m]):5.1f} % "
              "of the sweep's wall time")
    print("  (run wall time well above its CPU time = the worker waited for a core: other load on the machine)")
    print(f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
