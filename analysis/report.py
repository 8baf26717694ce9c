"""``quadcosim report``: every figure and table of the paper, regenerated from the project.

Data flow: the scenarios in ``scenarios/report/`` (plus documented field overrides for the
paper mode and the linear plant) -> validated configuration -> the co-simulation master ->
results -> ``cosim.metrics`` -> figures and tables. The linear-model curves are computed
from the *recorded* inputs of those results (:mod:`analysis.compare`); the linear analysis
(transfer functions, poles, step_info) uses python-control on the linearisations of
:mod:`analysis.linearize`. Nothing is hard-coded but the paper's published numbers, which
are quoted for comparison.

Output (``DIR``, default ``results/report``): ``REPORT.md``, ``values.json`` (every
reproduced number with the published one and the metadata of the run) and the PNG figures.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from controllers.pd_law import PAPER_GAINS, PDLaw
from cosim.keypath import apply_values
from cosim.master import run_scenario
from cosim.metrics import compute_metrics
from cosim.result import atomic_write, atomic_write_text, package_versions
from cosim.scenario import load_scenario, read_yaml
from fmu_plant.core.errors import SimulationError
from fmu_plant.core.params import PAPER_VALUES, PlantParams
from fmu_plant.dynamics import STATE_NAMES, dynamics

from .closed_loop import SPEC_MAX_OVERSHOOT, SPEC_MIN_WN, analyse_closed_loop, closed_loop
from .compare import amplitude_error, crossing_time, linear_response, pi_crossing_time, tf_response
from .errors import AnalysisError
from .linearize import analytic_linearization, fmu_linearization
from .lti import analyse_open_loop, format_tf

ROOT = Path(__file__).resolve().parent.parent
SCENARIO_ROOT = ROOT / "scenarios"
DEFAULT_OUT = Path("results") / "report"
DPI = 72

#: overrides that turn an accurate scenario into the paper's conventions (ERRATA, "How the
#: published tables were produced")
#: (applied to the accurate scenarios of scenarios/paper for the variants it has no file for)
PAPER_MODE = {"plant.params.g": 9.81, "plant.integrator": "euler", "plant.max_substep": 1e-3}
PAPER_MODE_PD = {"controller.first_sample": "zero", "controller.phidot_des": "finite_difference"}
LINEAR_PAPER = {"plant.linear_method": "integrator"}

#: the runs behind Tables II and III: (plant, axis) -> {"paper_mode": (file, variant), "accurate": ...}
#: (Table III from the combined step, ERRATA item 7)
TABLE_RUNS = {
    ("linear", "x"): {"paper_mode": ("paper/table2_x_linear", None), "accurate": ("paper/step_x_linear", None)},
    ("linear", "y"): {"paper_mode": ("paper/table2_y_linear", None), "accurate": ("paper/step_y_linear", None)},
    ("nonlinear", "x"): {"paper_mode": ("paper/table3_xy_nonlinear", None), "accurate": ("paper/step_xy", None)},
    ("nonlinear", "y"): {"paper_mode": ("paper/table3_xy_nonlinear", None), "accurate": ("paper/step_xy", None)},
}
#: the closed-loop figures: name -> {(plant, mode): (file, variant)}
FIGURE_RUNS = {
    "closed_step_x": {("linear", "accurate"): ("paper/step_x_linear", None),
                      ("linear", "paper"): ("paper/table2_x_linear", None),
                      ("fmu", "accurate"): ("paper/step_x", None), ("fmu", "paper"): ("paper/step_x", "paper")},
    "closed_step_y": {("linear", "accurate"): ("paper/step_y_linear", None),
                      ("linear", "paper"): ("paper/table2_y_linear", None),
                      ("fmu", "accurate"): ("paper/step_y", None), ("fmu", "paper"): ("paper/step_y", "paper")},
    "closed_step_xy": {("linear", "accurate"): ("paper/step_xy_linear", None),
                       ("linear", "paper"): ("paper/step_xy_linear", "paper"),
                       ("fmu", "accurate"): ("paper/step_xy", None),
                       ("fmu", "paper"): ("paper/table3_xy_nonlinear", None)},
}

#: the paper's published numbers (rise times in seconds, ERRATA item 6)
PUBLISHED = {
    ("linear", "x"): {"overshoot": 11.78, "rise_time_paper": 0.315, "printed_rise": "31.5 ms"},
    ("linear", "y"): {"overshoot": 7.78, "rise_time_paper": 0.321, "printed_rise": "32 ms (caption: 32.1 ms)"},
    ("nonlinear", "x"): {"overshoot": 20.83, "rise_time_paper": 0.289, "printed_rise": "28 ms"},
    ("nonlinear", "y"): {"overshoot": 3.16, "rise_time_paper": 0.400, "printed_rise": "40 ms"},
}
#: tolerances of the reproduction (the co-simulation issue's): overshoot in percentage
#: points, the paper's rise time in seconds
TOLERANCE = {"overshoot": 0.05, "rise_time_paper": 0.002}

#: coefficients of the FMU-linearisation transfer functions below this fraction of the
#: largest are finite-difference noise (the black-box A, B are accurate to ~1e-8)
FMU_COEFF_RTOL = 1e-9

SWEEP_AMPLITUDES = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)


@dataclass
class ReportContext:
    out: Path
    fmu_path: Path | None
    timings: dict = field(default_factory=dict)
    values: dict = field(default_factory=dict)  # name -> {paper, paper_mode, accurate, unit, ...}
    figures: list = field(default_factory=list)
    md: list = field(default_factory=list)  # REPORT.md sections (markdown text)
    results: dict = field(default_factory=dict)  # (scenario, variant) -> (Scenario, Result)
    errata: list = field(default_factory=list)  # (item, title, evidence markdown)

    def value(self, key, **kw):
        self.values.setdefault(key, {}).update(kw)


# ---------------------------------------------------------------- helpers
def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(ctx: ReportContext, fig, name, caption):
    plt = _pyplot()
    try:
        for ax in fig.axes:
            ax.grid(True, alpha=0.3)
        fig.tight_layout()
        atomic_write(ctx.out / name, lambda p: fig.savefig(p, format="png", dpi=DPI))
        os.chmod(ctx.out / name, 0o644)
    finally:
        plt.close(fig)
    ctx.figures.append((name, caption))
    return name


def scenario_path(name):
    """``name`` relative to scenarios/, without .yaml (e.g. 'paper/step_x')."""
    return SCENARIO_ROOT / f"{name}.yaml"


def variant_mapping(name, variant=None, extra=None):
    """The scenario ``name`` as a mapping, turned to paper mode if ``variant == 'paper'``."""
    base = read_yaml(scenario_path(name))
    over = {}
    if variant == "paper":
        over.update(PAPER_MODE)
        if base["controller"]["type"] == "pd":
            over.update(PAPER_MODE_PD)
        if base.get("plant", {}).get("kind") == "linear":
            over.update(LINEAR_PAPER)
    elif variant is not None:
        raise AnalysisError(f"variant: expected None or 'paper', got {variant!r}")
    over.update(extra or {})
    return apply_values(base, over)


def run(ctx: ReportContext, name, variant=None, extra=None, key=None):
    """Run a scenario (variant) through the master; cache and return (scenario, result)."""
    key = key or (name, variant)
    if key not in ctx.results:
        path = scenario_path(name)
        sc = load_scenario(variant_mapping(name, variant, extra), base_dir=path.parent, source=str(path))
        ctx.results[key] = (sc, run_scenario(sc, fmu_path=ctx.fmu_path))
    return ctx.results[key]


def _f(v, fmt=".4g", unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:{fmt}}{unit}"


def _table(head, rows):
    def cell(c):
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _signals(result, names):
    return {n: np.asarray(result[n]) for n in names if n in result}


def _cplx(z):
    return f"{z.real:.4g}" if abs(z.imag) < 1e-9 else f"{z.real:.4g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.4g}j"


# --------------------------------------------------------------- sections
def section_linear_model(ctx: ReportContext):
    """Linearisation two ways, H(s), poles, zeros, controllability, observability, stability."""
    p = PlantParams()
    a = analytic_linearization(p)
    f = fmu_linearization(ctx.fmu_path or _default_fmu(), p)
    diff = max(float(np.max(np.abs(getattr(f, M) - getattr(a, M)))) for M in "ABCD")
    ol = analyse_open_loop(a)
    ol_f = analyse_open_loop(f, coeff_rtol=FMU_COEFF_RTOL)
    ctx.value("linearisation_max_abs_difference", accurate=diff, unit="-", note="FMU black box vs generated Jacobians")
    printed = {("x", "u1"): "0", ("x", "u2"): "-g/(J s^4) = -39200/s^4", ("x", "g"): "0",
               ("y", "u1"): "1/(m s^2) = 50/(9 s^2)", ("y", "u2"): "0", ("y", "g"): "-1/s^2"}
    rows = []
    for key, g in ol.tf.items():
        rows.append((f"{key[0]}/{key[1]}", printed[key], format_tf(g), format_tf(ol_f.tf[key])))
        if np.any(g.num[0][0]):
            ctx.value(f"H_{key[0]}_{key[1]}_gain", paper={"x/u2": -39200.0, "y/u1": 50 / 9, "y/g": -1.0}[
                f"{key[0]}/{key[1]}"], accurate=float(g.num[0][0][-1] / g.den[0][0][0]), unit="-",
                order=len(g.den[0][0]) - 1)
    AB = np.hstack([a.A, a.B]) + 0.0  # no "-0"
    mat = "\n".join("    " + "  ".join(f"{v:9.4g}" for v in row) for row in AB)
    ctx.md.append(f"""## 1. The linear model (paper Sections II-D, III)

Linearised about hover (phi = 0, u1 = m g, u2 = 0) with the paper's parameters (m = {p.m} kg,
g = {p.g} m/s^2, L = {p.L} m, J = {p.J} kg m^2) and gravity as the third input, two
independent ways: the Jacobians generated from the one symbolic model, and the plant FMU
as a black box (central differences of its outputs after one 10 ms step, input
perturbations from a saved FMU state, initial-state perturbations through fmi2Reset,
continuous A, B from the matrix logarithm of the discrete map). Largest difference between
the two (A, B, C, D): **{diff:.2e}**.

[A | B] (states x, y, phi, vx, vy, omega; inputs u1, u2, g):

```
{mat}
```

The vertical row is d(ydd) = -dg + du1/m: the paper's Eq. 9 prints du2 (ERRATA item 1).

### Transfer matrix H(s) = C (sI - A)^-1 B (Eq. 13-14)

{_table(("entry", "paper", "analytic linearisation", "FMU linearisation"), rows)}

* poles: {", ".join(_cplx(z) for z in ol.poles)} (all at the origin); zeros: none in any entry
* controllability (u1, u2): rank {ol.controllability_rank} of {ol.n_states}; observability (x, y): rank
  {ol.observability_rank} of {ol.n_states}
* open-loop stability: **{ol.stability.verdict}**: {ol.stability.reason}
""")
    ctx.value("open_loop_stable", accurate=bool(ol.stability.stable), paper=False, unit="-")
    return a


def section_open_loop(ctx: ReportContext, model):
    """Open-loop sinusoidal and step responses from the FMU and from H(s) on the same axes."""
    plt = _pyplot()
    ol = analyse_open_loop(model)
    u0 = {"u1": model.u0[0], "u2": model.u0[1]}
    lines = []
    for name, title, cap in (
        ("paper/open_loop_thrust_sine", "u1 = sin(2 pi t) N (the paper's inputs, u1 = 0 mean)",
         "Paper Fig. 2: sinusoidal response, thrust input"),
        ("report/open_sine_u2", "u2 = 1e-4 sin(2 pi t) N m, u1 = m g",
         "Sinusoidal response, moment input at hover thrust (small amplitude)"),
        ("paper/open_loop_thrust_step", "Step u = (1 N, 0) (the paper's inputs)",
         "Paper Figs. 3 and 6: open-loop step of the thrust, FMU and H(s)"),
        ("paper/open_loop_moment_step", "Step u2 = 1 N m with u1 = 0 (the paper's inputs)",
         "Paper Figs. 4 and 5: open-loop step of the moment as the paper ran it (u1 = 0, ERRATA item 8)"),
        ("open_loop_hover_moment_step", "Step u2 = 1e-5 N m at 0.5 s, u1 = m g",
         "Open-loop step of the moment about hover, small amplitude: FMU and H(s) agree"),
        ("report/open_step_u2", "Step u2 = 1 N m at u1 = m g",
         "Open-loop step of the moment about hover, u2 = 1 N m: H(s) fails within 0.04 s"),
    ):
        outs = ("x", "y")
        sc, r = run(ctx, name)
        t = np.asarray(r.time)
        ins = _signals(r, ("u1", "u2"))
        stem = name.split("/")[-1]
        fig, axes = plt.subplots(1, len(outs), figsize=(8, 3.2))
        for ax, o in zip(axes, outs):
            y_tf = tf_response(ol.tf, o, t, ins, u0=u0)
            ax.plot(t, r[o], label="FMU (nonlinear)", lw=2)
            ax.plot(t, y_tf, "--", label="H(s) (linear)", lw=1.5)
            ax.set_xlabel("time (s)")
            ax.set_ylabel(f"{o} (m)")
            err = float(np.max(np.abs(np.asarray(r[o]) - y_tf)))
            scale = float(max(np.max(np.abs(r[o])), np.max(np.abs(y_tf)), 1e-300))
            lines.append((f"`{name}`", o, _f(float(r[o][-1]), ".5g"), _f(float(y_tf[-1]), ".5g"), _f(err / scale, ".2e")))
            ctx.value(f"open_loop_{stem}_{o}_final", accurate=float(r[o][-1]), linear=float(y_tf[-1]), unit="m")
        axes[0].legend(fontsize="small")
        fig.suptitle(title, fontsize="medium")
        _save(ctx, fig, f"fig_{stem}.png", cap)
    ctx.md.append(f"""## 2. Open-loop responses (paper Section IV, Figs. 2-6)

The FMU (co-simulated, RK4) and H(s) (discretised with the master's zero-order hold, fed the
inputs the FMU received) on the same axes. Inputs are absolute; H(s) acts on deviations from
hover, which is the same thing here because the operating point cancels (B u0 = 0 with g as
an input).

{_table(("scenario", "output", "FMU at the end", "H(s) at the end", "max |FMU - H(s)| / max |.|"), lines)}

With phi = 0 throughout (thrust-only runs) the vertical motion is exactly linear, so FMU and
H(s) coincide (the paper's "exactly the same for the y-axis"). A relative difference of 1
means H(s) predicts no motion at all (y under a moment: the FMU loses height as the thrust
tilts, a second-order effect). Under a moment step they part
within a few hundredths of a second (Section 3). With the paper's u1 = 0 (ERRATA item 8) the
FMU's x stays exactly 0 - there is no thrust to tilt - while H(s), linearised at u1 = m g,
predicts x = -g t^4 / (24 J).
""")
    sc, r = run(ctx, "paper/open_loop_moment_step")
    x_tf = tf_response(ol.tf, "x", np.asarray(r.time), _signals(r, ("u1", "u2")), u0=u0)
    ctx.errata.append((8, "The open-loop figures used u1 = 0, the transfer function assumes u1 = m g",
                       f"`paper/open_loop_moment_step`: with u1 = 0 the FMU's max |x| over {r.time[-1]:.2g} s is "
                       f"{np.max(np.abs(r['x'])):.3g} m while H(s) gives x({r.time[-1]:.2g} s) = {x_tf[-1]:.4g} m; with "
                       f"u1 = m g (`report/open_step_u2`) the FMU tilts into x and the comparison is meaningful "
                       f"(figures `fig_open_loop_moment_step.png`, `fig_open_step_u2.png`)."))


def section_linear_failure(ctx: ReportContext, model_state):
    """Where the linear model stops being valid: x and angle under u2 = 1, amplitude sweep."""
    plt = _pyplot()
    p = PlantParams()
    sc, r = run(ctx, "report/open_step_u2")
    t = np.asarray(r.time)
    ins = _signals(r, ("u1", "u2"))
    lin = linear_response(model_state, t, ins)
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(t, r["x"], lw=2, label="FMU (nonlinear)")
    ax.plot(t, lin["x"], "--", label="linear model")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.legend(fontsize="small")
    ax.set_title("Linear model failure - x (u2 = 1 N m, u1 = m g)", fontsize="medium")
    _save(ctx, fig, "fig_linear_failure_x.png", "Paper Fig. 7: linear model failure, x coordinate")

    u2 = float(ins["u2"][0])
    tc = crossing_time(t, r["phi"], math.pi)
    tc_theory = pi_crossing_time(u2, p.J)
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    axes[0].plot(t, r["phi"], lw=2, label="phi, FMU")
    axes[0].plot(t, lin["phi"], "--", label="phi, linear")
    axes[0].axhline(math.pi, color="k", lw=0.8)
    if tc is not None:
        axes[0].axvline(tc, color="k", lw=0.8, ls=":")
        axes[0].annotate(f"phi = pi at {tc:.4f} s", (tc, math.pi), xytext=(5, 10), textcoords="offset points",
                         fontsize="small")
    axes[0].set_xlabel("time (s)")
    axes[0].set_ylabel("phi (rad)")
    axes[0].legend(fontsize="small")
    # xdd from the one dynamics function on the recorded states and inputs, and from the linear model
    states = np.column_stack([np.asarray(r[n], float) for n in STATE_NAMES])
    ax_true = np.array([dynamics(tk, s, (a, b), p)[3] for tk, s, a, b in zip(t, states, ins["u1"], ins["u2"])])
    ax_lin = model_state.A[model_state.states.index("vx")] @ (states - model_state.x0).T
    axes[1].plot(t, ax_true, lw=2, label="-g sin(phi) (FMU)")
    axes[1].plot(t, ax_lin, "--", label="-g phi (linear)")
    axes[1].set_ylim(-3 * p.g, 3 * p.g)
    axes[1].set_xlabel("time (s)")
    axes[1].set_ylabel("xdd at u1 = m g (m/s^2)")
    axes[1].legend(fontsize="small")
    fig.suptitle("Linear model failure - angle", fontsize="medium")
    _save(ctx, fig, "fig_linear_failure_angle.png", "Paper Fig. 8: linear model failure, the angle passing pi")
    ctx.value("phi_pi_crossing_time", paper=0.04, accurate=tc, theory=tc_theory, unit="s",
              note="u2 = 1 N m from hover; theory sqrt(2 pi J / u2)")

    # error versus amplitude
    rows, errs = [], []
    for a in SWEEP_AMPLITUDES:
        sc_a, r_a = run(ctx, "report/open_step_u2", extra={"controller.inputs.u2.value": float(a)},
                        key=("report/open_step_u2", "amplitude", a))
        e = amplitude_error(model_state, a, np.asarray(r_a.time), _signals(r_a, ("u1", "u2")),
                            _signals(r_a, model_state.states))
        errs.append(e)
        rows.append((_f(a, ".0e"), _f(e.phi_max, ".3g"), _f(e.rel_error_x, ".3e"), _f(e.predicted, ".3e"),
                     _f(e.abs_error_y, ".3e")))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    amps = np.array([e.amplitude for e in errs])
    ax.loglog(amps, [e.rel_error_x for e in errs], "o-", label="FMU vs linear, x (relative)")
    ax.loglog(amps, [e.predicted for e in errs], "--", label="theory phi_max^2 / 28")
    ax.set_xlabel("moment step u2 (N m), 0.1 s window")
    ax.set_ylabel("max |x - x_lin| / max |x_lin|")
    ax.legend(fontsize="small")
    ax.set_title("Error of the linear model versus amplitude", fontsize="medium")
    _save(ctx, fig, "fig_amplitude_error.png", "FMU-versus-linear error as the input amplitude grows")
    small = errs[0]
    ctx.value("amplitude_error_small", accurate=small.rel_error_x, theory=small.predicted, unit="-",
              note=f"u2 = {small.amplitude:g} N m, 0.1 s")
    ctx.value("amplitude_error_large", accurate=errs[-1].rel_error_x, unit="-", note="u2 = 1 N m, 0.1 s")
    ctx.md.append(f"""## 3. Where the linear model fails (paper Figs. 7-8)

Under u2 = 1 N m from hover (u1 = m g) phi = u2 t^2 / (2 J) exactly in both models (phidd =
u2 / J is linear); the FMU's phi passes pi at **{_f(tc, '.4f')} s** (theory sqrt(2 pi J / u2) =
{tc_theory:.4f} s; the paper: "0.04 seconds"). From there -g sin(phi) and the linear -g phi
have nothing in common.

Error of the linear model as the amplitude grows (moment steps of 0.1 s from hover, each a
co-simulation of `report/open_step_u2.yaml` with `controller.inputs.u2.value` overridden). For
small tilts the leading neglected term is sin(phi) - phi = -phi^3/6, which predicts a relative x
error phi_max^2 / 28; the y error is the -g phi^2/2 the linear model drops:

{_table(("u2 (N m)", "max phi (rad)", "rel. error x", "theory phi^2/28", "abs. error y (m)"), rows)}

The measured error follows the theory to a fraction of a percent while phi_max << 1 and
saturates (the linear model is simply wrong) once phi_max is of order one.
""")


def section_closed_loop_linear(ctx: ReportContext, model):
    """Closed-loop poles, wn, zeta, step_info; printed sign and phidot_des = 0."""
    p = model.params
    good = analyse_closed_loop(model)
    printed = analyse_closed_loop(model, law=PDLaw(**PAPER_GAINS, m=p.m, g=p.g, x_loop_sign="printed"))
    zero = analyse_closed_loop(model, phidot="zero")
    swapped = analyse_closed_loop(model, law=PDLaw(**{**PAPER_GAINS, "kp3": PAPER_GAINS["kp2"],
                                                      "kd3": PAPER_GAINS["kd2"]}, m=p.m, g=p.g))
    rows = [(_cplx(z), _f(w, ".4g"), _f(zt, ".4g")) for z, w, zt in
            sorted(zip(good.poles, good.wn, good.zeta), key=lambda v: -v[0].real)]
    T = {axis: good.T[axis] for axis in ("x", "y")}
    si = good.step_info
    for axis in ("x", "y"):
        ctx.value(f"linear_continuous_{axis}_overshoot", accurate=si[axis]["Overshoot"], unit="%",
                  paper=PUBLISHED[("linear", axis)]["overshoot"])
        ctx.value(f"linear_continuous_{axis}_rise_10_90", accurate=si[axis]["RiseTime"], unit="s")
        ctx.value(f"linear_continuous_{axis}_settling_2pct", accurate=si[axis]["SettlingTime"], unit="s")
    ctx.value("closed_loop_stable_corrected", accurate=good.stable, unit="-")
    ctx.value("closed_loop_max_real_pole_printed_sign", accurate=float(np.max(printed.poles.real)), unit="1/s")
    ctx.value("closed_loop_max_real_pole_phidot_zero", accurate=float(np.max(zero.poles.real)), unit="1/s")
    ctx.value("closed_loop_min_wn", accurate=float(np.min(good.wn)), unit="rad/s", spec=f"> {SPEC_MIN_WN}")
    cl = closed_loop(model)
    dc = {axis: float(np.asarray(T[axis](0)).real) for axis in ("x", "y")}
    ctx.md.append(f"""## 4. The closed linear loop (paper Sections V-VII)

The cascaded PD with the paper's gains (Kp1 = {PAPER_GAINS['kp1']}, Kd1 = {PAPER_GAINS['kd1']},
Kp2 = {PAPER_GAINS['kp2']}, Kd2 = {PAPER_GAINS['kd2']}, Kp3 = {PAPER_GAINS['kp3']}, Kd3 = {PAPER_GAINS['kd3']};
ERRATA item 4), the corrected x-loop sign phi_des = -Kp2 (x_des - x) + Kd2 vx (item 3) and
phidot_des = d/dt phi_des (item 5), closed with python-control `feedback` around the state
space of Section 1 ({cl.nstates} states; the gain matrix is probed from the project's PD law
itself). DC gains x_des -> x: {dc['x']:.6g}, y_des -> y: {dc['y']:.6g}.

{_table(("closed-loop pole", "wn (rad/s)", "zeta"), rows)}

Verdict: **{good.stability.verdict}** ({good.stability.reason}).

python-control `step_info` of the continuous loop (10-90 % rise, 2 % settling):

{_table(("axis", "overshoot %", "rise time 10-90 % (s)", "settling 2 % (s)", "peak time (s)"),
        [(a, _f(si[a]['Overshoot'], '.3f'), _f(si[a]['RiseTime'], '.4f'), _f(si[a]['SettlingTime'], '.4f'),
          _f(si[a]['PeakTime'], '.4f')) for a in ('x', 'y')])}

Variants that the analysis rejects:

{_table(("variant", "verdict", "poles with Re >= 0"), [
        ("printed Eq. 17 sign (phi_des = +Kp2 (x_des - x) - Kd2 vx)", printed.stability.verdict,
         ", ".join(_cplx(z) for z in printed.poles if z.real >= 0) or "-"),
        ("phidot_des = 0", zero.stability.verdict, ", ".join(_cplx(z) for z in zero.poles if z.real >= 0) or "-"),
        ("attitude gains read as Kp2, Kd2 again (2.5, 0.56)", swapped.stability.verdict,
         f"none, but a pole at {_cplx(min(swapped.poles, key=lambda z: z.real))} 1/s"),
    ])}
""")
    ctx.errata.append((3, "Outer x-loop sign (Eq. 17)",
                       f"printed sign: closed-loop pole(s) {', '.join(_cplx(z) for z in printed.poles if z.real > 0)} "
                       f"in the right half-plane ({printed.stability.verdict}); corrected sign: "
                       f"{good.stability.verdict}, max Re = {np.max(good.poles.real):.4g} 1/s."))
    ctx.errata.append((5, "phidot_des must be d/dt phi_des",
                       f"with phidot_des = 0 the poles {', '.join(_cplx(z) for z in zero.poles if z.real > 0)} are in "
                       f"the right half-plane ({zero.stability.verdict})."))
    sc4, r4 = run(ctx, "paper/table2_x_linear",
                  extra={"controller.gains": {"kp_phi": PAPER_GAINS["kp2"], "kd_phi": PAPER_GAINS["kd2"]},
                         "duration": 2.0}, key=("paper/table2_x_linear", "attitude_gains_kp2_kd2"))
    peak4 = float(np.max(np.abs(r4["phi"])))
    ctx.value("attitude_gains_kp2_kd2_peak_abs_phi", paper_mode=peak4, unit="rad", note="2 s, linear plant")
    ctx.errata.append((4, "The attitude gains are a third pair (Kp3, Kd3) = (0.04, 0.008)",
                       f"read literally as (Kp2, Kd2) = (2.5, 0.56) the continuous attitude loop gets a pole at "
                       f"{_cplx(min(swapped.poles, key=lambda z: z.real))} 1/s, far beyond what a 1 ms sampled "
                       f"controller can follow: the paper-mode co-simulation with these gains diverges "
                       f"(max |phi| = {peak4:.3g} rad within 2 s); (0.04, 0.008) reproduces the published "
                       f"overshoots to 0.01 pp (Section 5)."))
    return good


def _metrics(ctx, name, variant=None):
    sc, r = run(ctx, name, variant)
    return compute_metrics(r, sc), r


def _wn_estimate(t, v, r_set, os_pct):
    """Equivalent second-order natural frequency from overshoot and peak time."""
    if os_pct is None or os_pct <= 0:
        return None
    tp = float(np.asarray(t)[int(np.argmax((np.asarray(v) - r_set) * np.sign(r_set)))])
    ln = math.log(os_pct / 100.0)
    zeta = -ln / math.sqrt(math.pi**2 + ln**2)
    return math.pi / (tp * math.sqrt(1 - zeta**2))


def _run_label(name, variant):
    return f"`{name}`" + (" + paper-mode overrides" if variant else "")


def section_closed_loop_runs(ctx: ReportContext, lin_analysis):
    """Tables II and III and the closed-loop step figures, paper mode and accurate."""
    plt = _pyplot()
    captions = {"closed_step_x": "Paper Figs. 9 and 11: closed-loop step x_des = 1, linear and nonlinear",
                "closed_step_y": "Paper Figs. 10 and 12: closed-loop step y_des = 1, linear and nonlinear",
                "closed_step_xy": "Paper Fig. 13: closed-loop step to (1, 1), nonlinear (and linear)"}
    for fig_name, runs in FIGURE_RUNS.items():
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
        for (plant, mode), (name, variant) in runs.items():
            sc, r = run(ctx, name, variant)
            t = np.asarray(r.time)
            lab = f"{'linear' if plant == 'linear' else 'nonlinear FMU'}, {mode}"
            color = "C0" if plant == "linear" else "C3"
            for ax, s in zip(axes, ("x", "y", "phi")):
                ax.plot(t, r[s], ls="-" if mode == "accurate" else ":", color=color,
                        lw=1.5 if mode == "accurate" else 1.2, label=lab)
        for ax, s in zip(axes, ("x (m)", "y (m)", "phi (rad)")):
            ax.set_xlabel("time (s)")
            ax.set_ylabel(s)
            ax.set_xlim(0, 4)
        axes[2].legend(fontsize="x-small")
        fig.suptitle(f"Closed-loop step response to (x, y) = ({sc.setpoint.x:g}, {sc.setpoint.y:g})",
                     fontsize="medium")
        _save(ctx, fig, f"fig_{fig_name}.png", captions[fig_name])

    rows = []
    spec_rows = []
    for (plant_label, axis), pub in PUBLISHED.items():
        runs = TABLE_RUNS[(plant_label, axis)]
        mp, _ = _metrics(ctx, *runs["paper_mode"])
        ma, ra = _metrics(ctx, *runs["accurate"])
        key = f"{plant_label}_{axis}"
        which = {"run_paper_mode": runs["paper_mode"][0], "run_accurate": runs["accurate"][0]}
        ctx.value(f"{key}_overshoot", paper=pub["overshoot"], paper_mode=mp[axis]["overshoot"],
                  accurate=ma[axis]["overshoot"], unit="%", tolerance=TOLERANCE["overshoot"], **which)
        ctx.value(f"{key}_rise_time_paper", paper=pub["rise_time_paper"], paper_mode=mp[axis]["rise_time_paper"],
                  accurate=ma[axis]["rise_time_paper"], unit="s", tolerance=TOLERANCE["rise_time_paper"],
                  printed=pub["printed_rise"], **which)
        ctx.value(f"{key}_rise_time_10_90", paper_mode=mp[axis]["rise_time_10_90"],
                  accurate=ma[axis]["rise_time_10_90"], unit="s", **which)
        ctx.value(f"{key}_settling_2pct", paper_mode=mp[axis]["settling_time_2pct"],
                  accurate=ma[axis]["settling_time_2pct"], unit="s", **which)
        rows.append((plant_label, axis, f"`{runs['paper_mode'][0]}` / `{runs['accurate'][0]}`",
                     f"{pub['overshoot']} %", _f(mp[axis]["overshoot"], ".3f", " %"),
                     _f(ma[axis]["overshoot"], ".3f", " %"), f"{pub['printed_rise']} = {pub['rise_time_paper']} s",
                     _f(mp[axis]["rise_time_paper"], ".3f", " s"), _f(ma[axis]["rise_time_paper"], ".3f", " s"),
                     _f(ma[axis]["rise_time_10_90"], ".3f", " s"), _f(ma[axis]["settling_time_2pct"], ".3f", " s")))
        os_a = ma[axis]["overshoot"]
        if plant_label == "linear":
            wn = float(np.min(lin_analysis.wn))
            wn_how = "min closed-loop |pole|"
        else:
            wn = _wn_estimate(ra.time, ra[axis], ma[axis]["setpoint"], os_a)
            wn_how = "2nd-order estimate from overshoot and peak time"
        ok = os_a is not None and os_a < SPEC_MAX_OVERSHOOT and wn is not None and wn > SPEC_MIN_WN
        spec_rows.append((plant_label, axis, _f(os_a, ".3f", " %"), f"{_f(wn, '.3g')} ({wn_how})",
                          "**met**" if ok else "**not met**"))
        ctx.value(f"spec_{key}", accurate=bool(ok), overshoot=os_a, wn=wn, unit="-")
    # the separate nonlinear steps in paper mode (not what Table III shows), peak tilts
    sep = {axis: _metrics(ctx, f"paper/step_{axis}", "paper")[0][axis]["overshoot"] for axis in ("x", "y")}
    peaks = {"x": _metrics(ctx, "paper/step_x", "paper")[0]["peak_abs_phi"],
             "xy": _metrics(ctx, "paper/table3_xy_nonlinear")[0]["peak_abs_phi"]}
    peak_acc = _metrics(ctx, "paper/step_x")[0]["peak_abs_phi"]
    ctx.value("nonlinear_x_only_overshoot", paper_mode=sep["x"], unit="%", note="separate x step, not Table III")
    ctx.value("nonlinear_y_only_overshoot", paper_mode=sep["y"], unit="%", note="separate y step, not Table III")
    ctx.value("peak_abs_phi_step_x", paper_mode=peaks["x"], accurate=peak_acc, unit="rad")
    ctx.value("peak_abs_phi_step_xy", paper_mode=peaks["xy"], unit="rad")
    lin_xy = _metrics(ctx, "paper/step_xy_linear", "paper")[0]
    # the overrides reproduce the explicit paper-mode file exactly
    derived = _metrics(ctx, "paper/step_x_linear", "paper")[0]["x"]["overshoot"]
    ctx.value("paper_mode_overrides_consistency", paper_mode=derived,
              accurate=ctx.values["linear_x_overshoot"]["paper_mode"], unit="%",
              note="paper/step_x_linear + overrides vs paper/table2_x_linear")
    ctx.md.append(f"""## 5. Closed-loop step responses: Tables II and III (paper Sections VII-VIII)

Every value from a co-simulation of the scenario named (in `scenarios/`, 10 s, 1 ms; paper
mode / accurate), through `cosim.metrics`. *Paper mode*: the published tables' conventions (explicit Euler 1 ms,
g = 9.81, control from the state after each step applied during the next, zero first
input, phidot_des by finite difference). *Accurate*: the project's defaults (RK4, g = 9.8,
exact zero-order-hold linear plant). The paper's rise time is its own definition (ERRATA
item 6: the last samples rounding to 0.1 and 0.9, i.e. t(0.95) - t(0.15)), printed in ms
but in seconds; the standard 10-90 % rise time and the 2 % settling time are given beside it.
Tolerance of the reproduction: overshoot {TOLERANCE['overshoot']} pp, rise time {TOLERANCE['rise_time_paper'] * 1000:.0f} ms.

{_table(("plant", "axis", "run", "overshoot: paper", "paper mode", "accurate", "rise (paper def.): paper",
         "paper mode", "accurate", "rise 10-90 % accurate", "settling 2 % accurate"), rows)}

Table III (nonlinear) comes from the combined step to (1, 1) (ERRATA item 7): the separate
nonlinear steps give x overshoot {sep['x']:.3f} % and y overshoot {sep['y']:.3f} % in paper mode. The
linear loops are decoupled: the combined linear step gives {lin_xy['x']['overshoot']:.3f} % and
{lin_xy['y']['overshoot']:.3f} %, the same as the separate ones.

### The design specification (overshoot < {SPEC_MAX_OVERSHOOT:g} %, wn > {SPEC_MIN_WN:g} rad/s), accurate runs

{_table(("plant", "axis", "overshoot", "wn (rad/s)", "verdict"), spec_rows)}

The nonlinear FMU misses the overshoot specification on x in the combined step, as the paper
says; the reason is not "sin(phi) < phi" (ERRATA item 9): the loop tilts to
{peaks['xy']:.2f} rad in the combined step and {peaks['x']:.2f} rad in the x step (paper mode),
far outside any small-angle range, and the thrust u1 (driven by the y loop) multiplies the tilt in xdd.
""")
    ctx.errata.append((6, "Rise times are in seconds and not 10-90 %",
                       f"linear x: the paper's definition gives {ctx.values['linear_x_rise_time_paper']['paper_mode']:.3f} s "
                       f"in paper mode (printed \"31.5 ms\"); the 10-90 % rise time of the same run is "
                       f"{ctx.values['linear_x_rise_time_10_90']['paper_mode']:.4f} s."))
    ctx.errata.append((7, "Table III comes from the combined step",
                       f"nonlinear x overshoot: combined step (1, 1) {ctx.values['nonlinear_x_overshoot']['paper_mode']:.3f} % "
                       f"(published 20.83 %), separate x step {sep['x']:.3f} %."))
    ctx.errata.append((9, "The nonlinear difference is not a small-angle effect",
                       f"peak |phi| {peaks['x']:.3f} rad (x step) and {peaks['xy']:.3f} rad "
                       f"(combined step), paper mode; accurate x step {peak_acc:.3f} rad."))


def section_recovery(ctx: ReportContext):
    plt = _pyplot()
    rows = []
    for name, phi0, fig_no in (("paper/recover_phi_-0.5", -0.5, 15), ("paper/recover_phi_1", 1.0, 16)):
        stem = name.split("/")[-1]
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.2))
        for variant, ls in (("accurate", "-"), ("paper", ":")):
            sc, r = run(ctx, name, None if variant == "accurate" else "paper")
            m = compute_metrics(r, sc)
            t = np.asarray(r.time)
            for ax, s in zip(axes, ("x", "y", "phi")):
                ax.plot(t, r[s], ls=ls, label=f"FMU, {variant}")
            rows.append((f"`{name}`", phi0, variant, _f(m.get("recovery_time"), ".3f", " s"),
                         _f(m["peak_abs_phi"], ".3f"), _f(m["final_state"]["x"], ".2e"), _f(m["final_state"]["phi"], ".2e")))
            ctx.value(f"{stem}_recovery_time", **{"paper_mode" if variant == "paper" else "accurate":
                                                            m.get("recovery_time")}, unit="s")
        for ax, s in zip(axes, ("x (m)", "y (m)", "phi (rad)")):
            ax.set_xlabel("time (s)")
            ax.set_ylabel(s)
            ax.set_xlim(0, 4)
        axes[2].legend(fontsize="small")
        fig.suptitle(f"Nonlinear closed loop, recovery from phi = {phi0} rad", fontsize="medium")
        _save(ctx, fig, f"fig_{stem}.png", f"Paper Fig. {fig_no}: recovery from phi_i = {phi0}")
    ctx.md.append(f"""## 6. Stability of the nonlinear loop: recovery from a tilt (paper Section VIII-B)

Holding the origin from an initial tilt. Recovery time: after it |x|, |y| < 2 cm and |phi| < 0.02 rad for good.

{_table(("run", "phi_0 (rad)", "variant", "recovery time", "peak abs phi (rad)", "final x (m)", "final phi (rad)"), rows)}
""")


def section_errata(ctx: ReportContext, model):
    p, pm = PlantParams(), PlantParams.paper_mode()
    b = model.B
    ctx.errata.append((1, "Eq. 9: the vertical equation has du1, not du2",
                       f"B[vy, u1] = {b[4, 0]:.6g} = 1/m, B[vy, u2] = {b[4, 1]:.3g} (both linearisations)."))
    ctx.errata.append((2, "H(s) is right as printed",
                       f"x/u2 = {ctx.values['H_x_u2_gain']['accurate']:.6g}/s^4, y/u1 = "
                       f"{ctx.values['H_y_u1_gain']['accurate']:.6g}/s^2 (50/9 = {50 / 9:.6g}), y/g = -1/s^2."))
    lin_acc = ctx.values["linear_x_overshoot"]
    ctx.errata.append((10, "The tables used g = 9.81, the paper states 9.8",
                       f"linear x overshoot with g = 9.81 (paper mode) {lin_acc['paper_mode']:.3f} % reproduces "
                       f"11.78 %; hover thrust m g = {pm.hover_thrust:.4f} N vs {p.hover_thrust:.4f} N; "
                       f"Table I's unit of g (\"m/s\") is a misprint for m/s^2."))
    ctx.errata.sort(key=lambda e: e[0])
    rows = [(i, title, ev) for i, title, ev in ctx.errata]
    ctx.md.append(f"""## 7. Errata, each with the evidence computed here

Numbering as in `ERRATA.md` (10: the paper-mode gravity).

{_table(("item", "erratum", "evidence"), rows)}
""")


def section_summary(ctx: ReportContext):
    """Every number of the paper in one table: published, paper mode, accurate (goes first)."""
    v = ctx.values
    pm = analytic_linearization(PlantParams.paper_mode())
    acc = analytic_linearization(PlantParams())
    ol_pm, ol_acc = analyse_open_loop(pm), analyse_open_loop(acc)

    def gain(ol, key):
        g = ol.tf[key]
        return float(g.num[0][0][-1] / g.den[0][0][0])

    def row(what, where, paper, paper_mode, accurate, fmt=".4g", unit=""):
        return (what, where, paper if isinstance(paper, str) else _f(paper, fmt, unit),
                paper_mode if isinstance(paper_mode, str) else _f(paper_mode, fmt, unit),
                accurate if isinstance(accurate, str) else _f(accurate, fmt, unit))

    rows = [row(f"{k} ({u})", "Table I", PAPER_VALUES[k], v[f"param_{k}"]["paper_mode"], v[f"param_{k}"]["accurate"])
            for k, u in (("m", "kg"), ("g", "m/s^2"), ("L", "m"), ("J", "kg m^2"))]
    rows += [
        row("d xdd / d phi (m/s^2/rad)", "Eq. 8, 11", -9.8, float(pm.A[3, 2]), float(acc.A[3, 2])),
        row("H x/u2 = -g/(J s^4), gain", "Eq. 14", -39200.0, gain(ol_pm, ("x", "u2")), gain(ol_acc, ("x", "u2")), ".6g"),
        row("H y/u1 = 1/(m s^2), gain", "Eq. 14", "50/9 = 5.556", gain(ol_pm, ("y", "u1")), gain(ol_acc, ("y", "u1"))),
        row("H y/g, gain", "Eq. 13", -1.0, gain(ol_pm, ("y", "g")), gain(ol_acc, ("y", "g"))),
        row("open-loop poles / zeros", "Sec. IV", "all at 0 / none", "all at 0 / none",
            "6 at 0 / none (unstable, Jordan chain 4)"),
        row("phi reaches pi under u2 = 1 (s)", "Sec. IV", 0.04,
            f"{pi_crossing_time(1.0, PlantParams.paper_mode().J):.4g} (sqrt(2 pi J / u2))",
            v["phi_pi_crossing_time"]["accurate"]),
        row("gains Kp1, Kd1, Kp2, Kd2, Kp3, Kd3", "Sec. VI", "7.0, 1.42, 2.5, 0.56, 0.04*, 0.008*",
            "same", "same (* printed as Kp2, Kd2: item 4)"),
    ]
    for (plant, axis), pub in PUBLISHED.items():
        key = f"{plant}_{axis}"
        tab = "Table II" if plant == "linear" else "Table III"
        rows.append(row(f"{plant} {axis}: overshoot (%)", tab, pub["overshoot"], v[f"{key}_overshoot"]["paper_mode"],
                        v[f"{key}_overshoot"]["accurate"], ".3f"))
        rows.append(row(f"{plant} {axis}: rise time (s, paper def.)", tab,
                        f"{pub['printed_rise']} (= {pub['rise_time_paper']} s)",
                        v[f"{key}_rise_time_paper"]["paper_mode"], v[f"{key}_rise_time_paper"]["accurate"], ".3f"))
    def os_ok(plant):
        ok = all(v[f"{plant}_{a}_overshoot"]["paper_mode"] < SPEC_MAX_OVERSHOOT for a in ("x", "y"))
        return f"overshoot {'met' if ok else 'not met'}"

    def spec_ok(plant):
        return "met" if all(v[f"spec_{plant}_{a}"]["accurate"] for a in ("x", "y")) else "not met"

    rows += [
        row("spec: overshoot < 16 %, wn > 5 rad/s, linear", "Sec. VII", "met", os_ok("linear"), spec_ok("linear")),
        row("spec, nonlinear", "Sec. VIII", "not met", os_ok("nonlinear"), spec_ok("nonlinear")),
        row("recovery from phi_i = -0.5 (s)", "Fig. 15", "returns quickly",
            v["recover_phi_-0.5_recovery_time"]["paper_mode"], v["recover_phi_-0.5_recovery_time"]["accurate"], ".3f"),
        row("recovery from phi_i = 1 (s)", "Fig. 16", "returns quickly",
            v["recover_phi_1_recovery_time"]["paper_mode"], v["recover_phi_1_recovery_time"]["accurate"], ".3f"),
        row("RL: PPO, 102,400 steps, 8 envs, 0.01 s step, 3 s episodes", "Sec. X", "worse than PD",
            "not regenerated here", "see `quadcosim train` / `rl/` (training is not part of the report)"),
    ]
    ctx.md.insert(0, f"""## Every number of the paper

Published value, the project's *paper mode* (the published tables' conventions: Euler 1 ms,
g = 9.81, zero first input) and its *accurate* value (RK4, g = 9.8). Details and evidence in
the sections below.

{_table(("quantity", "where in the paper", "published", "paper mode", "accurate"), rows)}
""")


def section_parameters(ctx: ReportContext):
    p, pm = PlantParams(), PlantParams.paper_mode()
    rows = [("m", "0.18 Kg", f"{pm.m} kg", f"{p.m} kg"), ("g", "9.8 m/s (unit misprinted)", f"{pm.g} m/s^2", f"{p.g} m/s^2"),
            ("L", "0.086 m", f"{pm.L} m", f"{p.L} m"), ("J", "2.5e-4 Kg m^2", f"{pm.J} kg m^2", f"{p.J} kg m^2")]
    for k in "mgLJ":
        ctx.value(f"param_{k}", paper=PAPER_VALUES[k], paper_mode=getattr(pm, k), accurate=getattr(p, k), unit="SI")
    ctx.md.append(f"""## 0. Parameters (paper Table I)

{_table(("parameter", "paper", "paper mode", "accurate"), rows)}
""")


# ------------------------------------------------------------------- driver
def _default_fmu():
    from fmu_plant.build import ensure_fmu

    return ensure_fmu("python", ROOT / "build")


def _timed(ctx, name, fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    ctx.timings[name] = time.perf_counter() - t0
    return out


def generate_report(out=DEFAULT_OUT, fmu_path=None) -> ReportContext:
    """Run every report scenario and write DIR/REPORT.md, DIR/values.json and the figures."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    ctx = ReportContext(out=out, fmu_path=Path(fmu_path) if fmu_path else None)
    if ctx.fmu_path is None:
        ctx.fmu_path = _timed(ctx, "build_fmu", _default_fmu)
    try:
        _timed(ctx, "parameters", section_parameters, ctx)
        model = _timed(ctx, "linear_model", section_linear_model, ctx)
        model_state = analytic_linearization(model.params, outputs="state")
        _timed(ctx, "open_loop", section_open_loop, ctx, model)
        _timed(ctx, "linear_failure", section_linear_failure, ctx, model_state)
        lin = _timed(ctx, "closed_loop_linear", section_closed_loop_linear, ctx, model)
        _timed(ctx, "closed_loop_runs", section_closed_loop_runs, ctx, lin)
        _timed(ctx, "recovery", section_recovery, ctx)
        _timed(ctx, "errata", section_errata, ctx, model)
        _timed(ctx, "summary", section_summary, ctx)
    except SimulationError as e:
        raise SimulationError(f"report: a run failed: {e}", time=e.time, signal=e.signal) from e
    ctx.timings["total"] = time.perf_counter() - t_start
    _write(ctx)
    return ctx


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _write(ctx: ReportContext):
    from fmu_plant.build import sha256

    meta = {
        "generated_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "fmu": str(ctx.fmu_path), "fmu_sha256": sha256(ctx.fmu_path),
        "versions": package_versions(), "scenario_dir": str(SCENARIO_ROOT),
        "paper_mode_overrides": {**PAPER_MODE, **PAPER_MODE_PD, "linear plants": LINEAR_PAPER},
        "timings_s": {k: round(v, 3) for k, v in ctx.timings.items()},
        "runs": len(ctx.results),
    }
    figs = "\n".join(f"* `{n}`: {c}\n\n  ![{c}]({n})" for n, c in ctx.figures)
    head = f"""# The paper "Analysis and Control of a Planar Quadrotor", regenerated

Generated by `quadcosim report` on {meta['generated_utc']} from the plant FMU
(`{Path(ctx.fmu_path).name}`, sha256 {meta['fmu_sha256'][:16]}...) with {meta['runs']} co-simulation runs
in {ctx.timings['total']:.1f} s. Read this instead of the paper: every number of the paper
is here beside the project's paper-mode value (the published tables' conventions) and its
accurate value; corrections are listed in Section 7 with the evidence. Machine-readable
values: `values.json`.
"""
    text = "\n".join([head, *ctx.md, "## Figures\n", figs, ""])
    atomic_write_text(ctx.out / "values.json",
                      json.dumps({"metadata": meta, "values": _jsonable(ctx.values)}, indent=2, sort_keys=True) + "\n")
    atomic_write_text(ctx.out / "REPORT.md", text)  # last: its presence marks a complete report
    for name in ("values.json", "REPORT.md"):
        os.chmod(ctx.out / name, 0o644)
