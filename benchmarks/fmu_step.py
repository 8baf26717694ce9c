"""Cost of one co-simulation step of the plant: pythonfmu FMU, native FMU and the direct Python call.

One step = set the 5 inputs, advance 1 ms (RK4, one sub-step), get the 6 outputs; 10 s of
simulated time (10 000 steps) under a non-trivial input (thrust near hover, a small moment).
All cases run in this one process, interleaved and repeated, and each is reported by its best
repetition; the ratios are between figures measured side by side in this run.

Cases:
  direct          fmu_plant.core.integrators.integrate(...) called directly (no FMU)
  python/runtime  the pythonfmu FMU through fmikit.runtime.FMUInstance (fmpy, pre-resolved
                  ctypes calls and buffers)
  native/runtime  the native (C) FMU, same path
  python/fmpy     the pythonfmu FMU through plain fmpy FMU2Slave.setReal/doStep/getReal
  native/fmpy     the native FMU, same plain fmpy calls
  native/C host   the native FMU in fmu_plant/native/example_host.c, a plain C host (dlopen, no
                  Python), timed inside the host: the step cost an FMI tool written in C sees

Each in-process case is timed in wall time and in this process's CPU time (``time.process_time``): on a loaded
machine the wall time also counts the other processes' slices, the CPU time much less, so quote the CPU ratios
beside the load average there.

Targets (docs/decisions.md, "Plant step cost"): python/runtime <= 4x direct; native >= 2x faster than pythonfmu.

    python benchmarks/fmu_step.py [--repeat 5] [--steps 10000] [--build-dir build]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu_plant.build import ensure_fmu  # noqa: E402
from fmu_plant.core.integrators import integrate  # noqa: E402
from fmu_plant.core.params import PlantParams  # noqa: E402
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS, PlantFMU  # noqa: E402

H = 1e-3
P = PlantParams()


def input_table(n):
    return [(P.hover_thrust * (1.0 + 0.05 * math.sin(1.3 * k * H)), 2e-5 * math.sin(0.7 * k * H), 0.0, 0.0, 0.0)
            for k in range(n)]


class Timer:
    """Wall (perf_counter) and CPU (process_time: this process only, which the machine's load stretches far
    less) seconds of the timed loop."""

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.w, time.process_time() - self.c


def run_direct(table):
    s = (0.0,) * 6
    p = P.as_tuple()
    with Timer() as t:
        for u in table:
            s = integrate(s, u, p, H, 1e-3, "rk4")
    return t.wall, t.cpu, s


def run_runtime(path, table):
    with PlantFMU(path, params=P) as fmu:
        step = fmu.step
        with Timer() as t:
            for k, u in enumerate(table):
                y = step(u, k * H, H)
        return t.wall, t.cpu, tuple(y)


def run_plain_fmpy(path, table):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    vin, vout = [vr[n] for n in PLANT_INPUTS], [vr[n] for n in PLANT_OUTPUTS]
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), unzipdir=td),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        slave.instantiate()
        try:
            slave.setupExperiment(startTime=0.0)
            slave.setReal([vr[n] for n in ("m", "g", "L", "J")], list(P.as_tuple()))
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            with Timer() as t:
                for k, u in enumerate(table):
                    slave.setReal(vin, u)
                    slave.doStep(k * H, H)
                    y = slave.getReal(vout)
            slave.terminate()
        finally:
            slave.freeInstance()
    return t.wall, t.cpu, tuple(y)


def run_c_host(host, path, table):
    from fmu_plant.example_host import run_example_host

    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as td:
        proc, out, seconds = run_example_host(host, path, table, H, td)
    if out is None:
        raise SystemExit(f"the C host failed on {path}: {proc.stderr}")
    return seconds, seconds, tuple(out[-1])  # (timed inside the host: its loop's wall time for both)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="repetitions of every case (best is reported)")
    ap.add_argument("--steps", type=int, default=10_000, help="1 ms steps per repetition (10 s: 10000)")
    ap.add_argument("--build-dir", default=str(ROOT / "build"), help="where the FMUs are built or reused")
    args = ap.parse_args(argv)

    py_fmu = ensure_fmu("python", args.build_dir)
    nat_fmu = ensure_fmu("native", args.build_dir)
    table = input_table(args.steps)
    cases = {
        "direct": lambda: run_direct(table),
        "python/runtime": lambda: run_runtime(py_fmu, table),
        "native/runtime": lambda: run_runtime(nat_fmu, table),
        "python/fmpy": lambda: run_plain_fmpy(py_fmu, table),
        "native/fmpy": lambda: run_plain_fmpy(nat_fmu, table),
    }
    host_dir = tempfile.TemporaryDirectory(prefix="quadcosim_bench_host_")
    try:
        from fmu_plant.example_host import compile_example_host

        host = compile_example_host(host_dir.name)
        cases["native/C host"] = lambda: run_c_host(host, nat_fmu, table)
    except Exception as e:  # no C compiler: the other figures still stand
        print(f"(no C host case: {e})")
    best = {name: math.inf for name in cases}
    best_cpu = dict(best)
    finals = {}
    for _ in range(args.repeat):  # interleaved, so drifts in machine load hit every case alike
        for name, fn in cases.items():
            dt, cpu, final = fn()
            best[name], best_cpu[name] = min(best[name], dt), min(best_cpu[name], cpu)
            finals[name] = final
    # every path computes the very same trajectory
    ref = finals["direct"]
    worst = max(max(abs(a - b) for a, b in zip(f, ref)) for f in finals.values())

    load = os.getloadavg()
    print(f"plant step cost: setReal(5) + doStep(1 ms, RK4) + getReal(6), {args.steps} steps "
          f"({args.steps * H:g} s simulated), best of {args.repeat} (load average {load[0]:.2f} {load[1]:.2f} "
          f"{load[2]:.2f})")
    cpu = {name: 1e6 * t / args.steps for name, t in best_cpu.items()}
    print(f"CPU time of this process (the in-process cases): {'case':16s} {'us/step':>9s} {'x direct':>9s}")
    for name in cases:
        if name != "native/C host":
            print(f"{'':49s}{name:16s} {cpu[name]:9.2f} {cpu[name] / cpu['direct']:9.2f}")
    print(f"pythonfmu (runtime path) / direct call, CPU time = {cpu['python/runtime'] / cpu['direct']:5.2f}x, "
          f"plain fmpy calls {cpu['python/fmpy'] / cpu['direct']:5.2f}x")
    print()
    print("wall time:")
    us = {name: 1e6 * t / args.steps for name, t in best.items()}
    print(f"{'case':16s} {'us/step':>9s} {'x direct':>9s} {'x native':>9s}   real-time factor")
    for name in cases:
        native = "native/" + (name.split("/")[1] if "/" in name else "runtime")  # same call path
        print(f"{name:16s} {us[name]:9.2f} {us[name] / us['direct']:9.2f} {us[name] / us[native]:9.2f}"
              f"   {H * 1e6 / us[name]:10.0f}x")
    print()
    r_py = us["python/runtime"] / us["direct"]
    r_nat = us["python/runtime"] / us["native/runtime"]
    r_nat_plain = us["python/fmpy"] / us["native/fmpy"]
    print(f"pythonfmu (runtime path) / direct call   = {r_py:5.2f}x   target <= 4x   "
          f"{'MET' if r_py <= 4 else 'NOT MET'}")
    print(f"pythonfmu / native, runtime path         = {r_nat:5.2f}x   target >= 2x   "
          f"{'MET' if r_nat >= 2 else 'NOT MET'}")
    print(f"pythonfmu / native, plain fmpy calls     = {r_nat_plain:5.2f}x")
    print(f"native (runtime path) / direct call      = {us['native/runtime'] / us['direct']:5.2f}x")
    if "native/C host" in us:
        print(f"pythonfmu (runtime path) / native in a C host = {us['python/runtime'] / us['native/C host']:5.1f}x")
    print(f"largest difference of the final states between the paths: {worst:.1e}")
    host_dir.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
