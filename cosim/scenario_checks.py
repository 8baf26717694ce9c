"""Cross-key checks of a scenario, on the raw mapping (so they are reported together with
the structural problems the schema finds).

Each check looks only at values that are themselves valid (a wrong type is the schema's
message, not a second one here) and returns ``key.path: message`` strings: steps that are
not multiples of the communication step, key combinations that do not fit the plant or
controller type, setpoint forms, source time ranges, missing files and unknown signal names.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from controllers.policy import PolicyFormatError, load_policy
from controllers.sources import Table, table_file
from fmikit.errors import ScenarioError
from fmu_plant.core.integrators import MAX_SUBSTEPS as INTEGRATOR_MAX_SUBSTEPS

from .controller_kinds import extra_outputs, setpoint_kinds
from .schema import (
    ACTUATOR_SIGNALS,
    DISTURBANCE_SIGNALS,
    PLANT_INPUT_SIGNALS,
    SETPOINT_SIGNALS,
    STATE_SIGNALS,
)

#: the most communication steps of one run (about 35 us each on the linear plant, more on an FMU)
MAX_STEPS = 10_000_000
#: the most values one run records (rows x columns, the time column included)
MAX_RECORDED_VALUES = 10_000_000
#: the memory one recorded value takes while a run records and saves it (measured: about 60 bytes,
#: Python floats in lists, then the columns); used to say what a refused scenario would take
BYTES_PER_RECORDED_VALUE = 60
#: the most plant sub-steps in one communication step: the plant FMUs' own cap
#: (fmu_plant.core.integrators.MAX_SUBSTEPS, QC_MAX_SUBSTEPS in the native FMU), checked up front
MAX_SUBSTEPS_PER_STEP = INTEGRATOR_MAX_SUBSTEPS
#: the most plant sub-steps of one run (duration / max_substep)
MAX_SUBSTEPS = 1_000_000_000


def ratio(value: float, step: float) -> int:
    """How many ``step`` make ``value`` (at least 1)."""
    return max(1, int(round(value / step)))


def is_multiple(value: float, step: float) -> bool:
    q = value / step
    if not math.isfinite(q):  # 1e305 / 1e-3: not a multiple we can check (and far beyond MAX_STEPS)
        return False
    k = round(q)
    return k >= 1 and abs(k * step - value) <= 1e-9 * max(abs(value), step)


def _isnum(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive(v):
    return v if _isnum(v) and v > 0 else None


def _get(raw, *keys):
    node = raw
    for k in keys:
        if not isinstance(node, Mapping) or k not in node:
            return None
        node = node[k]
    return node


def _resolve(base_dir: Path, file: str) -> Path:
    p = Path(file)
    return p if p.is_absolute() else base_dir / p


def _step_problems(raw) -> list[str]:
    h, duration = _positive(raw.get("communication_step", 1e-3)), _positive(raw.get("duration"))
    if h is None:
        return []
    problems = []
    if duration is not None and duration / h <= MAX_STEPS and not is_multiple(duration, h):
        problems.append(f"duration: {duration!r} s is not a multiple of communication_step {h!r} s")
    for path in (("controller", "sample_period"), ("output", "record_interval")):
        v = _positive(_get(raw, *path))
        if v is not None and not is_multiple(v, h):
            problems.append(f"{'.'.join(path)}: {v!r} s is not a multiple of communication_step {h!r} s")
    return problems


def _size(n_bytes: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes / 1e3:.3g} kB"


def _work_problems(raw) -> list[str]:
    """The number of steps, recorded values and plant sub-steps against the limits above."""
    h, duration = _positive(raw.get("communication_step", 1e-3)), _positive(raw.get("duration"))
    if h is None or duration is None:
        return []
    problems = []
    steps = duration / h
    if steps > MAX_STEPS:
        problems.append(f"duration: {duration!r} s / communication_step {h!r} s is {steps:.3g} steps, above the "
                        f"limit of {MAX_STEPS} steps per run")
    interval = _positive(_get(raw, "output", "record_interval")) or h
    signals = _get(raw, "output", "signals")
    columns = 1 + (len(signals) if isinstance(signals, list) else len(known_signals(raw)))
    values = (duration / max(interval, h) + 1) * columns
    if values > MAX_RECORDED_VALUES:
        problems.append(f"output.record_interval: recording {columns} columns every {max(interval, h)!r} s for "
                        f"duration {duration!r} s is {values:.3g} values (about "
                        f"{_size(values * BYTES_PER_RECORDED_VALUE)} of memory), above the limit of "
                        f"{MAX_RECORDED_VALUES} values: record less often (output.record_interval) or fewer "
                        "signals (output.signals)")
    plant = raw.get("plant") if isinstance(raw.get("plant"), Mapping) else {}
    sub = _positive(plant.get("max_substep", 1e-3))
    if sub is not None and not (plant.get("kind") == "linear" and plant.get("linear_method", "exact") == "exact"):
        per_step = max(1.0, h / sub * (1.0 - 1e-9))  # a float: h / 5e-324 is inf, not an OverflowError
        if per_step > MAX_SUBSTEPS_PER_STEP:
            problems.append(f"plant.max_substep: {sub!r} s needs {per_step:.3g} sub-steps per communication_step "
                            f"{h!r} s, above the limit of {MAX_SUBSTEPS_PER_STEP}")
        elif steps * math.ceil(per_step) > MAX_SUBSTEPS:
            problems.append(f"plant.max_substep: {sub!r} s over duration {duration!r} s is "
                            f"{steps * math.ceil(per_step):.3g} plant sub-steps, above the limit of {MAX_SUBSTEPS} per run")
    return problems


def _plant_problems(plant) -> list[str]:
    if not isinstance(plant, Mapping):
        return []
    kind = plant.get("kind", "fmu")
    problems = []
    if kind == "linear" and "fmu" in plant:
        problems.append("plant.fmu: only for kind fmu (this plant is linear)")
    if kind == "fmu" and "linear_method" in plant:
        problems.append("plant.linear_method: only for kind linear (this plant is an FMU)")
    return problems


def _controller_problems(ctrl, base_dir: Path) -> list[str]:
    if not isinstance(ctrl, Mapping):
        return []
    problems = []
    inputs = ctrl.get("inputs")
    for name, src in inputs.items() if isinstance(inputs, Mapping) else ():
        if isinstance(src, Mapping) and "signal" in src:
            problems.append(f"controller.inputs.{name}.signal: not allowed here (the key names the signal)")
    if isinstance(ctrl.get("policy"), str) and ctrl.get("type") == "policy":
        p = _resolve(base_dir, ctrl["policy"])
        if not p.exists():
            problems.append(f"controller.policy: file {str(p)!r} does not exist")
        else:  # the pickle-free format, validated without running anything (a zip is refused unopened)
            try:
                load_policy(p)
            except PolicyFormatError as e:
                problems.append(f"controller.policy: {e}")
    lim = ctrl.get("motor_limits")
    if isinstance(lim, Mapping) and _isnum(lim.get("f_max")) and _isnum(lim.get("f_min", 0.0)):
        if not lim.get("f_min", 0.0) < lim["f_max"]:
            problems.append(f"controller.motor_limits.f_min: {lim.get('f_min')!r} must be below f_max "
                            f"{lim['f_max']!r}")
    return problems


def _design_model_problems(raw) -> list[str]:
    """``controller.model.linearization: fmu`` (:mod:`cosim.controller_model`) needs a plant FMU, and the
    FMU's inertia is the plant's: an assumed ``controller.model.J`` would be ignored."""
    if _get(raw, "controller", "model", "linearization") != "fmu":
        return []
    problems = []
    if _get(raw, "plant", "kind") == "linear":
        problems.append("controller.model.linearization: 'fmu' linearises the plant FMU, but plant.kind is 'linear'")
    if _get(raw, "controller", "model", "J") is not None:
        problems.append("controller.model.J: not used with linearization 'fmu' (A and B are the plant FMU's, at "
                        "plant.params.J); remove it or use linearization 'analytic'")
    return problems


def _setpoint_problems(sp, duration) -> list[str]:
    if not isinstance(sp, Mapping):
        return []
    problems = []
    forms = [k for k in ("steps", "waypoints", "trajectory") if k in sp] + (["x/y"] if ("x" in sp or "y" in sp) else [])
    if len(forms) > 1:
        problems.append(f"setpoint: give one of x/y, steps, waypoints or trajectory, not {' and '.join(forms)}")
    if not forms:
        problems.append("setpoint: give x/y, steps, waypoints or trajectory")
    steps = sp.get("steps")
    if isinstance(steps, list):
        times = [(i, s.get("time")) for i, s in enumerate(steps) if isinstance(s, Mapping)]
        times = [(i, t) for i, t in times if _isnum(t)]
        for (_, a), (i, b) in zip(times, times[1:]):
            if b <= a:
                problems.append(f"setpoint.steps[{i}].time: {b!r} s is not after the previous step ({a!r} s)")
        for i, t in times:
            if duration is not None and t > duration:
                problems.append(f"setpoint.steps[{i}].time: {t!r} s is after the end ({duration!r} s)")
    return problems


def _sources(raw) -> tuple[list, list[str]]:
    """[(key path, source mapping, signal)] of every disturbance and open-loop input, and the
    problems of disturbances that are not disturbances."""
    sources, problems = [], []
    dist = raw.get("disturbances")
    for i, d in enumerate(dist) if isinstance(dist, list) else ():
        if isinstance(d, Mapping):
            sources.append((f"disturbances[{i}]", d, d.get("signal")))
            if "signal" not in d:
                problems.append(f"disturbances[{i}].signal: required key missing "
                                f"(one of {', '.join(DISTURBANCE_SIGNALS)})")
            if d.get("type") == "hover":
                problems.append(f"disturbances[{i}].type: 'hover' is a thrust source, not a disturbance")
    inputs = _get(raw, "controller", "inputs")
    if isinstance(inputs, Mapping):
        sources += [(f"controller.inputs.{k}", v, k) for k, v in inputs.items() if isinstance(v, Mapping)]
    return sources, problems


def _source_problems(key: str, src: Mapping, signal, base_dir: Path) -> list[str]:
    problems = []
    if src.get("type") == "gust" and _isnum(src.get("start")) and _isnum(src.get("end")):
        if not src["end"] > src["start"]:
            problems.append(f"{key}.end: {src['end']!r} s must be after start {src['start']!r} s")
    if src.get("type") == "table" and isinstance(src.get("file"), str):
        column, time_column = src.get("column", signal), src.get("time_column", "time")
        if isinstance(column, str) and isinstance(time_column, str):
            try:
                Table.from_csv(table_file(base_dir, src["file"], key), column, time_column=time_column, key=key)
            except ScenarioError as e:
                problems += e.problems
    return problems


def known_signals(raw) -> set[str]:
    """The signals a run of the raw scenario produces (see :meth:`cosim.scenario.Scenario.signal_names`)."""
    known = set(STATE_SIGNALS) | set(PLANT_INPUT_SIGNALS)
    ctrl = raw.get("controller")
    if isinstance(ctrl, Mapping):
        if raw.get("setpoint") is not None or ctrl.get("type") in setpoint_kinds():
            known |= set(SETPOINT_SIGNALS)
        if ctrl.get("motor_limits") is not None:
            known |= set(ACTUATOR_SIGNALS)
        if isinstance(ctrl.get("type"), str):  # what the kind writes besides the commands (the MPC's solve times)
            known |= set(extra_outputs(ctrl["type"]))
    if _get(raw, "setpoint", "trajectory", "feed_forward") is True:
        known |= {"vx_des", "vy_des"}
    return known


def _signal_problems(raw) -> list[str]:
    known = known_signals(raw)
    listing = ", ".join(sorted(known))
    problems = []
    out_signals = _get(raw, "output", "signals")
    recorded = None
    if isinstance(out_signals, list):
        recorded = {s for s in out_signals if isinstance(s, str)}
        for i, s in enumerate(out_signals):
            if isinstance(s, str) and s not in known:
                problems.append(f"output.signals[{i}]: unknown signal {s!r} (known here: {listing})")
    met_signals = _get(raw, "metrics", "signals")
    for i, s in enumerate(met_signals) if isinstance(met_signals, list) else ():
        if isinstance(s, str) and s not in known:
            problems.append(f"metrics.signals[{i}]: unknown signal {s!r} (known here: {listing})")
        elif isinstance(s, str) and recorded is not None and s not in recorded:
            problems.append(f"metrics.signals[{i}]: {s!r} is not recorded (add it to output.signals)")
    return problems


def consistency_problems(raw: Mapping, base_dir: Path) -> list[str]:
    """Every cross-key problem of the raw scenario mapping (file paths relative to ``base_dir``)."""
    problems = _step_problems(raw)
    problems += _work_problems(raw)
    problems += _plant_problems(raw.get("plant"))
    problems += _controller_problems(raw.get("controller"), base_dir)
    problems += _design_model_problems(raw)
    problems += _setpoint_problems(raw.get("setpoint"), _positive(raw.get("duration")))
    sources, source_problems = _sources(raw)
    problems += source_problems
    for key, src, signal in sources:
        problems += _source_problems(key, src, signal, base_dir)
    return problems + _signal_problems(raw)
