"""The report's numbers: computed from the co-simulation runs and the linear models.

Each function takes the data it needs (the :class:`~analysis.report.runs.Runs`, a linear
model, the values so far), records the reproduced numbers with ``values.set(name, ...)``
(they become ``values.json``) and returns a plain dict of what the figures and the text of
its section need. No formatting and no plotting here.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.pd_law import PAPER_GAINS, PDLaw
from cosim.metrics import compute_metrics
from fmu_plant.core.params import PlantParams
from fmu_plant.dynamics import STATE_NAMES, dynamics
from fmu_plant.paper import PAPER_VALUES, PUBLISHED

from ..closed_loop import SPEC_MAX_OVERSHOOT, SPEC_MIN_WN, analyse_closed_loop, closed_loop
from ..compare import amplitude_error, crossing_time, linear_response, pi_crossing_time, tf_response
from ..linearize import analytic_linearization, directional_linearization, fmu_linearization
from ..lti import analyse_open_loop
from .runs import FAILURE_RUN, FIGURE_RUNS, OPEN_LOOP_RUNS, RECOVERY_RUNS, SWEEP_AMPLITUDES, TABLE_RUNS

#: tolerances of the reproduction (the co-simulation issue's): overshoot in percentage
#: points, the paper's rise time in seconds
TOLERANCE = {"overshoot": 0.05, "rise_time_paper": 0.002}
#: coefficients of the FMU-linearisation transfer functions below this fraction of the
#: largest are finite-difference noise (the black-box A, B are accurate to ~1e-8)
FMU_COEFF_RTOL = 1e-9
#: the gains of the paper's Eq. 13-14 (the entries that are not zero)
PAPER_H_GAINS = {("x", "u2"): -39200.0, ("y", "u1"): 50 / 9, ("y", "g"): -1.0}
#: the paper's "0.04 seconds" for phi to pass pi under u2 = 1 N m (Section IV)
PAPER_PI_TIME = 0.04


class Values(dict):
    """name -> {paper, paper_mode, accurate, unit, ...}: the content of values.json."""

    def set(self, key, **kw):
        self.setdefault(key, {}).update(kw)


def _signals(result, names):
    return {n: np.asarray(result[n]) for n in names if n in result}


def _dc_gain(g):
    return float(g.num[0][0][-1] / g.den[0][0][0])


def parameters(values: Values):
    """Table I: the paper's, paper-mode and accurate plant parameters."""
    p, pm = PlantParams(), PlantParams.paper_mode()
    for k in "mgLJ":
        values.set(f"param_{k}", paper=PAPER_VALUES[k], paper_mode=getattr(pm, k), accurate=getattr(p, k), unit="SI")
    values.set("hover_thrust", paper_mode=pm.hover_thrust, accurate=p.hover_thrust, unit="N", note="m g; erratum 10")
    return {"accurate": p, "paper_mode": pm}


def linear_model(values: Values, fmu_path):
    """Linearisation three ways (generated Jacobians, FMU black box, the native FMU's directional
    derivatives) and the open-loop analysis."""
    from fmu_plant.build import ensure_fmu

    p = PlantParams()
    a = analytic_linearization(p)
    f = fmu_linearization(fmu_path, p)
    dd = directional_linearization(ensure_fmu("native"), p)
    diff = max(float(np.max(np.abs(getattr(f, M) - getattr(a, M)))) for M in "ABCD")
    diff_dd = max(float(np.max(np.abs(getattr(dd, M) - getattr(a, M)))) for M in "ABCD")
    values.set("linearisation_directional_max_abs_difference", accurate=diff_dd, unit="-",
               note="native FMU's directional derivatives vs generated Jacobians")
    ol = analyse_open_loop(a)
    ol_f = analyse_open_loop(f, coeff_rtol=FMU_COEFF_RTOL)
    values.set("linearisation_max_abs_difference", accurate=diff, unit="-", note="FMU black box vs generated Jacobians")
    for key, g in ol.tf.items():
        if np.any(g.num[0][0]):
            values.set(f"H_{key[0]}_{key[1]}_gain", paper=PAPER_H_GAINS[key], accurate=_dc_gain(g), unit="-",
                       order=len(g.den[0][0]) - 1)
    values.set("open_loop_stable", accurate=bool(ol.stability.stable), paper=False, unit="-")
    vy = a.states.index("vy")
    values.set("B_vy_u1", accurate=float(a.B[vy, 0]), unit="1/kg", note="erratum 1: Eq. 9 prints du2 here")
    values.set("B_vy_u2", accurate=float(a.B[vy, 1]), unit="1/(kg m)", note="erratum 1")
    return {"params": p, "model": a, "analysis": ol, "analysis_fmu": ol_f, "max_difference": diff,
            "max_difference_directional": diff_dd,
            "AB": np.hstack([a.A, a.B]) + 0.0}  # + 0.0: no "-0"


def open_loop(values: Values, runs, model):
    """The FMU and H(s) on the recorded inputs of each open-loop run."""
    ol = analyse_open_loop(model)
    u0 = {"u1": model.u0[0], "u2": model.u0[1]}
    curves, rows = [], []
    for name, title, caption in OPEN_LOOP_RUNS:
        sc, r = runs.run(name)
        t = np.asarray(r.time)
        ins = _signals(r, ("u1", "u2"))
        stem = name.split("/")[-1]
        curve = {"stem": stem, "title": title, "caption": caption, "t": t, "fmu": {}, "tf": {}}
        for o in ("x", "y"):
            y_tf = tf_response(ol.tf, o, t, ins, u0=u0)
            err = float(np.max(np.abs(np.asarray(r[o]) - y_tf)))
            scale = float(max(np.max(np.abs(r[o])), np.max(np.abs(y_tf)), 1e-300))
            rows.append({"run": name, "output": o, "fmu_final": float(r[o][-1]), "tf_final": float(y_tf[-1]),
                         "rel_error": err / scale})
            values.set(f"open_loop_{stem}_{o}_final", accurate=float(r[o][-1]), linear=float(y_tf[-1]), unit="m")
            curve["fmu"][o], curve["tf"][o] = np.asarray(r[o]), y_tf
        curves.append(curve)
    moment = next(c for c in curves if c["stem"] == "open_loop_moment_step")
    evidence = {"t_end": float(moment["t"][-1]), "fmu_max_abs_x": float(np.max(np.abs(moment["fmu"]["x"]))),
                "tf_x_end": float(moment["tf"]["x"][-1])}
    return {"curves": curves, "rows": rows, "erratum_8": evidence}


def _xdd(model_state, t, r, ins, p):
    """xdd from the one dynamics function on the recorded states and inputs, and from the linear model."""
    states = np.column_stack([np.asarray(r[n], float) for n in STATE_NAMES])
    true = np.array([dynamics(tk, s, (a, b), p)[3] for tk, s, a, b in zip(t, states, ins["u1"], ins["u2"])])
    lin = model_state.A[model_state.states.index("vx")] @ (states - model_state.x0).T
    return true, lin


def linear_failure(values: Values, runs, model_state):
    """Where the linear model stops being valid: x and angle under u2 = 1, amplitude sweep."""
    p = PlantParams()
    sc, r = runs.run(FAILURE_RUN)
    t = np.asarray(r.time)
    ins = _signals(r, ("u1", "u2"))
    lin = linear_response(model_state, t, ins)
    tc = crossing_time(t, r["phi"], math.pi)
    tc_theory = pi_crossing_time(float(ins["u2"][0]), p.J)
    xdd, xdd_lin = _xdd(model_state, t, r, ins, p)
    values.set("phi_pi_crossing_time", paper=PAPER_PI_TIME, accurate=tc, theory=tc_theory, unit="s",
               note="u2 = 1 N m from hover; theory sqrt(2 pi J / u2)")
    errs = []
    for a in SWEEP_AMPLITUDES:
        sc_a, r_a = runs.run(FAILURE_RUN, extra={"controller.inputs.u2.value": float(a)},
                             key=(FAILURE_RUN, "amplitude", a))
        errs.append(amplitude_error(model_state, a, np.asarray(r_a.time), _signals(r_a, ("u1", "u2")),
                                    _signals(r_a, model_state.states)))
    small = errs[0]
    values.set("amplitude_error_small", accurate=small.rel_error_x, theory=small.predicted, unit="-",
               note=f"u2 = {small.amplitude:g} N m, 0.1 s")
    values.set("amplitude_error_large", accurate=errs[-1].rel_error_x, unit="-", note="u2 = 1 N m, 0.1 s")
    return {"t": t, "x": np.asarray(r["x"]), "x_lin": lin["x"], "phi": np.asarray(r["phi"]), "phi_lin": lin["phi"],
            "pi_time": tc, "pi_time_theory": tc_theory, "xdd": xdd, "xdd_lin": xdd_lin, "g": p.g, "sweep": errs}


def closed_loop_linear(values: Values, runs, model):
    """Closed-loop poles, wn, zeta, step_info; the printed sign, phidot_des = 0, swapped gains."""
    p = model.params
    good = analyse_closed_loop(model)
    printed = analyse_closed_loop(model, law=PDLaw(**PAPER_GAINS, m=p.m, g=p.g, x_loop_sign="printed"))
    zero = analyse_closed_loop(model, phidot="zero")
    swapped = analyse_closed_loop(model, law=PDLaw(**{**PAPER_GAINS, "kp3": PAPER_GAINS["kp2"],
                                                      "kd3": PAPER_GAINS["kd2"]}, m=p.m, g=p.g))
    si = good.step_info
    for axis in ("x", "y"):
        values.set(f"linear_continuous_{axis}_overshoot", accurate=si[axis]["Overshoot"], unit="%",
                   paper=PUBLISHED[("linear", axis)]["overshoot"])
        values.set(f"linear_continuous_{axis}_rise_10_90", accurate=si[axis]["RiseTime"], unit="s")
        values.set(f"linear_continuous_{axis}_settling_2pct", accurate=si[axis]["SettlingTime"], unit="s")
    values.set("closed_loop_stable_corrected", accurate=good.stable, unit="-")
    values.set("closed_loop_max_real_pole_printed_sign", accurate=float(np.max(printed.poles.real)), unit="1/s")
    values.set("closed_loop_max_real_pole_phidot_zero", accurate=float(np.max(zero.poles.real)), unit="1/s")
    values.set("closed_loop_max_real_pole_corrected", accurate=float(np.max(good.poles.real)), unit="1/s")
    values.set("closed_loop_min_real_pole_attitude_kp2_kd2", accurate=float(np.min(swapped.poles.real)), unit="1/s",
               note="erratum 4: the attitude gains read as (Kp2, Kd2)")
    values.set("closed_loop_min_wn", accurate=float(np.min(good.wn)), unit="rad/s", spec=f"> {SPEC_MIN_WN}")
    cl = closed_loop(model)
    dc = {axis: float(np.asarray(good.T[axis](0)).real) for axis in ("x", "y")}
    # erratum 4: the attitude gains read as (Kp2, Kd2) in a paper-mode co-simulation
    sc4, r4 = runs.run("paper/table2_x_linear",
                       extra={"controller.gains": {"kp_phi": PAPER_GAINS["kp2"], "kd_phi": PAPER_GAINS["kd2"]},
                              "duration": 2.0}, key=("paper/table2_x_linear", "attitude_gains_kp2_kd2"))
    peak4 = float(np.max(np.abs(r4["phi"])))
    values.set("attitude_gains_kp2_kd2_peak_abs_phi", paper_mode=peak4, unit="rad", note="2 s, linear plant")
    return {"corrected": good, "printed": printed, "phidot_zero": zero, "swapped": swapped, "nstates": cl.nstates,
            "dc_gain": dc, "swapped_peak_abs_phi": peak4}


def _metrics(runs, name, variant=None):
    sc, r = runs.run(name, variant)
    return compute_metrics(r, sc), r


def wn_estimate(t, v, r_set, os_pct):
    """Equivalent second-order natural frequency from overshoot and peak time."""
    if os_pct is None or os_pct <= 0:
        return None
    tp = float(np.asarray(t)[int(np.argmax((np.asarray(v) - r_set) * np.sign(r_set)))])
    ln = math.log(os_pct / 100.0)
    zeta = -ln / math.sqrt(math.pi**2 + ln**2)
    return math.pi / (tp * math.sqrt(1 - zeta**2))


def closed_loop_curves(runs):
    """The closed-loop step figures' curves: name -> (setpoint, [(plant, mode, t, x, y, phi)])."""
    out = {}
    for fig_name, spec in FIGURE_RUNS.items():
        curves = []
        for (plant, mode), (name, variant) in spec.items():
            sc, r = runs.run(name, variant)
            curves.append((plant, mode, np.asarray(r.time), r["x"], r["y"], r["phi"]))
        out[fig_name] = ((sc.setpoint.x, sc.setpoint.y), curves)
    return out


def _table_row(values: Values, runs, plant, axis, pub, lin_analysis):
    spec = TABLE_RUNS[(plant, axis)]
    mp, _ = _metrics(runs, *spec["paper_mode"])
    ma, ra = _metrics(runs, *spec["accurate"])
    key = f"{plant}_{axis}"
    which = {"run_paper_mode": spec["paper_mode"][0], "run_accurate": spec["accurate"][0]}
    values.set(f"{key}_overshoot", paper=pub["overshoot"], paper_mode=mp[axis]["overshoot"],
               accurate=ma[axis]["overshoot"], unit="%", tolerance=TOLERANCE["overshoot"], **which)
    values.set(f"{key}_rise_time_paper", paper=pub["rise_time_paper"], paper_mode=mp[axis]["rise_time_paper"],
               accurate=ma[axis]["rise_time_paper"], unit="s", tolerance=TOLERANCE["rise_time_paper"],
               printed=pub["printed_rise"], **which)
    values.set(f"{key}_rise_time_10_90", paper_mode=mp[axis]["rise_time_10_90"],
               accurate=ma[axis]["rise_time_10_90"], unit="s", **which)
    values.set(f"{key}_settling_2pct", paper_mode=mp[axis]["settling_time_2pct"],
               accurate=ma[axis]["settling_time_2pct"], unit="s", **which)
    os_a = ma[axis]["overshoot"]
    if plant == "linear":
        wn, wn_how = float(np.min(lin_analysis.wn)), "min closed-loop |pole|"
    else:
        wn = wn_estimate(ra.time, ra[axis], ma[axis]["setpoint"], os_a)
        wn_how = "2nd-order estimate from overshoot and peak time"
    ok = os_a is not None and os_a < SPEC_MAX_OVERSHOOT and wn is not None and wn > SPEC_MIN_WN
    values.set(f"spec_{key}", accurate=bool(ok), overshoot=os_a, wn=wn, unit="-")
    return {"plant": plant, "axis": axis, "runs": (spec["paper_mode"][0], spec["accurate"][0]), "published": pub,
            "paper_mode": mp[axis], "accurate": ma[axis], "wn": wn, "wn_how": wn_how, "spec_met": ok}


def closed_loop_runs(values: Values, runs, lin_analysis):
    """Tables II and III (paper mode and accurate), the specification, the separate steps and tilts."""
    table = [_table_row(values, runs, plant, axis, pub, lin_analysis) for (plant, axis), pub in PUBLISHED.items()]
    # the separate nonlinear steps in paper mode (not what Table III shows), peak tilts
    sep = {axis: _metrics(runs, f"paper/step_{axis}", "paper")[0][axis]["overshoot"] for axis in ("x", "y")}
    peaks = {"x": _metrics(runs, "paper/step_x", "paper")[0]["peak_abs_phi"],
             "xy": _metrics(runs, "paper/table3_xy_nonlinear")[0]["peak_abs_phi"]}
    peak_acc = _metrics(runs, "paper/step_x")[0]["peak_abs_phi"]
    values.set("nonlinear_x_only_overshoot", paper_mode=sep["x"], unit="%", note="separate x step, not Table III")
    values.set("nonlinear_y_only_overshoot", paper_mode=sep["y"], unit="%", note="separate y step, not Table III")
    values.set("peak_abs_phi_step_x", paper_mode=peaks["x"], accurate=peak_acc, unit="rad")
    values.set("peak_abs_phi_step_xy", paper_mode=peaks["xy"], unit="rad")
    lin_xy = _metrics(runs, "paper/step_xy_linear", "paper")[0]
    # the overrides reproduce the explicit paper-mode file exactly
    derived = _metrics(runs, "paper/step_x_linear", "paper")[0]["x"]["overshoot"]
    values.set("paper_mode_overrides_consistency", paper_mode=derived,
               accurate=values["linear_x_overshoot"]["paper_mode"], unit="%",
               note="paper/step_x_linear + overrides vs paper/table2_x_linear")
    return {"table": table, "separate_overshoot": sep, "peak_abs_phi": peaks, "peak_abs_phi_x_accurate": peak_acc,
            "linear_xy_overshoot": {a: lin_xy[a]["overshoot"] for a in ("x", "y")}}


def recovery(values: Values, runs):
    """Recovery from an initial tilt, accurate and paper mode."""
    out = []
    for name, phi0, fig_no in RECOVERY_RUNS:
        stem = name.split("/")[-1]
        variants = []
        for variant in ("accurate", "paper"):
            sc, r = runs.run(name, None if variant == "accurate" else "paper")
            m = compute_metrics(r, sc)
            variants.append({"variant": variant, "t": np.asarray(r.time), "x": r["x"], "y": r["y"], "phi": r["phi"],
                             "metrics": m})
            values.set(f"{stem}_recovery_time", **{"paper_mode" if variant == "paper" else "accurate":
                                                   m.get("recovery_time")}, unit="s")
        out.append({"run": name, "stem": stem, "phi0": phi0, "paper_figure": fig_no, "variants": variants})
    return out


def summary():
    """The open-loop gains and the pi-crossing time in paper mode and accurate (for the summary table)."""
    pm_params = PlantParams.paper_mode()
    out = {}
    for mode, params in (("paper_mode", pm_params), ("accurate", PlantParams())):
        m = analytic_linearization(params)
        ol = analyse_open_loop(m)
        out[mode] = {"dxdd_dphi": float(m.A[3, 2]), **{k: _dc_gain(ol.tf[k]) for k in PAPER_H_GAINS}}
    out["paper_mode"]["pi_time"] = pi_crossing_time(1.0, pm_params.J)
    return out
