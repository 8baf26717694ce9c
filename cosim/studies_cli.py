"""``quadcosim sweep`` and ``quadcosim animate``."""

from __future__ import annotations

import sys
from pathlib import Path


def _sweep(args) -> int:
    from .sweep import RESULTS_CSV, RESULTS_PARQUET, load_sweep, run_sweep

    if args.workers is not None and args.workers < 0:
        print(f"quadcosim sweep: error: --workers: must be >= 0, got {args.workers}", file=sys.stderr)
        return 2
    sweep = load_sweep(args.sweep)
    if args.check:
        print(f"{args.sweep}: ok ({len(sweep.points())} points over {', '.join(sweep.paths)})")
        return 0
    out = Path(args.out) if args.out else Path("results") / "studies" / sweep.name
    df = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                   retry_failed=args.retry_failed)
    n_ok = int((df["status"] == "ok").sum())
    print(f"{sweep.name}: {len(df)} points, {n_ok} ok, {len(df) - n_ok} failed -> "
          f"{out / RESULTS_CSV}, {out / RESULTS_PARQUET}")
    if "success" in df:
        print(f"success: {int(df['success'].fillna(False).astype(bool).sum())} of {len(df)}")
    if sweep.plot:
        print(f"plot: {out / (sweep.name + '.png')}; summary: {out / 'summary.json'}")
    return 0


def _animate(args) -> int:
    from .animate import animate, load_flight

    labels = args.label or []
    flights = [load_flight(d, label=labels[i] if i < len(labels) else None)
               for i, d in enumerate([args.result, *(args.overlay or [])])]
    n = animate(flights, args.out, fps=args.fps, duration=args.duration, speed=args.speed,
                size=(args.size, args.size), view=args.view, start=args.start, trail=not args.no_trail)
    print(f"wrote {args.out} ({n} frames at {args.fps:g} fps)")
    return 0


def register(sub):
    p = sub.add_parser("sweep", help="run a parameter sweep (many co-simulations) on Dask",
                       description="Run every point of a sweep file on an embedded Dask LocalCluster "
                                   "(or an existing scheduler); resumable; writes results.csv/.parquet.")
    p.add_argument("sweep", help="sweep YAML file (e.g. scenarios/sweeps/region_of_attraction.yaml)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: this machine's cores; 0: no Dask, in this process)")
    where.add_argument("--scheduler", help="address of an existing Dask scheduler (e.g. tcp://host:8786)")
    p.add_argument("--out", help="output folder (default results/studies/<sweep name>)")
    p.add_argument("--retry-failed", action="store_true", help="run the failed points of a previous run again")
    p.add_argument("--check", action="store_true", help="only validate the sweep file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_sweep)

    p = sub.add_parser("animate", help="animate a recorded flight (GIF, or MP4 with imageio-ffmpeg)")
    p.add_argument("result", help="result folder written by `quadcosim run`")
    p.add_argument("--overlay", action="append", metavar="RESULT_DIR",
                   help="another result drawn over the first (repeatable), e.g. the PPO flight")
    p.add_argument("--label", action="append", help="legend label of each result, in order (repeatable)")
    p.add_argument("--out", default="flight.gif", help="output .gif or .mp4 (default flight.gif)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per second (default 20)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds of flight to show (default: the whole first result)")
    p.add_argument("--start", type=float, default=None, help="first simulated time shown (default: the start)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--size", type=int, default=480, help="frame width and height in pixels (default 480)")
    p.add_argument("--view", type=float, nargs=4, metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
                   help="fixed view in metres (default: holds the whole flight)")
    p.add_argument("--no-trail", action="store_true", help="do not draw the trail")
    p.set_defaults(func=_animate)
