"""What the foreign engines of :mod:`.engines` are handed for a loaded SSP system: the package as a file or a
folder, and fmpy's ``parameter_set`` of the resolved values (refused, naming why, where fmpy would run the package
otherwise than resolved).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .ssp_format import SSPError
from .ssp_load import SSPSystem


def _folder_or_file(system: SSPSystem) -> str:
    """The package as the loader read it: the extracted folder of an archive, else what was given."""
    return str(system._tmp or system.source)


def _ssp_file(system: SSPSystem) -> str:
    """What fmpy's simulate_ssp opens: the archive load_ssp checked (fmpy extracts it again itself)."""
    src = Path(system.source)
    if src.is_file() and src.suffix == ".ssp":
        return str(src)
    raise SSPError(["the fmpy engine runs .ssp archives only (simulate_ssp opens the archive itself); zip the "
                    "folder"], system.source)


@dataclass
class _FmpyParameter:
    name: str
    value: object


@dataclass
class _FmpyParameterSet:
    parameters: list


def fmpy_parameter_set(system: SSPSystem) -> _FmpyParameterSet:
    """The resolved values as fmpy's ``parameter_set`` (``component.variable`` names).

    fmpy matches a name to a component by ``startswith(component name)``, sets every input connector of a
    component to its connector value (0 until connected) in every step and cannot set a String: a package
    fmpy would run otherwise than resolved is refused, naming why."""
    problems, params = [], []
    names = list(system.components)
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                problems.append(f"component {b!r}: its name starts with the name of component {a!r}; fmpy would "
                                f"apply {a!r}'s parameters to it")
    connected = {c.end for c in system.connections}
    for comp in system.components.values():
        for var, value in comp.parameters.items():
            v = comp.variables.get(var)
            if comp.connectors.get(var) == "input" and (comp.name, var) not in connected:
                problems.append(f"component {comp.name!r}: input connector {var!r} is bound to {value!r} but "
                                "unconnected; fmpy sets it to 0 in every step (drop the connector)")
            if isinstance(value, str):
                if v is not None and v.start == value:
                    continue  # the FMU's own start value: nothing to set
                problems.append(f"component {comp.name!r}: String parameter {var!r} = {value!r}; fmpy's "
                                "simulate_ssp cannot set a String")
                continue
            params.append(_FmpyParameter(f"{comp.name}.{var}", value))
    if problems:
        raise SSPError(problems, system.source)
    return _FmpyParameterSet(params)
