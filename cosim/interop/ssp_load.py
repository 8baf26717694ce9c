"""An SSP system parsed and validated against the FMUs it names: :func:`load_ssp`.

:func:`load_ssp` reads an ``.ssp`` archive, an extracted folder or a ``.ssd`` file. A missing
FMU, an unknown component, connector or parameter, a connection against the FMU's causalities
all end in one :class:`~.ssp_format.SSPError` listing every problem with the file it came from.
"""

from __future__ import annotations

import math
import os
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from fmu_plant.archive import ArchiveError, parse_xml, read_model_description, read_xml_file, safe_extract
from fmu_plant.runtime import PLANT_INPUTS, PLANT_OUTPUTS

from .ssp_format import NS, OSP_ANNOTATION, SSD_NAME, VALUE_TYPES, SSPError, q


@dataclass
class SSPComponent:
    name: str
    source: str
    fmu: Path
    connectors: dict  # name -> kind
    parameters: dict  # name -> value (float or str)
    variables: dict = field(default_factory=dict)  # FMU variable name -> fmpy ScalarVariable


@dataclass
class SSPConnection:
    start: tuple[str, str]
    end: tuple[str, str]


@dataclass
class SSPSystem:
    """A validated SSP system; ``close()`` removes the folder an archive was extracted to."""

    name: str
    source: str
    components: dict
    connections: list
    start_time: float
    stop_time: float | None
    step_size: float | None
    _tmp: str | None = None

    def close(self):
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def plant_name(self) -> str:
        """The component with the plant FMU's interface (inputs u1.. and outputs x..)."""
        found = [c.name for c in self.components.values()
                 if all(v in c.variables and c.variables[v].causality == "input" for v in PLANT_INPUTS)
                 and all(v in c.variables and c.variables[v].causality == "output" for v in PLANT_OUTPUTS)]
        if len(found) != 1:
            raise SSPError([f"expected exactly one component with the plant's interface "
                            f"({', '.join(PLANT_INPUTS)} -> {', '.join(PLANT_OUTPUTS)}), found "
                            f"{len(found)}{': ' + ', '.join(found) if found else ''}"], self.source)
        return found[0]


def load_ssp(path: os.PathLike | str) -> SSPSystem:
    """Parse and validate an SSP (``.ssp`` archive, folder or ``.ssd``); raise :class:`SSPError`.

    An archive is checked and extracted by :func:`fmu_plant.archive.safe_extract` (a refused
    member names the archive and the member); every FMU it names is checked the same way
    before its modelDescription (without DTD) is read.
    """
    path = Path(path)
    source = str(path)
    tmp = None
    if not path.exists():
        raise SSPError(["no such file or folder"], source)
    if path.is_file() and path.suffix == ".ssp":
        try:
            tmp = str(safe_extract(path, kind="ssp"))
        except ArchiveError as e:
            raise SSPError([_archive_problem(e)], source) from None
        ssd = Path(tmp) / SSD_NAME
    elif path.is_dir():
        ssd = path / SSD_NAME
    else:
        ssd = path
    try:
        return _parse(ssd, source, tmp, read_model_description)
    except BaseException:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
        raise


def _archive_problem(e: ArchiveError) -> str:
    """An :class:`ArchiveError` as one problem line: ``member 'x': problem`` (or the problem)."""
    return f"member {e.member!r}: {e.problem}" if e.member is not None else e.problem


def _parse(ssd: Path, source: str, tmp, read_model_description) -> SSPSystem:
    root = _read_root(ssd, source)
    problems = []
    if not str(root.get("version", "")).startswith("1."):
        problems.append(f"{SSD_NAME}: version {root.get('version')!r} is not SSP 1.x")
    system = root.find("ssd:System", NS)
    if system is None:
        raise SSPError([f"{SSD_NAME}: no ssd:System element"], source)
    components = _parse_components(system, ssd.parent, problems, read_model_description)
    connections = _parse_connections(system, components, problems)
    start_time, stop_time, step = _parse_experiment(root, problems)
    if problems:
        raise SSPError(problems, source)
    return SSPSystem(root.get("name", ""), source, components, connections, start_time, stop_time, step, tmp)


def _read_root(ssd: Path, source: str) -> ET.Element:
    """The root element of ``ssd``; a missing or malformed file is an :class:`SSPError` at once."""
    if not ssd.is_file():
        raise SSPError([f"{SSD_NAME} is missing"], source)
    try:
        root = parse_xml(read_xml_file(ssd), SSD_NAME)
    except ArchiveError as e:
        raise SSPError([f"{SSD_NAME}: {e.problem}"], source) from None
    if root.tag != q("ssd:SystemStructureDescription"):
        raise SSPError([f"{SSD_NAME}: the root element is {root.tag!r}, not ssd:SystemStructureDescription"], source)
    return root


def _float(text, what, problems):
    """``text`` as a finite float; anything else (also inf and NaN) is a problem naming ``what``."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        problems.append(f"{what}: expected a number, got {text!r}")
        return None
    if not math.isfinite(v):
        problems.append(f"{what}: expected a finite number, got {text!r}")
        return None
    return v


def _integer(text, what, problems):
    """``text`` as an FMI Integer (a whole number in the 32-bit range); else a problem naming ``what``."""
    try:
        v = int(str(text).strip())
    except (TypeError, ValueError):
        problems.append(f"{what}: expected an integer, got {text!r}")
        return None
    if not -2**31 <= v < 2**31:
        problems.append(f"{what}: {v} is outside the 32-bit range of an FMI Integer")
        return None
    return v


def _parse_parameters(comp_el, cname, problems) -> dict:
    values = {}
    for pset in comp_el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if pset.get("source"):
            problems.append(f"component {cname!r}: external parameter files (source={pset.get('source')!r}) "
                            "are not supported; use inline ssd:ParameterValues")
            continue
        for p in pset.iterfind("ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
            pname = p.get("name")
            typed = [(t, p.find(f"ssv:{t}", NS)) for t in VALUE_TYPES]
            typed = [(t, el) for t, el in typed if el is not None]
            if not typed:
                problems.append(f"component {cname!r}: parameter {pname!r} has no ssv:Real/Integer/Boolean/String value")
                continue
            t, el = typed[0]
            raw = el.get("value")
            what = f"component {cname!r}: parameter {pname!r} (ssv:{t} value)"
            if not pname:
                problems.append(f"component {cname!r}: an ssv:Parameter without a name")
            elif raw is None:
                problems.append(f"{what}: no value attribute")
            elif t == "String":
                values[pname] = raw
            elif t == "Boolean":
                if raw not in ("true", "false", "1", "0"):
                    problems.append(f"{what}: expected true or false, got {raw!r}")
                else:
                    values[pname] = raw in ("true", "1")
            else:
                v = (_integer if t == "Integer" else _float)(raw, what, problems)
                if v is not None:
                    values[pname] = v
    return values


def _parse_components(system: ET.Element, base: Path, problems: list, read_model_description) -> dict:
    """``{name: SSPComponent}`` of ``ssd:Elements``; each FMU's modelDescription is read and checked."""
    components = {}
    for el in system.iterfind("ssd:Elements/*", NS):
        cname = el.get("name")
        if el.tag != q("ssd:Component"):
            problems.append(f"element {cname!r}: only ssd:Component elements are supported, got {el.tag}")
            continue
        if cname in components:
            problems.append(f"component {cname!r}: the name is used twice")
            continue
        if not cname:
            problems.append(f"element {len(components) + 1}: an ssd:Component without a name")
            continue
        src = el.get("source") or ""
        fmu = _component_file(base, src, cname, problems)
        connectors = _parse_connectors(el, cname, problems)
        comp = SSPComponent(cname, src, fmu or base / "?", connectors, _parse_parameters(el, cname, problems))
        components[cname] = comp
        if fmu is None:
            continue
        if not fmu.is_file():
            problems.append(f"component {cname!r}: FMU {src!r} not found (looked for {fmu})")
            continue
        try:
            md = read_model_description(fmu)
        except ArchiveError as e:
            problems.append(f"component {cname!r}: FMU {src!r}: {_archive_problem(e)}")
            continue
        comp.variables = {v.name: v for v in md.modelVariables}
        _check_variables(comp, problems)
    return components


def _component_file(base: Path, src: str, cname: str, problems: list) -> Path | None:
    """The FMU file ``src`` names, a relative path inside the SSP's folder; else a problem and None."""
    where = f"component {cname!r}: source {src!r}"
    if not src:
        problems.append(f"component {cname!r}: no source (the FMU file)")
        return None
    if "\\" in src or src.startswith("/") or ":" in src or any(ord(c) < 32 for c in src):
        problems.append(f"{where}: must be a relative path inside the SSP (no leading '/', no '\\', ':' or URI scheme)")
        return None
    root = base.resolve()
    fmu = (root / src).resolve()
    if ".." in src.split("/") or root not in fmu.parents:
        problems.append(f"{where}: leaves the SSP's folder")
        return None
    return fmu


def _parse_connectors(el: ET.Element, cname: str, problems: list) -> dict:
    """``{name: kind}`` of a component's ``ssd:Connectors``; unnamed or repeated connectors are problems."""
    connectors = {}
    for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        name = c.get("name")
        if not name:
            problems.append(f"component {cname!r}: an ssd:Connector without a name")
        elif name in connectors:
            problems.append(f"component {cname!r}: connector {name!r} is declared twice")
        else:
            connectors[name] = c.get("kind")
    return connectors


def _check_variables(comp: SSPComponent, problems: list) -> None:
    """Connectors and parameters of ``comp`` against the variables (and causalities) of its FMU."""
    cname, src = comp.name, comp.source
    names = ", ".join(comp.variables)
    for con, kind in comp.connectors.items():
        var = comp.variables.get(con)
        if var is None:
            problems.append(f"component {cname!r}: connector {con!r} is not a variable of {src} (has: {names})")
        elif kind in ("input", "output", "parameter") and var.causality != kind:
            problems.append(f"component {cname!r}: connector {con!r} is declared {kind!r} but is "
                            f"{var.causality!r} in {src}")
    for pname in comp.parameters:
        var = comp.variables.get(pname)
        if var is None:
            problems.append(f"component {cname!r}: parameter {pname!r} is not a variable of {src} (has: {names})")
        elif var.causality not in ("parameter", "input"):
            problems.append(f"component {cname!r}: {pname!r} is a(n) {var.causality} of {src}, not a "
                            "parameter or input, and cannot be given a start value")


def _parse_connections(system: ET.Element, components: dict, problems: list) -> list[SSPConnection]:
    """The valid ``ssd:Connections`` (output -> input of known connectors); every input fed at most once."""
    connections = []
    for i, el in enumerate(system.iterfind("ssd:Connections/ssd:Connection", NS)):
        start = (el.get("startElement"), el.get("startConnector"))
        end = (el.get("endElement"), el.get("endConnector"))
        where = f"connection {i + 1} ({start[0]}.{start[1]} -> {end[0]}.{end[1]})"
        ok = True
        for (cname, con), role, causality in ((start, "start", "output"), (end, "end", "input")):
            comp = components.get(cname)
            if comp is None:
                problems.append(f"{where}: unknown component {cname!r} (has: {', '.join(components)})")
                ok = False
            elif con not in comp.connectors:
                problems.append(f"{where}: unknown connector {con!r} of component {cname!r} "
                                f"(declared: {', '.join(comp.connectors)})")
                ok = False
            elif con in comp.variables and comp.variables[con].causality != causality:
                problems.append(f"{where}: the {role} {cname}.{con} must be an {causality}")
                ok = False
        if ok:
            connections.append(SSPConnection(start, end))
    inputs_fed = {}
    for c in connections:
        if c.end in inputs_fed:
            problems.append(f"input {c.end[0]}.{c.end[1]} is connected twice (from {inputs_fed[c.end]} and "
                            f"{c.start[0]}.{c.start[1]})")
        inputs_fed[c.end] = f"{c.start[0]}.{c.start[1]}"
    return connections


def _parse_experiment(root: ET.Element, problems: list) -> tuple[float, float | None, float | None]:
    """(start time, stop time, communication step) of ``ssd:DefaultExperiment`` and its OSP annotation."""
    start_time, stop_time, step = 0.0, None, None
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        where = f"{SSD_NAME}: ssd:DefaultExperiment"
        start_time = _float(exp.get("startTime", "0"), f"{where} startTime", problems) or 0.0
        if exp.get("stopTime") is not None:
            stop_time = _float(exp.get("stopTime"), f"{where} stopTime", problems)
            if stop_time is not None and stop_time <= start_time:
                problems.append(f"{where} stopTime: {exp.get('stopTime')!r} must be after startTime {start_time!r}")
                stop_time = None
        for alg in exp.iterfind(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/"
                                "osp:FixedStepAlgorithm", NS):
            what = f"{where}/ssd:Annotations/osp:FixedStepAlgorithm baseStepSize"
            step = _float(alg.get("baseStepSize"), what, problems)
            if step is not None and step <= 0.0:
                problems.append(f"{what}: {alg.get('baseStepSize')!r} must be > 0")
                step = None
    return start_time, stop_time, step
