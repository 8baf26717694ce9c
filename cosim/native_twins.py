"""Which units the master's compiled loop (:mod:`cosim.native_loop`) can step, and the blocks with a C twin.

:func:`why_not` says why a run must keep the Python loop (None: every stepped unit is a native
:class:`~fmikit.runtime.FMUInstance`, every block an FMU block of one or a block of :data:`TWINS`);
:func:`twin` gives a block's C twin kind; the PD block's twin is the native PD controller FMU
(:func:`pd_twin_fmu`) started with :func:`pd_fmu_parameters`.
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
    """The kind of C twin ``block`` has (``"steps"``, ``"limits"``, ``"pd"``) or None."""
    if not _TWIN_KINDS:  # (the classes imported on first use, not with this module)
        from controllers.actuator import MotorLimits
        from controllers.pd import CascadedPD
        from controllers.sources import Constant, SetpointSteps, Step

        _TWIN_KINDS.update({SetpointSteps: "steps", MotorLimits: "limits", CascadedPD: "pd", Constant: "constant",
                            Step: "step"})
    kind = _TWIN_KINDS.get(type(block))
    if kind == "pd" and len(block.inputs) != 8:  # the PD FMU's inputs (x_des, y_des, state); not a variant
        return None
    return kind


#: the blocks with a C twin (see the module docstring)
TWINS = ("SetpointSteps", "MotorLimits", "CascadedPD", "Constant", "Step")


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
            if twin(inner) is not None:
                continue
            return f"block {b.name!r} ({type(inner).__name__}) is neither an FMU nor one of {', '.join(TWINS)}"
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


__all__ = ["TWINS", "pd_fmu_parameters", "pd_twin_fmu", "stepped_instance", "twin", "why_not"]
