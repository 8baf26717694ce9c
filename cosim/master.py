"""The fixed-step co-simulation master.

:class:`Master` steps one plant (the plant FMU through :class:`fmu_plant.runtime.PlantFMU`,
or :class:`cosim.plants.LinearPlant`) together with blocks
(:class:`controllers.base.Block`) connected by signal names:

* the time grid is t = t0 + n h from an integer step counter n = 0..N (never t += h);
* a block with sample period T = k h runs at the steps n with n % k == 0 and its outputs
  are held in between (zero-order hold);
* at every grid point: due blocks run (in data-flow order, from the plant outputs at t),
  the signals are recorded (every ``record_every`` steps), then the plant steps from t to
  t + h with the plant inputs held;
* the name routing is resolved once into integer indices before the loop;
* a non-finite plant input or output, a block error or an FMU error stops the run with a
  :class:`SimulationError` naming the time and the signal; the error carries the result
  recorded up to there (``error.result``, marked incomplete);
* Ctrl-C (SIGINT) never interrupts an FMU call (a KeyboardInterrupt inside the pythonfmu
  FMU's Python code would end in fmi2Fatal): while a run is in progress (:func:`deferred_sigint`)
  SIGINT only sets a flag, the master checks it between steps, stops and raises
  :class:`RunInterrupted` (a KeyboardInterrupt) carrying the partial result (``.result``,
  marked incomplete and ``interrupted``); the previous handler is restored afterwards.

When every component is a native FMI 2.0 FMU (the all-native SSP), the loop runs compiled
(:mod:`cosim.native_loop`, bit-for-bit the same result; ``Master(loop="python")`` or
``QUADCOSIM_LOOP=python`` keeps the Python loop; SIGINT is then acted on every 1000 steps).

:func:`run_scenario` builds everything from a scenario (plant, blocks, recording) and
returns the :class:`~cosim.result.Result` with its metadata.
"""

from __future__ import annotations

import contextlib
import math
import re
import signal
import threading
import time as _time
from collections.abc import Sequence
from datetime import datetime, timezone
from operator import itemgetter
from pathlib import Path

import numpy as np

from controllers.base import Block
from fmu_plant.core.errors import FMUBuildError, QuadcosimError, SimulationError
from fmu_plant.runtime_guard import SIGINT_GUARD

from .native_loop import LOOPS, compiled_loop
from .plants import LinearPlant, acquire_plant
from .result import Result, package_versions
from .scenario import STATE_SIGNALS, Scenario, load_scenario

#: preferred column order of results (then every other signal in routing order)
COLUMN_ORDER = (*STATE_SIGNALS, "u1", "u2")


class WiringError(QuadcosimError, ValueError):
    """Blocks and plant cannot be connected (a signal read but never written, written twice, ...)."""


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run between two steps; ``result`` holds what was recorded (incomplete)."""

    def __init__(self, message, result=None, time=None):
        super().__init__(message)
        self.result = result
        self.time = time


class _Interrupt:
    """The flag a deferred SIGINT sets."""

    def __init__(self):
        self.hit = False

    def handler(self, signum, frame):
        self.hit = True


_NEVER = _Interrupt()  # for runs that cannot take SIGINT over (not the main thread, a custom handler)
_ACTIVE: _Interrupt | None = None


@contextlib.contextmanager
def deferred_sigint():
    """While inside, SIGINT sets ``.hit`` on the yielded flag instead of raising KeyboardInterrupt.

    Only Python's default handler (or the runtime's :data:`~fmu_plant.runtime_guard.SIGINT_GUARD`, which
    acts as the default one outside FMU calls) is replaced, only in the main thread; nested uses share the
    outer flag. On leaving, the previous handler is restored, and an interrupt that nobody
    acted on (``.hit`` still set, no exception on the way out) is raised as KeyboardInterrupt.
    """
    global _ACTIVE
    if _ACTIVE is not None:
        yield _ACTIVE
        return
    current = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() \
            or not (current is signal.default_int_handler or current == SIGINT_GUARD.handler):
        yield _NEVER
        return
    flag = _Interrupt()
    previous = signal.signal(signal.SIGINT, flag.handler)
    _ACTIVE = flag
    try:
        yield flag
    finally:
        _ACTIVE = None
        signal.signal(signal.SIGINT, previous)
    if flag.hit:
        raise KeyboardInterrupt


def _getter(indices):
    if not indices:
        return lambda s: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda s: (s[i],)
    return itemgetter(*indices)


class Master:
    """Fixed-step master for one plant and a list of blocks.

    Args:
        plant: object with ``input_names``, ``output_names``, ``step(inputs, t, h)``,
            ``outputs()`` (a PlantFMU or LinearPlant, initialised)
        blocks: the blocks; evaluation order follows the data flow (a block runs after the
            blocks whose outputs it reads; plant outputs are always available)
        step: communication step h (s)
        n_steps: number of steps N (the run ends at t0 + N h)
        t0: start time
        record_every: record every this many steps (and always the last point)
        record: signal names to record (default: all, state and u1, u2 first)
        loop: ``"auto"`` (the compiled loop of :mod:`cosim.native_loop` when every component is a native FMI
            2.0 FMU, same result bit for bit) or ``"python"``; the metadata says which ran (``loop``, ``loop_reason``)
    """

    def __init__(self, plant, blocks: Sequence[Block], step: float, n_steps: int, t0: float = 0.0,
                 record_every: int = 1, record: Sequence[str] | None = None, loop: str = "auto"):
        if loop not in LOOPS:
            raise WiringError(f"loop: expected one of {', '.join(LOOPS)}, got {loop!r}")
        self.loop = loop
        if not (step > 0 and math.isfinite(step)):
            raise WiringError(f"communication step: must be a finite number > 0 s, got {step!r}")
        if int(n_steps) != n_steps or n_steps < 1:
            raise WiringError(f"n_steps: expected a positive integer, got {n_steps!r}")
        if int(record_every) != record_every or record_every < 1:
            raise WiringError(f"record_every: expected a positive integer, got {record_every!r}")
        self.plant = plant
        self.h = float(step)
        self.n_steps = int(n_steps)
        self.t0 = float(t0)
        self.record_every = int(record_every)
        self.blocks = self._order(list(blocks))
        self._route(record)

    # ------------------------------------------------------------- wiring
    def _order(self, blocks):
        names = [b.name for b in blocks]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise WiringError(f"block names must be unique, repeated: {', '.join(dup)}")
        writer = {}
        for name in self.plant.output_names:
            writer[name] = "plant"
        for b in blocks:
            for s in b.outputs:
                if s in writer:
                    raise WiringError(f"signal {s!r} is written by both {writer[s]!r} and block {b.name!r}")
                writer[s] = b.name
        produced_by = {s: w for s, w in writer.items() if w != "plant"}
        for b in blocks:
            for s in b.inputs:
                if s not in writer:
                    raise WiringError(f"block {b.name!r} reads signal {s!r}, which no block or the plant writes")
        ordered, done, pending = [], set(), list(blocks)
        while pending:
            for b in pending:
                if all(produced_by.get(s) in done or produced_by.get(s) is None or produced_by[s] == b.name
                       for s in b.inputs):
                    ordered.append(b)
                    done.add(b.name)
                    pending.remove(b)
                    break
            else:
                raise WiringError("blocks form an algebraic loop: " + ", ".join(b.name for b in pending))
        self._writer = writer
        return ordered

    def _route(self, record):
        names = list(self.plant.output_names)
        for b in self.blocks:
            names += [s for s in b.outputs if s not in names]
        names += [s for s in self.plant.input_names if s not in names]  # unconnected inputs: 0
        self.signal_names = tuple(names)
        idx = {n: i for i, n in enumerate(names)}
        self._idx = idx
        self._plant_in = _getter([idx[n] for n in self.plant.input_names])
        self._n_out = len(self.plant.output_names)
        self._sched = []
        for b in self.blocks:
            sp = b.sample_period
            if sp is None:
                k = 1
            else:
                k = round(sp / self.h)
                if k < 1 or abs(k * self.h - sp) > 1e-9 * max(sp, self.h):
                    raise WiringError(f"block {b.name!r}: sample period {sp!r} s is not a multiple of the "
                                      f"communication step {self.h!r} s")
            self._sched.append((b, k, _getter([idx[s] for s in b.inputs]), [idx[s] for s in b.outputs]))
        if record is None:
            record = [n for n in COLUMN_ORDER if n in idx] + [n for n in names if n not in COLUMN_ORDER]
        unknown = [n for n in record if n not in idx]
        if unknown:
            raise WiringError(f"record: unknown signal(s) {', '.join(unknown)} (signals: {', '.join(names)})")
        self.record_names = tuple(record)

    # ---------------------------------------------------------------- run
    def run(self, metadata: dict | None = None) -> Result:
        """Run from t0 to t0 + N h; return the Result (raise SimulationError or RunInterrupted with ``.result``)."""
        with deferred_sigint() as intr:
            return self._run(metadata, intr)

    def _run(self, metadata, intr):
        t0 = self.t0
        sig = [0.0] * len(self.signal_names)
        sig[: self._n_out] = self.plant.outputs()
        for b in self.blocks:
            b.reset(t0)
        metadata = dict(metadata or {})
        compiled, why = compiled_loop(self, self.loop)
        metadata["loop"] = "python" if compiled is None else "compiled"
        if compiled is None:
            metadata["loop_reason"] = why
        wall0 = _time.perf_counter()
        if compiled is None:
            rows, steps_recorded = [], []
            n, t, error, interrupted = self._loop(sig, rows, steps_recorded, intr)
            idx = self._idx
            cols = {name: [row[idx[name]] for row in rows] for name in self.record_names}
        else:
            n, t, error, interrupted, cols, steps_recorded = compiled.run(sig, intr)
        wall = _time.perf_counter() - wall0
        N = self.n_steps
        if interrupted:
            intr.hit = False  # acted on here
            stop = SimulationError(f"interrupted (SIGINT) at t = {t:.6g} s after {n} of {N} steps",
                                   time=t, signal=None)
            result = self._result(cols, steps_recorded, n, wall, stop, metadata)
            result.metadata["interrupted"] = True
            raise RunInterrupted(str(stop), result, t)
        result = self._result(cols, steps_recorded, n, wall, error, metadata)
        if error is not None:
            error.result = result
            raise error
        return result

    def _loop(self, sig, rows, steps_recorded, intr):
        """The Python stepping loop from n = 0; returns (n, t, error or None, interrupted)."""
        h, t0, N, r = self.h, self.t0, self.n_steps, self.record_every
        plant = self.plant
        n_out = self._n_out
        plant_in = self._plant_in
        plant_step = plant.step
        isfinite = math.isfinite
        plain = [(b.step, k, gi, oi) for b, k, gi, oi in self._sched]
        append = rows.append
        rec_n = steps_recorded.append
        n = 0
        t = t0
        stage = "start"
        try:
            while True:
                t = t0 + n * h
                if intr.hit:  # Ctrl-C arrived (deferred_sigint): stop between two steps
                    return n, t, None, True
                for fn, k, gi, oi in plain:
                    if n % k == 0:
                        stage = fn
                        out = fn(t, gi(sig))
                        for j, i in enumerate(oi):
                            sig[i] = out[j]
                if n % r == 0 or n == N:
                    append(sig[:])
                    rec_n(n)
                if n == N:
                    return n, t, None, False
                stage = "plant"
                u = plant_in(sig)
                s = sum(u)
                if not isfinite(s):
                    self._bad_input(u, t)
                y = plant_step(u, t, h)
                s = sum(y)
                if not isfinite(s):
                    self._bad_output(y, t)
                sig[:n_out] = y
                n += 1
        except Exception as e:
            return n, t, self._stopped(e, t, stage), False

    def _bad_input(self, u, t):
        """Inputs whose sum is not finite: raise the error of the first one that is not (none: the step goes on)."""
        plant = self.plant
        bad = next((nm for nm, v in zip(plant.input_names, u) if not math.isfinite(v)), None)
        if bad is None:
            return
        raise SimulationError(f"plant input {bad} = {u[plant.input_names.index(bad)]!r} is not finite "
                              f"at t = {t:.6g} s (written by {self._writer.get(bad, 'nobody')})",
                              time=t, signal=bad)

    def _bad_output(self, y, t):
        """Outputs whose sum is not finite: raise the error of the first one that is not (none: go on)."""
        bad = next((nm for nm, v in zip(self.plant.output_names, y) if not math.isfinite(v)), None)
        if bad is None:
            return
        raise SimulationError(f"plant output {bad} is not finite after the step from t = {t:.6g} s",
                              time=t + self.h, signal=bad)

    @staticmethod
    def _stopped(e: Exception, t: float, stage) -> SimulationError:
        """The SimulationError a run stops with for the exception ``e`` raised at ``t`` in ``stage``."""
        if isinstance(e, SimulationError):
            if e.time is None:
                e.time = t
            if e.signal is None:
                m = re.search(r"(?:state|input) (\w+)", str(e))
                e.signal = m.group(1) if m else None
            return e
        who = getattr(getattr(stage, "__self__", None), "name", stage)  # a block failed: name it and the time
        error = SimulationError(f"block {who!r} failed at t = {t:.6g} s: {type(e).__name__}: {e}",
                                time=t, signal=None)
        error.__cause__ = e
        return error

    def _result(self, cols, steps, n_done, wall, error, metadata):
        N, h, t0 = self.n_steps, self.h, self.t0
        times = t0 + np.asarray(steps, dtype=float) * h  # as t0 + k * h for each k (same doubles), vectorised
        meta = dict(metadata or {})
        meta.update({
            "complete": error is None,
            "error": None if error is None else str(error),
            "error_time": None if error is None else error.time,
            "error_signal": None if error is None else error.signal,
            "steps_done": n_done,
            "steps": N,
            "communication_step": h,
            "start_time": t0,
            "wall_time_s": wall,
            "blocks": [{"name": b.name, "type": type(b).__name__, "sample_period": b.sample_period,
                        "inputs": list(b.inputs), "outputs": list(b.outputs)} for b in self.blocks],
        })
        return Result(times, cols, meta)


# ---------------------------------------------------------------- scenarios
_SHA_CACHE: dict[tuple, str] = {}


def fmu_sha256(path: Path) -> str:
    from fmu_plant.build import sha256

    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _SHA_CACHE:
        _SHA_CACHE[key] = sha256(path)
    return _SHA_CACHE[key]


def default_build_dir() -> Path:
    """Where FMUs are built: :func:`fmu_plant.locations.default_build_dir` ($QUADCOSIM_BUILD_DIR, the
    checkout's build/, or a per-user cache for an installed wheel)."""
    from fmu_plant.locations import default_build_dir as build_dir

    return build_dir()


def plant_fmu_path(kind: str = "python") -> Path:
    """The up-to-date plant FMU of ``kind`` (built on first use)."""
    from fmu_plant.build import ensure_fmu

    try:
        return ensure_fmu(kind, default_build_dir())
    except ImportError as e:
        raise FMUBuildError(f"plant.fmu: {kind!r} needs fmu_plant/native_build.py, which is not available ({e})") \
            from None


def run_scenario(scenario, fmu_path=None) -> Result:
    """Run a scenario (path, mapping or :class:`Scenario`) and return its Result.

    ``fmu_path`` overrides the plant FMU (default: the up-to-date FMU of ``plant.fmu``).
    On a failure the :class:`SimulationError` carries the partial result (``.result``).
    """
    from .blocks import build_blocks

    sc: Scenario = load_scenario(scenario)
    blocks = build_blocks(sc, plant_fmu=fmu_path)
    params = sc.plant_params()
    x0 = sc.initial_state.as_tuple()
    meta = {
        "scenario_name": sc.name,
        "scenario_source": sc.source,
        "scenario": sc.to_dict(),  # the keys given: load_scenario() of it gives the same scenario
        "scenario_resolved": sc.model_dump(mode="json"),  # with every default filled in
        "hover_thrust": params.hover_thrust,
        "versions": package_versions(),
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    models = {b.name: b.model_info for b in blocks if getattr(b, "model_info", None) is not None}
    if models:  # the LQR's / MPC's design model (cosim.controller_model)
        meta["controller_model"] = models
    # Ctrl-C waits until no FMU call is in progress (instantiate, reset, step; see Master.run)
    with deferred_sigint():
        if sc.plant.kind == "linear":
            method = "exact" if sc.plant.linear_method == "exact" else sc.plant.integrator
            plant = LinearPlant(params, x0, method=method, max_substep=sc.plant.max_substep)
            meta["plant"] = {"kind": "linear", "method": method, "about": "hover (phi = 0, u1 = m g)",
                             "source": "fmu_plant.dynamics.jacobians"}

            def release(p, ok):
                return None
        else:
            path = Path(fmu_path) if fmu_path is not None else plant_fmu_path(sc.plant.fmu_kind)
            plant, release = acquire_plant(path, params, x0, sc.plant.integrator, sc.plant.max_substep)
            meta["plant"] = {"kind": "fmu", "fmu": sc.plant.fmu, "fmi": sc.plant.fmi, "path": str(path),
                             "sha256": fmu_sha256(path), "model_name": plant.md.modelName, "guid": plant.md.guid,
                             "generation_tool": plant.md.generationTool}
        ok = False
        try:
            master = Master(plant, blocks, sc.communication_step, sc.n_steps, record_every=sc.record_every,
                            record=sc.output.signals)
            result = master.run(meta)
            ok = True
            return result
        finally:
            release(plant, ok)


__all__ = ["COLUMN_ORDER", "LinearPlant", "Master", "RunInterrupted", "WiringError", "default_build_dir",
           "deferred_sigint", "fmu_sha256", "plant_fmu_path", "run_scenario"]
