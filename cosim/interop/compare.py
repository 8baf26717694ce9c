"""One closed-loop scenario run by every engine of :data:`.engines.ENGINES`, and the largest difference of every
trajectory.

1. the project's master with the in-process PD block (:func:`cosim.master.run_scenario`);
2. the project's master on the scenario exported as an SSP (the PD as an FMU), Gauss-Seidel: the same
   exchange order as 1, so 1 and 2 must agree to :data:`TOLERANCE` (1e-9);
3. every other engine of the registry on the same SSP (``ecos-cli``, a process without Python, on the
   scenario exported with the native FMUs). They all exchange in Jacobi order, so each is compared with
   the master running the same package in Jacobi order, to the engine's own tolerance
   (:data:`TOLERANCES`: 1e-9; the ecos CLI's CSV holds six decimals). Every engine's rows are labelled
   ``t0 + k h`` by the protocol (fmpy's own labels, the step's start time, and ecos's float sums are
   relabelled explicitly there), and the rows are matched by time;
4. for information: libcosim against 1, the effect of the Jacobi order's one-step lag (large for the
   paper's derivative kick), raw and with libcosim shifted back one step.

An engine that is not installed, or that refuses the package (it names why), is listed under ``skipped``
with its one-line reason; fmpy's ``simulate_ssp`` starts every connector at 0, so its pair is checked only
when every connected output starts at 0 (else it is reported for information, with that reason).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError

from ..result import Result
from .engines import ENGINES, max_differences
from .ssp_export import export_ssp
from .ssp_load import load_ssp

TOLERANCE = 1e-9
#: per engine, where it is not :data:`TOLERANCE`: the ecos CLI's CSV prints six decimals (std::to_string)
TOLERANCES = {"ecos-cli": 5.0000001e-7}
#: engines run on the package with the native FMUs (a process without Python runs no pythonfmu FMU; the toolbox's
#: container is run with the native set it is documented for)
NATIVE_ONLY = ("ecos-cli", "toolbox")
SAME_ORDER = "in_process_pd vs pd_fmu (master, same order)"
LAG_INFO = "libcosim vs master gauss-seidel (in-process pd)"


def _pair_name(engine: str) -> str:
    return f"{engine} vs master jacobi" + (" (native fmus)" if engine in NATIVE_ONLY else "")


def _qualified(in_process: Result, like: Result) -> Result:
    """The in-process run's columns under the SSP run's ``component.variable`` names."""
    cols = {}
    for name in like.names:
        var = name.split(".", 1)[1]
        if var in in_process.columns:
            cols[name] = in_process[var]
    return Result(in_process.time, cols, {})


def _shifted(res: Result, dt: float) -> Result:
    return Result(res.time - dt, res.columns, {})


def run_engines(system, reference: Result, skipped: dict, native_package=None) -> dict:
    """``{engine: (its Result, the master's Jacobi Result it is compared with)}`` for every engine but the master
    on the loaded package ``system``; an unavailable or refusing engine goes into ``skipped`` with its reason.
    ``native_package()``: the package with native FMUs for :data:`NATIVE_ONLY` engines (None: the same)."""
    runs = {}
    for name, engine in ENGINES.items():
        if name == "master":
            continue
        why = engine.unavailable()
        if why is not None:
            skipped[name] = why
            continue
        try:
            if name in NATIVE_ONLY and native_package is not None:
                with load_ssp(native_package()) as nsys:
                    runs[name] = (engine.run(nsys), ENGINES["master"].run(nsys, exchange="jacobi"))
            else:
                runs[name] = (engine.run(system), reference)
        except (QuadcosimError, ValueError) as e:
            skipped[name] = str(e).replace("\n", " ")
    return runs


def check_runs(runs: dict, starts: dict, pairs: dict, checked: list, info: dict) -> None:
    """Each engine's pair into ``pairs``; checked, or information for fmpy when a connected output starts off 0
    (``starts``: the connected outputs' values at t0)."""
    for name, (res, ref) in runs.items():
        pair = _pair_name(name)
        pairs[pair] = max_differences(ref, res)
        if name == "fmpy" and any(v != 0.0 for v in starts.values()):
            nonzero = sorted(k for k, v in starts.items() if v != 0.0)
            info[pair] = f"fmpy starts every connector at 0, these outputs start elsewhere: {', '.join(nonzero[:4])}"
        else:
            checked.append(pair)


def _finish(report: dict, pairs: dict, checked: list) -> dict:
    report["tolerances"] = {p: TOLERANCES.get(p.split(" ", 1)[0], TOLERANCE) for p in pairs}
    report["max"] = {k: max(v.values()) if v else float("nan") for k, v in pairs.items()}
    report["ok"] = bool(checked) and all(report["max"][k] <= report["tolerances"][k] for k in checked)
    return report


def compare_system(system_file) -> dict:
    """A system file (``kind: system``) run by the master and, exported as an SSP, by every engine: the master on
    the package against the master on the file in both orders, every other engine against the file's Jacobi run."""
    from ..system import load_system, run_system
    from .ssp_system import export_system_ssp

    sc = load_system(system_file)
    pairs, checked, skipped, info = {}, [], {}, {}
    refs = {x: run_system(sc.with_changes({"exchange": x})) for x in ("gauss-seidel", "jacobi")}
    with tempfile.TemporaryDirectory(prefix="quadcosim_compare_") as td:
        ssp = export_system_ssp(sc, Path(td) / f"{sc.system.name}.ssp")
        with load_ssp(ssp) as system:
            for x, ref in refs.items():
                pair = f"master on the package vs the system file ({x})"
                pairs[pair] = max_differences(ref, ENGINES["master"].run(system, exchange=x))
                checked.append(pair)
            runs = run_engines(system, refs["jacobi"], skipped)
    # what fmpy's zero start changes: the connected outputs (its inputs start at 0 instead of them)
    connected = {c.source for c in sc.system.connections}
    starts = {k: float(v[0]) for k, v in refs["jacobi"].columns.items() if k in connected}
    check_runs(runs, starts, pairs, checked, info)
    report = {"scenario": sc.system.name, "steps": sc.system.n_steps, "communication_step": sc.system.step,
              "tolerance": TOLERANCE, "pairs": pairs, "checked": checked, "info": info, "skipped": skipped,
              "range": {k: float(np.ptp(v)) for k, v in refs["gauss-seidel"].columns.items()}}
    return _finish(report, pairs, checked)


def compare(scenario, plant_fmu=None, pd_fmu=None, ssp_path=None) -> dict:
    """Run ``scenario`` in the master (in-process PD and PD FMU) and every engine; return the report."""
    from ..master import run_scenario
    from ..scenario import load_scenario

    sc = load_scenario(scenario)
    # every step and every signal is compared, whatever the scenario records
    sc = sc.with_changes({"output.record_interval": sc.communication_step, "output.signals": None})
    pairs, checked, skipped, info = {}, [], {}, {}
    with tempfile.TemporaryDirectory(prefix="quadcosim_compare_") as td:
        ssp = Path(ssp_path) if ssp_path is not None else Path(td) / f"{sc.name}.ssp"
        export_ssp(sc, ssp, plant_fmu=plant_fmu, pd_fmu=pd_fmu)
        in_process = run_scenario(sc, fmu_path=plant_fmu)
        with load_ssp(ssp) as system:
            master_gs = ENGINES["master"].run(system, exchange="gauss-seidel")
            master_j = ENGINES["master"].run(system, exchange="jacobi")
            pairs[SAME_ORDER] = max_differences(_qualified(in_process, master_gs), master_gs)
            checked.append(SAME_ORDER)

            def native_package():
                path = Path(td) / f"{sc.name}_native.ssp"
                if not path.exists():
                    export_ssp(sc, path, fmu="native")
                return path

            runs = run_engines(system, master_j, skipped, native_package)
            connected = {f"{c.start[0]}.{c.start[1]}" for c in system.connections}
            starts = {k: float(v[0]) for k, v in master_j.columns.items() if k in connected}
        check_runs(runs, starts, pairs, checked, info)
        lag = None
        if "libcosim" in runs:
            lib = runs["libcosim"][0]
            qualified = _qualified(in_process, lib)
            pairs[LAG_INFO] = max_differences(qualified, lib)
            info[LAG_INFO] = "one-step lag"
            lag = max_differences(_shifted(lib, sc.communication_step), qualified)
    report = {
        "scenario": sc.name,
        "steps": int(sc.n_steps),
        "communication_step": sc.communication_step,
        "tolerance": TOLERANCE,
        "pairs": pairs,
        "checked": checked,
        "info": info,
        "skipped": skipped,
        "range": {s: float(np.ptp(in_process[s])) for s in in_process.names},
    }
    if lag:
        report["lag_aligned"] = {LAG_INFO: {"pairs": lag, "max": max(lag.values()), "worst": max(lag, key=lag.get)}}
    return _finish(report, pairs, checked)


def format_report(report: dict) -> str:
    lines = [f"scenario {report['scenario']}: {report['steps']} steps of {report['communication_step']:g} s",
             f"{'comparison':52s} {'max |diff|':>11s}  {'worst signal':16s}  {'lag-aligned':>11s}  checked"]
    for name, diffs in report["pairs"].items():
        worst = max(diffs, key=diffs.get) if diffs else "-"
        lag = report.get("lag_aligned", {}).get(name)
        lagged = f"{lag['max']:11.3e}" if lag else f"{'-':>11s}"
        tol = report["tolerances"][name]
        if name not in report["checked"]:
            why = report.get("info", {}).get(name, "")
            mark = f"info ({why}; aligned worst: {lag['worst']})" if lag else f"info ({why})"
        else:
            mark = f"<= {tol:.0e}" if report["max"][name] <= tol else "EXCEEDS"
        lines.append(f"{name:52s} {report['max'][name]:11.3e}  {worst:16s}  {lagged}  {mark}")
    for name, why in report.get("skipped", {}).items():
        lines.append(f"{name + ' (skipped)':52s} {'-':>11s}  {why}")
    if report.get("lag_aligned"):
        lines.append("lag-aligned: libcosim's sample at t_(k+1) against the master's at t_k (its one-step lag "
                     "removed); what remains is the effect of the late control on the trajectory")
    lines.append("every engine's rows are labelled t0 + k h (fmpy's start-of-step labels and ecos's float time "
                 "relabelled) and matched by time")
    return "\n".join(lines)
