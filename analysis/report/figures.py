"""The report's figures (matplotlib), each drawn from the dict of a :mod:`.numbers` function.

Every function returns ``[(figure, file name, caption)]``; :func:`save` writes them.
"""

from __future__ import annotations

import math
import os

from cosim.result import atomic_write

DPI = 72


def pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save(out, figures):
    """Write ``[(figure, name, caption)]`` as PNG files under ``out``; return [(name, caption)]."""
    plt = pyplot()
    done = []
    for fig, name, caption in figures:
        try:
            for ax in fig.axes:
                ax.grid(True, alpha=0.3)
            fig.tight_layout()
            atomic_write(out / name, lambda p, fig=fig: fig.savefig(p, format="png", dpi=DPI))
            os.chmod(out / name, 0o644)
        finally:
            plt.close(fig)
        done.append((name, caption))
    return done


def open_loop(data):
    """FMU and H(s) on the same axes, one figure per open-loop run."""
    plt = pyplot()
    figs = []
    for c in data["curves"]:
        fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
        for ax, o in zip(axes, ("x", "y")):
            ax.plot(c["t"], c["fmu"][o], label="FMU (nonlinear)", lw=2)
            ax.plot(c["t"], c["tf"][o], "--", label="H(s) (linear)", lw=1.5)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{o} (m)")
        axes[0].legend(fontsize="small")
        fig.suptitle(c["title"], fontsize="medium")
        figs.append((fig, f"fig_{c['stem']}.png", c["caption"]))
    return figs


def _failure_x(d):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(d["t"], d["x"], lw=2, label="FMU (nonlinear)")
    ax.plot(d["t"], d["x_lin"], "--", label="linear model")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.legend(fontsize="small")
    ax.set_title("Linear model failure - x (u2 = 1 N m, u1 = m g)", fontsize="medium")
    return fig, "fig_linear_failure_x.png", "Paper Fig. 7: linear model failure, x coordinate"


def _failure_angle(d):
    plt = pyplot()
    tc = d["pi_time"]
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    axes[0].plot(d["t"], d["phi"], lw=2, label="phi, FMU")
    axes[0].plot(d["t"], d["phi_lin"], "--", label="phi, linear")
    axes[0].axhline(math.pi, color="k", lw=0.8)
    if tc is not None:
        axes[0].axvline(tc, color="k", lw=0.8, ls=":")
        axes[0].annotate(f"phi = pi at {tc:.4f} s", (tc, math.pi), xytext=(5, 10), textcoords="offset points",
                         fontsize="small")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("phi (rad)")
    axes[0].legend(fontsize="small")
    axes[1].plot(d["t"], d["xdd"], lw=2, label="-g sin(phi) (FMU)")
    axes[1].plot(d["t"], d["xdd_lin"], "--", label="-g phi (linear)")
    axes[1].set_ylim(-3 * d["g"], 3 * d["g"])
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("xdd at u1 = m g (m/s^2)")
    axes[1].legend(fontsize="small")
    fig.suptitle("Linear model failure - angle", fontsize="medium")
    return fig, "fig_linear_failure_angle.png", "Paper Fig. 8: linear model failure, the angle passing pi"


def _amplitude_error(d):
    plt = pyplot()
    errs = d["sweep"]
    fig, ax = plt.subplots(figsize=(6, 3.6))
    amps = [e.amplitude for e in errs]
    ax.loglog(amps, [e.rel_error_x for e in errs], "o-", label="FMU vs linear, x (relative)")
    ax.loglog(amps, [e.predicted for e in errs], "--", label="theory phi_max^2 / 28")
    ax.set_xlabel("moment step u2 (N m), 0.1 s window")
    ax.set_ylabel("max |x - x_lin| / max |x_lin|")
    ax.legend(fontsize="small")
    ax.set_title("Error of the linear model versus amplitude", fontsize="medium")
    return fig, "fig_amplitude_error.png", "FMU-versus-linear error as the input amplitude grows"


def linear_failure(data):
    """Paper Figs. 7-8 and the error-versus-amplitude plot."""
    return [_failure_x(data), _failure_angle(data), _amplitude_error(data)]


CLOSED_CAPTIONS = {"closed_step_x": "Paper Figs. 9 and 11: closed-loop step x_des = 1, linear and nonlinear",
                   "closed_step_y": "Paper Figs. 10 and 12: closed-loop step y_des = 1, linear and nonlinear",
                   "closed_step_xy": "Paper Fig. 13: closed-loop step to (1, 1), nonlinear (and linear)"}


def _three_panels(plt):
    return plt.subplots(1, 3, figsize=(10, 3.2))


def _label_panels(axes):
    for ax, s in zip(axes, ("x (m)", "y (m)", "phi (rad)")):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(s)
        ax.set_xlim(0, 4)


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
        axes[2].legend(fontsize="x-small")
        fig.suptitle(f"Closed-loop step response to (x, y) = ({sx:g}, {sy:g})", fontsize="medium")
        figs.append((fig, f"fig_{fig_name}.png", CLOSED_CAPTIONS[fig_name]))
    return figs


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
        axes[2].legend(fontsize="small")
        fig.suptitle(f"Nonlinear closed loop, recovery from phi = {rec['phi0']} rad", fontsize="medium")
        figs.append((fig, f"fig_{rec['stem']}.png", f"Paper Fig. {rec['paper_figure']}: recovery from "
                     f"phi_i = {rec['phi0']}"))
    return figs
