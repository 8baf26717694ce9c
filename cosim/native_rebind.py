"""A compiled loop's component table reused for the next run of the same structure (:mod:`cosim.system.prepared`).

:func:`rebind` takes a :class:`~cosim.native_loop.CompiledLoop` made with ``reusable=True`` and the master of
the next run: when that run has the table's structure (the same units, signals, record and twin kinds), the
values are written into the table (the twins' parameters and states, the PD twin restarted with its block's
gains, the stepped FMUs' times); otherwise :class:`Restructured` and the table is unchanged. The run is then
stepped exactly as a new table's would be (tests/test_sweep_reuse.py).
"""

from __future__ import annotations

import ctypes

import numpy as np

from .engine_blocks import OneStepDelay
from .native_loop import _twin_values
from .native_twins import PYTHON, VALUE_KINDS, pd_fmu_parameters, stepped_instance, twin, twin_values


class Restructured(Exception):
    """:func:`rebind` was given a run of another structure (the caller builds a new table)."""


def _restart_pd(table, pos, fmu, values):
    """The PD twin at ``pos`` started with its block's ``values``: restored from the FMU state saved right after
    its last initialisation with the same values (``fmi2SetFMUstate``: the same state, one call), else
    ``fmi2Reset`` and initialised with them (:meth:`~fmikit.runtime.FMUInstance.reset`), that state saved
    (freed by :meth:`~cosim.native_loop.CompiledLoop.release`)."""
    restore = table.__dict__.setdefault("restore", {})
    saved = restore.get(pos)
    if saved is not None and saved[2] == values:
        fmu.set_state(saved[1], time=0.0)
        return
    fmu.reset(values, 0.0)
    fmu.time = 0.0
    cs = fmu.md.coSimulation
    if cs is not None and (getattr(cs, "canGetAndSetFMUstate", False) or getattr(cs, "canGetAndSetFMUState", False)):
        if saved is not None:
            del restore[pos]
            fmu.free_state(saved[1])
        restore[pos] = (fmu, fmu.get_state(), dict(values))


def rebind(table, master):
    """``table`` (a reusable :class:`~cosim.native_loop.CompiledLoop`) for the next run of ``master``, a run of
    the same structure as the table's (the same units, signals and record; its blocks and FMUs with new values,
    the FMUs restarted): the twins' parameters and states are written again, the PD twin restarted with its
    block's parameters (:func:`_restart_pd`), the stepped FMUs' times taken. Only a ``reusable`` table that has not failed; :class:`Restructured` when ``master`` is not
    of its structure (the table is then unchanged)."""
    if not table.reusable or table._released or table._python:
        raise Restructured("the table was released or fell back to the Python loop")
    units = master.units
    if (len(units) != len(table.comps) or master.signal_names != table.master.signal_names
            or master.record_names != table.master.record_names or master.n_steps != table.master.n_steps
            or master.record_every != table.master.record_every or master.exchange != table.master.exchange):
        raise Restructured("another system")
    plan = []
    for pos, (u, old) in enumerate(zip(units, table.master.units)):
        if (u.stepped, u.inputs, u.outputs, u.k) != (old.stepped, old.inputs, old.outputs, old.k):
            raise Restructured(f"unit {u.name!r} changed")
        comp, fmu = table.comps[pos], table.fmus[pos]
        if u.stepped:
            inst = stepped_instance(u.obj)
            if inst is not fmu:
                raise Restructured(f"unit {u.name!r}: another FMU instance")
            plan.append((pos, "fmu", inst, None))
            continue
        b = u.obj
        inner = b.block if type(b) is OneStepDelay else b
        kind = twin(inner) if not hasattr(inner, "fmu") else None
        if comp.kind == PYTHON:  # a Python block: the new one runs (its step read from the new master's plan)
            if kind is not None or hasattr(inner, "fmu"):
                raise Restructured(f"unit {u.name!r}: another block")
            plan.append((pos, "python", b, None))
            continue
        if (type(b) is OneStepDelay) != (comp.held is not None):
            raise Restructured(f"unit {u.name!r}: its exchange changed")
        if kind in VALUE_KINDS:  # the twins of native_twins.twin_values (their floating-point state too)
            code, par, istate, dstate = twin_values(inner, kind)
            arrays = table._keep[pos]
            if code != comp.kind or len(par) != len(arrays[4]) or len(dstate) != len(arrays[6]):
                raise Restructured(f"unit {u.name!r}: another twin")
            plan.append((pos, "twin", inner, (par, np.zeros(comp.n_out), istate, dstate)))
        elif kind in ("steps", "limits", "constant", "step"):
            code, par, out, istate = _twin_values(inner, kind, comp.n_out)
            if code != comp.kind or len(par) != len(table._keep[pos][4]):
                raise Restructured(f"unit {u.name!r}: another twin")
            plan.append((pos, "twin", inner, (par, out, istate, None)))
        elif kind == "pd" and any(fmu is f for f, _ in table._twins):
            if inner.sample_period != comp.step:
                raise Restructured(f"unit {u.name!r}: another sample period")
            plan.append((pos, "pd", fmu, pd_fmu_parameters(inner)))
        else:  # an FMU block: the same instance only
            if getattr(inner, "fmu", None) is not fmu:
                raise Restructured(f"unit {u.name!r}: another block")
            plan.append((pos, "fmu", fmu, None))
    # the same structure: the values written (nothing above changed the table)
    table.master, table.delays = master, []
    for pos, what, obj, values in plan:
        comp, arrays = table.comps[pos], table._keep[pos]
        if what == "twin":
            par, out, istate, dstate = values
            arrays[4][:], arrays[3][:], arrays[5][:] = par, out, istate
            if dstate is not None:
                arrays[6][:] = dstate
            table.fmus[pos] = obj
        elif what == "python":
            table.fmus[pos] = obj
            continue
        elif what == "pd":
            _restart_pd(table, pos, obj, values)
        if what != "twin":
            comp.time = obj.time
        b = master.units[pos].obj
        if type(b) is OneStepDelay:
            held = np.ctypeslib.as_array(ctypes.cast(comp.held, ctypes.POINTER(ctypes.c_double)),
                                         (comp.n_out,))
            held[:] = b._held
            table.delays.append((b, held))
    return table


__all__ = ["Restructured", "rebind"]
