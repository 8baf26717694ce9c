"""The general engine's speed on a system of two native FMUs in a loop, against ecos on the same SSP.

A Van der Pol oscillator and a mass-spring-damper (the project's C test FMUs, tests/fmus/c) connected both
ways (``osc.x0 -> mass.F``, ``mass.x -> osc.u``), 10^4 steps of 1 ms, Jacobi (ecos's algorithm), from a system
file; the same system exported with ``export-ssp`` (:func:`cosim.interop.ssp_system.export_system_ssp`) and
run by ecospy in this process. Interleaved rounds, best of each, same process:

  ecos stepping         ``EcosSimulation.step(10^4)`` (its own loop; instantiation and init outside the clock)
  master stepping       :func:`cosim.system.run_system` on the system file, its compiled loop
                        (cosim.native_loop): the result's ``wall_time_s`` (the stepping loop and the recording
                        of every output at every step, what ecos does not do)
  master whole run      the same call around everything (instances from the pool restarted, the Result built)
  master Python loop    ``run_system(..., loop="python")``, whole run (its result equals the compiled one's
                        bit for bit, checked here)

Target (docs/decisions.md, "Without Python"): the compiled loop's stepping within 1.2x of ecos's. Then the quadrotor preset: a scenario
run through the system form (cosim.master.run_scenario, Master.of_units) against the engine's plant-and-blocks
form (Master(plant, blocks)), both Python loop. Prints the times, their ratios and the load average; asserts
nothing but that the runs agree.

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

STEPS, H = 10_000, 1e-3


def _loop_file(folder: Path) -> Path:
    import yaml

    from tests.fmus.testmodels import build_test_fmu

    osc, msd = build_test_fmu("vanderpol", folder / "osc"), build_test_fmu("msd", folder / "msd")
    doc = {"kind": "system", "name": "osc_mass", "step": H, "stop_time": STEPS * H, "exchange": "jacobi",
           "components": {"osc": {"fmu": str(osc), "parameters": {"mu": 1.5}},
                          "mass": {"fmu": str(msd), "parameters": {"k": 20.0, "c": 0.3}}},
           "connections": ["osc.x0 -> mass.F", "mass.x -> osc.u"]}
    path = folder / "osc_mass.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def ecos_stepping(package) -> tuple[float, float]:
    """(wall s of ecos's 10^4 steps, the mass's final position) on the loaded SSP ``package``."""
    from cosim.interop.ecos import ecospy, parameter_set_name

    eco = ecospy()
    with eco.EcosSimulation(step_size=H, ssp_path=str(package._tmp)) as sim:
        sim.init(0, parameter_set_name(package))  # (ecos applies the bindings of the named set only)
        t = time.perf_counter()
        sim.step(STEPS)
        wall = time.perf_counter() - t
        x = sim.get_real("mass::x")
        sim.terminate()
    return wall, x


def two_fmus(rounds: int) -> None:
    from cosim.interop.ssp_load import load_ssp
    from cosim.interop.ssp_system import export_system_ssp
    from cosim.system import load_system, run_system

    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_system_") as td:
        td = Path(td)
        sc = load_system(_loop_file(td))
        ssp = export_system_ssp(sc, td / "osc_mass.ssp")
        best = {k: float("inf") for k in ("ecos", "stepping", "whole", "python")}
        with load_ssp(ssp) as package:
            run_system(sc), ecos_stepping(package)  # warm-up: the compiled loop built, the instances pooled
            for _ in range(rounds):
                wall, x_ecos = ecos_stepping(package)
                best["ecos"] = min(best["ecos"], wall)
                t = time.perf_counter()
                fast = run_system(sc)
                best["whole"] = min(best["whole"], time.perf_counter() - t)
                best["stepping"] = min(best["stepping"], fast.metadata["wall_time_s"])
                t = time.perf_counter()
                slow = run_system(sc, loop="python")
                best["python"] = min(best["python"], time.perf_counter() - t)
        assert fast.metadata["loop"] == "compiled", fast.metadata.get("loop_reason")
        same = all(fast[n].tobytes() == slow[n].tobytes() for n in fast.names)
        # ecos adds t += h in floats and records nothing: its final position agrees to the drift of its clock
        drift = abs(x_ecos - fast["mass.x"][-1])
    e = best["ecos"]
    print(f"two native FMUs in a loop (Van der Pol <-> mass-spring-damper, Jacobi, {STEPS} steps), best of {rounds}:")
    print(f"  ecos stepping (EcosSimulation.step)        {e * 1e3:8.2f} ms  {e / STEPS * 1e6:6.3f} us/step")
    for key, label in (("stepping", "master stepping (compiled loop, records)"),
                       ("whole", "master whole run_system (compiled)"), ("python", "master whole run_system (Python)")):
        print(f"  {label:42s} {best[key] * 1e3:8.2f} ms  {best[key] / STEPS * 1e6:6.3f} us/step  "
              f"{best[key] / e:5.2f}x ecos")
    print(f"  compiled loop's stepping / ecos's stepping: {best['stepping'] / e:.2f}x (target <= 1.2x); "
          f"compiled == Python loop bit for bit: {same}; |x_ecos - x_master| at the end: {drift:.2g}")


def preset(rounds: int) -> None:
    from cosim.blocks import build_blocks
    from cosim.master import Master, run_scenario
    from cosim.plants import LinearPlant
    from cosim.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "paper" / "step_xy_linear.yaml")

    def plant_and_blocks():
        method = "exact" if sc.plant.linear_method == "exact" else sc.plant.integrator
        plant = LinearPlant(sc.plant_params(), sc.initial_state.as_tuple(), method=method,
                            max_substep=sc.plant.max_substep)
        return Master(plant, build_blocks(sc), sc.communication_step, sc.n_steps).run()

    os.environ["QUADCOSIM_LOOP"] = "python"
    try:
        run_scenario(sc), plant_and_blocks()  # warm-up
        master, system = [], []
        for _ in range(rounds):
            t = time.perf_counter()
            plant_and_blocks()
            master.append(time.perf_counter() - t)
            t = time.perf_counter()
            run_scenario(sc)
            system.append(time.perf_counter() - t)
    finally:
        os.environ.pop("QUADCOSIM_LOOP", None)
    m, s = statistics.median(master), statistics.median(system)
    print(f"step_xy_linear (10^4 steps, PD block, linear plant, Python loop), median of {rounds}: "
          f"Master(plant, blocks) {m * 1e3:.1f} ms, run_scenario (the preset, Master.of_units) {s * 1e3:.1f} ms, "
          f"ratio {s / m:.3f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    load0 = os.getloadavg()
    two_fmus(args.rounds)
    preset(args.rounds)
    load1 = os.getloadavg()
    print(f"load average: {load0[0]:.1f} at the start, {load1[0]:.1f} at the end (2 cores)")


if __name__ == "__main__":
    main()
