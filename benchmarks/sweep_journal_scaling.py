"""The sweep's bookkeeping at 10^3, 10^4 and 10^5 points: journal appends, resume, the table, memory.

A sweep of N points (a square grid over the initial tilt and rate of ``recover_phi_1``) runs in this
process (``workers=0``) with a stand-in for the co-simulation that returns at once a record of the size a
region-of-attraction point has (its metrics), so what is timed is the sweep's own work per point:

* ``run``: points generated and hashed, each record journaled (one line each, appended), the table built
  and written (``results.csv``, ``results.parquet``) and the metadata;
* ``resume``: the same sweep again on the complete folder: the journal read back (N lines, each checked
  against its point), nothing to run, the table written again;
* ``table``: the table build and write alone (within ``run``);
* the peak resident memory of the process (``ru_maxrss``) of each phase, each in a fresh process.

Linear means a constant cost per point across N; "memory flat" (docs/decisions.md, "Sweeps at scale"): the peak at 10^5 points within
100 MB of the peak at 10^3.

    python benchmarks/sweep_journal_scaling.py [--sizes 1000 10000 100000]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: docs/decisions.md, "Sweeps at scale": the peak memory at the largest size within this many MB of the smallest
MEMORY_TARGET_MB = 100


def fake_run(base, values, fmu_path=None, base_dir=None, trajectory=False):
    """A record like a region-of-attraction point's, without the co-simulation: its cost said to be a real point's
    (7 ms: on Dask the batches, and so the tasks, are the real sweep's), the memory its process's peak."""
    from cosim.studies.run import _peak_rss_mb

    phi, omega = values["initial_state.phi"], values["initial_state.omega"]
    ok = abs(phi) + abs(omega) / 50 < 3
    return {"status": "ok", "error_type": "", "error": "",
            "metrics": {"recovery_time": 1.0 + abs(phi) if ok else None, "peak_abs_phi": abs(phi) + 0.01 * abs(omega)},
            "wall_s": 0.007, "cpu_s": 0.007, "pid": os.getpid(), "rss_mb": _peak_rss_mb()}


def sweep_file(folder: Path, n: int) -> Path:
    side = int(math.isqrt(n))
    base = ROOT / "scenarios" / "paper" / "recover_phi_1.yaml"
    f = folder / f"scale{n}.yaml"
    f.write_text(json.dumps({"name": f"scale{n}", "base": str(base), "set": {"plant.fmu": "native"},
                             "vary": {"initial_state.phi": {"linspace": [-3.0, 3.0, side]},
                                      "initial_state.omega": {"linspace": [-150.0, 150.0, n // side]}}}))
    return f


def child(sweep_path: str, out: str) -> None:
    sys.path.insert(0, str(ROOT))
    from cosim.studies import run as run_mod
    from cosim.studies.spec import load_sweep
    from cosim.studies.table import build_table, write_table

    sweep = load_sweep(sweep_path, max_points=10**6)
    table_s = []
    build, write = run_mod.build_table, run_mod.write_table

    def timed_build(*a):
        t = time.perf_counter()
        df = build(*a)
        table_s.append(time.perf_counter() - t)
        return df

    def timed_write(*a):
        t = time.perf_counter()
        write(*a)
        table_s.append(time.perf_counter() - t)

    run_mod.build_table, run_mod.write_table = timed_build, timed_write
    assert build_table and write_table
    t = time.perf_counter()
    df = run_mod.run_sweep(sweep, out, workers=0, progress=False, run_fn=fake_run, plot=False)
    wall = time.perf_counter() - t
    print(json.dumps({"points": len(df), "wall_s": wall, "table_s": sum(table_s),
                      "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "parquet_mb": (Path(out) / "results.parquet").stat().st_size / 1e6,
                      "journal_mb": (Path(out) / "journal.jsonl").stat().st_size / 1e6}))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(*args.child)
        return 0
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            f = sweep_file(Path(tmp), n)
            out = Path(tmp) / f"out{n}"
            got = {}
            for phase in ("run", "resume"):
                proc = subprocess.run([sys.executable, __file__, "--child", str(f), str(out)], capture_output=True,
                                      text=True, env={**os.environ, "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1"})
                if proc.returncode != 0:
                    print(proc.stderr[-3000:], file=sys.stderr)
                    return 1
                got[phase] = json.loads(proc.stdout.strip().splitlines()[-1])
            rows.append(got)
    print(f"load {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'points':>8s} {'run s':>8s} {'us/pt':>7s} {'table s':>8s} {'resume s':>9s} {'us/pt':>7s} "
          f"{'peak MB run':>11s} {'resume':>7s} {'parquet MB':>10s} {'journal MB':>10s}")
    for r in rows:
        run, res = r["run"], r["resume"]
        n = run["points"]
        print(f"{n:8d} {run['wall_s']:8.2f} {run['wall_s'] / n * 1e6:7.0f} {run['table_s']:8.2f} "
              f"{res['wall_s']:9.2f} {res['wall_s'] / n * 1e6:7.0f} {run['peak_mb']:11.1f} {res['peak_mb']:7.1f} "
              f"{run['parquet_mb']:10.2f} {run['journal_mb']:10.2f}")
    if len(rows) > 1:
        grow = max(rows[-1][p]["peak_mb"] for p in ("run", "resume")) - max(rows[0][p]["peak_mb"] for p in ("run", "resume"))
        print(f"peak memory {rows[-1]['run']['points']} vs {rows[0]['run']['points']} points: +{grow:.1f} MB "
              f"(target within {MEMORY_TARGET_MB} MB: {'met' if grow <= MEMORY_TARGET_MB else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
