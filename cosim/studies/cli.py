"""``quadcosim sweep`` (the ``animate`` subcommand is :mod:`cosim.viz.cli`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from fmikit.arguments import whole
from fmikit.locations import RUNS

#: local worker processes per core at most (each is a Python process holding an FMU instance)
MAX_WORKERS_PER_CORE = 4


def _sweep(args) -> int:
    from .common import RESULTS_CSV, RESULTS_PARQUET, SUMMARY
    from .run import run_sweep
    from .spec import MAX_POINTS, load_sweep

    if args.workers is not None and args.workers < 0:
        print(f"quadcosim sweep: error: --workers: must be >= 0, got {args.workers}", file=sys.stderr)
        return 2
    cores = os.cpu_count() or 1
    if args.workers is not None and args.workers > MAX_WORKERS_PER_CORE * cores:
        print(f"quadcosim sweep: error: --workers: {args.workers} is more than {MAX_WORKERS_PER_CORE} per core "
              f"({cores} cores here); each worker is a process with its own FMU", file=sys.stderr)
        return 2
    if args.keep_trajectories < 0:
        print(f"quadcosim sweep: error: --keep-trajectories: must be >= 0, got {args.keep_trajectories}",
              file=sys.stderr)
        return 2
    if args.max_points is not None and args.max_points < 1:
        print(f"quadcosim sweep: error: --max-points: must be >= 1, got {args.max_points}", file=sys.stderr)
        return 2
    from ..resources import resolve_input

    sweep = load_sweep(resolve_input(args.sweep), max_points=args.max_points or MAX_POINTS)
    if args.check:
        print(f"{args.sweep}: ok ({sweep.n_points} points over {', '.join(sweep.paths)})")
        return 0
    if args.workers != 0 and args.scheduler is None:
        from .run import prestart_local_workers

        prestart_local_workers()  # the workers' imports go on while this process imports pandas and Dask
    # the studies extra's table libraries before any point runs (not after a long sweep)
    import pandas  # noqa: F401
    import pyarrow  # noqa: F401

    out = Path(args.out) if args.out else RUNS / "studies" / sweep.name
    df = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                   retry_failed=args.retry_failed, keep_trajectories=args.keep_trajectories)
    n_ok = int((df["status"] == "ok").sum())
    print(f"{sweep.name}: {len(df)} points, {n_ok} ok, {len(df) - n_ok} failed -> "
          f"{out / RESULTS_CSV}, {out / RESULTS_PARQUET}")
    if "success" in df:
        print(f"success: {int(df['success'].fillna(False).astype(bool).sum())} of {len(df)}")
    if sweep.plot:
        print(f"plot: {out / (sweep.name + '.png')}; summary: {out / SUMMARY}")
    if args.keep_trajectories:
        print(f"trajectories of {min(args.keep_trajectories, len(df))} points: {out / 'trajectories'}")
    return 0


def register(sub):
    p = sub.add_parser("sweep", help="run a parameter sweep (many co-simulations) on Dask",
                       description="Run every point of a sweep file on an embedded Dask LocalCluster "
                                   "(or an existing scheduler); resumable; writes results.csv/.parquet.")
    p.add_argument("sweep", help="sweep YAML file (e.g. scenarios/sweeps/region_of_attraction.yaml)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=whole(0), default=None,
                       help="local worker processes (default: this machine's cores; 0: no Dask, in this process)")
    where.add_argument("--scheduler", help="address of an existing Dask scheduler (e.g. tcp://host:8786)")
    p.add_argument("--out", help="output folder (default runs/studies/<sweep name>)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed points of a previous run again")
    p.add_argument("--check", action="store_true", help="only validate the sweep file")
    p.add_argument("--max-points", type=whole(1), default=None, metavar="N",
                   help="refuse a sweep of more than N points (default 100000; counted before any is generated)")
    p.add_argument("--keep-trajectories", type=whole(0), default=0, metavar="N",
                   help="also write the full recorded result of N points, spread evenly over the sweep, to "
                        "OUT/trajectories/point-<id>.csv (default 0: the table of metrics only)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)
