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
the load average. Beside the wall time, the CPU time of each method's processes (the process and
its worker processes, from ``getrusage(RUSAGE_CHILDREN)``) per run: on a loaded machine the wall
times mostly measure the share of the cores each method got, the CPU time per run what it costs. Targets (issue 11): 1 worker >= 0.95x and 2 workers >= 1.8x the loop's runs/s.

    python benchmarks/sweep_scaling.py [--points 200] [--rounds 2]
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


def sweep_spec(points: int) -> dict:
    return {"name": "scaling", "base": str(BASE),
            "vary": {"initial_state.x": {"linspace": [-0.005, 0.005, points]}}}


def child_loop(sweep_file: str) -> None:
    """The reference: a plain loop of run_scenario over the sweep's points, in this process."""
    sys.path.insert(0, str(ROOT))
    from cosim.keypath import apply_values
    from cosim.master import run_scenario
    from cosim.scenario import load_scenario
    from cosim.studies.spec import load_sweep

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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--workers", type=int, nargs="+", default=[0, 1, 2], help="worker counts of the sweeps")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "SWEEP_FILE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child_loop(args.child[1])

    sys.path.insert(0, str(ROOT))
    from cosim.master import plant_fmu_path

    plant_fmu_path("python")  # built (or found up to date) before any clock starts
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    methods = ["loop", *(f"sweep:{w}" for w in args.workers)]
    wall = {m: [] for m in methods}
    cpu = {m: [] for m in methods}
    print(f"{args.points} runs of step_xy (10 s at 1 ms, PD, plant FMU) per method; {os.cpu_count()} cores; "
          f"load average {_load()}")
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        sweep_file = Path(td) / "scaling.yaml"
        sweep_file.write_text(yaml.safe_dump(sweep_spec(args.points)))
        for r in range(args.rounds):
            order = methods[r % len(methods):] + methods[:r % len(methods)]
            for m in order:
                out = Path(td) / f"{m.replace(':', '')}-{r}"
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                proc = subprocess.run(_command(m, sweep_file, out), env=env, capture_output=True, text=True)
                wall[m].append(time.perf_counter() - t0)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[m].append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
                if proc.returncode != 0:
                    raise SystemExit(f"{m} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
                if m != "loop" and f"{args.points} ok, 0 failed" not in proc.stdout:
                    raise SystemExit(f"{m}: not every point ran ok:\n{proc.stdout}")
                print(f"  round {r + 1} {m:10} {wall[m][-1]:7.2f} s (CPU {cpu[m][-1]:7.2f} s)   "
                      f"load average {_load()}", flush=True)

    names = {"loop": "plain loop of run_scenario, in process"}
    names.update({f"sweep:{w}": f"quadcosim sweep --workers {w}" + (" (no Dask)" if w == 0 else "")
                  for w in args.workers})
    ref = args.points / statistics.median(wall["loop"])
    ref_cpu = statistics.median(cpu["loop"]) / args.points
    print(f"\n{'':42} {'wall s':>8} {'runs/s':>8} {'x loop':>8} {'CPU ms/run':>11} {'x loop':>7}"
          f"   (median of {args.rounds} rounds)")
    for m in methods:
        w, c = statistics.median(wall[m]), statistics.median(cpu[m]) / args.points
        print(f"{names[m]:42} {w:8.2f} {args.points / w:8.2f} {args.points / w / ref:8.3f} {1e3 * c:11.1f} "
              f"{c / ref_cpu:7.3f}")
    print("targets: --workers 1 >= 0.95x, --workers 2 >= 1.8x the loop")
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
