"""One closed-loop scenario run three ways, and the largest difference of every trajectory.

1. the project's master with the in-process PD block (:func:`cosim.master.run_scenario`);
2. the project's master with the PD controller FMU (the exported SSP run by :func:`.ssp_run.run_ssp`);
3. libcosim on the exported SSP (:func:`.ssp_run.run_ssp_libcosim`);
4. ecos (ecospy, :func:`.ecos.run_ssp_ecos`) on the same scenario exported with the native FMUs.

1 and 2 use the same exchange order and must agree to :data:`TOLERANCE` (1e-9). libcosim's
fixed-step algorithm is Jacobi: a value crossing a connection arrives one communication step
later. So 3 is compared with the master running the same SSP in the Jacobi order
(``exchange="jacobi"``), to the same tolerance; its difference from 1 (the effect of the
one-step lag, large for the paper's derivative kick) is reported for information only. Ecos's
fixed-step algorithm is Jacobi too: 4 is compared with the same master run, to the same tolerance
(the native FMUs are bit-identical to the pythonfmu ones).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from fmu_plant.core.errors import SimulationError
from fmu_plant.runtime import PLANT_OUTPUTS

from .ecos import run_ssp_ecos
from .ssp_export import export_ssp
from .ssp_format import CONTROLLER, PD_OUTPUTS, PLANT
from .ssp_run import run_ssp, run_ssp_libcosim

TOLERANCE = 1e-9


def _max_diff(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, float]:
    return {n: float(np.max(np.abs(np.asarray(a[n]) - np.asarray(b[n])))) for n in a}


def compare(scenario, plant_fmu=None, pd_fmu=None, ssp_path=None) -> dict:
    """Run ``scenario`` three ways; return the per-signal max |difference| of each pair."""
    from ..master import run_scenario
    from ..scenario import load_scenario

    sc = load_scenario(scenario)
    # every step and every signal is compared, whatever the scenario records
    sc = sc.with_changes({"output.record_interval": sc.communication_step, "output.signals": None})
    with tempfile.TemporaryDirectory(prefix="quadcosim_compare_") as td:
        ssp = Path(ssp_path) if ssp_path is not None else Path(td) / f"{sc.name}.ssp"
        export_ssp(sc, ssp, plant_fmu=plant_fmu, pd_fmu=pd_fmu)
        in_process = run_scenario(sc, fmu_path=plant_fmu)
        pd_fmu_gs = run_ssp(ssp)
        pd_fmu_jacobi = run_ssp(ssp, exchange="jacobi")
        lib = run_ssp_libcosim(ssp)
        native = Path(td) / f"{sc.name}_native.ssp"
        export_ssp(sc, native, fmu="native")
        eco = run_ssp_ecos(native)
    signals = (*PLANT_OUTPUTS, *PD_OUTPUTS)
    n = len(lib["time"])

    def master_cols(result, rows=slice(None)):
        return {s: result[s][rows] for s in signals}

    # libcosim records after each step: states at t_1..t_N; the controller output read after
    # the step from t_{k-1} is the one applied over the step from t_k (Jacobi).
    lib_cols = {s: lib[f"{PLANT}.{s}"] for s in PLANT_OUTPUTS}
    lib_cols.update({s: lib[f"{CONTROLLER}.{s}"][:-1] for s in PD_OUTPUTS})

    def vs_lib(result, other=lib_cols):
        cols = {s: result[s][1:n + 1] for s in PLANT_OUTPUTS}
        cols.update({s: result[s][1:n] for s in PD_OUTPUTS})
        return _max_diff(other, cols)

    # ecos records like libcosim (after each step, the same keys)
    eco_cols = {s: eco[f"{PLANT}.{s}"] for s in PLANT_OUTPUTS}
    eco_cols.update({s: eco[f"{CONTROLLER}.{s}"][:-1] for s in PD_OUTPUTS})

    def vs_lib_lag_aligned(result):
        """libcosim one communication step later than the master: its sample at t_(k+1) against t_k."""
        cols = {s: result[s][0:n] for s in PLANT_OUTPUTS}
        cols.update({s: result[s][0:n - 1] for s in PD_OUTPUTS})
        return _max_diff(lib_cols, cols)

    if not np.allclose(lib["time"], in_process.time[1:], rtol=0, atol=1e-12):
        raise SimulationError(f"{sc.name}: libcosim and the master did not run on the same time grid")
    report = {
        "scenario": sc.name,
        "steps": int(sc.n_steps),
        "communication_step": sc.communication_step,
        "tolerance": TOLERANCE,
        "pairs": {
            "in_process_pd vs pd_fmu (master, same order)":
                _max_diff(master_cols(in_process), master_cols(pd_fmu_gs)),
            "libcosim vs master jacobi (pd_fmu)": vs_lib(pd_fmu_jacobi),
            "libcosim vs master gauss-seidel (in-process pd)": vs_lib(in_process),
            "ecos vs master jacobi (native fmus)": vs_lib(pd_fmu_jacobi, eco_cols),
        },
        "checked": ["in_process_pd vs pd_fmu (master, same order)", "libcosim vs master jacobi (pd_fmu)",
                    "ecos vs master jacobi (native fmus)"],
        "range": {s: float(np.ptp(in_process[s])) for s in signals},
    }
    report["max"] = {k: max(v.values()) for k, v in report["pairs"].items()}
    # beside the raw difference of the information row: the same pair with libcosim shifted back one step
    lag = vs_lib_lag_aligned(in_process)
    report["lag_aligned"] = {"libcosim vs master gauss-seidel (in-process pd)": {
        "pairs": lag, "max": max(lag.values()), "worst": max(lag, key=lag.get)}}
    report["ok"] = all(report["max"][k] <= TOLERANCE for k in report["checked"])
    return report


def format_report(report: dict) -> str:
    lines = [f"scenario {report['scenario']}: {report['steps']} steps of {report['communication_step']:g} s",
             f"{'comparison':52s} {'max |diff|':>11s}  {'worst signal':12s}  {'lag-aligned':>11s}  checked"]
    for name, diffs in report["pairs"].items():
        worst = max(diffs, key=diffs.get)
        lag = report.get("lag_aligned", {}).get(name)
        lagged = f"{lag['max']:11.3e}" if lag else f"{'-':>11s}"
        if name not in report["checked"]:
            mark = f"info (one-step lag; aligned worst: {lag['worst']})" if lag else "info (one-step lag)"
        else:
            mark = f"<= {report['tolerance']:.0e}" if report["max"][name] <= report["tolerance"] else "EXCEEDS"
        lines.append(f"{name:52s} {report['max'][name]:11.3e}  {worst:12s}  {lagged}  {mark}")
    if report.get("lag_aligned"):
        lines.append("lag-aligned: libcosim's sample at t_(k+1) against the master's at t_k (its one-step lag "
                     "removed); what remains is the effect of the late control on the trajectory")
    return "\n".join(lines)
