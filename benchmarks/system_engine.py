"""The general engine's cost on the quadrotor: a scenario run as its system (cosim.system.preset: every block a
component, connections by name, run_system) against the same scenario through Master(plant, blocks), both on
the Python loop, interleaved rounds, same process; and a loop of two C test FMUs (MSD + Params, 10^4 steps)
from a system file. Prints wall times per run and their ratio with the load average; asserts nothing.

    python benchmarks/system_engine.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    os.environ["QUADCOSIM_LOOP"] = "python"  # the Python loop on both sides (the compiled one takes Master's form)

    from cosim.master import run_scenario
    from cosim.scenario import load_scenario
    from cosim.system import load_system, run_system
    from cosim.system.preset import run_scenario_system

    sc = load_scenario(ROOT / "scenarios" / "paper" / "step_xy_linear.yaml")
    run_scenario(sc), run_scenario_system(sc)  # warm-up
    master, system = [], []
    for _ in range(args.rounds):
        t = time.perf_counter()
        run_scenario(sc)
        master.append(time.perf_counter() - t)
        t = time.perf_counter()
        run_scenario_system(sc)
        system.append(time.perf_counter() - t)
    m, s = statistics.median(master), statistics.median(system)
    print(f"step_xy_linear (10^4 steps, PD block, linear plant), median of {args.rounds}: "
          f"Master(plant, blocks) {m * 1e3:.1f} ms, as a system {s * 1e3:.1f} ms, ratio {s / m:.3f}x")

    from tests.fmus.testmodels import build_test_fmu

    with tempfile.TemporaryDirectory() as tmp:
        msd, gain = build_test_fmu("msd", Path(tmp)), build_test_fmu("params", Path(tmp))
        loop = load_system({"kind": "system", "name": "loop", "step": 1e-3, "stop_time": 10.0, "components": {
            "plant": {"fmu": str(msd)}, "damper": {"fmu": str(gain), "parameters": {"a": -4.0, "b": 0.0}}},
            "connections": ["plant.v -> damper.u", "damper.y -> plant.F"]})
        run_system(loop)
        times, cpu = [], []
        for _ in range(args.rounds):
            t, c = time.perf_counter(), time.process_time()
            run_system(loop)
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        w, c = statistics.median(times), statistics.median(cpu)
        print(f"two C test FMUs in a loop (10^4 steps), run_system median of {args.rounds}: {w * 1e3:.1f} ms wall, "
              f"{c * 1e3:.1f} ms CPU ({c / 1e4 * 1e6:.1f} us CPU per step)")
    print(f"load average: {' '.join(Path('/proc/loadavg').read_text().split()[:3])}")


if __name__ == "__main__":
    main()
