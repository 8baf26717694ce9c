"""SSP packages and the resolved system model (:class:`cosim.system.System`), both ways.

* :func:`to_system`: a loaded package (:class:`~.ssp_load.SSPSystem`) as a :class:`System` that
  :func:`cosim.system.run_system` runs: every component an FMU component (its bound parameters as
  ``parameters``, bound inputs and other variables as ``start``), the connections, the experiment, the
  Gauss-Seidel order of ``ssd:Elements`` and every output connector recorded;
* :func:`export_system_ssp`: a system (a system scenario file, ``kind: system``) as an SSP 1.0 package:
  every FMU component an ``ssd:Component`` (its FMU under ``resources/``), a connector for every output
  and every connected input (an unconnected input keeps its start value as a binding: fmpy's
  ``simulate_ssp`` would set a declared input connector to 0 in every step), the values in the one named
  parameter set inline on each component and in ``resources/default.ssv`` with qualified names, the
  experiment and the step (``osp:FixedStepAlgorithm``). Values are written only in forms every engine
  applies (no ``ssv:String``: :func:`~.ssp_export.portable_values`). A block component is embedded as its
  FMU twin where it has one (:data:`FMU_TWINS`: the ``pd`` block as the native PD controller FMU, the
  block's law as its parameters and its step as the FMU's ``sample_period``); any other block is refused
  by name.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

from fmikit.errors import ScenarioError

from .ssp_format import FMU_TYPE, OSP_ANNOTATION, PARAMETER_FILE, PARAMETER_SET, SSD_NAME, q
from .ssp_load import SSPSystem

#: FMI types as SSP connector types (ssc:Real, ...)
_CONNECTOR_TYPE = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}


def to_system(ssp: SSPSystem, step: float, stop_time: float, exchange: str = "gauss-seidel"):
    """``ssp`` as a :class:`cosim.system.System` (FMU paths inside the folder the loaded package owns)."""
    from ..system import Component, Connection, System

    comps = []
    for c in ssp.components.values():
        params = {k: v for k, v in c.parameters.items()
                  if getattr(c.variables.get(k), "causality", None) == "parameter"}
        start = {k: v for k, v in c.parameters.items() if k not in params}
        comps.append(Component(c.name, "fmu", fmu=Path(c.fmu), fmi=3 if c.fmi_version.startswith("3") else 2,
                               parameters=params, start=start))
    conns = [Connection(s[0], s[1], e[0], e[1]) for s, e in ((c.start, c.end) for c in ssp.connections)]
    record = [f"{comp}.{var}" for comp, var in ssp.recorded_outputs()]
    return System(ssp.name or "ssp", tuple(comps), tuple(conns), float(step), float(stop_time),
                  start_time=ssp.start_time, exchange=exchange, order=tuple(ssp.components), record=tuple(record),
                  source=ssp.source)


def _values(parent, values: Mapping[str, object], prefix: str = "") -> None:
    for key, value in values.items():
        p = ET.SubElement(parent, q("ssv:Parameter"), {"name": prefix + key})
        if isinstance(value, bool):
            ET.SubElement(p, q("ssv:Boolean"), {"value": "true" if value else "false"})
        elif isinstance(value, int):
            ET.SubElement(p, q("ssv:Integer"), {"value": str(value)})
        else:
            ET.SubElement(p, q("ssv:Real"), {"value": repr(float(value))})


def system_ssd(system, sources: Mapping[str, str], infos: Mapping[str, object], values: Mapping[str, dict]) -> bytes:
    """The SystemStructure.ssd of ``system`` (every component an FMU; ``sources``: component -> file in the
    package; ``infos``: component -> :class:`cosim.system.fmuinfo.FMUInfo`; ``values``: component -> bound
    values)."""
    fed = {(c.dst, c.dst_var) for c in system.connections}
    root = ET.Element(q("ssd:SystemStructureDescription"), {"version": "1.0", "name": system.name})
    sysel = ET.SubElement(root, q("ssd:System"), {"name": system.name,
                                                   "description": system.description or f"system {system.name}"})
    elements = ET.SubElement(sysel, q("ssd:Elements"))
    by_name = {c.name: c for c in system.components}
    for comp in (by_name[n] for n in system.order):  # the Gauss-Seidel order: the master runs ssd:Elements in order
        info = infos[comp.name]
        el = ET.SubElement(elements, q("ssd:Component"), {"name": comp.name, "type": FMU_TYPE,
                                                          "source": sources[comp.name]})
        conns = ET.SubElement(el, q("ssd:Connectors"))
        for v in info.variables.values():
            if v.type not in _CONNECTOR_TYPE:
                continue
            if v.causality == "output" or (v.causality == "input" and (comp.name, v.name) in fed):
                # no unit attribute: SSP 1.0 requires it to name an ssd:Units entry (the FMUs declare the units)
                ET.SubElement(ET.SubElement(conns, q("ssd:Connector"), {"name": v.name, "kind": v.causality}),
                              q(f"ssc:{_CONNECTOR_TYPE[v.type]}"))
        if values[comp.name]:
            binding = ET.SubElement(ET.SubElement(el, q("ssd:ParameterBindings")), q("ssd:ParameterBinding"))
            pset = ET.SubElement(ET.SubElement(binding, q("ssd:ParameterValues")), q("ssv:ParameterSet"),
                                 {"version": "1.0", "name": PARAMETER_SET})
            _values(ET.SubElement(pset, q("ssv:Parameters")), values[comp.name])
    connections = ET.SubElement(sysel, q("ssd:Connections"))
    for c in system.connections:
        ET.SubElement(connections, q("ssd:Connection"), {"startElement": c.src, "startConnector": c.src_var,
                                                         "endElement": c.dst, "endConnector": c.dst_var})
    exp = ET.SubElement(root, q("ssd:DefaultExperiment"), {"startTime": repr(float(system.start_time)),
                                                           "stopTime": repr(float(system.stop_time))})
    ann = ET.SubElement(ET.SubElement(exp, q("ssd:Annotations")), q("ssc:Annotation"), {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(ann, q("osp:Algorithm")), q("osp:FixedStepAlgorithm"),
                  {"baseStepSize": repr(float(system.step))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _ssv(values: Mapping[str, dict]) -> bytes:
    root = ET.Element(q("ssv:ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
    params = ET.SubElement(root, q("ssv:Parameters"))
    for comp, vals in values.items():
        _values(params, vals, f"{comp}.")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _pd_twin(comp, system, base_dir: Path) -> tuple[Path, dict]:
    """The native PD controller FMU and the values that make it the ``pd`` block ``comp`` (the FMU runs every
    base step and samples at the block's step, holding its outputs in between, as the block does)."""
    from controllers.native_build import ensure_native_pd_fmu

    from ..master import default_build_dir
    from ..native_loop import pd_fmu_parameters
    from ..system.blocks import BlockContext, build_block

    block = build_block(comp.block, comp.config, BlockContext(comp.name, comp.step_multiple * system.step, base_dir,
                                                              system.stop_time - system.start_time))
    return ensure_native_pd_fmu(default_build_dir()), {**pd_fmu_parameters(block), **comp.start}


#: block types with an FMU twin: block type -> function(component, system, base folder) -> (FMU, values)
FMU_TWINS = {"pd": _pd_twin}


def export_system_ssp(system_file, out: os.PathLike | str) -> Path:
    """Write a system scenario (path, mapping, :class:`cosim.system.SystemScenario` or a resolved
    :class:`cosim.system.System`) as an SSP 1.0 package."""
    from fmikit.fmu_archive import write_reproducible_zip

    from ..system import System, load_system
    from ..system.fmuinfo import fmu_info
    from .ssp_export import portable_values

    if isinstance(system_file, System):  # a resolved system: relative files from the folder of its source
        system = system_file
        source = system.source
        base_dir = Path(source).resolve().parent if source else Path.cwd()
    else:
        sc = load_system(system_file)
        system, source, base_dir = sc.system, sc.source, sc.base_dir
    out = Path(out)
    problems = []
    if out.suffix != ".ssp":
        problems.append(f"--out: an SSP package must end in .ssp, got {str(out)!r}")
    for comp in system.components:
        if comp.kind != "fmu" and comp.block not in FMU_TWINS:
            problems.append(f"components.{comp.name}: a {comp.block!r} block has no FMU to embed in an SSP (blocks "
                            f"with an FMU twin: {', '.join(FMU_TWINS)}); replace it with an FMU component")
        elif comp.kind == "fmu" and comp.step_multiple != 1:
            problems.append(f"components.{comp.name}.step: an SSP has one communication step for every component "
                            f"(this one runs every {comp.step_multiple} steps)")
    if system.record_every != 1:
        problems.append("record_interval: not exportable (every engine records every step)")
    if problems:
        raise ScenarioError(problems, source)
    sources, infos, values, files = {}, {}, {}, {}
    for comp in system.components:
        if comp.kind == "fmu":
            fmu, vals = Path(comp.fmu), comp.start_values()
        else:
            fmu, vals = FMU_TWINS[comp.block](comp, system, base_dir)
        src = f"resources/{fmu.name}"
        if src in files and files[src] != fmu.resolve():
            src = f"resources/{comp.name}_{fmu.name}"
        files[src] = fmu.resolve()
        sources[comp.name], infos[comp.name] = src, fmu_info(fmu)
        values[comp.name] = portable_values(vals, fmu, comp.name, problems)
    if problems:
        raise ScenarioError(problems, source)
    members = {SSD_NAME: system_ssd(system, sources, infos, values), PARAMETER_FILE: _ssv(values)}
    members.update({src: path.read_bytes() for src, path in files.items()})
    write_reproducible_zip(out, members)
    return out
