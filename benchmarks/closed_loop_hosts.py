"""The all-native closed loop (native plant + native PD, step_xy, 10 s at 1 ms) in four FMI hosts, one run.

Cases, each timed around the stepping only (instantiation, initialisation and result handling outside
the clock where the host allows it), best of ``--repeat`` repetitions, interleaved:

  C host          controllers/native/closed_loop_host.c (dlopen, no Python), timed inside the host
  ecos            ecospy in this process on the exported all-native SSP: ``EcosSimulation.step(n)``
                  (its own loop, Jacobi), outputs read once at the end
  libcosim        libcosimpy on the same SSP (Jacobi), as cosim.interop.libcosim runs it (recording on)
  master (SSP)    the project's master on the same SSP (cosim.interop.ssp_run.run_ssp: the plant and
                  the PD FMU as FMUBlocks, Gauss-Seidel, every signal recorded)
  master (PD)     the project's master on the scenario with the in-process Python PD block and the
                  native plant (cosim.master.run_scenario): the "Python master" of the C host target

Targets (issue 14): C host >= 20x faster than the Python master; master (SSP) within 1.2x of ecos.

    python benchmarks/closed_loop_hosts.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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


def scenario():
    doc = yaml.safe_load((ROOT / "scenarios" / "paper" / "step_xy.yaml").read_text())
    doc["plant"]["fmu"] = "native"
    return load_scenario(doc)


def time_c_host(host, plant, pd, work, sc):
    from controllers.pd import CascadedPD
    from cosim.blocks import build_blocks
    from cosim.interop.ssp_export import pd_fmu_parameters
    from fmu_plant.runtime import plant_parameters

    pd_block = next(b for b in build_blocks(sc) if isinstance(b, CascadedPD))
    pv = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), None, sc.plant.max_substep)
    proc, rows, seconds = run_closed_loop(host, plant, pd, STEPS, H, work, pv,
                                          {**pd_fmu_parameters(pd_block), "x_des": 1.0, "y_des": 1.0})
    assert proc.returncode == 0 and abs(rows[-1, 1] - 1.0) < 0.01, proc.stderr
    return seconds


def time_ecos(system):
    eco = ecospy()
    pset = parameter_set_name(system)
    folder = system._tmp
    with eco.EcosSimulation(step_size=H, ssp_path=folder) as sim:
        sim.init(0, pset)
        t0 = time.perf_counter()
        sim.step(STEPS)
        dt = time.perf_counter() - t0
        x = sim.get_real("plant::x")
        sim.terminate()
    assert abs(x - 1.0) < 0.01, x
    return dt


def time_libcosim(system):
    t0 = time.perf_counter()
    res = run_ssp_libcosim(system)
    dt = time.perf_counter() - t0
    assert abs(res["plant.x"][-1] - 1.0) < 0.01
    return dt


def time_master_ssp(system):
    t0 = time.perf_counter()
    res = run_ssp(system)
    dt = time.perf_counter() - t0
    assert abs(res["x"][-1] - 1.0) < 0.01
    return dt


def time_master_pd(sc):
    t0 = time.perf_counter()
    res = run_scenario(sc)
    dt = time.perf_counter() - t0
    assert abs(res["x"][-1] - 1.0) < 0.01
    return dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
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
                "master (SSP)": lambda k: time_master_ssp(system),
                "master (PD)": lambda k: time_master_pd(sc),
            }
            for k in range(args.repeat):
                for name, fn in cases.items():
                    best[name] = min(best.get(name, float("inf")), fn(k))
    print(f"all-native closed loop, step_xy {STEPS * H:g} s at {H * 1e3:g} ms, best of {args.repeat} "
          f"(load average {os.getloadavg()[0]:.1f}):")
    for name, s in best.items():
        print(f"  {name:14s} {s * 1e3:9.2f} ms  {s / STEPS * 1e6:7.3f} us/step")
    c_vs_python = best["master (PD)"] / best["C host"]
    ssp_vs_ecos = best["master (SSP)"] / best["ecos"]
    print(f"C host vs Python master (in-process PD): {c_vs_python:.1f}x faster (target >= 20x)")
    print(f"master on the all-native SSP / ecos: {ssp_vs_ecos:.2f}x (target <= 1.2x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
