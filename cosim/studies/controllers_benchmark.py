"""The controller benchmark (docs/decisions.md, "Controllers compared on the same tasks"): PD, PID, LQR, MPC and the committed PPO policy side by side.

Every run goes through :func:`cosim.master.run_scenario` on the native plant FMU (:data:`PLANT_FMU`; 1 ms communication
step, RK4). The controllers (:data:`CONTROLLERS`) assume the nominal plant (m = 0.18 kg,
J = 2.5e-4 kg m^2). The sets:

* ``nominal``: the 100 random goals of the PPO evaluation (``results/ppo/evaluation.json``: the
  initial states and goals drawn as in training, seed 12345; 5 s each) without motor limits;
* ``motor_limits``: the same with per-motor thrust limits 0..1.764 N (the policy's own limits,
  thrust-to-weight 2) -- these limits also hold in every set below;
* ``wind_gusts``: the same with a 1 - cos gust from 1 s to 2 s, amplitudes drawn uniformly in
  +-0.3 N (x) and +-0.2 N (y) per episode (seed 2026);
* ``mass_inertia``: the same with the plant's mass and inertia drawn uniformly within +-30 %
  (seed 2027), the controllers keeping the nominal values;
* ``step_1_1``: the step to (1, 1) from rest (8 s): overshoot, 2 % settling, peak |phi|, effort;
* ``circle`` (radius 0.5 m, 4 s per lap, two laps) and ``figure_eight`` (lemniscate of half-width
  1 m, 8 s per lap, two laps) with the reference's velocity as feed-forward for PID, LQR and MPC
  (the PD and the policy read only the position): tracking RMSE and maximum error over the
  second lap.

Success (random goals): within 5 cm (and 2 cm) of the goal with |phi| < 0.1 rad over the last
second, as in the PPO evaluation. The runs go to Dask workers (an embedded LocalCluster,
:func:`cosim.studies.cluster.local_cluster`): the step and tracking runs first, then the random goals in batches;
``workers=0`` runs them here.

Its cost (benchmarks/RESULTS.md, "The controller benchmark"): ~2,400 co-simulations of 5 s at 1 ms, each cheap
because every controller runs in the compiled loop (:mod:`cosim.native_loop`): PD, PID, LQR and the gusts as C
twins, the MPC and the policies as Python blocks inside it, sampled at 50 Hz while the plant steps in C between
samples; the random-goal runs take the sweep points' cheap run (:func:`cosim.system.prepared.run_reused`); the LQR and
MPC designs are computed once per process; a run identical to an earlier one (a policy, which keeps its own motor
limits, in ``nominal`` and ``motor_limits``) is made once. Every record is the same, bit for bit, as when each run
was a new Python-loop co-simulation (tests/test_controllers_benchmark_twins.py).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from fmikit.errors import QuadcosimError, SimulationError
from fmikit.out_paths import claim_out_folder
from fmu_plant.core.params import PAPER_VALUES

from .common import RUN_LOG

#: the committed PPO evaluation whose random goals the benchmark reuses (the checkout's, or the wheel's copy)
EVALUATION = "results/ppo/evaluation.json"
#: the nominal plant the controllers are designed for: the paper's values (the one source, fmu_plant.core.params)
M, G, J = PAPER_VALUES["m"], PAPER_VALUES["g"], PAPER_VALUES["J"]
F_MAX = 1.764
LIMITS = {"f_max": F_MAX}
MODEL = {"m": M, "g": G}
EPISODE_TIME = 5.0
SUCCESS_TILT, SUCCESS_TIME = 0.1, 1.0

#: the compared controllers (scenario ``controller`` mappings without motor limits)
CONTROLLERS = {
    "PD": {"type": "pd", "model": MODEL},
    "PID": {"type": "pid", "integral_radius": 0.2, "model": MODEL},
    "LQR": {"type": "lqr", "integral": True, "integral_radius": 0.2, "model": {**MODEL, "J": J}},
    "MPC": {"type": "mpc", "model": {**MODEL, "J": J}},
    "PPO": {"type": "policy", "policy": "results/ppo/policy"},  # the committed policy (cosim.resources)
    # the robust tracking policy (docs/decisions.md, "The tracking policy": +-30 % mass/inertia, gusts, moving references; reads vx_des, vy_des)
    "PPO-track": {"type": "policy", "policy": "results/ppo/track/policy"},
}
RANDOM_SETS = {
    "nominal": "100 random goals, no motor limits (the policy keeps its own 0..1.764 N)",
    "motor_limits": "100 random goals, motors 0..1.764 N",
    "wind_gusts": "100 random goals, motors limited, 1 - cos gust 1-2 s of up to 0.3 N (x), 0.2 N (y)",
    "mass_inertia": "100 random goals, motors limited, mass and inertia within +-30 % (controllers nominal)",
}
TRACKING = {
    "circle": ({"type": "circle", "period": 4.0, "size": 0.5, "center": {"x": 0.0, "y": 1.0},
                "feed_forward": True}, (0.5, 1.0), 8.0),
    "figure_eight": ({"type": "lemniscate", "period": 8.0, "size": 1.0, "center": {"x": 0.0, "y": 1.0},
                      "feed_forward": True}, (0.0, 1.0), 16.0),
}
STEP_TIME = 8.0
#: the plant FMU of every run: the native C FMU (the same RK4 on the same generated equations as the pythonfmu
#: FMU, its records bit for bit the same: tests/test_controllers_benchmark.py), at a fraction of the CPU time
PLANT_FMU = "native"


def _plant(**params) -> dict:
    return {"fmu": PLANT_FMU, **({"params": params} if params else {})}


class BenchmarkError(QuadcosimError, ValueError):
    """The benchmark cannot run (a missing committed file, a bad output folder)."""


# ------------------------------------------------------------------ scenarios
def episodes(path: Path | None = None, n: int = 100) -> list[dict]:
    """The random-goal episodes (initial state, goal) of the committed PPO evaluation (``path``: another one)."""
    try:
        if path is None:
            from cosim.resources import result_file

            path = result_file(EVALUATION)
        data = json.loads(Path(path).read_text())
        per = data["random_goal"]["ppo"]["per_episode"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise BenchmarkError(f"episodes: cannot read the random goals from {str(path)!r} (the committed PPO "
                             f"evaluation, shipped with the package): {e}") from None
    return [{"initial_state": list(map(float, p["initial_state"])), "goal": list(map(float, p["goal"]))}
            for p in per[:n]]


def _controller(name: str, limited: bool) -> dict:
    c = json.loads(json.dumps(CONTROLLERS[name]))
    if c["type"] == "policy":
        from cosim.resources import policy_dir

        c["policy"] = str(policy_dir(c["policy"]))
    if limited and c["type"] != "policy":
        c["motor_limits"] = dict(LIMITS)
    return c


def random_scenarios(set_name: str, name: str, eps: list[dict]) -> list[dict]:
    """The scenario mappings of one set and controller, in episode order."""
    if set_name == "wind_gusts":
        amp = np.random.default_rng(2026).uniform(-1, 1, (len(eps), 2)) * [0.3, 0.2]
    if set_name == "mass_inertia":
        scale = np.random.default_rng(2027).uniform(0.7, 1.3, (len(eps), 2))
    out = []
    for k, ep in enumerate(eps):
        sc = {"name": f"{set_name}_{name}_{k:03d}", "duration": EPISODE_TIME,
              "initial_state": dict(zip(("x", "y", "phi", "vx", "vy", "omega"), ep["initial_state"])),
              "controller": _controller(name, set_name != "nominal"),
              "setpoint": {"x": ep["goal"][0], "y": ep["goal"][1]},
              "output": {"record_interval": 0.001}, "plant": _plant()}
        if set_name == "wind_gusts":
            sc["disturbances"] = [
                {"type": "gust", "signal": s, "start": 1.0, "end": 2.0, "value": float(a), "shape": "one_minus_cosine"}
                for s, a in zip(("wind_fx", "wind_fy"), amp[k])]
        if set_name == "mass_inertia":
            sc["plant"] = _plant(m=float(M * scale[k, 0]), J=float(J * scale[k, 1]))
        out.append(sc)
    return out


# ------------------------------------------------------------------ one run
_PLANT_PATH: dict = {}  # build folder's variables -> (the plant FMU's path, its stat), its stamp checked once


def _plant_fmu() -> Path:
    """The up-to-date plant FMU of :data:`PLANT_FMU` (its stamp, ~7 ms of source hashing, checked once per process
    while the file stays the same, as the PD twin's FMU is)."""
    import os

    from cosim.master import plant_fmu_path
    from fmikit.stamp import checked_once

    key = (PLANT_FMU, os.environ.get("QUADCOSIM_BUILD_DIR"), os.environ.get("XDG_CACHE_HOME"))
    return checked_once(_PLANT_PATH, key, lambda: plant_fmu_path(PLANT_FMU))


def _run(sc: dict, reused: bool = False):
    """The result of the scenario mapping ``sc`` (a failed run's partial result). ``reused``: the sweep points'
    cheap run (:func:`cosim.system.prepared.run_reused`: the structure's system, instances and compiled-loop
    table made once per process, the same numbers bit for bit; its columns are valid until the next run)."""
    from cosim.master import run_scenario

    try:
        if reused:
            from cosim.scenario import load_scenario
            from cosim.system.prepared import run_reused

            return run_reused(load_scenario(sc), fmu_path=_plant_fmu(), copy=False)
        return run_scenario(sc)
    except SimulationError as e:
        if getattr(e, "result", None) is None:
            raise
        return e.result


def _effort(r, hover):
    t = r.time
    with np.errstate(over="ignore", invalid="ignore"):
        return (float(np.trapezoid((r["u1"] - hover) ** 2, t)), float(np.trapezoid(r["u2"] ** 2, t)))


def _solve_times(r, signal="mpc_solve_time") -> list[float]:
    if signal not in r:
        return []
    v = np.asarray(r[signal])
    return [float(x) for x in v[::20]]  # one value per 20 ms MPC sample (1 ms recording)


def _solve_stats(times: list[float], cpu: list[float]) -> dict:
    if not times:
        return {}
    return {"solve_time_median_ms": 1e3 * float(np.median(times)), "solve_time_p99_ms": 1e3 * float(np.percentile(times, 99)),
            "solve_cpu_median_ms": 1e3 * float(np.median(cpu)), "solve_cpu_p99_ms": 1e3 * float(np.percentile(cpu, 99))}


def random_record(sc: dict) -> dict:
    """Outcome of one random-goal run (never raises for a failing controller)."""
    try:
        r = _run(sc, reused=True)
    except QuadcosimError as e:
        return {"success": False, "success_2cm": False, "error": str(e)}
    gx, gy = sc["setpoint"]["x"], sc["setpoint"]["y"]
    t = r.time
    err = np.hypot(r["x"] - gx, r["y"] - gy)
    last = t >= t[-1] - SUCCESS_TIME - 1e-9
    ok_tilt = bool(r.complete and np.all(np.abs(r["phi"][last]) < SUCCESS_TILT))
    m = sc.get("plant", {}).get("params", {}).get("m", M)
    e1, e2 = _effort(r, m * G)
    return {"success": bool(ok_tilt and np.all(err[last] < 0.05)),
            "success_2cm": bool(ok_tilt and np.all(err[last] < 0.02)),
            "final_error": float(err[-1]), "peak_abs_phi": float(np.nanmax(np.abs(r["phi"]))),
            "effort_u1": e1, "effort_u2": e2, "complete": bool(r.complete),
            "fallbacks": float(r["mpc_fallbacks"][-1]) if "mpc_fallbacks" in r else None,
            "solve_times": _solve_times(r), "solve_cpu_times": _solve_times(r, "mpc_solve_cpu_time")}


def run_batch(scenarios: list[dict]) -> list[dict]:
    from .cluster import tune_worker

    tune_worker()
    return [random_record(sc) for sc in scenarios]


def fixed_run(task: str, name: str):
    """(record, result) of the step (``task`` ``"step_1_1"``) or a tracking task of controller ``name``."""
    from .cluster import tune_worker

    tune_worker()
    if task == "step_1_1":
        r = _run(step_scenario(name))
        return step_record(r), r
    r = _run(tracking_scenario(task, name))
    return tracking_record(task, r), r


#: what the Dask workers import in the fork server before they start (every run needs them)
WORKER_IMPORTS = ("cosim.studies.controllers_benchmark", "cosim.system.prepared", "cosim.scenario", "cosim.blocks",
                  "controllers.mpc", "controllers.lqr", "controllers.policy", "osqp", "control", "scipy.linalg",
                  "scipy.sparse")


def _same_run(sc: dict) -> str:
    """What a random-goal run depends on (its scenario but for its name): identical runs give identical records."""
    return json.dumps({k: v for k, v in sc.items() if k != "name"}, sort_keys=True)


def _run_all(tasks: list[dict], fixed: list[tuple], workers: int, bar) -> tuple[list[dict], list]:
    """(the records of ``tasks`` in order, the (record, result) of each ``fixed`` run); ``bar.update(k)`` as runs
    end (here, or on the Dask workers: the long fixed runs first, then the random goals in batches of 10).
    A random-goal run identical to an earlier one (the policies, which keep their own motor limits, fly the
    same runs in ``nominal`` and ``motor_limits``) is run once and its record counted for both."""
    first: dict = {}  # what a run depends on -> its index in unique
    unique, which = [], []  # the runs made; the one answering each task
    for sc in tasks:
        key = _same_run(sc)
        if key not in first:
            first[key] = len(unique)
            unique.append(sc)
        which.append(first[key])
    size = 10
    chunks = [unique[i:i + size] for i in range(0, len(unique), size)]
    answers = np.bincount(which, minlength=len(unique))  # tasks per run made (the bar counts tasks)
    counted = [int(answers[i:i + size].sum()) for i in range(0, len(unique), size)]
    if workers == 0:
        done = []
        for task, name in fixed:
            done.append(fixed_run(task, name))
            bar.update(1)
        recs = []
        for c, k in zip(chunks, counted):
            recs += run_batch(c)
            bar.update(k)
    else:
        from distributed import Client, as_completed

        from .cluster import local_cluster

        with local_cluster(workers, WORKER_IMPORTS) as cluster, Client(cluster) as client:
            fixed_futures = [client.submit(fixed_run, task, name, pure=False) for task, name in fixed]
            futures = [client.submit(run_batch, c, pure=False) for c in chunks]
            size_of = {f.key: k for f, k in zip(futures, counted)} | {f.key: 1 for f in fixed_futures}
            for f in as_completed(fixed_futures + futures):
                bar.update(size_of[f.key])
            done = [f.result() for f in fixed_futures]
            recs = [rec for f in futures for rec in f.result()]
    return [recs[i] for i in which], done


# ------------------------------------------------------------------ the benchmark
def _summary(recs: list[dict]) -> dict:
    n = len(recs)
    fin = [r["final_error"] for r in recs if "final_error" in r]
    out = {"runs": n, "success_5cm": sum(r["success"] for r in recs), "success_2cm": sum(r["success_2cm"] for r in recs),
           "median_final_error": float(np.median(fin)) if fin else None,
           "median_peak_abs_phi": float(np.median([r["peak_abs_phi"] for r in recs if "peak_abs_phi" in r] or [np.nan])),
           "median_effort_u1": float(np.median([r["effort_u1"] for r in recs if "effort_u1" in r] or [np.nan])),
           "median_effort_u2": float(np.median([r["effort_u2"] for r in recs if "effort_u2" in r] or [np.nan]))}
    st = [s for r in recs for s in r.get("solve_times", [])]
    if st:
        out.update(_solve_stats(st, [s for r in recs for s in r.get("solve_cpu_times", [])]))
        out["fallbacks"] = int(sum(r.get("fallbacks") or 0 for r in recs))
    return out


def step_scenario(name: str) -> dict:
    return {"name": f"step_1_1_{name}", "duration": STEP_TIME, "controller": _controller(name, True),
            "setpoint": {"x": 1.0, "y": 1.0}, "plant": _plant()}


def tracking_scenario(task: str, name: str) -> dict:
    traj, start, duration = TRACKING[task]
    return {"name": f"{task}_{name}", "duration": duration, "initial_state": {"x": start[0], "y": start[1]},
            "controller": _controller(name, True), "setpoint": {"trajectory": dict(traj)}, "plant": _plant()}


def step_record(r) -> dict:
    from cosim.metrics import compute_metrics

    m = compute_metrics(r)
    e1, e2 = _effort(r, M * G)
    out = {"overshoot_x_pct": m["x"]["overshoot"], "overshoot_y_pct": m["y"]["overshoot"],
           "settling_x_s": m["x"]["settling_time_2pct"], "settling_y_s": m["y"]["settling_time_2pct"],
           "peak_abs_phi": m.get("peak_abs_phi"), "effort_u1": e1, "effort_u2": e2,
           "final_error": float(math.hypot(1.0 - r["x"][-1], 1.0 - r["y"][-1]))}
    return {**out, **_solve_stats(_solve_times(r), _solve_times(r, "mpc_solve_cpu_time"))}


def tracking_record(task: str, r) -> dict:
    period = TRACKING[task][0]["period"]
    t = r.time
    e = np.hypot(r["x"] - r["x_des"], r["y"] - r["y_des"])
    lap2 = t >= period - 1e-9
    e1, e2 = _effort(r, M * G)
    out = {"rmse": float(np.sqrt(np.mean(e[lap2] ** 2))), "max_error": float(np.max(e[lap2])),
           "peak_abs_phi": float(np.max(np.abs(r["phi"]))), "effort_u1": e1, "effort_u2": e2,
           "complete": bool(r.complete)}
    return {**out, **_solve_stats(_solve_times(r), _solve_times(r, "mpc_solve_cpu_time"))}


def run_benchmark(out_dir, workers: int = 2, n_episodes: int = 100, controllers=None, progress=print) -> dict:
    """Run every set; write ``results.json``, ``README.md`` and the figures to ``out_dir``."""
    from cosim.master import plant_fmu_path

    # only an earlier benchmark's folder is written into (a user's folder of that name is refused)
    out = claim_out_folder(out_dir, "controller benchmark", ("results.json",), ("fig_*.png", RUN_LOG))
    names = list(controllers or CONTROLLERS)
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown:
        raise BenchmarkError(f"controllers: unknown {', '.join(unknown)} (known: {', '.join(CONTROLLERS)})")
    eps = episodes(n=n_episodes)
    plant_fmu_path(PLANT_FMU)  # built once here, before the workers start
    wall0 = time.perf_counter()
    tasks, keys = [], []
    for s in RANDOM_SETS:
        for n in names:
            scs = random_scenarios(s, n, eps)
            tasks += scs
            keys += [(s, n)] * len(scs)
    from ..progress import progress as progress_bar

    fixed = [("step_1_1", n) for n in names] + [(task, n) for task in TRACKING for n in names]
    progress(f"benchmark-controllers: {len(tasks)} random-goal runs and {len(fixed)} step and tracking runs on "
             f"{workers or 'no'} Dask workers (on two quiet cores about 2 minutes for the default 100 episodes; "
             f"benchmarks/RESULTS.md)")
    bar = progress_bar(total=len(tasks) + len(fixed), desc="benchmark-controllers", unit="run")
    recs, done = _run_all(tasks, fixed, workers, bar)
    per: dict = {}
    for (s, n), rec in zip(keys, recs):
        per.setdefault(s, {}).setdefault(n, []).append(rec)
    results = {"random": {s: {n: _summary(per[s][n]) for n in names} for s in RANDOM_SETS},
               "per_episode": {s: {n: [{k: v for k, v in r.items() if k not in ("solve_times", "solve_cpu_times")}
                                       for r in per[s][n]]
                                   for n in names} for s in RANDOM_SETS}}
    series = {}
    for (task, n), (rec, r) in zip(fixed, done):
        series[(task, n)] = r
        results.setdefault(task, {})[n] = rec
    bar.close()
    results["wall_time_s"] = time.perf_counter() - wall0
    results["episodes"] = len(eps)
    results["controllers"] = {n: CONTROLLERS[n] for n in names}
    out.mkdir(parents=True, exist_ok=True)
    from .controllers_report import figures, markdown

    figs = figures(results, series, out, names, laps={task: TRACKING[task][0]["period"] for task in TRACKING})
    (out / "README.md").write_text(markdown(results, names, figs))
    stored = json.loads(json.dumps(results, default=float))
    # timings (wall time, MPC solve times) differ on every run: they go to the uncommitted run log, so a
    # regeneration leaves the committed results.json and README.md as they are when the numbers are the same
    timings = {"wall_time_s": stored.pop("wall_time_s"), "mpc_solve_times_ms": split_timings(stored)}
    (out / "results.json").write_text(json.dumps(stored, indent=1, sort_keys=True) + "\n")
    (out / RUN_LOG).write_text(json.dumps(timings, indent=1, sort_keys=True) + "\n")
    for line in solve_time_lines(timings["mpc_solve_times_ms"]):
        progress(f"benchmark-controllers: MPC solve time {line}")
    progress(f"benchmark-controllers: wrote {out}/README.md, results.json, {RUN_LOG} (timings, not committed) "
             f"and {len(figs)} figures in {results['wall_time_s']:.0f} s")
    return results


TIMING_PREFIXES = ("solve_time_", "solve_cpu_")


def split_timings(obj, path: str = "") -> dict:
    """Remove every MPC solve-time entry from the nested dict ``obj``; return them as {key path: value}."""
    out = {}
    if isinstance(obj, dict):
        for k in list(obj):
            where = f"{path}.{k}" if path else str(k)
            if isinstance(k, str) and k.startswith(TIMING_PREFIXES):
                out[where] = obj.pop(k)
            else:
                out.update(split_timings(obj[k], where))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.update(split_timings(v, f"{path}[{i}]"))
    return out


def solve_time_lines(timings: dict) -> list[str]:
    """``set: wall median / p99 ms, CPU median / p99 ms`` for each random set with MPC solve times."""
    rows: dict = {}
    for where, v in timings.items():
        head, _, key = where.rpartition(".")
        rows.setdefault(head, {})[key] = v
    return [f"{head}: wall {r.get('solve_time_median_ms', float('nan')):.3f} / "
            f"{r.get('solve_time_p99_ms', float('nan')):.3f} ms, CPU {r.get('solve_cpu_median_ms', float('nan')):.3f} / "
            f"{r.get('solve_cpu_p99_ms', float('nan')):.3f} ms" for head, r in sorted(rows.items())]
