"""What a system needs from an FMU's modelDescription, read safely (:func:`fmikit.archive.read_model_description`:
the archive checked, no DTD, nothing extracted) into plain data: :class:`FMUInfo`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

from fmikit.archive import ArchiveError, read_model_description

#: modelDescription types -> the exchanged type (FMI 3.0 Float64/Float32 are Real, the integers Integer)
_TYPE = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer", "Enumeration": "Integer",
         "Int8": "Integer", "UInt8": "Integer", "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer",
         "UInt32": "Integer", "Int64": "Integer", "UInt64": "Integer", "Boolean": "Boolean", "String": "String"}


@dataclass(frozen=True)
class VarInfo:
    """``type``: the exchanged type (Real | Integer | Boolean | String, or the modelDescription's own name
    for others); ``fmi_type``: the modelDescription's (Float64, Float32, Int8 ... UInt64, Enumeration, ...)."""

    name: str
    causality: str
    variability: str | None
    type: str
    unit: str | None
    start: object
    fmi_type: str = ""


@dataclass(frozen=True)
class FMUInfo:
    """``fmi``: 2 or 3; ``variables``: by name; ``feedthrough``: output -> the inputs it depends on directly
    (None: not declared, so every input, as the standard says)."""

    path: Path
    fmi: int
    model_name: str
    guid: str
    generation_tool: str | None
    cosimulation: bool
    variables: dict
    feedthrough: dict

    def of(self, causality: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.causality == causality]


_CACHE: dict[tuple, FMUInfo] = {}
_LOCK = threading.Lock()


def _unit(v) -> str | None:
    if v.unit:
        return v.unit
    dt = getattr(v, "declaredType", None)
    return getattr(dt, "unit", None) or None


def fmu_info(path: Path) -> FMUInfo:
    """The FMU's :class:`FMUInfo` (cached per path, size and modification time); :class:`ArchiveError` when
    the archive or its modelDescription is refused."""
    path = Path(path)
    st = path.stat()
    key = (str(path), st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)  # (the file by its name and identity)
    with _LOCK:
        if key in _CACHE:
            return _CACHE[key]
    md = read_model_description(path)
    variables = {}
    for v in md.modelVariables:
        variables[v.name] = VarInfo(v.name, v.causality or "local", v.variability, _TYPE.get(v.type, v.type),
                                    _unit(v), v.start, v.type)
    inputs = {n for n, v in variables.items() if v.causality == "input"}
    ft = {}
    for u in md.outputs or ():
        name = u.variable.name
        ft[name] = None if u.dependencies is None else {d.name for d in u.dependencies if d.name in inputs}
    for name, v in variables.items():  # an output the ModelStructure does not list: dependencies unknown
        if v.causality == "output" and name not in ft:
            ft[name] = None
    guid = getattr(md, "guid", None) or getattr(md, "instantiationToken", None) or ""
    info = FMUInfo(path, int(md.fmiVersion.split(".")[0]), md.modelName, guid, md.generationTool,
                   md.coSimulation is not None, variables, ft)
    with _LOCK:
        _CACHE[key] = info
    return info


__all__ = ["ArchiveError", "FMUInfo", "VarInfo", "fmu_info"]
