"""Figures and the Markdown page of the controller benchmark (:mod:`cosim.studies.controllers_benchmark`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLORS = {"PD": "tab:gray", "PID": "tab:blue", "LQR": "tab:green", "MPC": "tab:red", "PPO": "tab:purple",
          "PPO-track": "tab:orange"}


def _fig(ncols=1, width=6.0, height=4.2):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 11})
    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), dpi=100, squeeze=False)
    return plt, fig, axes[0]


def figures(results: dict, series: dict, out: Path, names) -> list[str]:
    """One figure per task with every controller; returns the file names."""
    files = []
    for s, per in results["per_episode"].items():
        plt, fig, (ax,) = _fig()
        for n in names:
            err = np.sort([r.get("final_error", np.inf) for r in per[n]])
            err = np.where(np.isfinite(err), np.maximum(err, 1e-6), 1e3)
            ax.step(np.arange(1, len(err) + 1), err, where="post", color=COLORS[n],
                    label=f"{n} ({results['random'][s][n]['success_5cm']}/{len(err)})")
        for level in (0.05, 0.02):
            ax.axhline(level, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_ylim(1e-6, 1e3)
        ax.set_xlabel("episode (sorted by final error)")
        ax.set_ylabel("final distance to the goal (m)")
        ax.set_title(f"random goals: {s} (success at 5 cm in the legend)")
        ax.legend(loc="upper left", fontsize=9)
        fig.tight_layout()
        f = f"fig_random_{s}.png"
        fig.savefig(out / f)
        plt.close(fig)
        files.append(f)
    plt, fig, axes = _fig(3, width=4.6)
    for n in names:
        r = series[("step_1_1", n)]
        for ax, sig in zip(axes, ("x", "y", "phi")):
            ax.plot(r.time, r[sig], color=COLORS[n], label=n)
    for ax, sig, unit in zip(axes, ("x", "y", "phi"), ("m", "m", "rad")):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{sig} ({unit})")
        ax.set_xlim(0, 4)
    axes[0].legend(fontsize=9)
    fig.suptitle("step to (1, 1), motors 0..1.764 N")
    fig.tight_layout()
    fig.savefig(out / "fig_step_1_1.png")
    plt.close(fig)
    files.append("fig_step_1_1.png")
    for task in ("circle", "figure_eight"):
        plt, fig, (ax,) = _fig(width=6.5, height=5.0)
        ref = series[(task, names[0])]
        ax.plot(ref["x_des"], ref["y_des"], color="k", lw=2, ls="--", label="reference")
        for n in names:
            r = series[(task, n)]
            ax.plot(r["x"], r["y"], color=COLORS[n], lw=1.2,
                    label=f"{n} (RMSE {100 * results[task][n]['rmse']:.1f} cm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"{task.replace('_', ' ')} tracking, motors limited\n(RMSE over the 2nd lap)")
        ax.legend(fontsize=9, loc="center left", bbox_to_anchor=(1.02, 0.5))
        fig.tight_layout()
        f = f"fig_{task}.png"
        fig.savefig(out / f, bbox_inches="tight")
        plt.close(fig)
        files.append(f)
    return files


def _fmt(v, scale=1.0, digits=3):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    return f"{v * scale:.{digits}g}"


def _best(results_task: dict, key: str, names, lower=True):
    vals = {n: results_task[n].get(key) for n in names}
    vals = {n: v for n, v in vals.items() if v is not None and np.isfinite(v)}
    if not vals:
        return "-"
    return (min if lower else max)(vals, key=vals.get)


def markdown(results: dict, names, figs) -> str:
    sets = list(results["random"])
    L = ["# Controller benchmark: PD, PID, LQR, MPC and PPO on the plant FMU", "",
         "Regenerate with `quadcosim benchmark-controllers --out results/controllers` (scripts/main.sh); the "
         "sets and the success criterion are described in `cosim/studies/controllers_benchmark.py` and "
         "`docs/controllers.md`. Every run goes through the co-simulation master on the pythonfmu plant FMU "
         "(1 ms step, RK4); the controllers assume the nominal plant. Timings are not "
         "committed (see below).", "",
         "## Random goals (100 episodes each: success at 5 cm / 2 cm over the last second, |phi| < 0.1 rad)", "",
         "| set | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for s in sets:
        row = [f"{results['random'][s][n]['success_5cm']} / {results['random'][s][n]['success_2cm']}" for n in names]
        L.append(f"| {s} | " + " | ".join(row) + " |")
    L += ["", "Median final error (mm), median peak |phi| (rad), median effort int (u1 - m g)^2 dt (N^2 s):", "",
          "| set | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for s in sets:
        row = [f"{_fmt(results['random'][s][n]['median_final_error'], 1e3)} mm, "
               f"{_fmt(results['random'][s][n]['median_peak_abs_phi'])}, "
               f"{_fmt(results['random'][s][n]['median_effort_u1'])}" for n in names]
        L.append(f"| {s} | " + " | ".join(row) + " |")
    if "MPC" in names:
        L += ["", "MPC fallbacks (unsolved QPs, answered by the last plan's next input or hover): "
              + ", ".join(f"{s} {results['random'][s]['MPC'].get('fallbacks', 0)}" for s in sets) + ". "
              "Its solve times (median and 99th percentile per 50 Hz sample, wall and CPU time) depend on the "
              "machine and its load, so they are printed by the command and kept in the uncommitted "
              "`run-log.json` beside this file, not here; `python benchmarks/mpc_solve_time.py` measures them "
              "on their own (figures in `benchmarks/RESULTS.md`).", ""]
    L += ["", "## Step to (1, 1), motors 0..1.764 N", "",
          "| metric | " + " | ".join(names) + " | best |", "|---|" + "---|" * (len(names) + 1)]
    st = results["step_1_1"]
    for key, label in (("overshoot_x_pct", "overshoot x %"), ("overshoot_y_pct", "overshoot y %"),
                       ("settling_x_s", "2 % settling x (s)"), ("settling_y_s", "2 % settling y (s)"),
                       ("peak_abs_phi", "peak abs(phi) (rad)"), ("effort_u1", "int (u1 - m g)^2 dt (N^2 s)"),
                       ("effort_u2", "int u2^2 dt (N^2 m^2 s)"), ("final_error", "final error (m)")):
        L.append(f"| {label} | " + " | ".join(_fmt(st[n].get(key)) for n in names) + f" | {_best(st, key, names)} |")
    L += ["", "## Tracking (motors limited; RMSE and max error over the second lap)", "",
          "| task | metric | " + " | ".join(names) + " | best |", "|---|---|" + "---|" * (len(names) + 1)]
    for task in ("circle", "figure_eight"):
        tr = results[task]
        for key, label, sc in (("rmse", "RMSE (cm)", 100), ("max_error", "max error (cm)", 100),
                               ("peak_abs_phi", "peak abs(phi) (rad)", 1)):
            L.append(f"| {task} | {label} | " + " | ".join(_fmt(tr[n].get(key), sc) for n in names)
                     + f" | {_best(tr, key, names)} |")
    L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    L += ["", "## Who wins where", "", *summary_lines(results, names), "", "## Why", "", *WHY, ""]
    return "\n".join(L)


#: the reasons behind the numbers, from the controllers' design (see docs/controllers.md)
WHY = [
    "- **PD and PID fail the same random goals** (nominal and with motor limits): the PID is the paper's PD with "
    "the same gains plus a slow integral, so the fast transient that loses them (large tilt and rate at the "
    "start, saturated motors) is the PD's. The integral only matters near the goal.",
    "- **LQR and MPC weigh tilt against position** (Q, R) instead of commanding a tilt proportional to the "
    "position error, so the peak |phi| is smaller and the PD's losing transient does not occur. The MPC also plans with the per-motor "
    "limits as hard constraints and |phi| <= 0.6 rad as a soft one, so it never asks for thrust it cannot get; "
    "the fallback count of its unsolved QPs is listed above.",
    "- **Mass and inertia +-30 %**: a mass error dm needs a thrust offset dm g. Only integral action supplies "
    "it: the PID and the LQR with integral states remove the altitude offset; the PD keeps dm g / kp_y, and "
    "the MPC (no integral state or disturbance model here) and the policy (trained on the nominal mass) keep "
    "an offset, mostly beyond 2 cm.",
    "- **Wind gusts** are over by 2 s; what is left at the end is the controller's own convergence: the "
    "LQR's integral states (integrated only within 0.2 m) are still settling at 5 s in some episodes, hence "
    "its 2 cm rate.",
    "- **Tracking**: PID, LQR and MPC get the reference velocity as feed-forward (the PD and the policy see "
    "only the position and lag most). None has acceleration feed-forward, so the remaining error is the lag "
    "behind the reference's acceleration, smallest for the stiffest loop: the PID with the paper's gains. "
    "The LQR/MPC weights were tuned for the step (small tilt), which makes them softer trackers.",
    "- **The policy** wins the step metrics it was trained for (step to a goal with these motor limits), but "
    "was never trained on moving goals: it tracks worst.",
]


def summary_lines(results: dict, names) -> list[str]:
    """The summary, written from the numbers of this run."""
    out = []
    for s in results["random"]:
        r = results["random"][s]
        best = max(names, key=lambda n: (r[n]["success_5cm"], r[n]["success_2cm"]))
        out.append(f"- **{s}**: most successes {best} ({r[best]['success_5cm']}/{r[best]['runs']} at 5 cm, "
                   f"{r[best]['success_2cm']} at 2 cm); " + ", ".join(
                       f"{n} {r[n]['success_5cm']}/{r[n]['success_2cm']}" for n in names if n != best) + ".")
    st = results["step_1_1"]
    out.append(f"- **step to (1, 1)**: least overshoot in x {_best(st, 'overshoot_x_pct', names)}, fastest x settling "
               f"{_best(st, 'settling_x_s', names)}, smallest peak tilt {_best(st, 'peak_abs_phi', names)}.")
    for task in ("circle", "figure_eight"):
        out.append(f"- **{task}**: lowest RMSE {_best(results[task], 'rmse', names)} ("
                   + ", ".join(f"{n} {100 * results[task][n]['rmse']:.1f} cm" for n in names) + ").")
    return out
