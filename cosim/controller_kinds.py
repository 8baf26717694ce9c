"""The one registry of controller kinds: what ``controller: {type: KIND, ...}`` may name.

Each :class:`ControllerKind` holds, in one place, the kind's config model (a pydantic model whose ``type``
field is ``Literal[KIND]``; :mod:`cosim.schema` builds the scenario's ``controller`` union from the registry),
whether it reads the setpoint (``x_des``, ``y_des``: a setpoint block is then added), the signals it writes
besides the commands, and its block factory (``factory(scenario, outputs, plant_fmu) -> [Block]``, see
:mod:`cosim.blocks`). The built-in kinds (pd, open_loop, policy, pid, lqr, mpc) are registered by
:mod:`cosim.schema` (config) and :mod:`cosim.blocks` (factory); another package adds a kind with one call,
:func:`cosim.blocks.register_controller` (which also rebuilds the scenario model so files may use it). How to
add one: CONTRIBUTING.md.
"""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Annotated

from pydantic import BaseModel, Field


@dataclass(frozen=True)
class ControllerKind:
    """``extra_outputs``: the signals written besides the commands, a tuple or ``"module:NAME"`` of one
    (read on first use, so registering imports nothing heavy); see :func:`extra_outputs`."""

    name: str
    config: type[BaseModel]
    reads_setpoint: bool = True
    extra_outputs: tuple[str, ...] | str = ()
    factory: Callable | None = None


KINDS: dict[str, ControllerKind] = {}


def register_kind(name: str, config: type[BaseModel] | None = None, *, reads_setpoint: bool | None = None,
                  extra_outputs: tuple[str, ...] | str | None = None, factory: Callable | None = None
                  ) -> ControllerKind:
    """Register a controller kind, or update the given parts of a registered one."""
    old = KINDS.get(name)
    if old is None:
        if config is None:
            raise ValueError(f"controller kind {name!r}: a new kind needs its config model")
        tags = typing.get_args(config.model_fields["type"].annotation) if "type" in config.model_fields else ()
        if tags != (name,):
            raise ValueError(f"controller kind {name!r}: its config model needs `type: Literal[{name!r}]`")
        kind = ControllerKind(name, config, True if reads_setpoint is None else reads_setpoint,
                              extra_outputs if isinstance(extra_outputs, str) else tuple(extra_outputs or ()),
                              factory)
    else:
        changes = {k: v for k, v in (("config", config), ("reads_setpoint", reads_setpoint),
                                     ("extra_outputs", extra_outputs if extra_outputs is None or
                                      isinstance(extra_outputs, str) else tuple(extra_outputs)),
                                     ("factory", factory)) if v is not None}
        kind = replace(old, **changes)
    KINDS[name] = kind
    return kind


def controller_union():
    """The discriminated union of every registered kind's config model (the scenario's ``controller``)."""
    models = tuple(k.config for k in KINDS.values())
    union = models[0] if len(models) == 1 else typing.Union[models]  # noqa: UP007 (a runtime tuple)
    return Annotated[union, Field(discriminator="type")]


def setpoint_kinds() -> tuple[str, ...]:
    """The kinds that read the setpoint."""
    return tuple(k.name for k in KINDS.values() if k.reads_setpoint)


def kind_names() -> tuple[str, ...]:
    return tuple(KINDS)


def extra_outputs(name: str) -> tuple[str, ...]:
    """The signals kind ``name`` writes besides the commands (() for an unknown kind)."""
    kind = KINDS.get(name)
    if kind is None:
        return ()
    if isinstance(kind.extra_outputs, str):
        import importlib

        module, _, attr = kind.extra_outputs.partition(":")
        return tuple(getattr(importlib.import_module(module), attr))
    return kind.extra_outputs


__all__ = ["KINDS", "ControllerKind", "controller_union", "extra_outputs", "kind_names", "register_kind",
           "setpoint_kinds"]
