"""The standard plot of a run (``plot.png`` in every run folder).

One panel per quantity, each with its unit: on the left the state (position with the setpoints, velocity,
angle, angular rate), on the right the inputs (thrust, moment, disturbances). A result of any other system
(columns ``component.variable``) gets one panel per component (:func:`signal_rows`). Only the signals the result
recorded are drawn (``output.signals`` of the scenario may record a few); a panel without any of its signals
is left out, and disturbance inputs that are zero throughout are named in the footer instead of drawn.

Readable at its size: 1200 px wide, 11-pt text, legends above the panels (outside the data). The setpoints are
drawn as staircases with interleaved dashes, so ``x_des`` stays visible where it equals ``y_des``.

Two rules keep the scales about the flight rather than about one sample:

- **robust y-scale** (:func:`robust_limits`): when a few samples lie far outside the bulk of a panel's data
  (the one-sample derivative kick of ``u2`` at a setpoint step is -20 N m against a flight within +-0.6 N m),
  the axis is scaled to the bulk, the off-scale samples are marked with triangles at the edge, and the axis
  label and the legend say so;
- **time axis fitting the action** (:func:`action_end`): after the last time any drawn signal leaves a 1 % band
  around its final value the plot shows a margin and stops; the time axis label says where it stopped and why.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: what a panel of one unit shows: the state's quantities, the commands', the other inputs' (disturbances)
STATE_QUANTITY = {"m": "position", "rad": "angle", "m/s": "velocity", "rad/s": "angular rate"}
COMMAND_QUANTITY = {"N": "thrust", "N.m": "moment"}
INPUT_QUANTITY = {"N": "disturbance force", "N.m": "disturbance torque"}
#: the colours of a panel's signals in order (a panel of one state signal: the last one)
PALETTE = ("C0", "C1", "C2")


def _model():
    """(state names, command names, other input names, unit of each): the generated model's names and units
    (:mod:`fmu_plant.core._generated`, from fmu_plant/symbolic.py: what the plant FMUs' modelDescriptions
    declare; the commands are the inputs the controller writes, the first two)."""
    from fmu_plant.core._generated import INPUT_NAMES, STATE_NAMES, UNITS

    return STATE_NAMES, INPUT_NAMES[:2], INPUT_NAMES[2:], UNITS


def _by_unit(names, units):
    groups: dict = {}
    for n in names:
        groups.setdefault(units.get(n), []).append(n)
    return groups


def _label(quantity, unit, sigs, state):
    shown = f" ({unit.replace('.', ' ')})" if unit else ""  # N.m -> N m
    name = f" {sigs[0]}" if state and len(sigs) == 1 else ""
    return f"{quantity}{name}{shown}"


def model_panels():
    """(rows of two (ylabel with unit, signals in drawing order) panels, the disturbance inputs, the style of
    each signal), all from the model: a panel per unit of the state (with the setpoints of its signals), one
    per unit of the commands (with the motor limits' commanded values and thrusts), one per unit of the other
    inputs (the disturbances); a signal the model adds lands in the panel of its unit."""
    from controllers.actuator import MotorLimits
    from controllers.sources import SetpointSteps

    state, commands, others, units = _model()
    setpoints = SetpointSteps.outputs  # (x_des, y_des: the setpoint of each position)
    commanded = dict(zip(commands, MotorLimits(1.0, 1.0).inputs))  # (its default inputs: the commanded values)
    thrusts = tuple(s for s in MotorLimits.outputs if s not in commands)
    style: dict = {}
    cells = []
    for unit, sigs in _by_unit(state, units).items():
        des = [d for s in sigs for d in setpoints if d.startswith(f"{s}_")]
        cells.append((_label(STATE_QUANTITY.get(unit, "state"), unit, sigs, True), (*sigs, *des)))
        for i, s in enumerate(sigs):
            style[s] = dict(color=PALETTE[i] if len(sigs) > 1 else PALETTE[-1])
            if unit == "m":
                style[s]["lw"] = 2.0
        for d, (color, phase) in zip(des, (("#0b3d91", 0), ("#b34700", 6))):
            style[d] = dict(color=color, lw=1.8, ls=(phase, (6, 6)), drawstyle="steps-post")
    for k, (unit, sigs) in enumerate(_by_unit(commands, units).items()):
        extra = [commanded[s] for s in sigs if s in commanded]
        if units.get(commands[0]) == unit:
            extra += list(thrusts)
        cells.append((_label(COMMAND_QUANTITY.get(unit, "command"), unit, sigs, False), (*sigs, *extra)))
        for s in sigs:
            color = f"C{3 + k}"
            style[s] = dict(color=color, lw=2.0)
            if s in commanded:
                style[commanded[s]] = dict(color=color, lw=1.0, ls="--")
        if units.get(commands[0]) == unit:
            for i, f in enumerate(thrusts):
                style[f] = dict(color=PALETTE[i % 2], lw=1.2)
    for unit, sigs in _by_unit(others, units).items():
        cells.append((_label(INPUT_QUANTITY.get(unit, "input"), unit, sigs, False), tuple(sigs)))
        for i, s in enumerate(sigs):
            style[s] = dict(color=PALETTE[i] if len(sigs) > 1 else "C5")
    if len(cells) % 2:
        cells.append(None)
    return tuple(tuple(cells[i:i + 2]) for i in range(0, len(cells), 2)), tuple(others), style


#: the percentiles bounding the bulk of a panel's data
PERCENTILE = 99.5
#: clip when the data span more than this many times the bulk's span
CLIP_FACTOR = 3.0
#: a signal is settled within this fraction of its range around its final value
SETTLE_BAND = 0.01
WIDTH_IN, DPI, FONT_PT = 12.0, 100, 11


def robust_limits(arrays, percentile=PERCENTILE, factor=CLIP_FACTOR):
    """(low, high, n_off_scale) of a y-axis for the finite values of ``arrays``.

    The bulk is the range between the ``100 - percentile`` and ``percentile`` percentiles (width ``w``). When
    all the data span at most ``factor * w`` the limits are the data's own (nothing clipped); otherwise they
    are the extremes of the samples within ``w`` of the bulk, and the samples outside are off scale.
    Padding is left to the caller. ``(nan, nan, 0)`` without finite values.
    """
    v = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays]) if len(arrays) else np.array([])
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan"), 0
    lo_all, hi_all = float(v.min()), float(v.max())
    lo, hi = np.percentile(v, [100.0 - percentile, percentile])
    w = float(hi - lo)
    if w <= 0 or hi_all - lo_all <= factor * w:
        return lo_all, hi_all, 0
    inside = v[(v >= lo - w) & (v <= hi + w)]
    return float(inside.min()), float(inside.max()), int(v.size - inside.size)


def action_end(time, arrays, band=SETTLE_BAND):
    """The last time any of ``arrays`` is farther than ``band`` x its range from its final value."""
    t = np.asarray(time, dtype=float)
    end = float(t[0])
    for a in arrays:
        a = np.asarray(a, dtype=float)
        if not np.isfinite(a).all():
            return float(t[-1])  # a failed run: show all of it
        lo, hi, _ = robust_limits([a])
        tol = band * (hi - lo)
        moving = np.flatnonzero(np.abs(a - a[-1]) > tol) if tol > 0 else np.array([], dtype=int)
        if moving.size:
            end = max(end, float(t[min(moving[-1] + 1, len(t) - 1)]))
    return end


def _nice_ceil(v):
    """The smallest of 1, 2, 2.5, 5 x 10^k (and their multiples on that step) not below ``v``."""
    if v <= 0:
        return v
    step = 10 ** np.floor(np.log10(v)) / 2
    return float(np.ceil(v / step - 1e-9) * step)


def time_window(time, arrays):
    """(t_start, t_stop, t_settled): the shown time range and the action's end."""
    t = np.asarray(time, dtype=float)
    t0, t1 = float(t[0]), float(t[-1])
    if t1 <= t0:
        return t0, t0 + 1.0, t0
    settled = action_end(t, arrays)
    stop = t0 + _nice_ceil(max(1.3 * (settled - t0), 0.1 * (t1 - t0)))
    if stop >= t0 + 0.8 * (t1 - t0):
        stop = t1
    return t0, min(stop, t1), settled


def _fmt(v):
    return f"{v:.3g}"


def draw_result(result, title=None):
    """The figure of :func:`plot_result` (the caller closes it); matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t = np.asarray(result.time, dtype=float)
    panels, disturbances, style = model_panels()
    quiet = [s for s in disturbances if s in result and not np.any(np.asarray(result[s]) != 0)]

    rows = []
    for row in panels:
        cells = [(ylabel, [s for s in sigs if s in result and s not in quiet]) if ylabel else None
                 for ylabel, sigs in (c or (None, ()) for c in row)]
        cells = [c if c[1] else None for c in cells]
        if any(cells):
            rows.append(cells)
    if not rows and result.names:  # none of the plant's signals: any signals, a panel per component
        rows = signal_rows(result)
    drawn = [s for row in rows for c in row if c for s in c[1]]
    t0, t_stop, settled = time_window(t, [result[s] for s in drawn]) if len(t) else (0.0, 1.0, 0.0)
    shown = (t >= t0) & (t <= t_stop)

    nrows = max(len(rows), 1)
    height = 1.1 + 2.3 * nrows
    with plt.rc_context({"font.size": FONT_PT, "axes.titlesize": FONT_PT, "legend.fontsize": FONT_PT - 1}):
        fig = plt.figure(figsize=(WIDTH_IN, height), dpi=DPI)
        gs = fig.add_gridspec(nrows, 2, hspace=0.6, wspace=0.25)
        axes = []
        last = {col: max((r for r, row in enumerate(rows) if row[col]), default=-1) for col in (0, 1)}
        for r, row in enumerate(rows):
            for col, cell in enumerate(row):
                if cell is None:
                    continue
                ax = fig.add_subplot(gs[r, col], sharex=axes[0] if axes else None)
                axes.append(ax)
                _panel(ax, t, shown, result, *cell, style=style)
                if r == last[col]:
                    ax.set_xlabel("time (s)" + (f", first {t_stop:g} s of {t[-1]:g} s" if t_stop < t[-1] else ""))
                else:
                    ax.tick_params(labelbottom=False)
        if axes:
            axes[0].set_xlim(t0, t_stop)
        name = title or str(result.metadata.get("scenario_name", "") or "")
        if not result.complete:
            name += " (INCOMPLETE: " + str(result.error)[:80] + ")"
        fig.suptitle(name, fontsize=FONT_PT + 3)
        notes = []
        if len(t) and t_stop < t[-1]:
            notes.append(f"Every drawn signal stays within {100 * SETTLE_BAND:g} % of its final value after "
                         f"t = {settled:.2f} s; the rest of the run is not shown.")
        if quiet:
            notes.append(f"{', '.join(quiet)}: 0 throughout (not drawn).")
        if notes:
            fig.text(0.01, 0.008, "  ".join(notes), fontsize=FONT_PT - 1, color="0.3", va="bottom")
        fig.subplots_adjust(left=0.07, right=0.98, top=1.0 - 0.8 / height, bottom=0.75 / height)
    return fig


#: the most panels of a plot of any signals (the components after the last share the last panel)
MAX_PANELS = 10


def signal_rows(result):
    """Rows of two panels for any result: one panel per component (``component.variable`` columns; names
    without a dot share one panel), labelled with the unit when its signals share one
    (``result.metadata["units"]``)."""
    groups: dict[str, list[str]] = {}
    for name in result.names:
        comp, dot, _ = name.partition(".")
        groups.setdefault(comp if dot else "value", []).append(name)
    items = list(groups.items())
    if len(items) > MAX_PANELS:
        items = items[:MAX_PANELS - 1] + [("other", [s for _, sigs in items[MAX_PANELS - 1:] for s in sigs])]
    units = result.metadata.get("units") or {}
    cells = []
    for comp, sigs in items:
        unit = {units.get(s) for s in sigs}
        cells.append((comp + (f" ({unit.pop()})" if len(unit) == 1 and None not in unit else ""), sigs))
    if len(cells) % 2:
        cells.append(None)
    return [cells[i:i + 2] for i in range(0, len(cells), 2)]


def _panel(ax, t, shown, result, ylabel, sigs, style=None):
    style = style or {}
    data = {s: np.asarray(result[s], dtype=float) for s in sigs}
    for s in sigs:
        ax.plot(t[shown], data[s][shown], label=s, **style.get(s, {}))  # what is not shown is not drawn
    lo, hi, n_off = robust_limits([data[s][shown] for s in sigs])
    if np.isfinite(lo):
        pad = 0.08 * (hi - lo) if hi > lo else max(abs(lo) * 0.1, 1e-3)
        ymin, ymax = lo - pad, hi + pad
        ax.set_ylim(ymin, ymax)
        if n_off:
            for s in sigs:
                d = data[s]
                for mask, edge, marker in ((d > ymax, ymax, 6), (d < ymin, ymin, 7)):
                    mask &= shown
                    if not mask.any():
                        continue
                    k = int(np.flatnonzero(mask)[np.argmax(np.abs(d[mask]))])
                    ax.plot(t[mask], np.full(int(mask.sum()), edge), ls="none", marker=marker, ms=9,
                            color=style.get(s, {}).get("color", "k"), clip_on=False,
                            label=f"{s} off scale: {_fmt(d[k])} at {t[k]:.3g} s")
            ylabel = f"{ylabel}\nclipped at {PERCENTILE:g}th pct."
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.margins(x=0)
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=4, frameon=False, borderaxespad=0.2,
              handlelength=3.0, columnspacing=1.2)


def plot_result(result, path, title=None) -> Path:
    """Write the run's plot (see the module docstring) as a PNG to ``path``."""
    import matplotlib.pyplot as plt

    fig = draw_result(result, title)
    try:
        fig.savefig(path, dpi=DPI, format="png")
    finally:
        plt.close(fig)
    return Path(path)
