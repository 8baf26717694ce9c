"""Sweep throughput, end to end: runs per second of ``quadcosim sweep`` on 0, 1 and 2 Dask workers
against a plain in-process loop of ``run_scenario`` over the same points, side by side.

Every point is the paper's ``step_xy`` scenario (closed-loop PD through the plant FMU, 10 s at a
1 ms communication step) with the initial x shifted by a few millimetres, so each run is a
different point but costs the same. Each method runs in a fresh process and is timed from the
process's start to its exit, so interpreter start-up, imports, cluster start-up and shut-down,
the journal, the table and the metadata are all included:

* ``loop``: ``python sweep_scaling.py --child loop``: ``load_scenario`` + ``run_scenario`` of
  each point in a plain loop (the reference);
* ``sweep --workers 0``: ``quadcosim sweep`` without Dask (one by one in its process);
* ``sweep --workers N``: ``quadcosim sweep`` on an embedded LocalCluster of N worker processes.

The methods take turns (``--rounds`` rounds, the order rotated each round) so a change of the
machine's load hits all of them alike; the figures are the median over the rounds, printed with
the load average. Beside the wall time, the CPU time of all of each method's processes per run
(``getrusage(RUSAGE_CHILDREN)``; this process is made the child subreaper, Linux, so the fork
server the workers are forked from and anything else orphaned are reaped and counted here too):
on a loaded machine the wall times mostly measure the share of the cores each method got, the CPU
time what it costs. The fixed cost of each method (start-up and shut-down: interpreter, imports,
cluster, table) is measured apart with a sweep of 2 points (``--fixed-rounds``, the median),
printed as its wall time. Targets (docs/decisions.md, "Start-up and sweep overhead"): 1 worker >= 0.95x and 2 workers >= 1.8x the loop's
runs/s, checked at the end.

    python benchmarks/sweep_scaling.py [--points 200] [--rounds 2] [--fixed-rounds 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "paper" / "step_xy.yaml"
#: runs/s of --workers N over the loop's (docs/decisions.md, "Start-up and sweep overhead")
TARGETS = {1: 0.95, 2: 1.8}
PR_SET_CHILD_SUBREAPER = 36


def sweep_spec(points: int) -> dict:
    return {"name": "scaling", "base": str(BASE),
            "vary": {"initial_state.x": {"linspace": [-0.005, 0.005, points]}}}


def child_loop(sweep_file: str) -> None:
    """The reference: a plain loop of run_scenario over the sweep's points, in this process."""
    sys.path.insert(0, str(ROOT))
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario
    from cosim.studies.spec import load_sweep
    from fmikit.keypath import apply_values

    sweep = load_sweep(sweep_file)
    for p in sweep.points():
        run_scenario(load_scenario(apply_values(sweep.base, p.values), base_dir=BASE.parent))


def _command(method: str, sweep_file: Path, out: Path) -> list[str]:
    if method == "loop":
        return [sys.executable, __file__, "--child", "loop", str(sweep_file)]
    workers = method.split(":")[1]
    return [sys.executable, "-m", "quadcosim", "sweep", str(sweep_file), "--workers", workers, "--quiet",
            "--out", str(out)]


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _subreaper() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux), so their CPU time is counted."""
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _reap() -> None:
    """Wait for every descendant left (a fork server exits once the sweep's process is gone)."""
    while True:
        try:
            os.waitpid(-1, 0)
        except ChildProcessError:
            return


def _measure(method: str, sweep_file: Path, out: Path, env: dict, points: int) -> tuple[float, float]:
    """(wall s, CPU s of all the method's processes) of one run of ``method``."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(_command(method, sweep_file, out), env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    _reap()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{method} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    if method != "loop" and f"{points} ok, 0 failed" not in proc.stdout:
        raise SystemExit(f"{method}: not every point ran ok:\n{proc.stdout}")
    return wall, r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime


def _rounds(methods, rounds, sweep_file, td, env, points, label):
    wall = {m: [] for m in methods}
    cpu = {m: [] for m in methods}
    for r in range(rounds):
        order = methods[r % len(methods):] + methods[:r % len(methods)]
        for m in order:
            w, c = _measure(m, sweep_file, Path(td) / f"{label}-{m.replace(':', '')}-{r}", env, points)
            wall[m].append(w)
            cpu[m].append(c)
            print(f"  {label} round {r + 1} {m:10} {w:7.2f} s (CPU {c:7.2f} s)   load average {_load()}", flush=True)
    return wall, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--fixed-rounds", type=int, default=3, help="rounds of the 2-point sweeps (0: none)")
    ap.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2], help="worker counts of the sweeps")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "SWEEP_FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child_loop(args.child[1])

    sys.path.insert(0, str(ROOT))
    from cosim.master import plant_fmu_path

    plant_fmu_path("python")  # built (or found up to date) before any clock starts
    reaped = _subreaper()
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    methods = ["loop", *(f"sweep:{w}" for w in args.workers)]
    print(f"{args.points} runs of step_xy (10 s at 1 ms, PD, plant FMU) per method; {os.cpu_count()} cores; "
          f"load average {_load()}" + ("" if reaped else "; not a subreaper: orphaned processes not counted"))
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        fixed_file, sweep_file = Path(td) / "fixed.yaml", Path(td) / "scaling.yaml"
        fixed_file.write_text(yaml.safe_dump(sweep_spec(2)))
        sweep_file.write_text(yaml.safe_dump(sweep_spec(args.points)))
        fixed, _ = _rounds(methods, args.fixed_rounds, fixed_file, td, env, 2, "2 points")
        wall, cpu = _rounds(methods, args.rounds, sweep_file, td, env, args.points, f"{args.points} points")

    names = {"loop": "plain loop of run_scenario, in process"}
    names.update({f"sweep:{w}": f"quadcosim sweep --workers {w}" + (" (no Dask)" if w == 0 else "")
                  for w in args.workers})
    ref = args.points / statistics.median(wall["loop"])
    ref_cpu = statistics.median(cpu["loop"]) / args.points
    print(f"\n{'':42} {'wall s':>8} {'runs/s':>8} {'x loop':>8} {'CPU ms/run':>11} {'x loop':>7} {'2 points':>9}"
          f"   (median of {args.rounds} rounds; 2 points: of {args.fixed_rounds})")
    for m in methods:
        w, c = statistics.median(wall[m]), statistics.median(cpu[m]) / args.points
        two = f"{statistics.median(fixed[m]):8.2f}s" if fixed[m] else f"{'-':>9}"
        print(f"{names[m]:42} {w:8.2f} {args.points / w:8.2f} {args.points / w / ref:8.3f} {1e3 * c:11.1f} "
              f"{c / ref_cpu:7.3f} {two}")
    for n, target in TARGETS.items():
        if f"sweep:{n}" in wall:
            got = args.points / statistics.median(wall[f"sweep:{n}"]) / ref
            print(f"target --workers {n} >= {target}x the loop: {got:.3f}x, {'met' if got >= target else 'NOT met'}")
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
