"""How the engine (:class:`cosim.master.Master`) connects components: :class:`Unit` (one component as the engine
steps it), :func:`data_flow_order` (blocks after the blocks they read), the routing getters and the errors.
"""

from __future__ import annotations

from operator import itemgetter
from typing import NamedTuple

from fmikit.errors import QuadcosimError


class WiringError(QuadcosimError, ValueError):
    """Blocks and plant cannot be connected (a signal read but never written, written twice, ...)."""



def _getter(indices):
    if not indices:
        return lambda s: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda s: (s[i],)
    return itemgetter(*indices)


class Unit(NamedTuple):
    """One component as the engine steps it (see :class:`Master`).

    ``obj`` is a :class:`controllers.base.Block` (``stepped`` False: ``obj.step(t, u)`` gives its outputs at
    ``t`` from its inputs at ``t``) or an FMU-like object (``stepped`` True: ``obj.step(u, t, h)`` steps it
    from ``t`` to ``t + h`` and gives its outputs at ``t + h``; ``obj.outputs()`` its outputs now).
    ``inputs`` / ``outputs``: the signal names read / written, in the order ``obj`` takes / returns them;
    ``variables_in`` / ``variables_out`` the component's own names for them (messages); ``k``: it runs every
    ``k`` base steps; ``label``: how messages name it (``plant``, ``component 'msd'``).
    """

    name: str
    obj: object
    stepped: bool
    inputs: tuple
    outputs: tuple
    k: int = 1
    label: str = ""
    variables_in: tuple = ()
    variables_out: tuple = ()


def _sample_multiple(name, sp, h) -> int:
    if sp is None:
        return 1
    k = round(sp / h)
    if k < 1 or abs(k * h - sp) > 1e-9 * max(sp, h):
        raise WiringError(f"block {name!r}: sample period {sp!r} s is not a multiple of the "
                          f"communication step {h!r} s")
    return k


def data_flow_order(blocks, plant_outputs) -> tuple[list, dict]:
    """(the blocks in data-flow order, signal -> writer name): a block runs after the blocks whose outputs it
    reads (the plant's outputs are always available; ties keep the given order). A :class:`WiringError` for
    repeated names, a signal written twice, a signal nobody writes, or an algebraic loop among the blocks."""
    names = [b.name for b in blocks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise WiringError(f"block names must be unique, repeated: {', '.join(dup)}")
    writer = dict.fromkeys(plant_outputs, "plant")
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
    return ordered, writer


__all__ = ["Unit", "WiringError", "data_flow_order"]
