"""Throughput of the co-simulation master next to the bare FMU step loop, in one run.

Prints steps per second of

* the bare loop of the plant issue (benchmarks/fmu_step.py): PlantFMU.step, t = n h;
* the master running the closed-loop PD scenario scenarios/paper/step_xy.yaml (10 s at
  1 ms, PD every step, recording every step), plant FMU instance reused;
* the same scenario on the linear plant (no FMU);

the ratio master / bare (target <= 1.5x), and the wall time of all paper scenarios
(``quadcosim paper`` without plots; target < 10 s). Each figure is the best of REPEAT runs.

    python benchmarks/cosim_throughput.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def bare_loop(path, n):
    """The plant issue's bare loop (benchmarks/fmu_step.py: PlantFMU.step, pre-resolved refs)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from fmu_step import input_table, run_runtime

    return run_runtime(path, input_table(n))[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    from cosim.cli import PAPER_DIR, run_paper
    from cosim.master import plant_fmu_path, run_scenario
    from cosim.scenario import load_scenario

    path = plant_fmu_path("python")
    sc = load_scenario(PAPER_DIR / "step_xy.yaml")
    n, h = sc.n_steps, sc.communication_step
    if not (sc.record_every == 1 and sc.sample_period == h):
        raise SystemExit(f"{sc.source}: expected PD and recording at every step")

    run_scenario(sc, fmu_path=path)  # warm up: instantiate the pooled FMU once
    lin_sc = sc.with_changes({"plant": {"kind": "linear"}})
    bare, master, total, linear = [], [], [], []
    for _ in range(args.repeat):  # interleaved, so that load changes hit every case alike
        bare.append(bare_loop(path, n))
        t0 = time.perf_counter()
        master.append(run_scenario(sc, fmu_path=path).metadata["wall_time_s"])
        total.append(time.perf_counter() - t0)
        linear.append(run_scenario(lin_sc).metadata["wall_time_s"])
    bare, master, total, linear = min(bare), min(master), min(total), min(linear)

    print(f"closed-loop PD scenario {sc.name}: {n} steps of {h:g} s, recording every step")
    print(f"  bare FMU step loop         : {n / bare:10.0f} steps/s  ({bare / n * 1e6:6.2f} us/step)")
    print(f"  master + PD + recording    : {n / master:10.0f} steps/s  ({master / n * 1e6:6.2f} us/step)")
    print(f"  run_scenario end to end    : {n / total:10.0f} steps/s  (scenario load, blocks, result)")
    print(f"  master on the linear plant : {n / linear:10.0f} steps/s  ({linear / n * 1e6:6.2f} us/step)")
    print(f"  ratio master / bare        : {master / bare:10.2f} x   (target <= 1.5)")

    import tempfile

    with tempfile.TemporaryDirectory() as td:
        walls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            summary = run_paper(td, plot=False, quiet=True)
            walls.append(time.perf_counter() - t0)
    print(f"all paper scenarios ({len(summary['metrics'])}, no plots): {min(walls):.2f} s wall "
          f"(simulation {summary['simulation_wall_time_s']:.2f} s; target < 10 s)")


if __name__ == "__main__":
    main()
