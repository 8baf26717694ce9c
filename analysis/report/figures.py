"""The report's figures (matplotlib), each drawn from the dict of a :mod:`.numbers` function.

Every function returns ``[(figure, file name, caption)]``; :func:`save` writes them.
"""

from __future__ import annotations

import functools
import math
import os

from cosim.result import atomic_write

#: 10 in x 120 dpi = 1200 px wide: shown at about its size in a Markdown viewer, with 11-13 pt text
DPI = 120
WIDTH = 10.0
STYLE = {"font.size": 12, "axes.titlesize": 13, "axes.labelsize": 12, "xtick.labelsize": 11, "ytick.labelsize": 11,
         "legend.fontsize": 11, "figure.titlesize": 13, "lines.linewidth": 1.8}


def styled(fn):
    """Draw ``fn``'s figures with :data:`STYLE` (the sizes are fixed when the text is made)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with pyplot().rc_context(STYLE):
            return fn(*args, **kwargs)

    return wrapper


def pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save(out, figures):
    """Write ``[(figure, name, caption)]`` as PNG files under ``out``; return [(name, caption)]."""
    plt = pyplot()
    done = []
    with plt.rc_context(STYLE):
        _save_all(plt, out, figures, done)
    return done


def _save_all(plt, out, figures, done):
    for fig, name, caption in figures:
        try:
            for ax in fig.axes:
                ax.grid(True, alpha=0.3)
            # a figure legend sits under the panels (legends outside the data)
            fig.tight_layout(rect=(0, 0.1, 1, 1) if fig.legends else None)
            atomic_write(out / name, lambda p, fig=fig: fig.savefig(p, format="png", dpi=DPI))
            os.chmod(out / name, 0o644)
        finally:
            plt.close(fig)
        done.append((name, caption))


@styled
def open_loop(data):
    """FMU and H(s) on the same axes, one figure per open-loop run."""
    plt = pyplot()
    figs = []
    for c in data["curves"]:
        fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.8))
        for ax, o in zip(axes, ("x", "y")):
            ax.plot(c["t"], c["fmu"][o], label="FMU (nonlinear)", lw=2)
            ax.plot(c["t"], c["tf"][o], "--", label="H(s) (linear)", lw=1.5)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{o} (m)")
        axes[0].legend()
        fig.suptitle(c["title"])
        figs.append((fig, f"fig_{c['stem']}.png", c["caption"]))
    return figs


@styled
def _failure_x(d):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(WIDTH, 4.0))
    ax.plot(d["t"], d["x"], lw=2, label="FMU (nonlinear)")
    ax.plot(d["t"], d["x_lin"], "--", label="linear model")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.legend()
    ax.set_title("Linear model failure - x (u2 = 1 N m, u1 = m g)")
    return fig, "fig_linear_failure_x.png", "Paper Fig. 7: linear model failure, x coordinate"


@styled
def _failure_angle(d):
    plt = pyplot()
    tc = d["pi_time"]
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.8))
    axes[0].plot(d["t"], d["phi"], lw=2, label="phi, FMU")
    axes[0].plot(d["t"], d["phi_lin"], "--", label="phi, linear")
    axes[0].axhline(math.pi, color="k", lw=0.8)
    if tc is not None:
        axes[0].axvline(tc, color="k", lw=0.8, ls=":")
        axes[0].annotate(f"phi = pi at {tc:.4f} s", (tc, math.pi), xytext=(8, -20), textcoords="offset points")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("phi (rad)")
    axes[0].legend()
    axes[1].plot(d["t"], d["xdd"], lw=2, label="-g sin(phi) (FMU)")
    axes[1].plot(d["t"], d["xdd_lin"], "--", label="-g phi (linear)")
    axes[1].set_ylim(-3 * d["g"], 3 * d["g"])
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("xdd at u1 = m g (m/s^2)")
    axes[1].legend()
    fig.suptitle("Linear model failure - angle")
    return fig, "fig_linear_failure_angle.png", "Paper Fig. 8: linear model failure, the angle passing pi"


@styled
def _amplitude_error(d):
    plt = pyplot()
    errs = d["sweep"]
    fig, ax = plt.subplots(figsize=(WIDTH, 4.2))
    amps = [e.amplitude for e in errs]
    ax.loglog(amps, [e.rel_error_x for e in errs], "o-", label="FMU vs linear, x (relative)")
    ax.loglog(amps, [e.predicted for e in errs], "--", label="theory phi_max^2 / 28")
    ax.set_xlabel("moment step u2 (N m), 0.1 s window")
    ax.set_ylabel("max |x - x_lin| / max |x_lin|")
    ax.legend()
    ax.set_title("Error of the linear model versus amplitude")
    return fig, "fig_amplitude_error.png", "FMU-versus-linear error as the input amplitude grows"


def linear_failure(data):
    """Paper Figs. 7-8 and the error-versus-amplitude plot."""
    return [_failure_x(data), _failure_angle(data), _amplitude_error(data)]


CLOSED_CAPTIONS = {"closed_step_x": "Paper Figs. 9 and 11: closed-loop step x_des = 1, linear and nonlinear",
                   "closed_step_y": "Paper Figs. 10 and 12: closed-loop step y_des = 1, linear and nonlinear",
                   "closed_step_xy": "Paper Fig. 13: closed-loop step to (1, 1), nonlinear (and linear)"}


def _three_panels(plt):
    return plt.subplots(1, 3, figsize=(WIDTH, 4.2))


def _legend_below(fig, ax):
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False)


def _label_panels(axes):
    for ax, s in zip(axes, ("x (m)", "y (m)", "phi (rad)")):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(s)
        ax.set_xlim(0, 4)


@styled
def closed_loop(curves):
    """Paper Figs. 9-13: x, y, phi of the linear and the nonlinear loop, accurate and paper mode."""
    plt = pyplot()
    figs = []
    for fig_name, ((sx, sy), runs) in curves.items():
        fig, axes = _three_panels(plt)
        for plant, mode, t, *signals in runs:
            lab = f"{'linear' if plant == 'linear' else 'nonlinear FMU'}, {mode}"
            color = "C0" if plant == "linear" else "C3"
            for ax, s in zip(axes, signals):
                ax.plot(t, s, ls="-" if mode == "accurate" else ":", color=color,
                        lw=1.5 if mode == "accurate" else 1.2, label=lab)
        _label_panels(axes)
        _legend_below(fig, axes[2])
        fig.suptitle(f"Closed-loop step response to (x, y) = ({sx:g}, {sy:g})")
        figs.append((fig, f"fig_{fig_name}.png", CLOSED_CAPTIONS[fig_name]))
    return figs


@styled
def recovery(data):
    """Paper Figs. 15-16: the recoveries from a tilt."""
    plt = pyplot()
    figs = []
    for rec in data:
        fig, axes = _three_panels(plt)
        for v, ls in zip(rec["variants"], ("-", ":")):
            for ax, s in zip(axes, ("x", "y", "phi")):
                ax.plot(v["t"], v[s], ls=ls, label=f"FMU, {v['variant']}")
        _label_panels(axes)
        _legend_below(fig, axes[2])
        fig.suptitle(f"Nonlinear closed loop, recovery from phi = {rec['phi0']} rad")
        figs.append((fig, f"fig_{rec['stem']}.png", f"Paper Fig. {rec['paper_figure']}: recovery from "
                     f"phi_i = {rec['phi0']}"))
    return figs
