"""``quadcosim benchmark-controllers``: PD, PID, LQR, MPC and PPO side by side (docs/decisions.md, "Controllers compared on the same tasks")."""

from __future__ import annotations

from pathlib import Path

from fmikit.arguments import whole
from fmikit.locations import RUNS


def _benchmark(args) -> int:
    from .controllers_benchmark import BenchmarkError, run_benchmark

    if args.workers < 0:
        raise BenchmarkError(f"--workers: must be >= 0, got {args.workers}")
    if not 1 <= args.episodes <= 100:
        raise BenchmarkError(f"--episodes: must be in 1..100 (the committed random goals), got {args.episodes}")
    controllers = args.controllers.split(",") if args.controllers else None
    run_benchmark(Path(args.out), workers=args.workers, n_episodes=args.episodes, controllers=controllers)
    return 0


def register(sub):
    p = sub.add_parser("benchmark-controllers", help="PD, PID, LQR, MPC and the PPO policy on the same tasks",
                       description="Random goals (nominal, motor limits, wind gusts, +-30 % mass and inertia), "
                                   "the step to (1, 1), circle and figure-eight tracking, through the master on "
                                   "the native plant FMU; writes README.md (tables, summary), results.json, "
                                   "figures. Cost: 24 co-simulations per random goal (4 sets x 6 controllers; "
                                   "2400 of 5 s each for the default 100) and 18 step and tracking runs, about "
                                   "200 s of CPU in all (about 2 minutes on two quiet cores, several times that "
                                   "on a loaded machine; benchmarks/RESULTS.md); --episodes 10 about a tenth. A "
                                   "progress bar (plain lines in a log) counts the runs.")
    p.add_argument("--out", default=str(RUNS / "controllers"), help="output folder (default runs/controllers; the "
                   "main job writes the committed results/controllers)")
    p.add_argument("--workers", type=whole(0, 1024), default=2, help="Dask worker processes (0: in this process; default 2)")
    p.add_argument("--episodes", type=whole(1), default=100, help="random goals per set (default 100)")
    p.add_argument("--controllers", help="comma-separated subset of PD,PID,LQR,MPC,PPO,PPO-track (default all)")
    p.set_defaults(func=_benchmark)
