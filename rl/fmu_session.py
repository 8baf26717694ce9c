"""One FMU instance over many episodes (:class:`FMUSession`, the engine of :class:`rl.fmu_env.FMUEnv`).

An episode starts by restoring the state saved after the first initialisation, by ``fmi2Reset``
or by a new instance (see :mod:`rl.fmu_env`); :func:`check_variables` checks variable names and
roles against a model description.

Restoring assumes that the FMU state (``fmi2GetFMUstate``) holds every state of the model. A model that
keeps some in places its FMU state leaves out (a pythonfmu model with an attribute it never registered)
would start each restored episode from a mix of the saved state and the last episode's end. So before it
relies on restoring, the session checks it once: :data:`PROBE_STEPS` steps from the just-initialised
instance (what a reset gives) are compared with the same steps after ``fmi2SetFMUstate`` of the state saved
before them (inputs held at their start values); if any output differs, it warns (``RuntimeWarning``) and
starts every episode by ``fmi2Reset`` instead (``restore_check`` says what was found).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .config import EnvConfigError

RESET_MODES = ("auto", "restore", "reset", "reinstantiate")
#: steps of the restore check (see the module docstring)
PROBE_STEPS = 10
_isfinite = math.isfinite
_MISSING = object()


def _start_of(v):
    """The declared start value of a model variable as a Python value (None when it has none)."""
    s = v.start
    if s is None:
        return None
    try:
        if v.type in ("Real", "Float64"):  # Float64: an FMI 3.0 FMU
            return float(s)
        if v.type in ("Integer", "Enumeration"):
            return int(s)
        if v.type == "Boolean":
            return s in (True, "true", "1", 1)
    except (TypeError, ValueError):
        return None
    return s


def check_variables(md, inputs=(), observations=(), start_names=(), where="FMU") -> None:
    """Check variable names against a model description; an EnvConfigError naming the first bad one."""
    variables = {v.name: v for v in md.modelVariables}

    def get(name, role):
        v = variables.get(name)
        if v is None:
            close = [n for n in variables if n.lower() == str(name).lower()]
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise EnvConfigError(f"{role} {name!r}: {where} has no variable of that name{hint}; its variables: "
                                 f"{', '.join(list(variables)[:40])}")
        return v

    for name in inputs:
        v = get(name, "action")
        if v.causality != "input":
            what = {"parameter": "a parameter", "calculatedParameter": "a calculated parameter",
                    "output": "an output", "local": "a local variable"}.get(v.causality, v.causality)
            hint = " (set it per episode in start_values)" if v.causality == "parameter" else ""
            raise EnvConfigError(f"action {name!r}: is {what} of {where}, not an input{hint}")
        if v.type not in ("Real", "Float64"):
            raise EnvConfigError(f"action {name!r}: is a {v.type} input; actions set Real inputs")
    for name in observations:
        v = get(name, "observation")
        if v.type not in ("Real", "Float64"):
            raise EnvConfigError(f"observation {name!r}: is a {v.type} variable; observations read Real variables")
    for name in start_names:
        v = get(name, "start value")
        if v.variability == "constant":
            raise EnvConfigError(f"start value {name!r}: is a constant of {where}; it cannot be set")
        settable = v.causality in ("parameter", "input") or v.initial in ("exact", "approx")
        if not settable:
            raise EnvConfigError(f"start value {name!r}: is {v.causality} with initial={v.initial or 'calculated'} "
                                 f"in {where}; only parameters, inputs and variables with a start value can be set")


class FMUSession:
    """One FMU instance over many episodes (see the module docstring for the reset ways).

    ``start(values)`` begins an episode with those start values (merged over ``base``) and returns
    (the output values, the way taken); ``step(inputs, t, h)`` is one doStep.
    """

    kind = "fmu"

    def __init__(self, path, inputs, outputs, base=None, reset_mode="auto", instance_name="fmu_env",
                 start_time=0.0, md=None, probe_step=None):
        from fmikit.archive import ArchiveError, read_model_description, safe_extract
        from fmikit.runtime import FMUInstance

        if reset_mode not in RESET_MODES:
            raise EnvConfigError(f"reset_mode: expected one of {', '.join(RESET_MODES)}, got {reset_mode!r}")
        path = Path(path)
        if not path.exists():
            raise EnvConfigError(f"fmu_path: {path}: no such FMU")
        try:
            self.md = md if md is not None else read_model_description(path)
        except ArchiveError as e:
            raise EnvConfigError(f"fmu_path: {e}") from None
        if self.md.coSimulation is None:
            raise EnvConfigError(f"fmu_path: {path} does not support co-simulation")
        if self.md.fmiVersion not in ("2.0", "3.0"):
            raise EnvConfigError(f"fmu_path: {path} is an FMI {self.md.fmiVersion} FMU; FMUEnv runs FMI 2.0 "
                                 "and 3.0 co-simulation FMUs")
        self.path = path
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.can_restore = bool(self.md.coSimulation.canGetAndSetFMUstate)
        if reset_mode == "restore" and not self.can_restore:
            raise EnvConfigError(f"reset_mode: 'restore' but {path.name} cannot get and set its FMU state "
                                 "(canGetAndSetFMUstate is false)")
        self.mode = ("restore" if self.can_restore else "reset") if reset_mode == "auto" else reset_mode
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        self.base = dict(base or {})
        self.start_time = float(start_time)
        self.instance_name = instance_name
        self.counts = {"restore": 0, "reset": 0, "reinstantiate": 0}
        self.reset_failure = None  # why fmi2Reset was given up, if it was
        self._dir = None
        try:
            self._dir = safe_extract(path, kind="fmu") if not path.is_dir() else None
        except ArchiveError as e:
            raise EnvConfigError(f"fmu_path: {e}") from None
        self._new_instance = lambda params: FMUInstance(
            path, instance_name=instance_name, inputs=self.inputs, outputs=self.outputs, parameters=params,
            start_time=self.start_time, unzip_dir=self._dir)
        self.fmu = None
        self.snapshot = None
        self.restore_check = None
        try:
            self.fmu = self._new_instance(self.base)
            if self.mode == "restore":
                self.snapshot = self.fmu.get_state()
                self._check_restore(probe_step)
        except BaseException:
            self.close()
            raise
        # the start values held in the saved state: the base, else the FMU's declared start
        self._snap_values = {n: _start_of(v) for n, v in self.variables.items()}
        self._snap_values.update(self.base)
        self._tunable = {n for n, v in self.variables.items() if v.variability == "tunable"}

    def _check_restore(self, h):
        """Steps from the fresh instance against the same steps after restoring its saved state (module docstring)."""
        import warnings

        if h is None:
            de = self.md.defaultExperiment
            h = float(de.stepSize) if de is not None and de.stepSize is not None else 1e-3
        held = []
        for name in self.inputs:
            s = _start_of(self.variables[name])
            held.append(float(s) if isinstance(s, (int, float)) and not isinstance(s, bool) else 0.0)
        from fmikit.errors import SimulationError

        runs = []
        try:
            for k in range(2):
                if k:
                    self.fmu.set_state(self.snapshot, time=self.start_time)
                runs.append([self.fmu.step(held, self.start_time + n * h, h) for n in range(PROBE_STEPS)])
        except SimulationError as e:  # it cannot step with its start inputs: nothing to compare, restore kept
            self.restore_check = {"steps": PROBE_STEPS, "step_size": h, "error": str(e), "restores": None}
            self.fmu.set_state(self.snapshot, time=self.start_time)
            return
        diff = float(np.max(np.abs(np.asarray(runs[0], float) - np.asarray(runs[1], float)))) if self.outputs else 0.0
        same = np.array_equal(np.asarray(runs[0]), np.asarray(runs[1]))
        self.restore_check = {"steps": PROBE_STEPS, "step_size": h, "max_abs_diff": diff, "restores": bool(same)}
        if same:
            self.fmu.set_state(self.snapshot, time=self.start_time)
            return
        warnings.warn(f"{self.path.name}: fmi2SetFMUstate does not restore every state of this FMU ({PROBE_STEPS} "
                      f"steps after restoring the saved state differ from the same steps of the fresh instance by up "
                      f"to {diff:.3g}): every episode starts by fmi2Reset instead", RuntimeWarning, stacklevel=4)
        self._drop_snapshot()
        self.mode = "reset"

    def start(self, values: Mapping):
        """Begin an episode with start ``values`` (over the base); (outputs, way taken)."""
        del self.fmu.log[:]  # the FMU's log messages are kept for one episode (a chatty FMU cannot fill memory)
        for name, v in values.items():
            self._check_value(name, v)
        full = {**self.base, **values}
        # the project's one reuse policy (the master's and the sweeps' too): restore, reset or a new instance
        from fmikit.instance_pool import restart

        failure = []
        way = restart(self.fmu, full, self.start_time, self.mode, self.snapshot, self._snap_values, self._tunable,
                      failure)
        if way != "reinstantiate":
            self.counts[way] += 1
            return self.fmu.outputs(), way
        if failure:
            self.reset_failure = failure[0]
            self._drop_snapshot()
            self.mode = "reinstantiate"  # from now on: fmi2Reset does not work with this FMU
        self.fmu.close()
        self.fmu = None
        self.fmu = self._new_instance(full)
        self.counts["reinstantiate"] += 1
        return self.fmu.outputs(), "reinstantiate"

    def _check_value(self, name, v):
        var = self.variables.get(name)
        if var is None:
            raise EnvConfigError(f"start value {name!r}: {self.path.name} has no variable of that name")
        t = var.type
        ok = (isinstance(v, str) if t == "String" else isinstance(v, (bool, np.bool_)) if t == "Boolean" else
              isinstance(v, (int, np.integer)) and not isinstance(v, bool) if t in ("Integer", "Enumeration") else
              isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and _isfinite(v))
        if not ok:
            raise EnvConfigError(f"start value {name!r}: expected a {'finite ' if t == 'Real' else ''}{t} value "
                                 f"for {self.path.name}, got {v!r}")

    def _drop_snapshot(self):
        if self.snapshot is not None and self.fmu is not None:
            try:
                self.fmu.free_state(self.snapshot)
            except Exception:
                pass
        self.snapshot = None

    def step(self, inputs, t, h):
        return self.fmu.step(inputs, t, h)

    def close(self):
        if getattr(self, "fmu", None) is not None:
            self._drop_snapshot()
            fmu, self.fmu = self.fmu, None
            fmu.close()
        if getattr(self, "_dir", None):
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
