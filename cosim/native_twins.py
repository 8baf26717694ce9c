"""Which units the master's compiled loop (:mod:`cosim.native_loop`) can step, and the blocks with a C twin.

:func:`why_not` says why a run must keep the Python loop (None: every stepped unit is a native
:class:`~fmikit.runtime.FMUInstance`, every block an FMU block of one or a block of :data:`TWINS`);
:func:`twin` gives a block's C twin kind; the PD block's twin is the native PD controller FMU
(:func:`pd_twin_fmu`) started with :func:`pd_fmu_parameters`; the PID, LQR and gust twins are laws of the C file
started with :func:`twin_values` (and their state written back by :func:`write_back`); a
:class:`~controllers.sources.Sum` of Constant, Step and Gust sources (a steady wind plus a gust on one input) is
the sum of its parts' laws in C (:data:`SUM_PARTS`). A block without a twin
that samples every k >= 2 communication steps (a sample-and-hold block: an MPC or a policy at 50 Hz on a 1 ms
plant step) runs in Python inside the compiled loop (:func:`python_block`): the loop stops when it is due, and
the plant is stepped in C between its samples.
"""

from __future__ import annotations

import os
from pathlib import Path

from fmikit.runtime import FMUInstance


def _native_fmu(fmu) -> str | None:
    """Why ``fmu`` cannot be stepped by the compiled loop (None: it can)."""
    if not isinstance(fmu, FMUInstance) or type(fmu).step is not FMUInstance.step:
        return f"{type(fmu).__name__} is not an FMUInstance"
    if fmu.python_inside:
        return f"{fmu.path.name} is a pythonfmu FMU"
    if fmu.native_calls() is None:
        return f"{fmu.path.name} is not instantiated"
    return None


_TWIN_KINDS: dict = {}  # block class -> the kind of its C twin


def twin(block) -> str | None:
    """The kind of C twin ``block`` has (``"steps"``, ``"limits"``, ``"pd"``, ``"sum"``, ...) or None."""
    if not _TWIN_KINDS:  # (the classes imported on first use, not with this module)
        from controllers.actuator import MotorLimits
        from controllers.lqr import LQR
        from controllers.pd import CascadedPD
        from controllers.pid import CascadedPID
        from controllers.sources import Constant, Gust, SetpointSteps, Step, Sum

        _TWIN_KINDS.update({SetpointSteps: "steps", MotorLimits: "limits", CascadedPD: "pd", Constant: "constant",
                            Step: "step", Gust: "gust", CascadedPID: "pid", LQR: "lqr", Sum: "sum"})
    kind = _TWIN_KINDS.get(type(block))
    if kind == "sum" and not all(_TWIN_KINDS.get(type(p)) in SUM_PARTS for p in block.parts):
        return None
    if kind == "pd" and len(block.inputs) != 8:  # the PD FMU's inputs (x_des, y_des, state); not a variant
        return None
    if kind == "lqr" and len(block._k[0]) > 8:  # (the C law's z has at most 8 entries)
        return None
    if kind == "pid" and block.law._analytic:  # its math.sin raises on an infinite phi, where C's sin gives nan
        return None
    return kind


#: the blocks with a C twin (see the module docstring)
TWINS = ("SetpointSteps", "MotorLimits", "CascadedPD", "Constant", "Step", "Gust", "CascadedPID", "LQR",
         "Sum (of Constant, Step, Gust)")
#: the C file's kinds of the twins of :func:`twin_values` and of a Python block (QC_CONSTANT .. QC_SUM)
CONSTANT, STEP, PYTHON, GUST, PID, LQR, SUM = 4, 5, 6, 7, 8, 9, 10
#: the twin kinds started with :func:`twin_values` (the others: cosim.native_loop._twin_values)
VALUE_KINDS = ("gust", "pid", "lqr", "sum")
#: the twin kinds a ``sum`` twin adds (each part: its C kind and its parameters, padded to SUM_SLOT numbers)
SUM_PARTS, SUM_SLOT = ("constant", "step", "gust"), 7


def _threshold(event: float) -> float:
    """controllers.sources._reached(t, event) is t >= this (computed here, once)."""
    return event - 1e-9 * max(1.0, abs(event))


def source_values(block, kind: str) -> tuple[int, list]:
    """(the C file's kind, its parameters) of the source ``block`` of ``kind`` ``constant``, ``step`` or ``gust``."""
    if kind == "constant":
        return CONSTANT, [block.v]
    if kind == "step":
        return STEP, [_threshold(block.time), block.v, block.before]
    if kind == "gust":
        return GUST, [_threshold(block.start), _threshold(block.end), block.v, block.start, block.end,
                      0.0 if block.shape == "rect" else 1.0]
    raise ValueError(f"no source values for kind {kind!r}")


def python_block(unit) -> bool:
    """Whether the block ``unit`` (no FMU, no twin) runs in Python inside the compiled loop: it samples every
    k >= 2 communication steps (between its samples the loop runs in C; a block of every step keeps the Python
    loop, which costs no more per step)."""
    return not unit.stepped and unit.k >= 2


def twin_values(block, kind: str):
    """(the C file's kind, its parameters, its integer state, its floating-point state) of the twin of ``block``
    of ``kind`` ``"gust"``, ``"pid"``, ``"lqr"`` or ``"sum"`` (the block just reset: its state is read from it)."""
    if kind == "gust":
        return GUST, source_values(block, kind)[1], [0], [0.0]
    if kind == "sum":  # its parts in order, SUM_SLOT numbers each: (C kind, its parameters, zeros)
        par = []
        for p in block.parts:
            code, values = source_values(p, twin(p))
            par += [float(code), *values, *[0.0] * (SUM_SLOT - 1 - len(values))]
        return SUM, par, [0], [0.0]
    if kind == "pid":
        law, lim = block.law, block.motor_limits
        f_min, f_max, L = lim if lim is not None else (0.0, 0.0, 1.0)
        par = [law.kp1, law.kd1, law.kp2, law.kd2, law.kp3, law.kd3, law.m, law.g, law.sample_period, law._s,
               1.0 if law._analytic else 0.0, block.ki_x, block.ki_y, block.i_max_x, block.i_max_y,
               block.integral_radius, 0.0 if lim is None else 1.0, f_min, f_max, L,
               1.0 if block.feed_forward else 0.0]
        return PID, par, [block.frozen], [block.ix, block.iy, law.prev_phi_des]
    if kind == "lqr":
        k1, k2 = block._k
        par = [*block.u_hover, block.sample_period, block.integral_radius, 1.0 if block.integral else 0.0,
               1.0 if block.feed_forward else 0.0, float(len(k1)), *k1, *k2]
        return LQR, par, [0], [block.ix, block.iy]
    raise ValueError(f"no twin values for kind {kind!r}")


def write_back(block, kind: str, istate, dstate) -> None:
    """The state of the twin (``istate``, ``dstate``) written into its ``block``, as the Python loop leaves it."""
    if kind == "pid":
        block.ix, block.iy, block.law.prev_phi_des = (float(v) for v in dstate[:3])
        block.frozen = int(istate[0])
    elif kind == "lqr":
        block.ix, block.iy = float(dstate[0]), float(dstate[1])


def stepped_instance(obj):
    """The :class:`FMUInstance` a stepped unit's ``obj`` steps through unchanged (an FMUInstance itself, or a
    system component exchanging Float64 only: ``compiled_instance``), else None."""
    if isinstance(obj, FMUInstance):
        return obj
    return getattr(obj, "compiled_instance", None)


def why_not(master) -> str | None:
    """Why the compiled loop cannot step ``master``'s units (None: it can): the stepped units first, then
    the blocks."""
    from .engine_blocks import FMUBlock, OneStepDelay  # (not cosim.blocks: every controller and pydantic)

    for u in master.units:
        if u.stepped:
            inst = stepped_instance(u.obj)
            if inst is not None:
                why = _native_fmu(inst)
            else:  # a system component exchanging other types says why; anything else is no FMUInstance
                why = getattr(u.obj, "not_compiled", None) or _native_fmu(u.obj)
            if why is not None:
                return f"the plant: {why}" if u.label == "plant" else f"{u.label}: {why}"
    for u in master.units:
        if u.stepped:
            continue
        b = u.obj
        inner = b.block if type(b) is OneStepDelay else b
        if type(inner) is not FMUBlock:
            if twin(inner) is not None or python_block(u):
                continue
            return (f"block {b.name!r} ({type(inner).__name__}) is neither an FMU nor one of {', '.join(TWINS)} "
                    "nor a block sampling every 2 or more steps")
        why = _native_fmu(inner.fmu)
        if why is not None:
            return f"block {b.name!r}: {why}"
    return None


def pd_fmu_parameters(block) -> dict:
    """Start values of the PD controller FMU that make it behave exactly like the
    :class:`~controllers.pd.CascadedPD` ``block`` (its C twin; also what an SSP export gives the PD FMU)."""
    law = block.law
    return {**law.gains(), "m": law.m, "g": law.g, "sample_period": law.sample_period,
            "phidot_des": law.phidot_des_mode, "x_loop_sign": law.x_loop_sign,
            "first_sample": block.first_sample}


_PD_FMU: dict = {}  # build folder's variables -> (path, its stat) of the native PD FMU, checked once


def pd_twin_fmu() -> Path:
    """The native PD controller FMU (built on first use; its stamp checked once per process while the file
    stays the same and the build folder's environment variables do not change)."""
    from controllers.native_build import ensure_native_pd_fmu
    from fmikit.stamp import checked_once

    key = (os.environ.get("QUADCOSIM_BUILD_DIR"), os.environ.get("XDG_CACHE_HOME"))
    return checked_once(_PD_FMU, key, ensure_native_pd_fmu)


__all__ = ["CONSTANT", "GUST", "LQR", "PID", "PYTHON", "STEP", "SUM", "SUM_PARTS", "SUM_SLOT", "TWINS", "VALUE_KINDS",
           "pd_fmu_parameters", "pd_twin_fmu", "python_block", "source_values", "stepped_instance", "twin",
           "twin_values", "why_not", "write_back"]
