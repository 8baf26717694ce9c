"""The text of REPORT.md, each section from the dict of a :mod:`.numbers` function."""

from __future__ import annotations

import math

import numpy as np

from controllers.pd_law import PAPER_GAINS
from fmu_plant.paper import PAPER_VALUES, PUBLISHED

from ..closed_loop import SPEC_MAX_OVERSHOOT, SPEC_MIN_WN
from ..lti import format_tf
from .numbers import TOLERANCE


def f(v, fmt=".4g", unit=""):
    """``v`` formatted, "-" for None and non-finite values."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:{fmt}}{unit}"


def table(head, rows):
    def cell(c):
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def cplx(z):
    return f"{z.real:.4g}" if abs(z.imag) < 1e-9 else f"{z.real:.4g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.4g}j"


def parameters(d):
    p, pm = d["accurate"], d["paper_mode"]
    rows = [("m", "0.18 Kg", f"{pm.m} kg", f"{p.m} kg"), ("g", "9.8 m/s (unit misprinted)", f"{pm.g} m/s^2", f"{p.g} m/s^2"),
            ("L", "0.086 m", f"{pm.L} m", f"{p.L} m"), ("J", "2.5e-4 Kg m^2", f"{pm.J} kg m^2", f"{p.J} kg m^2")]
    return f"""## 0. Parameters (paper Table I)

{table(("parameter", "paper", "paper mode", "accurate"), rows)}
"""


#: the paper's Eq. 13-14 as printed
PRINTED_H = {("x", "u1"): "0", ("x", "u2"): "-g/(J s^4) = -39200/s^4", ("x", "g"): "0",
             ("y", "u1"): "1/(m s^2) = 50/(9 s^2)", ("y", "u2"): "0", ("y", "g"): "-1/s^2"}


def linear_model(d):
    p, ol, ol_f = d["params"], d["analysis"], d["analysis_fmu"]
    rows = [(f"{key[0]}/{key[1]}", PRINTED_H[key], format_tf(g), format_tf(ol_f.tf[key])) for key, g in ol.tf.items()]
    mat = "\n".join("    " + "  ".join(f"{v:9.4g}" for v in row) for row in d["AB"])
    return f"""## 1. The linear model (paper Sections II-D, III)

Linearised about hover (phi = 0, u1 = m g, u2 = 0) with the paper's parameters (m = {p.m} kg,
g = {p.g} m/s^2, L = {p.L} m, J = {p.J} kg m^2) and gravity as the third input, three
ways: the Jacobians generated from the one symbolic model, the plant FMU
as a black box (central differences of its outputs after one 10 ms step, input
perturbations from a saved FMU state, initial-state perturbations through fmi2Reset,
continuous A, B from the matrix logarithm of the discrete map), and the native FMU's own
directional derivatives (fmi2GetDirectionalDerivative of der(x).. and the outputs, exact: C code
generated from the same symbolic Jacobians). Largest difference from the generated Jacobians
(A, B, C, D): black box **{d['max_difference']:.2e}**, directional derivatives
**{d['max_difference_directional']:.2e}**.

[A | B] (states x, y, phi, vx, vy, omega; inputs u1, u2, g):

```
{mat}
```

The vertical row is d(ydd) = -dg + du1/m: the paper's Eq. 9 prints du2 (erratum 1).

### Transfer matrix H(s) = C (sI - A)^-1 B (Eq. 13-14)

{table(("entry", "paper", "analytic linearisation", "FMU linearisation"), rows)}

* poles: {", ".join(cplx(z) for z in ol.poles)} (all at the origin); zeros: none in any entry
* controllability (u1, u2): rank {ol.controllability_rank} of {ol.n_states}; observability (x, y): rank
  {ol.observability_rank} of {ol.n_states}
* open-loop stability: **{ol.stability.verdict}**: {ol.stability.reason}
"""


def open_loop(d):
    rows = [(f"`{r['run']}`", r["output"], f(r["fmu_final"], ".5g"), f(r["tf_final"], ".5g"), f(r["rel_error"], ".2e"))
            for r in d["rows"]]
    return f"""## 2. Open-loop responses (paper Section IV, Figs. 2-6)

The FMU (co-simulated, RK4) and H(s) (discretised with the master's zero-order hold, fed the
inputs the FMU received) on the same axes. Inputs are absolute; H(s) acts on deviations from
hover, which is the same thing here because the operating point cancels (B u0 = 0 with g as
an input).

{table(("scenario", "output", "FMU at the end", "H(s) at the end", "max |FMU - H(s)| / max |.|"), rows)}

With phi = 0 throughout (thrust-only runs) the vertical motion is exactly linear, so FMU and
H(s) coincide (the paper's "exactly the same for the y-axis"). A relative difference of 1
means H(s) predicts no motion at all (y under a moment: the FMU loses height as the thrust
tilts, a second-order effect). Under a moment step they part
within a few hundredths of a second (Section 3). With the paper's u1 = 0 (erratum 8) the
FMU's x stays exactly 0 - there is no thrust to tilt - while H(s), linearised at u1 = m g,
predicts x = -g t^4 / (24 J).
"""


def linear_failure(d):
    rows = [(f(e.amplitude, ".0e"), f(e.phi_max, ".3g"), f(e.rel_error_x, ".3e"), f(e.predicted, ".3e"),
             f(e.abs_error_y, ".3e")) for e in d["sweep"]]
    return f"""## 3. Where the linear model fails (paper Figs. 7-8)

Under u2 = 1 N m from hover (u1 = m g) phi = u2 t^2 / (2 J) exactly in both models (phidd =
u2 / J is linear); the FMU's phi passes pi at **{f(d['pi_time'], '.4f')} s** (theory sqrt(2 pi J / u2) =
{d['pi_time_theory']:.4f} s; the paper: "0.04 seconds"). From there -g sin(phi) and the linear -g phi
have nothing in common.

Error of the linear model as the amplitude grows (moment steps of 0.1 s from hover, each a
co-simulation of `report/open_step_u2.yaml` with `controller.inputs.u2.value` overridden). For
small tilts the leading neglected term is sin(phi) - phi = -phi^3/6, which predicts a relative x
error phi_max^2 / 28; the y error is the -g phi^2/2 the linear model drops:

{table(("u2 (N m)", "max phi (rad)", "rel. error x", "theory phi^2/28", "abs. error y (m)"), rows)}

The measured error follows the theory to a fraction of a percent while phi_max << 1 and
saturates (the linear model is simply wrong) once phi_max is of order one.
"""


def _unstable(poles, strict=False):
    return ", ".join(cplx(z) for z in poles if (z.real > 0 if strict else z.real >= 0))


def closed_loop_linear(d):
    good, printed, zero, swapped = d["corrected"], d["printed"], d["phidot_zero"], d["swapped"]
    rows = [(cplx(z), f(w, ".4g"), f(zt, ".4g")) for z, w, zt in
            sorted(zip(good.poles, good.wn, good.zeta), key=lambda v: -v[0].real)]
    si, dc, g = good.step_info, d["dc_gain"], PAPER_GAINS
    steps = [(a, f(si[a]['Overshoot'], '.3f'), f(si[a]['RiseTime'], '.4f'), f(si[a]['SettlingTime'], '.4f'),
              f(si[a]['PeakTime'], '.4f')) for a in ('x', 'y')]
    variants = [
        ("printed Eq. 17 sign (phi_des = +Kp2 (x_des - x) - Kd2 vx)", printed.stability.verdict,
         _unstable(printed.poles) or "-"),
        ("phidot_des = 0", zero.stability.verdict, _unstable(zero.poles) or "-"),
        ("attitude gains read as Kp2, Kd2 again (2.5, 0.56)", swapped.stability.verdict,
         f"none, but a pole at {cplx(min(swapped.poles, key=lambda z: z.real))} 1/s"),
    ]
    return f"""## 4. The closed linear loop (paper Sections V-VII)

The cascaded PD with the paper's gains (Kp1 = {g['kp1']}, Kd1 = {g['kd1']},
Kp2 = {g['kp2']}, Kd2 = {g['kd2']}, Kp3 = {g['kp3']}, Kd3 = {g['kd3']};
erratum 4), the corrected x-loop sign phi_des = -Kp2 (x_des - x) + Kd2 vx (item 3) and
phidot_des = d/dt phi_des (item 5), closed with python-control `feedback` around the state
space of Section 1 ({d['nstates']} states; the gain matrix is probed from the project's PD law
itself). DC gains x_des -> x: {dc['x']:.6g}, y_des -> y: {dc['y']:.6g}.

{table(("closed-loop pole", "wn (rad/s)", "zeta"), rows)}

Verdict: **{good.stability.verdict}** ({good.stability.reason}).

python-control `step_info` of the continuous loop (10-90 % rise, 2 % settling):

{table(("axis", "overshoot %", "rise time 10-90 % (s)", "settling 2 % (s)", "peak time (s)"), steps)}

Variants that the analysis rejects:

{table(("variant", "verdict", "poles with Re >= 0"), variants)}
"""


def _tables_rows(d):
    rows, spec_rows = [], []
    for row in d["table"]:
        pub, mp, ma = row["published"], row["paper_mode"], row["accurate"]
        rows.append((row["plant"], row["axis"], f"`{row['runs'][0]}` / `{row['runs'][1]}`",
                     f"{pub['overshoot']} %", f(mp["overshoot"], ".3f", " %"),
                     f(ma["overshoot"], ".3f", " %"), f"{pub['rise_time_paper']:.3f} s; printed {pub['printed_rise']}",
                     f(mp["rise_time_paper"], ".3f", " s"), f(ma["rise_time_paper"], ".3f", " s"),
                     f(ma["rise_time_10_90"], ".3f", " s"), f(ma["settling_time_2pct"], ".3f", " s")))
        spec_rows.append((row["plant"], row["axis"], f(ma["overshoot"], ".3f", " %"),
                          f"{f(row['wn'], '.3g')} ({row['wn_how']})", "**met**" if row["spec_met"] else "**not met**"))
    return rows, spec_rows


def closed_loop_runs(d):
    rows, spec_rows = _tables_rows(d)
    sep, peaks, lin_xy = d["separate_overshoot"], d["peak_abs_phi"], d["linear_xy_overshoot"]
    return f"""## 5. Closed-loop step responses: Tables II and III (paper Sections VII-VIII)

Every value from a co-simulation of the scenario named (in `scenarios/`, 10 s, 1 ms; paper
mode / accurate), through `cosim.metrics`. *Paper mode*: the published tables' conventions (explicit Euler 1 ms,
g = 9.81, control from the state after each step applied during the next, zero first
input, phidot_des by finite difference). *Accurate*: the project's defaults (RK4, g = 9.8,
exact zero-order-hold linear plant). The paper's rise time is its own definition (erratum
6: the last samples rounding to 0.1 and 0.9, i.e. t(0.95) - t(0.15)), printed as "ms" but in
hundredths of a second ("31.5 ms" is 0.315 s, ten times the 0.0315 s that 31.5 ms would be); the standard 10-90 % rise time and the 2 % settling time are given beside it.
Tolerance of the reproduction: overshoot {TOLERANCE['overshoot']} pp, rise time {TOLERANCE['rise_time_paper'] * 1000:.0f} ms.

{table(("plant", "axis", "run", "overshoot: paper", "paper mode", "accurate", "rise (paper def.): paper",
         "paper mode", "accurate", "rise 10-90 % accurate", "settling 2 % accurate"), rows)}

Table III (nonlinear) comes from the combined step to (1, 1) (erratum 7): the separate
nonlinear steps give x overshoot {sep['x']:.3f} % and y overshoot {sep['y']:.3f} % in paper mode. The
linear loops are decoupled: the combined linear step gives {lin_xy['x']:.3f} % and
{lin_xy['y']:.3f} %, the same as the separate ones.

### The design specification (overshoot < {SPEC_MAX_OVERSHOOT:g} %, wn > {SPEC_MIN_WN:g} rad/s), accurate runs

{table(("plant", "axis", "overshoot", "wn (rad/s)", "verdict"), spec_rows)}

The nonlinear FMU misses the overshoot specification on x in the combined step, as the paper
says; the reason is not "sin(phi) < phi" (erratum 9): the loop tilts to
{peaks['xy']:.2f} rad in the combined step and {peaks['x']:.2f} rad in the x step (paper mode),
far outside any small-angle range, and the thrust u1 (driven by the y loop) multiplies the tilt in xdd.
"""


def recovery(d):
    rows = []
    for rec in d:
        for v in rec["variants"]:
            m = v["metrics"]
            rows.append((f"`{rec['run']}`", rec["phi0"], v["variant"], f(m.get("recovery_time"), ".3f", " s"),
                         f(m["peak_abs_phi"], ".3f"), f(m["final_state"]["x"], ".2e"), f(m["final_state"]["phi"], ".2e")))
    return f"""## 6. Stability of the nonlinear loop: recovery from a tilt (paper Section VIII-B)

Holding the origin from an initial tilt. Recovery time: after it |x|, |y| < 2 cm and |phi| < 0.02 rad for good.

{table(("run", "phi_0 (rad)", "variant", "recovery time", "peak abs phi (rad)", "final x (m)", "final phi (rad)"), rows)}
"""


def errata_items(values, ol, cll, clr):
    """[(item, title, evidence)] from the values and the dicts of the open loop (``ol``), the closed
    linear loop (``cll``) and the closed-loop runs (``clr``)."""
    e8 = ol["erratum_8"]
    good, printed, zero, swapped = cll["corrected"], cll["printed"], cll["phidot_zero"], cll["swapped"]
    sep, peaks = clr["separate_overshoot"], clr["peak_abs_phi"]
    v = values
    items = [
        (1, "Eq. 9: the vertical equation has du1, not du2",
         f"B[vy, u1] = {v['B_vy_u1']['accurate']:.6g} = 1/m, B[vy, u2] = {v['B_vy_u2']['accurate']:.3g} "
         f"(both linearisations)."),
        (2, "H(s) is right as printed",
         f"x/u2 = {v['H_x_u2_gain']['accurate']:.6g}/s^4, y/u1 = "
         f"{v['H_y_u1_gain']['accurate']:.6g}/s^2 (50/9 = {50 / 9:.6g}), y/g = -1/s^2."),
        (3, "Outer x-loop sign (Eq. 17)",
         f"printed sign: closed-loop pole(s) {_unstable(printed.poles, strict=True)} "
         f"in the right half-plane ({printed.stability.verdict}); corrected sign: "
         f"{good.stability.verdict}, max Re = {np.max(good.poles.real):.4g} 1/s."),
        (4, "The attitude gains are a third pair (Kp3, Kd3) = (0.04, 0.008)",
         f"read literally as (Kp2, Kd2) = (2.5, 0.56) the continuous attitude loop gets a pole at "
         f"{cplx(min(swapped.poles, key=lambda z: z.real))} 1/s, far beyond what a 1 ms sampled "
         f"controller can follow: the paper-mode co-simulation with these gains diverges "
         f"(max |phi| = {cll['swapped_peak_abs_phi']:.3g} rad within 2 s); (0.04, 0.008) reproduces the published "
         f"overshoots to 0.01 pp (Section 5)."),
        (5, "phidot_des must be d/dt phi_des",
         f"with phidot_des = 0 the poles {_unstable(zero.poles, strict=True)} are in "
         f"the right half-plane ({zero.stability.verdict})."),
        (6, "The rise times' \"ms\" digits are hundredths of a second, and the definition is not 10-90 %",
         f"linear x: the paper's definition gives {v['linear_x_rise_time_paper']['paper_mode']:.3f} s "
         f"in paper mode, printed \"31.5 ms\" (31.5 hundredths of a second; 31.5 ms would be 10 times "
         f"shorter); the 10-90 % rise time of the same run is "
         f"{v['linear_x_rise_time_10_90']['paper_mode']:.4f} s."),
        (7, "Table III comes from the combined step",
         f"nonlinear x overshoot: combined step (1, 1) {v['nonlinear_x_overshoot']['paper_mode']:.3f} % "
         f"(published 20.83 %), separate x step {sep['x']:.3f} %."),
        (8, "The open-loop figures used u1 = 0, the transfer function assumes u1 = m g",
         f"`paper/open_loop_moment_step`: with u1 = 0 the FMU's max |x| over {e8['t_end']:.2g} s is "
         f"{e8['fmu_max_abs_x']:.3g} m while H(s) gives x({e8['t_end']:.2g} s) = {e8['tf_x_end']:.4g} m; with "
         f"u1 = m g (`report/open_step_u2`) the FMU tilts into x and the comparison is meaningful "
         f"(figures `fig_open_loop_moment_step.png`, `fig_open_step_u2.png`)."),
        (9, "The nonlinear difference is not a small-angle effect",
         f"peak |phi| {peaks['x']:.3f} rad (x step) and {peaks['xy']:.3f} rad "
         f"(combined step), paper mode; accurate x step {clr['peak_abs_phi_x_accurate']:.3f} rad."),
        (10, "The tables used g = 9.81, the paper states 9.8",
         f"linear x overshoot with g = 9.81 (paper mode) {v['linear_x_overshoot']['paper_mode']:.3f} % reproduces "
         f"11.78 %; hover thrust m g = {v['hover_thrust']['paper_mode']:.4f} N vs {v['hover_thrust']['accurate']:.4f} N; "
         f"Table I's unit of g (\"m/s\") is a misprint for m/s^2."),
    ]
    return items


def errata(items, errata_link):
    return f"""## 7. Errata, each with the evidence computed here

Numbering as in the project's errata, [`docs/errata.md`]({errata_link}) (what the paper prints, the
correction and why; 10: the paper-mode gravity). The evidence below is computed by this run.

{table(("item", "erratum", "evidence"), items)}
"""


def _row(what, where, paper, paper_mode, accurate, fmt=".4g", unit=""):
    return (what, where, *(c if isinstance(c, str) else f(c, fmt, unit) for c in (paper, paper_mode, accurate)))


def _summary_rows(v, s):
    pm, acc = s["paper_mode"], s["accurate"]
    rows = [_row(f"{k} ({u})", "Table I", PAPER_VALUES[k], v[f"param_{k}"]["paper_mode"], v[f"param_{k}"]["accurate"])
            for k, u in (("m", "kg"), ("g", "m/s^2"), ("L", "m"), ("J", "kg m^2"))]
    rows += [
        _row("d xdd / d phi (m/s^2/rad)", "Eq. 8, 11", -9.8, pm["dxdd_dphi"], acc["dxdd_dphi"]),
        _row("H x/u2 = -g/(J s^4), gain", "Eq. 14", -39200.0, pm[("x", "u2")], acc[("x", "u2")], ".6g"),
        _row("H y/u1 = 1/(m s^2), gain", "Eq. 14", "50/9 = 5.556", pm[("y", "u1")], acc[("y", "u1")]),
        _row("H y/g, gain", "Eq. 13", -1.0, pm[("y", "g")], acc[("y", "g")]),
        _row("open-loop poles / zeros", "Sec. IV", "all at 0 / none", "all at 0 / none",
             "6 at 0 / none (unstable, Jordan chain 4)"),
        _row("phi reaches pi under u2 = 1 (s)", "Sec. IV", 0.04, f"{pm['pi_time']:.4g} (sqrt(2 pi J / u2))",
             v["phi_pi_crossing_time"]["accurate"]),
        _row("gains Kp1, Kd1, Kp2, Kd2, Kp3, Kd3", "Sec. VI", "7.0, 1.42, 2.5, 0.56, 0.04*, 0.008*",
             "same", "same (* printed as Kp2, Kd2: item 4)"),
    ]
    for (plant, axis), pub in PUBLISHED.items():
        key = f"{plant}_{axis}"
        tab = "Table II" if plant == "linear" else "Table III"
        rows.append(_row(f"{plant} {axis}: overshoot (%)", tab, pub["overshoot"], v[f"{key}_overshoot"]["paper_mode"],
                         v[f"{key}_overshoot"]["accurate"], ".3f"))
        rows.append(_row(f"{plant} {axis}: rise time (s, paper def.)", tab,
                         f"{pub['rise_time_paper']:.3f} s; printed {pub['printed_rise']}",
                         v[f"{key}_rise_time_paper"]["paper_mode"], v[f"{key}_rise_time_paper"]["accurate"], ".3f"))
    return rows


def summary(v, s):
    """Every number of the paper in one table: published, paper mode, accurate (goes first)."""
    def os_ok(plant):
        ok = all(v[f"{plant}_{a}_overshoot"]["paper_mode"] < SPEC_MAX_OVERSHOOT for a in ("x", "y"))
        return f"overshoot {'met' if ok else 'not met'}"

    def spec_ok(plant):
        return "met" if all(v[f"spec_{plant}_{a}"]["accurate"] for a in ("x", "y")) else "not met"

    rows = _summary_rows(v, s) + [
        _row("spec: overshoot < 16 %, wn > 5 rad/s, linear", "Sec. VII", "met", os_ok("linear"), spec_ok("linear")),
        _row("spec, nonlinear", "Sec. VIII", "not met", os_ok("nonlinear"), spec_ok("nonlinear")),
        _row("recovery from phi_i = -0.5 (s)", "Fig. 15", "returns quickly",
             v["recover_phi_-0.5_recovery_time"]["paper_mode"], v["recover_phi_-0.5_recovery_time"]["accurate"], ".3f"),
        _row("recovery from phi_i = 1 (s)", "Fig. 16", "returns quickly",
             v["recover_phi_1_recovery_time"]["paper_mode"], v["recover_phi_1_recovery_time"]["accurate"], ".3f"),
        _row("RL: PPO, 102,400 steps, 8 envs, 0.01 s step, 3 s episodes", "Sec. X", "worse than PD",
             "not regenerated here", "see `quadcosim train` / `rl/` (training is not part of the report)"),
    ]
    return f"""## Every number of the paper

Published value, the project's *paper mode* (the published tables' conventions: Euler 1 ms,
g = 9.81, zero first input) and its *accurate* value (RK4, g = 9.8). Details and evidence in
the sections below.

{table(("quantity", "where in the paper", "published", "paper mode", "accurate"), rows)}
"""


def head(meta, errata_link):
    return f"""# The paper "Analysis and Control of a Planar Quadrotor", regenerated

Generated by `quadcosim report` from the plant FMU (`{meta['fmu']}`, sha256
{meta['fmu_sha256'][:16]}...) with {meta['runs']} co-simulation runs. Read this instead of the paper: every
number of the paper is here beside the project's paper-mode value (the published tables' conventions) and its
accurate value; corrections are listed in Section 7 with the evidence (explained in
[`docs/errata.md`]({errata_link})). Machine-readable values: `values.json`.
"""


def figure_list(figures):
    return "\n".join(f"* `{n}`: {c}\n\n  ![{c}]({n})" for n, c in figures)
