"""What one sweep point costs inside a worker, against the compiled loop's own stepping time, side by side.

The all-native ``step_xy`` (native plant FMU, the paper's PD, 10 s at 1 ms: 10,000 steps), one process:

* ``stepping``: the compiled loop's own stepping of the run (the wall and CPU clocks around
  :meth:`cosim.native_loop.CompiledLoop.run` only, read by a wrapper);
* ``run``: a whole reused run, :func:`cosim.master.run_scenario` of the validated scenario with the
  plant FMU's path given (the instances come from the pool: restarted, not created), the Result and
  its metadata included; its *fixed cost* is ``run - stepping`` (docs/decisions.md, "Systems and registries": under 3 ms);
* ``point``: :func:`cosim.studies.run.run_point`, what a Dask task runs per point: the point's values
  applied to the base scenario, validated, run on its structure's prepared system (:mod:`cosim.system.prepared`:
  the system, its units and the compiled loop's table made once, only the values written per point) and its
  metrics computed into the record (docs/decisions.md, "Sweeps at scale": at most 1.5x ``stepping``);
* ``rebuilt``: the same point with ``QUADCOSIM_PREPARED=0`` (translated and its table built per point, the
  instances still the pool's: the point before the structure/values split), for the side-by-side gain.

Each point varies the initial tilt (so every run differs, at the same cost). The three are interleaved
(one of each per round, ``--points`` rounds, the heap frozen as in a worker) and the figures are the
medians of the per-round wall and CPU times, printed with the load average: on a shared machine the
ratios, measured side by side, are what holds.

    python benchmarks/sweep_point_cost.py [--points 200]
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

#: docs/decisions.md, "Sweeps at scale": per point at most this many times the compiled loop's stepping; docs/decisions.md, "Systems and registries": fixed cost (s)
POINT_TARGET, FIXED_TARGET = 1.5, 3e-3


def base_scenario() -> dict:
    doc = yaml.safe_load((ROOT / "scenarios" / "paper" / "step_xy.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=200)
    args = ap.parse_args(argv)

    from cosim import native_loop
    from cosim.master import run_scenario
    from cosim.studies.run import plant_path, run_point
    from cosim.studies.spec import validate_scenario
    from fmikit.keypath import apply_values

    stepping = []
    inner = native_loop.CompiledLoop.run

    def timed_run(self, sig, intr):
        w, c = time.perf_counter(), time.process_time()
        try:
            return inner(self, sig, intr)
        finally:
            stepping.append((time.perf_counter() - w, time.process_time() - c))

    native_loop.CompiledLoop.run = timed_run
    base, base_dir = base_scenario(), str(ROOT / "scenarios" / "paper")
    fmu = str(plant_path("native"))
    sc = validate_scenario(apply_values(base, {"initial_state.phi": 0.01}), base_dir)
    res = run_scenario(sc, fmu_path=fmu)
    assert res.metadata["loop"] == "compiled", res.metadata.get("loop_reason")
    run_point(base, {"initial_state.phi": 0.01}, fmu, base_dir)
    gc.collect()
    gc.freeze()  # as in a worker (cosim.studies.cluster.WORKER_SETUP)
    from cosim.system.prepared import PREPARED_ENV

    rows = {"stepping": [], "run": [], "point": [], "rebuilt": []}
    point_stepping = []
    for i in range(args.points):
        phi = 0.01 + 0.2 * i / max(1, args.points - 1)
        sc = validate_scenario(apply_values(base, {"initial_state.phi": phi}), base_dir)
        w, c = time.perf_counter(), time.process_time()
        res = run_scenario(sc, fmu_path=fmu)
        rows["run"].append((time.perf_counter() - w, time.process_time() - c))
        rows["stepping"].append(stepping[-1])
        w, c = time.perf_counter(), time.process_time()
        rec = run_point(base, {"initial_state.phi": phi}, fmu, base_dir)
        rows["point"].append((time.perf_counter() - w, time.process_time() - c))
        point_stepping.append(stepping[-1])
        assert rec["status"] == "ok", rec["error"]
        os.environ[PREPARED_ENV] = "0"
        try:
            w, c = time.perf_counter(), time.process_time()
            again = run_point(base, {"initial_state.phi": phi}, fmu, base_dir)
            rows["rebuilt"].append((time.perf_counter() - w, time.process_time() - c))
        finally:
            del os.environ[PREPARED_ENV]
        assert again["metrics"] == rec["metrics"]  # the same record, table reused or not
    med = {k: (statistics.median(v[0] for v in r), statistics.median(v[1] for v in r)) for k, r in rows.items()}
    step, step_cpu = med["stepping"]
    print(f"all-native step_xy, 10,000 steps; {args.points} interleaved rounds; load {os.getloadavg()[0]:.2f}")
    print(f"{'':10s} {'wall ms':>9s} {'CPU ms':>9s} {'wall/stepping':>14s} {'CPU/stepping':>13s}")
    for k in ("stepping", "run", "point", "rebuilt"):
        wall, cpu = med[k]
        print(f"{k:10s} {wall * 1e3:9.3f} {cpu * 1e3:9.3f} {wall / step:13.2f}x {cpu / step_cpu:12.2f}x")
    fixed = med["run"][0] - step
    fixed_cpu = med["run"][1] - step_cpu
    print(f"CPU: fixed cost {fixed_cpu * 1e3:.3f} ms ({'met' if fixed_cpu < FIXED_TARGET else 'NOT met'}), per point / "
          f"stepping {med['point'][1] / step_cpu:.2f}x ({'met' if med['point'][1] / step_cpu <= POINT_TARGET else 'NOT met'}"
          "); on a loaded machine the CPU times are the ones to read")
    print(f"fixed cost of a reused run (run - stepping): {fixed * 1e3:.3f} ms (target < {FIXED_TARGET * 1e3:.0f} ms: "
          f"{'met' if fixed < FIXED_TARGET else 'NOT met'})")
    ratio = med["point"][0] / step
    print(f"per point in a worker / stepping: {ratio:.2f}x (target <= {POINT_TARGET}x: "
          f"{'met' if ratio <= POINT_TARGET else 'NOT met'})")
    ps = statistics.median(v[1] for v in point_stepping)
    print(f"the stepping inside the points (reused table): {ps * 1e3:.3f} ms CPU ({ps / step_cpu:.2f}x the run's); "
          f"point (reused) / rebuilt: {med['point'][1] / med['rebuilt'][1]:.2f}x CPU")
    print(f"load after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
