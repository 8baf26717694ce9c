"""An SSP system parsed and validated against the FMUs it names: :func:`load_ssp`.

:func:`load_ssp` reads an ``.ssp`` archive, an extracted folder or a ``.ssd`` file. A missing
FMU, an unknown component, connector or parameter, a connection against the FMU's causalities
all end in one :class:`~.ssp_format.SSPError` listing every problem with the file it came from.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from fmikit.archive import ArchiveError, parse_xml, read_model_description, read_xml_file, safe_extract
from fmu_plant.plant_fmu import PLANT_INPUTS, PLANT_OUTPUTS

from .ssp_bindings import PARAMETER_SET_TYPE as PARAMETER_SET_TYPE  # re-exported
from .ssp_bindings import UNSUPPORTED_VALUE_TYPES as UNSUPPORTED_VALUE_TYPES
from .ssp_bindings import _float, _parse_bindings, _relative_file
from .ssp_format import FMU_TYPE, NS, OSP_ANNOTATION, SSD_NAME, SSPError, q


@dataclass
class SSPComponent:
    name: str
    source: str
    fmu: Path
    connectors: dict  # name -> kind
    parameters: dict  # name -> value (float, int, bool or str): every binding applied, in order
    variables: dict = field(default_factory=dict)  # FMU variable name -> fmpy ScalarVariable
    connector_types: dict = field(default_factory=dict)  # name -> "Real" | "Integer" | ... | None (not given)
    #: the component's own ssd:ParameterBindings, in document order (set name, prefix, source, values)
    bindings: list = field(default_factory=list)
    fmi_version: str = ""

    def unit_of(self, variable: str) -> str | None:
        """The unit the modelDescription declares for ``variable`` (its own or its type's), None if none."""
        var = self.variables.get(variable)
        if var is None:
            return None
        return getattr(var, "unit", None) or getattr(getattr(var, "declaredType", None), "unit", None) or None

    def type_of(self, variable: str) -> str | None:
        """The exchanged type of ``variable``: Real, Integer, Boolean or String (FMI 3.0's Float64 is Real, its
        integer types Integer, as :mod:`cosim.system.fmuinfo` maps them); None if unknown."""
        from ..system.fmuinfo import _TYPE

        var = self.variables.get(variable)
        return None if var is None else _TYPE.get(var.type, var.type)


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
    #: ``{(component, variable): value}`` bound by the ssd:System element's own bindings
    system_bindings: dict = field(default_factory=dict)
    #: the folder holding SystemStructure.ssd (where FMU and .ssv sources are resolved)
    folder: Path | None = None

    def close(self):
        if self._tmp:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def recorded_outputs(self) -> list[tuple[str, str]]:
        """What every engine records: each output connector of each component (connected or not), in the
        order of the SSD, then every start of a connection; (component, variable) once each."""
        out = [(c.name, con) for c in self.components.values() for con, kind in c.connectors.items()
               if kind == "output" or (kind is None and getattr(c.variables.get(con), "causality", None) == "output")]
        return list(dict.fromkeys([*out, *(c.start for c in self.connections)]))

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

    An archive is checked and extracted by :func:`fmikit.archive.safe_extract` (a refused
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
    _refuse_unsupported(system, problems)
    components = _parse_components(system, ssd.parent, problems, read_model_description)
    bound = _apply_system_bindings(system, components, ssd.parent, problems)
    for comp in components.values():
        if comp.variables:
            _check_variables(comp, problems)
    connections = _parse_connections(system, components, problems)
    start_time, stop_time, step = _parse_experiment(root, problems)
    if problems:
        raise SSPError(problems, source)
    return SSPSystem(root.get("name", ""), source, components, connections, start_time, stop_time, step, tmp,
                     bound, ssd.parent)


def _refuse_unsupported(system: ET.Element, problems: list) -> None:
    """Constructs of SSP 1.0 that are not run, each refused by name: signal dictionaries, connectors of the
    system itself (a system's inputs and outputs), connections with a transformation and connections to the
    system's own connectors."""
    where = f"{SSD_NAME}: ssd:System {system.get('name', '')!r}"
    if system.find("ssd:SignalDictionaries", NS) is not None:
        problems.append(f"{where}: ssd:SignalDictionaries are not supported (connect the components directly)")
    if system.find("ssd:Connectors/ssd:Connector", NS) is not None:
        names = [c.get("name") for c in system.iterfind("ssd:Connectors/ssd:Connector", NS)]
        problems.append(f"{where}: connectors of the system itself ({', '.join(map(repr, names))}) are not "
                        "supported (a system's inputs and outputs; connect the components directly)")
    for i, el in enumerate(system.iterfind("ssd:Connections/ssd:Connection", NS)):
        label = (f"connection {i + 1} ({el.get('startElement')}.{el.get('startConnector')} -> "
                 f"{el.get('endElement')}.{el.get('endConnector')})")
        for child in el:
            name = child.tag.rsplit("}", 1)[-1]
            if name.endswith("Transformation"):
                problems.append(f"{label}: ssc:{name} is not supported (connections carry values unchanged)")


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


#: component types of SSP 1.0 other than an FMU: a nested SSD or SSP
NESTED_TYPES = ("application/x-ssp-definition", "application/x-ssp-package")


def _parse_components(system: ET.Element, base: Path, problems: list, read_model_description) -> dict:
    """``{name: SSPComponent}`` of ``ssd:Elements``; each FMU's modelDescription is read and checked.

    Only FMU components (co-simulation, FMI 2.0 or 3.0) are run: a nested ``ssd:System``, an
    ``ssd:SignalDictionaryReference``, a component whose type is an SSD/SSP or whose implementation is
    ModelExchange is refused by name."""
    components = {}
    for el in system.iterfind("ssd:Elements/*", NS):
        cname = el.get("name")
        tag = el.tag.rsplit("}", 1)[-1]
        if el.tag == q("ssd:System"):
            problems.append(f"element {cname!r}: a nested ssd:System is not supported (flatten the system: every "
                            "component in the top-level ssd:Elements)")
            continue
        if el.tag != q("ssd:Component"):
            problems.append(f"element {cname!r}: ssd:{tag} is not supported (only ssd:Component elements)"
                            if el.tag.startswith(f"{{{NS['ssd']}}}") else
                            f"element {cname!r}: only ssd:Component elements are supported, got {el.tag}")
            continue
        if cname in components:
            problems.append(f"component {cname!r}: the name is used twice")
            continue
        if not cname:
            problems.append(f"element {len(components) + 1}: an ssd:Component without a name")
            continue
        ctype = el.get("type", FMU_TYPE)
        if ctype != FMU_TYPE:
            nested = " (a nested SSP is not supported)" if ctype in NESTED_TYPES else ""
            problems.append(f"component {cname!r}: type {ctype!r} is not supported{nested}; only {FMU_TYPE}")
            continue
        if el.get("implementation", "any") not in ("any", "CoSimulation"):
            problems.append(f"component {cname!r}: implementation {el.get('implementation')!r} is not supported "
                            "(only co-simulation FMUs are stepped)")
            continue
        src = el.get("source") or ""
        fmu = _component_file(base, src, cname, problems)
        connectors, types = _parse_connectors(el, cname, problems)
        comp = SSPComponent(cname, src, fmu or base / "?", connectors, {}, connector_types=types)
        for b in _parse_bindings(el, f"component {cname!r}", base, problems):
            comp.parameters.update(b.values)
            comp.bindings.append(b)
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
        if md.coSimulation is None:
            problems.append(f"component {cname!r}: FMU {src!r} has no co-simulation interface (model exchange "
                            "only); only co-simulation FMUs are stepped")
            continue
        comp.fmi_version = str(md.fmiVersion)
        comp.variables = {v.name: v for v in md.modelVariables}
    return components


def _apply_system_bindings(system: ET.Element, components: dict, base: Path, problems: list) -> dict:
    """Apply the ``ssd:ParameterBindings`` of the ``ssd:System`` element to its components.

    Their parameters are named ``component.variable`` (after the binding's prefix is removed); they
    override the components' own bindings (the outer binding wins). Returns ``{(component, variable):
    value}``; a name that addresses no component is a problem naming it (a system has no connectors here).
    """
    bound = {}
    for b in _parse_bindings(system, "SystemStructure.ssd: ssd:System", base, problems):
        for name, value in b.values.items():
            cname, dot, var = name.partition(".")
            comp = components.get(cname)
            if not dot or not var or comp is None:
                problems.append(f"{b.where}: parameter {name!r} names no component's variable (expected "
                                f"component.variable; components: {', '.join(components) or 'none'})")
                continue
            comp.parameters[var] = value
            bound[(cname, var)] = value
    return bound


def _component_file(base: Path, src: str, cname: str, problems: list) -> Path | None:
    """The FMU file ``src`` names, a relative path inside the SSP's folder; else a problem and None."""
    if not src:
        problems.append(f"component {cname!r}: no source (the FMU file)")
        return None
    return _relative_file(base, src, f"component {cname!r}: source {src!r}", problems)


#: connector types of SSP 1.0 that are exchanged (ssc:Enumeration and ssc:Binary are refused by name)
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String")


def _parse_connectors(el: ET.Element, cname: str, problems: list) -> tuple[dict, dict]:
    """(``{name: kind}``, ``{name: type}``) of a component's ``ssd:Connectors``; unnamed or repeated connectors
    are problems, and so is a type other than ssc:Real/Integer/Boolean/String (a connector without one is Real
    when its variable is)."""
    connectors, types = {}, {}
    for c in el.iterfind("ssd:Connectors/ssd:Connector", NS):
        name = c.get("name")
        if not name:
            problems.append(f"component {cname!r}: an ssd:Connector without a name")
        elif name in connectors:
            problems.append(f"component {cname!r}: connector {name!r} is declared twice")
        else:
            connectors[name] = c.get("kind")
            typed = [child.tag.rsplit("}", 1)[-1] for child in c if child.tag.startswith(f"{{{NS['ssc']}}}")]
            typed = [t for t in typed if t not in ("Dimension",)]
            if typed and typed[0] not in CONNECTOR_TYPES:
                problems.append(f"component {cname!r}: connector {name!r}: ssc:{typed[0]} connectors are not "
                                "supported (only ssc:Real, Integer, Boolean, String)")
            types[name] = typed[0] if typed else None
    return connectors, types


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
        where = (f"connection {i + 1} ({start[0] or '(system)'}.{start[1]} -> "
                 f"{end[0] or '(system)'}.{end[1]})")
        ok = True
        for (cname, con), role, causality in ((start, "start", "output"), (end, "end", "input")):
            comp = components.get(cname)
            if cname is None:
                problems.append(f"{where}: the {role} is a connector of the system itself (no {role}Element); "
                                "not supported: connect the components directly")
                ok = False
            elif comp is None:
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
            a, b = components[start[0]].type_of(start[1]), components[end[0]].type_of(end[1])
            if a is not None and b is not None and a != b:
                problems.append(f"{where}: {start[0]}.{start[1]} is {a} but {end[0]}.{end[1]} is {b}")
                ok = False
            ua, ub = components[start[0]].unit_of(start[1]), components[end[0]].unit_of(end[1])
            if ua and ub and ua != ub:
                problems.append(f"{where}: the units differ: {start[0]}.{start[1]} is in {ua!r}, "
                                f"{end[0]}.{end[1]} in {ub!r} (the modelDescriptions' declared units)")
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
