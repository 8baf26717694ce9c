"""The memory of a sweep's processes after 10^3 and after 10^5 points: the client (the sweep's own process, with the
embedded scheduler) and each of its 2 Dask workers, side by side.

Each size runs as one fresh process: a square grid over the initial tilt and rate of ``recover_phi_1`` (the
region-of-attraction study's fields) on an embedded cluster of 2 workers, with a stand-in for the co-simulation
that returns at once a record of a region-of-attraction point (its metrics) and says it took 7 ms (a real point's
cost: the batches, and so the number of tasks the scheduler and the client handle, are the real sweep's). What
grows with the number of points is then the sweep's own bookkeeping: the points and their hashes, the records
the table is built from, the journal, the futures and the scheduler's task states, the table's writing.

Printed: the client's peak resident memory (``ru_maxrss``), and each worker's (the records' ``rss_mb``, the
worker's own peak when it ran its last point), at each size; the target (docs/decisions.md, "Sweeps at scale"):
within 100 MB of the figures at 10^3 points. The co-simulation's own memory in a worker over a real study is in
the journal of any sweep (``rss_mb``): ``--journal DIR`` prints it for a finished sweep folder (its first 10^3
points against its last), with the client's peak from ``DIR/run-log.json``.

    python benchmarks/sweep_memory.py [--sizes 1000 100000] [--journal DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from sweep_journal_scaling import fake_run, sweep_file  # noqa: E402  (the same stand-in and grid)

#: docs/decisions.md, "Sweeps at scale": the peak memory at the largest size within this many MB of the smallest
MEMORY_TARGET_MB = 100


def child(sweep_path: str, out: str, workers: int) -> None:
    sys.path.insert(0, str(ROOT))
    from cosim.studies.run import run_sweep
    from cosim.studies.spec import load_sweep

    sweep = load_sweep(sweep_path, max_points=10**6)
    t = time.perf_counter()
    df = run_sweep(sweep, out, workers=workers, progress=False, run_fn=fake_run, plot=False)
    wall = time.perf_counter() - t
    workers_mb = {}
    with open(Path(out) / "journal.jsonl") as f:
        for line in f:
            rec = json.loads(line)
            workers_mb[rec["pid"]] = max(workers_mb.get(rec["pid"], 0.0), rec["rss_mb"] or 0.0)
    print(json.dumps({"points": len(df), "wall_s": wall, "client_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                      / 1024, "workers_mb": sorted(workers_mb.values())}))


def from_journal(folder: Path) -> int:
    """The workers' memory over a finished sweep (its journal's ``rss_mb``) and the client's peak (its run log)."""
    first, last = {}, {}
    with open(folder / "journal.jsonl") as f:
        for i, line in enumerate(f):
            rec = json.loads(line)
            pid, mb = rec.get("pid"), rec.get("rss_mb")
            if mb is None:
                continue
            if i < 1000:
                first[pid] = max(first.get(pid, 0.0), mb)
            last[pid] = max(last.get(pid, 0.0), mb)
    print(f"{folder}: {i + 1} records; worker peak RSS (MB) after its points among the first 1,000 -> at the end:")
    for pid in sorted(last):
        print(f"  worker {pid}: {first.get(pid, float('nan')):.1f} -> {last[pid]:.1f} "
              f"(+{last[pid] - first.get(pid, last[pid]):.1f})")
    log = folder / "run-log.json"
    if log.exists():
        print(f"  client peak RSS: {json.loads(log.read_text()).get('peak_rss_mb')} MB")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 100_000])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--journal", type=Path, help="a finished sweep folder: its workers' memory over the study")
    ap.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.child[0], args.child[1], int(args.child[2]))
        return 0
    if args.journal:
        return from_journal(args.journal)
    rows = []
    env = {**os.environ, "PYTHONHASHSEED": "0", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory(prefix="quadcosim_memory_") as tmp:
        for n in args.sizes:
            f = sweep_file(Path(tmp), n)
            proc = subprocess.run([sys.executable, __file__, "--child", str(f), str(Path(tmp) / f"out{n}"),
                                   str(args.workers)], capture_output=True, text=True, env=env)
            if proc.returncode != 0:
                print(proc.stderr[-3000:], file=sys.stderr)
                return 1
            rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(f"{args.workers} embedded workers, a stand-in run (a region-of-attraction record, said to cost 7 ms); "
          f"load {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'points':>8s} {'wall s':>8s} {'client peak MB':>15s}  workers' peak MB")
    for r in rows:
        print(f"{r['points']:8d} {r['wall_s']:8.1f} {r['client_mb']:15.1f}  "
              + " ".join(f"{w:.1f}" for w in r["workers_mb"]))
    if len(rows) > 1:
        a, b = rows[0], rows[-1]
        grow_c = b["client_mb"] - a["client_mb"]
        grow_w = max(b["workers_mb"]) - max(a["workers_mb"])
        for who, grow in (("client", grow_c), ("workers", grow_w)):
            print(f"{who}: {b['points']} vs {a['points']} points: {grow:+.1f} MB (target within {MEMORY_TARGET_MB} MB: "
                  f"{'met' if grow <= MEMORY_TARGET_MB else 'NOT met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
