"""Step-response and effort metrics, computed from a recorded Result (never by re-running).

Conventions, for a response v(t) stepping from v0 (its value at the step time) to the
setpoint r (for x and y the final x_des / y_des, the step time the last change of the
setpoint; for any other recorded signal the final value, from the start of the record):

* ``overshoot`` (%): 100 max((v - r) s) / |r - v0| with s = sign(r - v0); for a step from
  0 this is the paper's (max - r) / r.
* ``rise_time_10_90`` (s): from the first time v has covered 10 % of the step to the first
  time it has covered 90 % (linear interpolation between samples).
* ``rise_time_paper`` (s): the paper's own definition (ERRATA item 6): the time between the
  LAST samples where the normalised response, rounded to 0.1, equals 0.1 and 0.9
  (effectively t(0.95) - t(0.15)); not a standard rise time, named as such.
* ``settling_time_2pct`` (s, from the step): the time after which |v - r| stays within 2 %
  of |r - v0| (None if it never does within the record).
* ``steady_state_error``: r - v at the end of the record.
* ``peak_abs_phi`` (rad): max |phi|.
* ``control_effort``: integral of (u1 - m g)^2 dt (N^2 s) and of u2^2 dt (N^2 m^2 s).
* ``recovery_time`` (s): the time after which |x - x_des|, |y - y_des| and |phi| all stay
  within the tolerances (2 cm, 2 cm, 0.02 rad by default), None if never.
"""

from __future__ import annotations

import math

import numpy as np

from fmu_plant.dynamics import STATE_NAMES

STATE_SIGNALS = STATE_NAMES  # (the schema's names, without importing pydantic here)

STEP_METRICS = ("overshoot", "rise_time_10_90", "rise_time_paper", "settling_time_2pct", "steady_state_error")


def _none_if_nan(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


def normalized(v, v0, r):
    """(v - v0) / (r - v0): 0 at the start of the step, 1 at the setpoint."""
    return (np.asarray(v, dtype=float) - v0) / (r - v0)


def overshoot(t, v, r, v0=0.0) -> float:
    """Peak overshoot in percent of the step size (0 when the response never passes r)."""
    return _overshoot(normalized(v, v0, r))


def _overshoot(z) -> float:
    return float(max(0.0, (z.max() - 1.0) * 100.0))


def _first_crossing(t, z, level):
    above = z >= level
    if above.size == 0:
        return None
    i = int(above.argmax())  # the first True (0 when there is none: checked below)
    if not above[i]:
        return None
    if i == 0:
        return float(t[0])
    z0, z1 = z[i - 1], z[i]
    return float(t[i - 1] + (level - z0) / (z1 - z0) * (t[i] - t[i - 1]))


def rise_time_10_90(t, v, r, v0=0.0):
    return _rise_time_10_90(t, normalized(v, v0, r))


def _rise_time_10_90(t, z):
    a, b = _first_crossing(t, z, 0.1), _first_crossing(t, z, 0.9)
    return None if a is None or b is None else b - a


def rise_time_paper(t, v, r, v0=0.0):
    """ERRATA item 6: t(last sample with round(z, 1) == 0.9) - t(last with round(z, 1) == 0.1)."""
    return _rise_time_paper(t, normalized(v, v0, r))


def _last_true(mask):
    """Index of the last True of a boolean array (None if there is none)."""
    if mask.size == 0:
        return None
    j = mask.size - 1 - int(mask[::-1].argmax())
    return j if mask[j] else None


def _rise_time_paper(t, z):
    # round(z, 1) is rint(10 z) / 10 (numpy's own definition), and of those values only 1/10 is within
    # isclose's tolerance of 0.1 (the next ones are 0.1 away): round(z, 1) == 0.1 exactly when rint(10 z) == 1
    tenths = np.rint(z * 10.0)
    i1, i9 = _last_true(tenths == 1.0), _last_true(tenths == 9.0)
    if i1 is None or i9 is None:
        return None
    return float(t[i9] - t[i1])


def settling_time(t, v, r, v0=0.0, band=0.02, t_step=None):
    """Time from the step after which |v - r| <= band |r - v0| for the rest of the record."""
    t = np.asarray(t, dtype=float)
    err = np.abs(np.asarray(v, dtype=float) - r)
    outside = np.nonzero(err > band * abs(r - v0))[0]
    t_step = t[0] if t_step is None else t_step
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == len(t) - 1:
        return None
    return float(t[last + 1] - t_step)


def staying_within(t, deviations, tolerances):
    """First time after which every |deviation| stays within its tolerance (None if never)."""
    t = np.asarray(t, dtype=float)
    bad = np.zeros(t.shape, dtype=bool)
    for d, tol in zip(deviations, tolerances):
        bad |= np.abs(np.asarray(d, dtype=float)) > tol
    outside = np.nonzero(bad)[0]
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    return None if last == len(t) - 1 else float(t[last + 1])


def integral_square(t, u, offset=0.0, dt=None) -> float:
    """The trapezoidal integral of (u - offset)^2 over t; ``dt``: ``np.diff(t)`` if already computed (the
    same operations as ``np.trapezoid(y, t)``, in its order: the same double)."""
    if len(t) <= 1:
        return 0.0
    d = np.asarray(u, dtype=float) - offset
    dt = np.diff(np.asarray(t, dtype=float)) if dt is None else dt
    with np.errstate(over="ignore", invalid="ignore"):
        y = d * d
        return float((dt * (y[1:] + y[:-1]) / 2.0).sum())


def _finite_or_none(obj):
    """Replace non-finite floats (a diverged run) by None so the metrics stay valid JSON."""
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def step_metrics(t, v, r, v0, t_step=0.0, kernels=None) -> dict:
    """Every step metric of one response (a dict of floats or None); ``kernels``: the C passes
    (:func:`cosim.native_metrics.kernels`, the same doubles) or None (numpy)."""
    if abs(r - v0) < 1e-12:
        return {"setpoint": r, "initial": v0, "step_time": t_step, "overshoot": None, "rise_time_10_90": None,
                "rise_time_paper": None, "settling_time_2pct": None, "steady_state_error": float(r - v[-1]),
                "note": "no step (setpoint equals the initial value)"}
    if kernels is not None and len(v):
        return _step_metrics_native(t, v, float(r), float(v0), t_step, kernels)
    z = normalized(v, v0, r)  # once for the three metrics of the normalised response
    return {
        "setpoint": float(r), "initial": float(v0), "step_time": float(t_step),
        "overshoot": _overshoot(z),
        "rise_time_10_90": _none_if_nan(_rise_time_10_90(t, z)),
        "rise_time_paper": _none_if_nan(_rise_time_paper(t, z)),
        "settling_time_2pct": _none_if_nan(settling_time(t, v, r, v0, 0.02, t_step)),
        "steady_state_error": float(r - v[-1]),
    }


def _step_metrics_native(t, v, r, v0, t_step, kernels) -> dict:
    """:func:`step_metrics` from the indices and the maximum one C pass gives (:meth:`Kernels.step`): each
    metric as its numpy definition computes it (the crossings interpolated here on the same doubles)."""
    d = r - v0
    zmax, i10, i90, i1, i9, out = kernels.step(v, v0, r, 0.02 * abs(d))

    def crossing(i, level):  # _first_crossing's interpolation, z[i] = (v[i] - v0) / d as normalized() has it
        if i < 0:
            return None
        if i == 0:
            return float(t[0])
        z0, z1 = (v[i - 1] - v0) / d, (v[i] - v0) / d
        return float(t[i - 1] + (level - z0) / (z1 - z0) * (t[i] - t[i - 1]))

    a, b = crossing(i10, 0.1), crossing(i90, 0.9)
    n = len(v)
    settling = 0.0 if out < 0 else None if out == n - 1 else float(t[out + 1] - t_step)
    return {
        "setpoint": float(r), "initial": float(v0), "step_time": float(t_step),
        "overshoot": float(max(0.0, (zmax - 1.0) * 100.0)),
        "rise_time_10_90": _none_if_nan(None if a is None or b is None else b - a),
        "rise_time_paper": _none_if_nan(None if i1 < 0 or i9 < 0 else float(t[i9] - t[i1])),
        "settling_time_2pct": _none_if_nan(settling),
        "steady_state_error": float(r - v[-1]),
    }


def _last_change(t, sp):
    """Index of the last change of a setpoint column (0 if constant)."""
    d = np.nonzero(np.diff(sp) != 0.0)[0]
    return 0 if d.size == 0 else int(d[-1] + 1)


def compute_metrics(result, scenario=None, kernels=None) -> dict:
    """The metrics a scenario asks for, from its recorded result.

    Step metrics of x and y are taken over the segment after the last change of their
    setpoint (x_des, y_des), from the value at that time to the final setpoint. ``kernels``: the array
    passes in C (:func:`cosim.native_metrics.kernels`: a sweep's points), the same numbers as numpy's.
    """
    wanted = None
    signals = None
    tol = {"x": 0.02, "y": 0.02, "phi": 0.02}
    hover = None
    if scenario is not None:
        wanted = scenario.metrics.wanted
        signals = scenario.metrics.signals
        rt = scenario.metrics.recovery_tolerance
        tol = {"x": rt.x, "y": rt.y, "phi": rt.phi}
        hover = scenario.plant_params().hover_thrust
    if hover is None:
        hover = result.metadata.get("hover_thrust")
    if hover is None:
        raise ValueError("compute_metrics: give the scenario (the result's metadata has no hover_thrust)")
    wanted = set(wanted) if wanted is not None else None

    def want(name):
        return wanted is None or name in wanted

    t = result.time
    out: dict = {"complete": result.complete}
    if signals is None:
        signals = [s for s in ("x", "y") if f"{s}_des" in result]
    step_names = [m for m in STEP_METRICS if want(m)]
    if step_names:
        for s in signals:
            if s not in result:
                out[s] = {"note": f"signal {s} was not recorded"}
                continue
            if f"{s}_des" in result:
                sp = result[f"{s}_des"]
                i = _last_change(t, sp) if kernels is None or not len(sp) else kernels.last_change(sp)
                m = step_metrics(t[i:], result[s][i:], float(sp[-1]), float(result[s][i]), float(t[i]), kernels)
            else:  # no setpoint: the response from its start to its final value (as step_info does)
                v = result[s]
                m = step_metrics(t, v, float(v[-1]), float(v[0]), float(t[0]))
                m["note"] = "no setpoint signal: target is the final value"
            out[s] = {k: v for k, v in m.items() if k in step_names or k in ("setpoint", "initial", "step_time", "note")}
    if want("peak_abs_phi") and "phi" in result:
        phi = result["phi"]
        out["peak_abs_phi"] = float(np.max(np.abs(phi))) if kernels is None or not len(phi) else kernels.max_abs(phi)
    if want("control_effort") and "u1" in result and "u2" in result:
        if kernels is not None and len(t) > 1:  # (the terms in C, numpy's sum)
            out["control_effort"] = {"u1_dev_hover_sq_integral": kernels.integral_square(t, result["u1"], hover),
                                     "u2_sq_integral": kernels.integral_square(t, result["u2"], 0.0)}
        else:
            dt = np.diff(t) if len(t) > 1 else None  # (once for both)
            out["control_effort"] = {"u1_dev_hover_sq_integral": integral_square(t, result["u1"], hover, dt),
                                     "u2_sq_integral": integral_square(t, result["u2"], 0.0, dt)}
    if want("recovery_time") and all(s in result for s in ("x", "y", "phi")):
        xd = result["x_des"] if "x_des" in result else 0.0
        yd = result["y_des"] if "y_des" in result else 0.0
        tols = [tol["x"], tol["y"], tol["phi"]]
        if kernels is None or not len(t):
            out["recovery_time"] = staying_within(t, [result["x"] - xd, result["y"] - yd, result["phi"]], tols)
        else:  # (staying_within's rule on the last index outside)
            last = kernels.outside(result["x"], xd, result["y"], yd, result["phi"], tols)
            out["recovery_time"] = float(t[0]) if last < 0 else None if last == len(t) - 1 else float(t[last + 1])
        out["recovery_tolerance"] = tol
    if want("final_state"):
        out["final_state"] = {s: float(result[s][-1]) for s in STATE_SIGNALS if s in result}
    return _finite_or_none(out)


def system_metrics(result, system) -> dict:
    """The step metrics a system asks for (``system.metrics``, :class:`cosim.system.model.MetricSpec`), by
    signal: against a number (the step from the signal's first value), a reference signal (its final value,
    the segment after its last change, as ``x`` against ``x_des``) or the signal's own final value."""
    t = result.time
    out: dict = {"complete": result.complete}
    for spec in system.metrics:
        names = [m for m in STEP_METRICS if spec.wanted is None or m in spec.wanted]
        if spec.signal not in result or len(t) == 0:
            out[spec.signal] = {"note": f"signal {spec.signal} was not recorded"}
            continue
        v = result[spec.signal]
        ref = spec.reference
        if isinstance(ref, str):
            sp = result[ref]
            i = _last_change(t, sp)
            m = step_metrics(t[i:], v[i:], float(sp[-1]), float(v[i]), float(t[i]))
        elif ref is not None:
            m = step_metrics(t, v, float(ref), float(v[0]), float(t[0]))
        else:
            m = step_metrics(t, v, float(v[-1]), float(v[0]), float(t[0]))
            m["note"] = "no reference: target is the final value"
        out[spec.signal] = {k: x for k, x in m.items() if k in names or k in ("setpoint", "initial", "step_time", "note")}
    return _finite_or_none(out)


def _shown(v, fmt: str) -> str:
    """A metric in the table: a number formatted, anything else (None: not finite, missing) as '-'."""
    return f"{v:{fmt}}" if isinstance(v, (int, float)) and not isinstance(v, bool) else "-"


def metrics_table(metrics: dict) -> str:
    """A plain-text table of the metrics (printed by ``quadcosim run``); a value that is not a finite
    number (``None`` in metrics.json: a diverged run) is shown as '-'."""
    lines = []
    rows = []
    for s in ("x", "y", *(k for k in metrics if "." in k)):
        m = metrics.get(s)
        if isinstance(m, dict) and "overshoot" in m or (isinstance(m, dict) and "steady_state_error" in m):
            rows.append((s, m))
    if rows:
        head = ("signal", "setpoint", "overshoot %", "rise 10-90 s", "rise (paper) s", "settle 2% s", "ss error")
        lines.append("  ".join(f"{h:>14}" for h in head))

        f = _shown

        for s, m in rows:
            vals = (s, f(m.get("setpoint"), ".4g"), f(m.get("overshoot"), ".3f"), f(m.get("rise_time_10_90"), ".4f"),
                    f(m.get("rise_time_paper"), ".4f"), f(m.get("settling_time_2pct"), ".4f"),
                    f(m.get("steady_state_error"), ".3e"))
            lines.append("  ".join(f"{v:>14}" for v in vals))
    if "peak_abs_phi" in metrics:
        lines.append(f"peak |phi|: {_shown(metrics['peak_abs_phi'], '.4f')} rad")
    if "recovery_time" in metrics:
        rt = metrics["recovery_time"]
        lines.append("recovery time: " + (f"{_shown(rt, '.4f')} s" if rt is not None else "not recovered"))
    if "control_effort" in metrics:
        ce = metrics["control_effort"]
        lines.append(f"control effort: int (u1 - mg)^2 dt = {_shown(ce.get('u1_dev_hover_sq_integral'), '.4g')} N^2 s, "
                     f"int u2^2 dt = {_shown(ce.get('u2_sq_integral'), '.4g')} N^2 m^2 s")
    if not metrics.get("complete", True):
        lines.append("RESULT INCOMPLETE")
    return "\n".join(lines)
