"""Figures and the Markdown page of the controller benchmark (:mod:`cosim.studies.controllers_benchmark`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: colour-blind-safe line colours (Okabe-Ito), one per controller; the reference is black and dashed
COLORS = {"PD": "#999999", "PID": "#0072B2", "LQR": "#009E73", "MPC": "#D55E00", "PPO": "#CC79A7",
          "PPO-track": "#E69F00"}
#: the random-goal success thresholds drawn (and labelled) on those figures
THRESHOLDS = ((0.05, "--", "5 cm success threshold"), (0.02, ":", "2 cm threshold"))


def _fig(ncols=1, width=6.0, height=4.2, nrows=1, **kw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 11})
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height), dpi=100, squeeze=False, **kw)
    return plt, fig, axes.ravel()


def _close(fig):
    import matplotlib.pyplot as plt

    plt.close(fig)


def log_limits(values, must_show=()) -> tuple[float, float]:
    """Log-axis limits from the data: every positive finite value and ``must_show`` inside, a margin each side.

    The floor is a third of the smallest positive value (PD's ~1e-8 m errors stay visible), the top three times
    the largest; zeros and non-finite values are the caller's to place (see :func:`random_goal_figure`)."""
    v = np.asarray([*np.ravel(values), *must_show], dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return 1e-3, 1.0
    return float(v.min()) / 3.0, float(v.max()) * 3.0


def random_goal_figure(results: dict, s: str, names):
    """The sorted final errors of one random-goal set, every controller; returns the figure.

    Limits come from the data; a failed run (no finite error) is drawn in a marked band above them and an error of
    exactly 0 in a marked band below them, so no controller's curve leaves the axes."""
    plt, fig, (ax,) = _fig()
    per = results["per_episode"][s]
    errs = {n: np.sort(np.array([r.get("final_error", np.nan) for r in per[n]], dtype=float)) for n in names}
    allv = np.concatenate([e for e in errs.values()] or [np.array([])])
    lo, hi = log_limits(allv, [lv for lv, _, _ in THRESHOLDS])
    floor, top = lo, hi  # zeros drawn at the floor; failures at the top
    any_fail = any((~np.isfinite(e)).any() for e in errs.values())
    any_zero = any((e == 0).any() for e in errs.values())
    for n in names:
        e = errs[n]
        shown = np.where(np.isfinite(e), np.where(e > 0, e, floor), top)
        ax.step(np.arange(1, len(e) + 1), shown, where="post", color=COLORS[n],
                label=f"{n} ({results['random'][s][n]['success_5cm']}/{len(e)} at 5 cm)")
    for level, ls, label in THRESHOLDS:
        ax.axhline(level, color="k", lw=0.9, ls=ls, label=label)
    ax.set_yscale("log")
    ymin, ymax = (floor / 3.0 if any_zero else floor), (top * 3.0 if any_fail else top)
    if any_zero:
        ax.axhspan(ymin, floor * 1.5, color="0.9", zorder=0, label="error 0 (drawn at the floor)")
    if any_fail:
        ax.axhspan(top / 1.5, ymax, color="#F0E442", alpha=0.35, zorder=0, label="run failed (no final error)")
    ax.set_ylim(ymin, ymax)
    ax.set_xlabel("episode (sorted by final error)")
    ax.set_ylabel("final distance to the goal (m)")
    ax.set_title(f"random goals: {s}")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def tracking_error(r):
    """|position error| (m) over time of a tracking run."""
    return np.hypot(np.asarray(r["x"]) - np.asarray(r["x_des"]), np.asarray(r["y"]) - np.asarray(r["y_des"]))


def tracking_figure(results: dict, series: dict, task: str, names, lap_start: float | None = None):
    """Path panel (every controller on the reference) and the |position error| over time on a log scale, which
    ranks the controllers as their RMSE does (a path that looks on the reference can lag far behind it)."""
    plt, fig, (ax, ax_e) = _fig(2, width=6.0, height=5.0)
    ref = series[(task, names[0])]
    ax.plot(ref["x_des"], ref["y_des"], color="k", lw=2, ls="--", label="reference")
    errs = {n: tracking_error(series[(task, n)]) for n in names}
    # the log scale's floor: a third of the smallest error in the RMSE window (the start, where the error is 0,
    # is drawn at the floor instead of stretching the axis down to 1e-12)
    window = [e[np.asarray(series[(task, n)].time) >= (lap_start or 0.0)] for n, e in errs.items()]
    floor, _ = log_limits(np.concatenate(window))
    for n in names:
        r = series[(task, n)]
        label = f"{n} (RMSE {100 * results[task][n]['rmse']:.1f} cm)"
        ax.plot(r["x"], r["y"], color=COLORS[n], lw=1.2, label=label)
        ax_e.plot(r.time, np.maximum(errs[n], floor), color=COLORS[n], lw=1.0, label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("path")
    ax_e.set_yscale("log")
    lo, hi = log_limits(np.concatenate([np.maximum(e, floor) for e in errs.values()]))
    ax_e.set_ylim(lo, hi)
    if lap_start is not None:
        ax_e.axvspan(lap_start, max(float(series[(task, n)].time[-1]) for n in names), color="0.92", zorder=0,
                     label="2nd lap (RMSE window)")
    ax_e.set_xlabel("time (s)")
    ax_e.set_ylabel("|position error| (m)")
    ax_e.set_title(f"tracking error (log scale; below {floor:.2g} m drawn at it)")
    ax_e.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.suptitle(f"{task.replace('_', ' ')} tracking, motors limited (RMSE over the 2nd lap)")
    fig.tight_layout()
    return fig


def figures(results: dict, series: dict, out: Path, names, laps: dict | None = None) -> list[str]:
    """One figure per task with every controller; returns the file names. ``laps``: each tracking task's lap
    time (the RMSE window starts after the first lap)."""
    files = []
    for s in results["per_episode"]:
        fig = random_goal_figure(results, s, names)
        f = f"fig_random_{s}.png"
        fig.savefig(out / f)
        _close(fig)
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
        fig = tracking_figure(results, series, task, names, lap_start=(laps or {}).get(task))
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
    L += ["", "## Figures", "", FIGURE_CAPTION, ""] + [f"![{f}]({f})" for f in figs]
    L += ["", "## Who wins where", "", *summary_lines(results, names), "", "## Why", "", *WHY, ""]
    return "\n".join(L)


#: what the figures plot (the README's caption)
FIGURE_CAPTION = (
    "`fig_random_*`: each controller's final distance to the goal per episode, sorted, on a log scale whose "
    "limits come from the data (PD's errors near 1e-8 m stay visible; a failed run would sit in a marked band "
    "at the top), with the 5 cm and 2 cm thresholds labelled. `fig_circle`, `fig_figure_eight`: the paths on "
    "the reference (left) and the |position error| over time on a log scale (right; the shaded second lap is "
    "the RMSE window), which ranks the controllers as the table does: a path drawn on the reference can still "
    "lag behind it. Colours are the Okabe-Ito palette (colour-blind safe).")

#: the reasons behind the numbers, from the controllers' design (see docs/controllers.md)
WHY = [
    "- **PD and PID fail the same random goals** (nominal and with motor limits): the PID is the paper's PD with "
    "the same gains plus a slow integral, so the fast transient that loses them (large tilt and rate at the "
    "start, saturated motors) is the PD's. The integral only matters near the goal.",
    "- **LQR and MPC weigh tilt against position** (Q, R) instead of commanding a tilt proportional to the "
    "position error, so the peak |phi| is smaller and the PD's losing transient does not occur. The MPC also plans with the per-motor "
    "limits as hard constraints and |phi| <= 0.6 rad as a soft one, so it never asks for thrust it cannot get; "
    "the fallback count of its unsolved QPs is listed above.",
    "- **Mass and inertia +-30 %**: a mass error dm needs a thrust offset dm g. Integral action supplies it: "
    "the PID and the LQR with integral states remove the altitude offset, and so does the offset-free MPC, "
    "whose disturbance observer takes the error as a constant acceleration (controllers/mpc.py); the PD keeps "
    "dm g / kp_y, and the nominal policy (trained on the nominal mass) keeps an offset, mostly beyond 2 cm. "
    "PPO-track was trained with the mass and inertia drawn within these +-30 % (docs/rl.md).",
    "- **Wind gusts** are over by 2 s; what is left at the end is the controller's own convergence: the "
    "LQR's integral states (integrated only within 0.2 m) are still settling at 5 s in some episodes, hence "
    "its 2 cm rate.",
    "- **Tracking**: PID, LQR and MPC get the reference velocity as feed-forward (the PD and the nominal "
    "policy see only the position and lag most). None of them has acceleration feed-forward, so their "
    "remaining error is the lag behind the reference's acceleration, smallest for the stiffest of those "
    "loops: the PID with the paper's gains; the LQR/MPC weights were tuned for the step (small tilt), which "
    "makes them softer trackers. PPO-track reads the reference velocity and its change per sample (an "
    "acceleration estimate: the feed-forward the others lack) and was trained on moving references "
    "(docs/rl.md, \"The robust tracking policy\").",
    "- **The nominal policy** wins the step metrics it was trained for (step to a goal with these motor "
    "limits), but was never trained on moving goals: it tracks worst.",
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
