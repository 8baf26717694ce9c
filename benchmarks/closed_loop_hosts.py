"""The all-native closed loop (native plant + native PD, step_xy, 10 s at 1 ms) in four FMI hosts, one run.

Cases, best of ``--repeat`` repetitions (interleaved), wall-clock and CPU time (this process's, all
threads) of the same region; ecos and libcosim around the stepping only (instantiation outside the clock
where the host allows it), the master around the whole ``run_ssp`` call (instantiation, the loop,
recording and the Result included), the C host inside the host (wall only: another process):

  C host          controllers/native/closed_loop_host.c (dlopen, no Python), timed inside the host
  ecos            ecospy in this process on the exported all-native SSP: ``EcosSimulation.step(n)``
                  (its own loop, Jacobi), outputs read once at the end
  libcosim        libcosimpy on the same SSP (Jacobi), as cosim.interop.libcosim runs it (recording on)
  master (SSP)    the project's master on the same SSP (cosim.interop.ssp_run.run_ssp: the plant and
                  the PD FMU as FMUBlocks, Gauss-Seidel, every signal recorded), stepped by its compiled
                  loop (cosim.native_loop: both FMUs are native)
  master (SSP, Python loop)  the same with ``loop="python"`` (bit-identical result, checked here)
  master (PD)     the project's master on the scenario with the Python PD block and the native plant
                  (cosim.master.run_scenario), which now runs compiled: the PD block's C twin (the native PD
                  FMU) and the setpoint's, the instances reused from the pool (the sweep's case)
  master (PD, Python loop)  the same with QUADCOSIM_LOOP=python: the "Python master" of the C host target

Targets (docs/decisions.md, "Without Python"): C host >= 20x faster than the Python master; master (SSP) within 1.2x of ecos.

    python benchmarks/closed_loop_hosts.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import yaml  # noqa: E402

from controllers.native_build import ensure_native_pd_fmu  # noqa: E402
from controllers.native_host import compile_host, run_closed_loop  # noqa: E402
from cosim.interop.ecos import ecospy, parameter_set_name  # noqa: E402
from cosim.interop.ssp_export import export_ssp  # noqa: E402
from cosim.interop.ssp_load import load_ssp  # noqa: E402
from cosim.interop.ssp_run import run_ssp, run_ssp_libcosim  # noqa: E402
from cosim.master import default_build_dir, plant_fmu_path, run_scenario  # noqa: E402
from cosim.scenario import load_scenario  # noqa: E402

STEPS, H = 10_000, 1e-3


@contextmanager
def clock(out: list):
    """Append (wall s, CPU s) of the block to ``out``."""
    w, c = time.perf_counter(), time.process_time()
    yield
    out.append((time.perf_counter() - w, time.process_time() - c))


def scenario():
    doc = yaml.safe_load((ROOT / "scenarios" / "paper" / "step_xy.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    return load_scenario(doc)


def time_c_host(host, plant, pd, work, sc):
    from controllers.pd import CascadedPD
    from cosim.blocks import build_blocks
    from cosim.interop.ssp_export import pd_fmu_parameters
    from fmu_plant.plant_fmu import plant_parameters

    pd_block = next(b for b in build_blocks(sc) if isinstance(b, CascadedPD))
    pv = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), None, sc.plant.max_substep)
    proc, rows, seconds = run_closed_loop(host, plant, pd, STEPS, H, work, pv,
                                          {**pd_fmu_parameters(pd_block), "x_des": 1.0, "y_des": 1.0})
    assert proc.returncode == 0 and abs(rows[-1, 1] - 1.0) < 0.01, proc.stderr
    return seconds, float("nan")


def time_ecos(system):
    eco = ecospy()
    pset = parameter_set_name(system)
    folder = system._tmp
    with eco.EcosSimulation(step_size=H, ssp_path=folder) as sim:
        sim.init(0, pset)
        got = []
        with clock(got):
            sim.step(STEPS)
        x = sim.get_real("plant::x")
        sim.terminate()
    assert abs(x - 1.0) < 0.01, x
    return got[0]


def time_libcosim(system):
    got = []
    with clock(got):
        res = run_ssp_libcosim(system)
    assert abs(res["plant.x"][-1] - 1.0) < 0.01
    return got[0]


#: the master's results on the SSP per loop (the compiled one must equal the Python one bit for bit)
SSP_RESULTS = {}
#: best stepping-loop time of the master per loop (the result's wall_time_s: the loop and recording only)
LOOP_ONLY = {}


def time_master_ssp(system, loop):
    got = []
    with clock(got):
        res = run_ssp(system, loop=loop)
    want = "compiled" if loop == "auto" else "python"
    assert res.metadata["loop"] == want, res.metadata.get("loop_reason")
    assert abs(res["x"][-1] - 1.0) < 0.01
    SSP_RESULTS[want] = res
    LOOP_ONLY[want] = min(LOOP_ONLY.get(want, float("inf")), res.metadata["wall_time_s"])
    return got[0]


def time_master_pd(sc, loop="auto"):
    got = []
    if loop == "python":
        os.environ["QUADCOSIM_LOOP"] = "python"
    try:
        with clock(got):
            res = run_scenario(sc)
    finally:
        os.environ.pop("QUADCOSIM_LOOP", None)
    assert abs(res["x"][-1] - 1.0) < 0.01
    assert res.metadata["loop"] == ("compiled" if loop == "auto" else "python"), res.metadata.get("loop_reason")
    if loop == "auto":
        LOOP_ONLY["PD twins"] = min(LOOP_ONLY.get("PD twins", float("inf")), res.metadata["wall_time_s"])
    return got[0]


def same_results(a, b) -> bool:
    return a.names == b.names and np.array_equal(a.time, b.time) and \
        all(a[n].tobytes() == b[n].tobytes() for n in a.names)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    sc = scenario()
    build = default_build_dir()
    plant, pd = plant_fmu_path("native"), ensure_native_pd_fmu(build)
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_hosts_") as td:
        td = Path(td)
        host = compile_host(td / "host")
        ssp = export_ssp(sc, td / "step_xy_native.ssp", fmu="native")
        best = {}
        with load_ssp(ssp) as system:
            cases = {
                "C host": lambda k: time_c_host(host, plant, pd, td / f"c{k}", sc),
                "ecos": lambda k: time_ecos(system),
                "libcosim": lambda k: time_libcosim(system),
                "master (SSP)": lambda k: time_master_ssp(system, "auto"),
                "master (SSP, Python loop)": lambda k: time_master_ssp(system, "python"),
                "master (PD)": lambda k: time_master_pd(sc),
                "master (PD, Python loop)": lambda k: time_master_pd(sc, "python"),
            }
            load0 = os.getloadavg()
            for k in range(args.repeat):
                for name, fn in cases.items():
                    wall, cpu = fn(k)
                    old = best.get(name, (float("inf"), float("inf")))
                    best[name] = (min(old[0], wall), cpu if cpu != cpu else min(old[1], cpu))  # NaN: not measured
    load1 = os.getloadavg()
    print(f"all-native closed loop, step_xy {STEPS * H:g} s at {H * 1e3:g} ms, best of {args.repeat} "
          f"(load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end):")
    print(f"  {'':26s} {'wall ms':>9s} {'us/step':>8s} {'CPU ms':>9s}")
    for name, (s, c) in best.items():
        cpu = f"{c * 1e3:9.2f}" if c == c else f"{'-':>9s}"
        print(f"  {name:26s} {s * 1e3:9.2f} {s / STEPS * 1e6:8.3f} {cpu}")
    print(f"  master (SSP) stepping loop only (its wall_time_s): compiled {LOOP_ONLY['compiled'] * 1e3:.2f} ms, "
          f"Python {LOOP_ONLY['python'] * 1e3:.2f} ms")
    print(f"  master (PD) stepping loop only (compiled, C twins): {LOOP_ONLY['PD twins'] * 1e3:.2f} ms; "
          f"its fixed cost (the rest of the reused run): {(best['master (PD)'][0] - LOOP_ONLY['PD twins']) * 1e3:.2f} ms")
    c_vs_python = best["master (PD, Python loop)"][0] / best["C host"][0]
    print(f"C host vs Python master (in-process PD): {c_vs_python:.1f}x faster (target >= 20x)")
    for name in ("master (SSP)", "master (SSP, Python loop)", "master (PD)"):
        wall, cpu = (best[name][i] / best["ecos"][i] for i in (0, 1))
        print(f"{name} / ecos: {wall:.2f}x wall, {cpu:.2f}x CPU (target <= 1.2x)")
    loop = LOOP_ONLY["compiled"] / best["ecos"][0]
    print(f"compiled loop's stepping (master on the SSP) / ecos's stepping: {loop:.2f}x wall (target <= 1.2x)")
    same = same_results(SSP_RESULTS["compiled"], SSP_RESULTS["python"])
    print(f"master (SSP): compiled loop result bit-identical to the Python loop's: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
