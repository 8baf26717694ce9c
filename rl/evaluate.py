"""Evaluate a trained policy through the co-simulation master on the plant FMU, beside PD.

:func:`evaluate` runs

1. the random-goal evaluation: ``episodes`` episodes drawn exactly as in training
   (:func:`rl.env.draw_episode` from ``numpy.random.default_rng(seed)``), each a scenario
   run by :func:`cosim.master.run_scenario` with the policy as controller (``type:
   policy``), the plant FMU (:data:`PLANT_FMU`, the native one) stepped with the scenario's communication step
   (1 ms) and the policy sampled every ``dt``. Success: within ``success_radius`` (5 cm) of the goal with
   |phi| < ``success_tilt`` (0.1 rad) for the last ``success_time`` (1 s) of the episode;
   the 2 cm rate is reported too. The paper's PD is run on the same episodes, with the
   policy's motor limits and without limits.
2. step scenarios (the step to (1, 1) from rest, x and y steps, a step beyond the
   training box, a wind gust, a 20 % heavier quadrotor) with PPO, PD with the same motor
   limits and the paper's unlimited PD; metrics from :func:`cosim.metrics.compute_metrics`,
   overlay plots, and a verdict per metric (which controller is better).

The policy is a folder in the pickle-free format (:mod:`controllers.policy`; a
stable-baselines3 zip is refused: convert it with ``quadcosim import-policy --trust``).
``evaluation.json`` (written atomically) holds everything with the policy's (``policy.json``,
which records its weights' SHA-256) and FMU's SHA-256, the library versions and the acceptance criteria of the committed policy (docs/decisions.md, "The committed policy's acceptance") with pass/fail.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from controllers.policy import load_policy, policy_file
from cosim.master import fmu_sha256, run_scenario
from cosim.metrics import compute_metrics
from cosim.progress import progress
from cosim.resources import recorded_path
from cosim.result import atomic_write, atomic_write_text, package_versions
from cosim.scenario import load_scenario
from fmikit.arguments import SEED_MAX, whole_number
from fmikit.errors import QuadcosimError, SimulationError
from fmikit.locations import RUNS
from fmikit.out_paths import claim_out_folder
from fmu_plant.build import sha256

from .config import EnvConfig
from .env import draw_episode
from .import_policy import policy_env_config

CONTROLLERS = ("ppo", "pd_limited", "pd_unlimited")
LABELS = {"ppo": "PPO (motor limits)", "pd_limited": "paper PD, same motor limits",
          "pd_unlimited": "paper PD, no limits"}

#: step scenarios compared side by side: name -> (description, scenario keys)
STEP_SCENARIOS = {
    "step_1_1": ("step to (1, 1) from rest (the criterion)", {"setpoint": {"x": 1.0, "y": 1.0}}),
    "step_x": ("step to (1, 0) from rest", {"setpoint": {"x": 1.0, "y": 0.0}}),
    "step_y": ("step to (0, 1) from rest", {"setpoint": {"x": 0.0, "y": 1.0}}),
    "step_far": ("step to (2.5, 2.5): beyond the training box (goals within +-1 m of starts within +-1 m)",
                 {"setpoint": {"x": 2.5, "y": 2.5}}),
    "gust": ("hover at the origin, 1-cos wind gust of 0.5 N in x from 1 s to 2 s (no wind in training)",
             {"setpoint": {"x": 0.0, "y": 0.0},
              "disturbances": [{"type": "gust", "signal": "wind_fx", "start": 1.0, "end": 2.0, "value": 0.5,
                                "shape": "one_minus_cosine"}]}),
    "heavy": ("step to (1, 1) with a 20 % heavier quadrotor (controllers assume the nominal mass)",
              {"setpoint": {"x": 1.0, "y": 1.0}, "plant": {"params": {"m": 0.216}}}),
}
STEP_DURATION = 8.0
#: the plant FMU of every run (without ``--fmu``): the native C FMU. It integrates the same generated equations
#: with the same RK4 as the pythonfmu FMU and gives the same records bit for bit
#: (tests/test_rl_evaluate_plant.py); the PD runs then go through the compiled loop, and an evaluation costs
#: about a seventh of its CPU time on the pythonfmu plant (docs/decisions.md, "The main job's cost")
PLANT_FMU = "native"


def controller_config(kind: str, policy: Path, cfg: EnvConfig) -> dict:
    """Scenario ``controller`` mapping of one compared controller."""
    if kind == "ppo":
        return {"type": "policy", "policy": str(policy)}
    pd = {"type": "pd", "model": {"m": cfg.m, "g": cfg.g}}  # the controller assumes the nominal plant
    if kind == "pd_limited":
        pd["motor_limits"] = {"f_max": cfg.motor_max}
    elif kind != "pd_unlimited":
        raise QuadcosimError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {kind!r}")
    return pd


def episode_scenario(k: int, params, dist, state, goal, cfg: EnvConfig, controller: dict) -> dict:
    """The scenario of random-goal episode ``k`` (initial state, goal, plant, constant wind)."""
    sc = {
        "name": f"random_goal_{k:03d}",
        "duration": cfg.episode_time,
        "communication_step": cfg.max_substep,
        "plant": {"params": params.as_dict(), "integrator": cfg.integrator, "max_substep": cfg.max_substep},
        "initial_state": dict(zip(("x", "y", "phi", "vx", "vy", "omega"), state)),
        "controller": controller,
        "setpoint": {"x": goal[0], "y": goal[1]},
    }
    disturbances = [{"type": "constant", "signal": s, "value": v}
                    for s, v in zip(("wind_fx", "wind_fy", "torque_dist"), dist) if v]
    if disturbances:
        sc["disturbances"] = disturbances
    return sc


def episode_outcome(result, goal, cfg: EnvConfig) -> dict:
    """Success (5 cm, and 2 cm) over the last ``success_time`` of a recorded run."""
    t = result.time
    x, y, phi = result["x"], result["y"], result["phi"]
    err = np.hypot(goal[0] - x, goal[1] - y)
    last = t >= t[-1] - cfg.success_time - 1e-9
    left = bool(np.any(np.abs(x) > cfg.flight_box) or np.any(np.abs(y) > cfg.flight_box)
                or np.any(np.abs(phi) > cfg.max_tilt))
    tilt_ok = bool(result.complete and np.all(np.abs(phi[last]) < cfg.success_tilt))
    # success by the last second alone (the criterion); leaving the flight box or |phi| > max_tilt at any
    # instant (which ends a training episode, even when the flight recovers) is reported beside it
    return {
        "success": bool(tilt_ok and np.all(err[last] < cfg.success_radius)),
        "success_2cm": bool(tilt_ok and np.all(err[last] < 0.02)),
        "final_error": float(err[-1]),
        "max_error_last_s": float(err[last].max()),
        "max_abs_phi_last_s": float(np.abs(phi[last]).max()),
        "peak_abs_phi": float(np.abs(phi).max()),
        "left_box_or_exceeded_max_tilt": left,
    }


def _run(sc, fmu_path):
    try:
        return run_scenario(sc, fmu_path=fmu_path)
    except SimulationError as e:  # keep the partial record (e.g. a diverging controller)
        if getattr(e, "result", None) is None:
            raise
        return e.result


#: EnvConfig fields that ``episode_env`` may change: how episodes are drawn, not what the policy sees
EPISODE_FIELDS = ("mass_range", "inertia_range", "wind_max", "torque_dist_max", "start_box", "goal_box",
                  "rest_start_prob", "v0_max", "phi0_max", "omega0_max")


def random_goal_evaluation(policy: Path, cfg: EnvConfig, episodes: int, seed: int, fmu_path=None,
                           controllers=CONTROLLERS, draw_cfg: EnvConfig | None = None,
                           show_progress: bool = False) -> dict:
    rng = np.random.default_rng(seed)
    draws = [draw_episode(rng, draw_cfg or cfg) for _ in range(episodes)]
    out = {}
    # one run per episode and controller: the total counts runs, not episodes (the description says so)
    bar = progress(total=len(controllers) * episodes, desc=f"{episodes} episodes x {len(controllers)} controllers",
                   unit="run") if show_progress else None
    for kind in controllers:
        ctrl = controller_config(kind, policy, cfg)
        per = []
        if bar is not None:
            bar.set_description(f"{episodes} episodes x {len(controllers)} controllers ({LABELS.get(kind, kind)})")
        for k, (params, dist, state, goal) in enumerate(draws):
            r = _run(episode_scenario(k, params, dist, state, goal, cfg, ctrl), fmu_path)
            if bar is not None:
                bar.update(1)
            per.append({"episode": k, "initial_state": list(state), "goal": list(goal), "mass": params.m,
                        "disturbance": list(dist), **episode_outcome(r, goal, cfg)})
        out[kind] = {
            "success_rate": float(np.mean([p["success"] for p in per])),
            "success_rate_2cm": float(np.mean([p["success_2cm"] for p in per])),
            "mean_final_error": float(np.mean([p["final_error"] for p in per])),
            "median_final_error": float(np.median([p["final_error"] for p in per])),
            "mean_peak_abs_phi": float(np.mean([p["peak_abs_phi"] for p in per])),
            "left_box_or_exceeded_max_tilt": int(sum(p["left_box_or_exceeded_max_tilt"] for p in per)),
            # a momentary |phi| > max_tilt that recovers is counted above: how many of those still succeeded
            "left_box_or_exceeded_max_tilt_then_succeeded": int(sum(p["left_box_or_exceeded_max_tilt"]
                                                                    and p["success"] for p in per)),
            "per_episode": per,
        }
    if bar is not None:
        bar.close()
    return out


def step_comparison(policy: Path, cfg: EnvConfig, fmu_path=None) -> tuple[dict, dict]:
    """Metrics and results of every step scenario for every controller."""
    metrics, results = {}, {}
    for name, (desc, keys) in STEP_SCENARIOS.items():
        metrics[name] = {"description": desc}
        results[name] = {}
        for kind in CONTROLLERS:
            sc = {"name": f"{name}_{kind}", "duration": STEP_DURATION, "communication_step": cfg.max_substep,
                  "controller": controller_config(kind, policy, cfg), **keys}
            r = _run(sc, fmu_path)
            m = compute_metrics(r, load_scenario(sc))
            m["max_total_thrust_to_weight"] = float(np.max(r["u1"]) / (cfg.m * cfg.g))
            metrics[name][kind] = m
            results[name][kind] = r
    return metrics, results


#: (label, getter, lower is better) of the metrics compared per scenario
def _get(path):
    def get(m):
        for p in path:
            if not isinstance(m, dict) or m.get(p) is None:
                return None
            m = m[p]
        return float(m)
    return get


def _abs(getter):
    def get(m):
        v = getter(m)
        return None if v is None else abs(v)
    return get


VERDICT_METRICS = (
    ("overshoot x %", _get(("x", "overshoot"))),
    ("overshoot y %", _get(("y", "overshoot"))),
    ("rise 10-90 x s", _get(("x", "rise_time_10_90"))),
    ("rise 10-90 y s", _get(("y", "rise_time_10_90"))),
    ("settling 2% x s", _get(("x", "settling_time_2pct"))),
    ("settling 2% y s", _get(("y", "settling_time_2pct"))),
    ("|final error x| m", _abs(_get(("x", "steady_state_error")))),
    ("|final error y| m", _abs(_get(("y", "steady_state_error")))),
    ("recovery time s", _get(("recovery_time",))),
    ("peak |phi| rad", _get(("peak_abs_phi",))),
    ("effort int (u1-mg)^2 N^2 s", _get(("control_effort", "u1_dev_hover_sq_integral"))),
    ("effort int u2^2 N^2 m^2 s", _get(("control_effort", "u2_sq_integral"))),
)


def verdicts(metrics: dict) -> dict:
    """Per scenario and metric: the values and which of PPO / limited PD / unlimited PD is lower."""
    out = {}
    for name, per in metrics.items():
        rows = {}
        for label, get in VERDICT_METRICS:
            vals = {k: get(per[k]) for k in CONTROLLERS}
            if all(v is None for v in vals.values()):
                continue

            def better(a, b, vals=vals):
                va, vb = vals[a], vals[b]
                if va is None and vb is None:
                    return "neither"
                if vb is None:
                    return a
                if va is None:
                    return b
                if math.isclose(va, vb, rel_tol=0.02, abs_tol=1e-6):
                    return "tie"
                return a if va < vb else b

            rows[label] = {**vals, "ppo_vs_pd_limited": better("ppo", "pd_limited"),
                           "ppo_vs_pd_unlimited": better("ppo", "pd_unlimited")}
        out[name] = rows
    return out


#: the committed policy's acceptance (docs/decisions.md) is judged on at least this many random goals; a shorter run does not evaluate the
#: random-goal criteria (None: "not evaluated"), it does not fail them
ACCEPTANCE_EPISODES = 100


def criteria(random_goal: dict, metrics: dict, episodes: int) -> dict:
    m = metrics["step_1_1"]["ppo"]
    enough = episodes >= ACCEPTANCE_EPISODES
    c = {
        "success_rate_at_least_0.95": random_goal["ppo"]["success_rate"] >= 0.95 if enough else None,
        "episodes_at_least_100": True if enough else None,
        "step_1_1_overshoot_x_below_10pct": m["x"]["overshoot"] < 10.0,
        "step_1_1_overshoot_y_below_10pct": m["y"]["overshoot"] < 10.0,
        "step_1_1_settling_2pct_x_below_2s": (m["x"]["settling_time_2pct"] or math.inf) < 2.0,
        "step_1_1_settling_2pct_y_below_2s": (m["y"]["settling_time_2pct"] or math.inf) < 2.0,
        "step_1_1_peak_abs_phi_below_0.6": m["peak_abs_phi"] < 0.6,
    }
    c["all_passed"] = all(c.values()) if enough else None
    return c


def criteria_line(crit: dict, episodes: int) -> str:
    """``criteria: name=PASS, ...``; those a run of fewer than 100 episodes cannot judge are "not evaluated"."""
    line = "criteria: " + ", ".join(f"{k}={'not evaluated' if v is None else 'PASS' if v else 'FAIL'}"
                                    for k, v in crit.items())
    if episodes < ACCEPTANCE_EPISODES:
        line += (f" (the acceptance needs at least {ACCEPTANCE_EPISODES} episodes, this run has {episodes}: "
                 f"--episodes {ACCEPTANCE_EPISODES})")
    return line


def plot_comparison(results: dict, metrics: dict, out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"ppo": "tab:red", "pd_limited": "tab:blue", "pd_unlimited": "tab:gray"}
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for name, per in results.items():
        fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
        sane = {"x": 5.0, "y": 5.0, "phi": math.pi, "u1": 20.0}  # beyond: the run diverged
        for kind in CONTROLLERS:
            r = per[kind]
            diverged = any(np.max(np.abs(r[sig])) > lim for sig, lim in sane.items())
            label = LABELS[kind] + (" (diverges, off scale)" if diverged else "")
            for ax, sig in zip(axes.flat, ("x", "y", "phi", "u1")):
                ax.plot(r.time, r[sig], color=colors[kind], lw=1.2, label=label)
        ref = per["ppo"]
        for ax, sig in zip(axes.flat[:2], ("x", "y")):
            ax.plot(ref.time, ref[f"{sig}_des"], "k--", lw=0.8, label="setpoint")
        for ax, sig in zip(axes.flat, ("x", "y", "phi", "u1")):
            kept = [per[k][sig] for k in CONTROLLERS if np.max(np.abs(per[k][sig])) <= sane[sig]]
            if kept:
                lo, hi = min(float(np.min(v)) for v in kept), max(float(np.max(v)) for v in kept)
                pad = 0.05 * (hi - lo or 1.0)
                ax.set_ylim(lo - pad, hi + pad)
        for ax, (sig, unit) in zip(axes.flat, (("x", "m"), ("y", "m"), ("phi", "rad"), ("u1", "N"))):
            ax.set_ylabel(f"{sig} ({unit})")
            ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("t (s)")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(f"{name}: {metrics[name]['description']}", fontsize=9)
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        atomic_write(path, lambda p, fig=fig: fig.savefig(p, dpi=70, format="png"))
        plt.close(fig)
        files.append(str(path))
    return files


def summary_text(report: dict) -> str:
    rg = report["random_goal"]
    lines = [f"random-goal evaluation through the co-simulation master ({report['episodes']} episodes, "
             f"seed {report['seed']}):"]
    for kind in CONTROLLERS:
        if kind in rg:
            lines.append(f"  {LABELS[kind]:<30} success {rg[kind]['success_rate']:.2%} at 5 cm, "
                         f"{rg[kind]['success_rate_2cm']:.2%} at 2 cm, median final error "
                         f"{rg[kind]['median_final_error'] * 100:.2f} cm, out of the flight box or tilted "
                         f"past {math.degrees(report['criterion'].get('max_tilt_rad', math.pi / 2)):.0f} deg "
                         f"at some instant in {rg[kind]['left_box_or_exceeded_max_tilt']} "
                         f"({rg[kind].get('left_box_or_exceeded_max_tilt_then_succeeded', 0)} of them "
                         f"recovered and succeeded)")
    lines.append("")
    for name, rows in report["verdicts"].items():
        lines.append(f"{name}: {report['step_metrics'][name]['description']}")
        lines.append(f"  {'metric':<28}{'PPO':>10}{'PD lim':>10}{'PD unlim':>10}   vs PD lim   vs PD unlim")
        for label, v in rows.items():
            def f(x):
                return f"{x:10.4g}" if x is not None else f"{'-':>10}"
            lines.append(f"  {label:<28}{f(v['ppo'])}{f(v['pd_limited'])}{f(v['pd_unlimited'])}"
                         f"   {v['ppo_vs_pd_limited']:<11} {v['ppo_vs_pd_unlimited']}")
    lines.append("")
    lines.append(criteria_line(report["criteria"], report["episodes"]))
    return "\n".join(lines)


def evaluate(policy, episodes=100, seed=12345, out_dir=None, fmu_path=None, plots=True, comparisons=True,
             controllers=CONTROLLERS, episode_env=None, show_progress=False) -> dict:
    """Run the evaluation; write ``evaluation.json`` (and plots) to ``out_dir``; return the report.

    ``episode_env`` changes how the random episodes are drawn (:data:`EPISODE_FIELDS`, e.g.
    ``{"mass_range": 0.15, "wind_max": 0.2}`` for a robustness test); the policy's own
    observation and action settings are never changed.
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise QuadcosimError(f"--episodes: must be an integer >= 1, got {episodes!r}")
    whole_number("--seed", seed, 0, SEED_MAX)
    loaded = load_policy(policy)  # PolicyFormatError naming the file and key; never unpickles
    policy = loaded.path.resolve()
    cfg = policy_env_config(loaded)
    meta = loaded.provenance.get("training", {}) if isinstance(loaded.provenance, dict) else {}
    episode_env = dict(episode_env or {})
    bad = sorted(set(episode_env) - set(EPISODE_FIELDS))
    if bad:
        raise QuadcosimError(f"--episode-env: only {', '.join(EPISODE_FIELDS)} may change, got {', '.join(bad)}")
    draw_cfg = EnvConfig.from_mapping({**cfg.as_dict(), **episode_env})
    # only an earlier evaluation's folder is written into (results/ppo holds the policy beside it)
    out = claim_out_folder(Path(out_dir) if out_dir is not None else RUNS / "evaluation", "evaluation",
                           ("evaluation.json",), ("plots",))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise QuadcosimError(f"--out: cannot create {str(out)!r}: {e.strerror}") from None
    # the project's plant FMU is named by its file name (it lies in a build folder or the per-user cache), a
    # user's by its path as recorded_path gives it: a record holds no absolute path
    shown_fmu = None if fmu_path is None else recorded_path(fmu_path)
    if fmu_path is None:
        from cosim.master import plant_fmu_path

        fmu_path = plant_fmu_path(PLANT_FMU)
        shown_fmu = Path(fmu_path).name
    report = {
        "policy": recorded_path(policy), "policy_sha256": sha256(policy_file(policy)),
        "weights_sha256": loaded.weights_sha256,
        "fmu": shown_fmu, "fmu_sha256": fmu_sha256(Path(fmu_path)),
        "episodes": episodes, "seed": seed,
        "criterion": {"success_radius_m": cfg.success_radius, "success_tilt_rad": cfg.success_tilt,
                      "success_time_s": cfg.success_time, "episode_time_s": cfg.episode_time,
                      "motor_max_N": cfg.motor_max, "thrust_to_weight": cfg.thrust_to_weight,
                      "flight_box_m": cfg.flight_box, "max_tilt_rad": cfg.max_tilt},
        "through": "cosim.master.run_scenario on the plant FMU, controller type 'policy'",
        "command": "quadcosim " + " ".join(sys.argv[1:]) if sys.argv and "evaluate" in sys.argv else None,
        "versions": package_versions(),
        "training": {k: meta.get(k) for k in ("command", "seed", "train", "result")},
    }
    report["episode_env"] = {k: getattr(draw_cfg, k) for k in EPISODE_FIELDS}
    rg = random_goal_evaluation(policy, cfg, episodes, seed, fmu_path, controllers, draw_cfg, show_progress)
    report["random_goal"] = rg
    report["success_rate"] = rg["ppo"]["success_rate"] if "ppo" in rg else None
    report["success_rate_2cm"] = rg["ppo"]["success_rate_2cm"] if "ppo" in rg else None
    if comparisons:
        metrics, results = step_comparison(policy, cfg, fmu_path)
        report["step_metrics"] = metrics
        report["verdicts"] = verdicts(metrics)
        report["criteria"] = criteria(rg, metrics, episodes)
        report["plots"] = [str(Path(p).relative_to(out)) for p in plot_comparison(results, metrics, out / "plots")] \
            if plots else []
        report["summary_text"] = summary_text(report)
    else:
        report["summary_text"] = f"success rate {report['success_rate']} over {episodes} episodes"
    atomic_write_text(out / "evaluation.json", json.dumps(report, indent=1, default=float) + "\n")
    atomic_write_text(out / "evaluation.txt", report["summary_text"] + "\n")  # what the command printed
    return report
