"""The built-in studies' plots and summaries, drawn by ``quadcosim sweep`` from the table.

A sweep file's ``plot`` section picks one kind:

* ``region_of_attraction``: ``x`` and ``y`` are two varied fields (e.g. initial angle and
  rate), ``settling`` a metric column; a heat map of recovered / not recovered / failed
  and one of the settling time of the recovered points. Needs the sweep's ``success``.
* ``pareto``: ``x`` and ``y`` are metric columns or lists of them (a list is their
  maximum, e.g. the overshoot of BOTH axes); the points, their Pareto front (both
  minimised) and the point whose varied values equal ``mark`` (e.g. the paper's gains).
* ``robustness``: ``x`` and ``y`` two varied fields for the scatter, ``worst`` a metric
  column (larger is worse); the success rate and the worst case. Needs ``success``.

Each kind writes ``<DIR>/<name>.png`` and ``<DIR>/summary.json`` (atomically).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .common import SUMMARY, write_json

KINDS = ("region_of_attraction", "pareto", "robustness")
KEYS = {
    "region_of_attraction": {"kind", "x", "y", "settling", "title"},
    "pareto": {"kind", "x", "y", "mark", "title", "x_label", "y_label"},
    "robustness": {"kind", "x", "y", "worst", "title"},
}
REQUIRED = {
    "region_of_attraction": {"x", "y", "settling"},
    "pareto": {"x", "y"},
    "robustness": {"x", "y", "worst"},
}


def check_plot(plot, paths) -> list[str]:
    """Problems of a sweep's ``plot`` section (``paths``: the varied field paths)."""
    if not isinstance(plot, Mapping):
        return [f"plot: expected a mapping with kind ({', '.join(KINDS)}), got {plot!r}"]
    kind = plot.get("kind")
    if kind not in KINDS:
        return [f"plot.kind: expected one of {', '.join(KINDS)}, got {kind!r}"]
    problems = []
    unknown = sorted(set(plot) - KEYS[kind])
    if unknown:
        problems.append(f"plot: unknown key(s) {', '.join(map(repr, unknown))} for kind {kind} "
                        f"(allowed: {', '.join(sorted(KEYS[kind]))})")
    for k in sorted(REQUIRED[kind] - set(plot)):
        problems.append(f"plot.{k}: required for kind {kind}")
    if kind in ("region_of_attraction", "robustness"):
        for k in ("x", "y"):
            if k in plot and plot[k] not in paths:
                problems.append(f"plot.{k}: must be one of the varied fields ({', '.join(paths)}), got {plot[k]!r}")
    if kind == "pareto":
        for k in ("x", "y"):
            v = plot.get(k)
            if v is not None and not (isinstance(v, str) or (isinstance(v, list) and v
                                                              and all(isinstance(s, str) for s in v))):
                problems.append(f"plot.{k}: expected a metric name or a list of them, got {v!r}")
        mark = plot.get("mark")
        if mark is not None:
            if not isinstance(mark, Mapping):
                problems.append(f"plot.mark: expected a mapping of varied field -> value, got {mark!r}")
            else:
                for k in mark:
                    if k not in paths:
                        problems.append(f"plot.mark.{k}: not a varied field ({', '.join(paths)})")
    for k in ("settling", "worst"):
        if k in plot and not isinstance(plot[k], str):
            problems.append(f"plot.{k}: expected a metric name, got {plot[k]!r}")
    return problems


def _metric(df, spec):
    names = [spec] if isinstance(spec, str) else list(spec)
    missing = [n for n in names if n not in df.columns]
    if missing:
        raise KeyError(f"no metric column {', '.join(missing)} in the table (has: {', '.join(df.columns)})")
    vals = np.column_stack([df[n].to_numpy(dtype=float) for n in names])
    return np.max(vals, axis=1)


def _label(spec):
    return spec if isinstance(spec, str) else "max(" + ", ".join(spec) + ")"


#: axis labels (with units) of the key paths and metrics the studies plot; a plot spec's x_label/y_label wins
AXIS_LABELS = {
    "initial_state.x": "initial x (m)", "initial_state.y": "initial y (m)",
    "initial_state.phi": "initial angle phi (rad)", "initial_state.vx": "initial vx (m/s)",
    "initial_state.vy": "initial vy (m/s)", "initial_state.omega": "initial rate omega (rad/s)",
    "plant.params.m": "mass m (kg)", "plant.params.J": "inertia J (kg m²)", "plant.params.L": "arm length L (m)",
    "plant.params.g": "gravity g (m/s²)",
    "recovery_time": "recovery time (s)", "peak_abs_phi": "peak |phi| (rad)",
    "settling_time_2pct": "2 % settling time (s)", "overshoot": "overshoot (%)",
}


def axis_label(key, spec=None, which=None) -> str:
    """A human label with units for a key path or metric (the spec's ``x_label``/``y_label`` first)."""
    if spec is not None and which and spec.get(f"{which}_label"):
        return spec[f"{which}_label"]
    if isinstance(key, str) and key in AXIS_LABELS:
        return AXIS_LABELS[key]
    if isinstance(key, str) and key.startswith("controller.gains."):
        return f"gain {key.rsplit('.', 1)[-1]}"
    return _label(key)


def pareto_front(x, y):
    """Indices of the non-dominated points (both minimised), sorted by x."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    order = ok[np.lexsort((y[ok], x[ok]))]
    front, best = [], math.inf
    for i in order:
        if y[i] < best:
            front.append(int(i))
            best = y[i]
    return front


def _finite(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return v
    return v if math.isfinite(v) else None


def _row(df, i, cols):
    out = {}
    for c in cols:
        v = df[c].iloc[i]
        kind = df[c].dtype.kind
        out[c] = int(v) if kind in "iu" else _finite(v) if kind == "f" else (v.item() if hasattr(v, "item") else v)
    return out


def draw(sweep, df, out_dir):
    """Draw the sweep's plot and write its summary; return the PNG path."""
    out_dir = Path(out_dir)
    kind = sweep.plot["kind"]
    fig, summary = {"region_of_attraction": _roa, "pareto": _pareto, "robustness": _robustness}[kind](
        sweep, df, sweep.plot)
    png = out_dir / f"{sweep.name}.png"
    tmp = png.with_name(f".{png.stem}.tmp.png")
    fig.savefig(tmp, dpi=90)
    import matplotlib.pyplot as plt

    plt.close(fig)
    tmp.replace(png)
    summary = {"sweep": sweep.name, "kind": kind, "points": int(len(df)), **summary}
    write_json(out_dir / SUMMARY, summary)
    return png


def _figure(ncols, width=5.2, height=4.2):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False)
    return fig, axes[0]


def _grid(df, xk, yk, values):
    xs = np.unique(df[xk].to_numpy(dtype=float))
    ys = np.unique(df[yk].to_numpy(dtype=float))
    z = np.full((len(ys), len(xs)), np.nan)
    xi = np.searchsorted(xs, df[xk].to_numpy(dtype=float))
    yi = np.searchsorted(ys, df[yk].to_numpy(dtype=float))
    z[yi, xi] = values
    return xs, ys, z


def _edges(v):
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


#: colour-blind-safe outcome colours (Okabe-Ito): run failed grey, not recovered orange, recovered blue
OUTCOME_COLORS = ("#595959", "#E69F00", "#0072B2")
OUTCOME_LABELS = ("run failed", "not recovered", "recovered")


def _roa(sweep, df, spec):
    from matplotlib.colors import ListedColormap

    xk, yk = spec["x"], spec["y"]
    ok = (df["status"] == "ok").to_numpy()
    rec = df["success"].fillna(False).to_numpy(dtype=bool) if "success" in df else ok
    outcome = np.where(~ok, 0.0, np.where(rec, 2.0, 1.0))  # 0 failed run, 1 not recovered, 2 recovered
    settle = df[spec["settling"]].to_numpy(dtype=float) if spec["settling"] in df else np.full(len(df), np.nan)
    settle = np.where(rec, settle, np.nan)
    xs, ys, zo = _grid(df, xk, yk, outcome)
    _, _, zs = _grid(df, xk, yk, settle)
    # a fine grid gets bigger panels: at least ~2 pixels per cell at the figure's 90 dpi
    cells = max(len(xs), len(ys))
    fig, (a1, a2) = _figure(2) if cells <= 100 else _figure(2, 8.0, 6.6)
    # colour-blind-safe (Okabe-Ito): recovered blue, not recovered orange, a failed run grey
    cmap = ListedColormap(OUTCOME_COLORS)
    a1.pcolormesh(_edges(xs), _edges(ys), zo, cmap=cmap, vmin=-0.5, vmax=2.5, rasterized=cells > 100)
    from matplotlib.patches import Patch

    a1.legend(handles=[Patch(color=c, label=lab) for c, lab in zip(OUTCOME_COLORS, OUTCOME_LABELS)][::-1],
              fontsize=8, loc="upper right", framealpha=0.9)
    a1.set_title("outcome of each initial state")
    # the colour scale spans the recovered points that had to recover: a point that starts settled (the origin,
    # 0 s) is drawn in light grey below the scale instead of stretching it down to zero
    import matplotlib

    cmap_s = matplotlib.colormaps["viridis"].copy()
    cmap_s = cmap_s.with_extremes(under="0.85")
    pos = zs[np.isfinite(zs) & (zs > 0)]
    scale = {"vmin": float(pos.min()), "vmax": float(pos.max())} if pos.size else {}
    m = a2.pcolormesh(_edges(xs), _edges(ys), zs, cmap=cmap_s, rasterized=cells > 100, **scale)
    fig.colorbar(m, ax=a2, label=axis_label(spec["settling"]), extend="min" if pos.size else "neither")
    a2.set_title("time to recover (light grey: starts settled, 0 s)")
    for a in (a1, a2):
        a.set_xlabel(axis_label(xk, spec, "x"))
        a.set_ylabel(axis_label(yk, spec, "y"))
    fig.suptitle(spec.get("title", sweep.description or sweep.name))
    fig.tight_layout()
    return fig, {"recovered": int(rec.sum()), "not_recovered": int((ok & ~rec).sum()),
                 "failed_runs": int((~ok).sum()), "recovered_fraction": float(rec.mean()) if len(rec) else 0.0}


def front_scale(values, front_values, share=0.1):
    """The axis scale that shows the Pareto front: linear unless the front spans less than ``share`` of the
    points' range (e.g. overshoots of 0 .. 0.5 % among points up to 90 %), then symmetric log with its linear
    part below the front's smallest non-zero magnitude, so a front at ~0 spreads over the decades it covers."""
    v = np.asarray(values, dtype=float)
    f = np.asarray(front_values, dtype=float)
    v, f = v[np.isfinite(v)], f[np.isfinite(f)]
    if f.size < 2 or v.size < 2 or np.ptp(v) == 0 or np.ptp(f) >= share * np.ptp(v):
        return "linear", {}
    nz = np.abs(f[f != 0])
    if not nz.size:
        return "linear", {}
    return "symlog", {"linthresh": float(10.0 ** np.floor(np.log10(nz.min()))), "linscale": 0.5}


def _pareto(sweep, df, spec):
    ok = (df["status"] == "ok").to_numpy()
    x = _metric(df, spec["x"])
    y = _metric(df, spec["y"])
    x = np.where(ok, x, np.nan)
    y = np.where(ok, y, np.nan)
    front = pareto_front(x, y)
    fig, (ax,) = _figure(1, 6.4, 4.6)
    ax.scatter(x, y, s=10, c="0.65", label="grid points")
    ax.plot(x[front], y[front], "o-", color=OUTCOME_COLORS[2], ms=4, label="Pareto front")
    scales = {"x": front_scale(x, x[front]), "y": front_scale(y, y[front])}
    for k, (name, kw) in scales.items():
        getattr(ax, f"set_{k}scale")(name, **kw)
    summary = {"x": _label(spec["x"]), "y": _label(spec["y"]), "front": []}
    cols = ["point_id", *sweep.paths]
    for i in front:
        summary["front"].append({**_row(df, i, cols), "x": _finite(x[i]), "y": _finite(y[i])})
    mark = spec.get("mark")
    if mark:
        sel = np.ones(len(df), dtype=bool)
        for k, v in mark.items():
            sel &= np.isclose(df[k].to_numpy(dtype=float), float(v), rtol=1e-9, atol=1e-12)
        idx = np.flatnonzero(sel)
        if len(idx):
            i = int(idx[0])
            ax.scatter([x[i]], [y[i]], marker="*", s=180, c="tab:red", zorder=5, label="paper's gains")
            summary["marked"] = {**_row(df, i, cols), "x": _finite(x[i]), "y": _finite(y[i]),
                                 "on_front": i in front}
        else:
            summary["marked"] = None
    note = {k: f" [symlog: linear below {kw['linthresh']:g}]" if name == "symlog" else ""
            for k, (name, kw) in scales.items()}
    ax.set_xlabel(spec.get("x_label", _label(spec["x"])) + note["x"])
    ax.set_ylabel(spec.get("y_label", _label(spec["y"])) + note["y"])
    ax.set_title(spec.get("title", sweep.description or sweep.name))
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    summary["failed_runs"] = int((~ok).sum())
    return fig, summary


def _robustness(sweep, df, spec):
    xk, yk = spec["x"], spec["y"]
    ok = (df["status"] == "ok").to_numpy()
    succ = df["success"].fillna(False).to_numpy(dtype=bool) if "success" in df else ok
    worst_v = df[spec["worst"]].to_numpy(dtype=float) if spec["worst"] in df else np.full(len(df), np.nan)
    fig, (a1, a2) = _figure(2)
    xv, yv = df[xk].to_numpy(dtype=float), df[yk].to_numpy(dtype=float)
    a1.scatter(xv[succ], yv[succ], s=12, color=OUTCOME_COLORS[2], label="success")
    a1.scatter(xv[~succ], yv[~succ], s=18, color=OUTCOME_COLORS[1], marker="x", label="failure")
    a1.set_xlabel(axis_label(xk, spec, "x"))
    a1.set_ylabel(axis_label(yk, spec, "y"))
    a1.legend(fontsize=8)
    a1.set_title(f"success rate {succ.mean():.0%} of {len(df)}")
    a2.hist(worst_v[np.isfinite(worst_v)], bins=20, color="0.55")
    a2.set_xlabel(axis_label(spec["worst"]))
    a2.set_ylabel("runs")
    summary = {"success_rate": float(succ.mean()) if len(df) else 0.0, "successes": int(succ.sum()),
               "failed_runs": int((~ok).sum())}
    if np.isfinite(worst_v).any():
        i = int(np.nanargmax(worst_v))
        a2.axvline(worst_v[i], color=OUTCOME_COLORS[1], ls="--", label="worst case")
        a2.legend(fontsize=8)
        summary["worst_case"] = {**_row(df, i, ["point_id", *sweep.paths]), spec["worst"]: _finite(worst_v[i]),
                                 "success": bool(succ[i])}
    a2.set_title(f"worst case: largest {axis_label(spec['worst']).split(' (')[0]}")
    fig.suptitle(spec.get("title", sweep.description or sweep.name))
    fig.tight_layout()
    return fig, summary
