"""The closed loop as a system of FMUs: SSP 1.0 export, loading/validation, and running it.

* :func:`export_ssp` writes an SSP 1.0 package (a zip): ``SystemStructure.ssd`` describing the
  plant FMU and the PD controller FMU, their connections and the parameter values of the
  scenario (inline ``ssv:ParameterSet`` bindings), plus both FMUs under ``resources/``. The
  communication step travels in the Open Simulation Platform's annotation
  (``osp:FixedStepAlgorithm baseStepSize``) of ``ssd:DefaultExperiment``, which libcosim reads;
  libcosim loads the package itself, so no separate ``OspSystemStructure.xml`` is needed.
* :func:`load_ssp` parses an ``.ssp`` archive, an extracted folder or a ``.ssd`` file and
  validates it against the FMUs it names: a missing FMU, an unknown component, connector or
  parameter, a connection against the FMU's causalities all end in one :class:`SSPError`
  listing every problem with the file it came from.
* :func:`run_ssp` runs a loaded system in the project's master (:class:`cosim.master.Master`):
  the component with the plant's interface is the plant, every other component becomes an
  :class:`FMUBlock`. ``exchange="jacobi"`` delays every block output by one step
  (:class:`OneStepDelay`), the exchange order of libcosim's fixed-step algorithm.
* :func:`run_ssp_libcosim` runs the same package in libcosim.

Only scenarios that a pair of FMUs can express are exported: the plant as an FMU, the ``pd``
controller without motor limits, a constant setpoint from t = 0 (given to the controller FMU
as start values of its inputs ``x_des, y_des``) and no disturbances; anything else is a
:class:`~fmu_plant.core.errors.ScenarioError` naming the key.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from controllers.base import Block
from controllers.pd import CascadedPD
from fmu_plant.build import write_reproducible_zip
from fmu_plant.core.errors import ScenarioError
from fmu_plant.core.params import PlantParams
from fmu_plant.runtime import PLANT_INPUTS, PLANT_OUTPUTS, FMUInstance, PlantFMU, plant_parameters

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
OSP_ANNOTATION = "com.opensimulationplatform"
PLANT, CONTROLLER = "plant", "pd"
PD_OUTPUTS = ("u1", "u2")
SETPOINTS = ("x_des", "y_des")
EXCHANGES = ("gauss-seidel", "jacobi")
_TYPES = ("Real", "Integer", "Boolean", "String")


class SSPError(ScenarioError):
    """An SSP package is invalid (``problems`` lists each problem; ``source`` names the file)."""


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


# ------------------------------------------------------------------ export
def pd_fmu_parameters(block: CascadedPD) -> dict:
    """Start values of the PD controller FMU that make it behave exactly like ``block``."""
    law = block.law
    return {**law.gains(), "m": law.m, "g": law.g, "sample_period": law.sample_period,
            "phidot_des": law.phidot_des_mode, "x_loop_sign": law.x_loop_sign,
            "first_sample": block.first_sample}


def _exportable(sc) -> tuple[list[str], tuple[float, float]]:
    """Problems that keep ``sc`` from being an SSP of plant + PD FMU, and its constant setpoint."""
    problems = []
    if sc.plant.kind != "fmu":
        problems.append(f"plant.kind: {sc.plant.kind!r} cannot be exported (an SSP holds FMUs; use 'fmu')")
    if sc.controller.type != "pd":
        problems.append(f"controller.type: only 'pd' has a controller FMU, got {sc.controller.type!r}")
    elif sc.controller.motor_limits is not None:
        problems.append("controller.motor_limits: not exportable (there is no actuator FMU)")
    if sc.disturbances:
        problems.append(f"disturbances: {len(sc.disturbances)} given; not exportable (there are no source FMUs)")
    schedule, initial = sc.setpoint_schedule()
    setpoint = initial
    if schedule is None:
        problems.append("setpoint.waypoints: not exportable (only a constant setpoint from t = 0)")
    elif len(schedule) > 1 or (schedule and schedule[0][0] != 0.0):
        problems.append("setpoint.steps: not exportable (only a constant setpoint from t = 0)")
    elif schedule:
        setpoint = schedule[0][1:]
    return problems, setpoint


def _parameter_set(parent, name: str, values: Mapping[str, object]) -> None:
    binding = ET.SubElement(ET.SubElement(parent, _q("ssd:ParameterBindings")), _q("ssd:ParameterBinding"))
    pset = ET.SubElement(ET.SubElement(binding, _q("ssd:ParameterValues")), _q("ssv:ParameterSet"),
                         {"version": "1.0", "name": name})
    params = ET.SubElement(pset, _q("ssv:Parameters"))
    for key, value in values.items():
        p = ET.SubElement(params, _q("ssv:Parameter"), {"name": key})
        if isinstance(value, str):
            ET.SubElement(p, _q("ssv:String"), {"value": value})
        else:
            ET.SubElement(p, _q("ssv:Real"), {"value": repr(float(value))})


def _component(elements, name: str, source: str, connectors: Sequence[tuple[str, str]],
               parameters: Mapping[str, object]) -> None:
    comp = ET.SubElement(elements, _q("ssd:Component"), {"name": name, "type": FMU_TYPE, "source": source})
    conns = ET.SubElement(comp, _q("ssd:Connectors"))
    for var, kind in connectors:
        ET.SubElement(ET.SubElement(conns, _q("ssd:Connector"), {"name": var, "kind": kind}), _q("ssc:Real"))
    _parameter_set(comp, name, parameters)


def ssd_xml(name: str, description: str, plant_source: str, pd_source: str, plant_values: Mapping,
            pd_values: Mapping, start_time: float, stop_time: float, step_size: float) -> bytes:
    """The SystemStructure.ssd of plant + PD controller (both FMUs referenced by ``*_source``)."""
    root = ET.Element(_q("ssd:SystemStructureDescription"), {"version": "1.0", "name": name})
    system = ET.SubElement(root, _q("ssd:System"), {"name": "closed_loop", "description": description})
    elements = ET.SubElement(system, _q("ssd:Elements"))
    _component(elements, PLANT, plant_source,
               [(v, "input") for v in PD_OUTPUTS] + [(v, "output") for v in PLANT_OUTPUTS], plant_values)
    _component(elements, CONTROLLER, pd_source,
               [(v, "input") for v in (*SETPOINTS, *PLANT_OUTPUTS)] + [(v, "output") for v in PD_OUTPUTS],
               pd_values)
    connections = ET.SubElement(system, _q("ssd:Connections"))
    for var in PLANT_OUTPUTS:
        ET.SubElement(connections, _q("ssd:Connection"), {"startElement": PLANT, "startConnector": var,
                                                          "endElement": CONTROLLER, "endConnector": var})
    for var in PD_OUTPUTS:
        ET.SubElement(connections, _q("ssd:Connection"), {"startElement": CONTROLLER, "startConnector": var,
                                                          "endElement": PLANT, "endConnector": var})
    exp = ET.SubElement(root, _q("ssd:DefaultExperiment"),
                        {"startTime": repr(float(start_time)), "stopTime": repr(float(stop_time))})
    ann = ET.SubElement(ET.SubElement(exp, _q("ssd:Annotations")), _q("ssc:Annotation"), {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(ann, _q("osp:Algorithm")), _q("osp:FixedStepAlgorithm"),
                  {"baseStepSize": repr(float(step_size))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def export_ssp(scenario, out: os.PathLike | str, plant_fmu: os.PathLike | str | None = None,
               pd_fmu: os.PathLike | str | None = None) -> Path:
    """Write ``scenario`` (path, mapping or Scenario) as an SSP 1.0 package at ``out`` (``.ssp``)."""
    from controllers.fmu_build import ensure_pd_fmu

    from .blocks import build_blocks
    from .master import default_build_dir, plant_fmu_path
    from .scenario import load_scenario

    sc = load_scenario(scenario)
    out = Path(out)
    problems, setpoint = _exportable(sc)
    if out.suffix != ".ssp":
        problems.append(f"--out: an SSP package must end in .ssp, got {str(out)!r}")
    if problems:
        raise ScenarioError(problems, sc.source)
    pd_block = next(b for b in build_blocks(sc) if isinstance(b, CascadedPD))
    plant_fmu = Path(plant_fmu) if plant_fmu is not None else plant_fmu_path(sc.plant.fmu)
    pd_fmu = Path(pd_fmu) if pd_fmu is not None else ensure_pd_fmu(default_build_dir())
    for what, path in (("plant", plant_fmu), ("controller", pd_fmu)):
        if not path.is_file():
            raise ScenarioError([f"{what} FMU: no such file {str(path)!r}"], sc.source)
    plant_values = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                                    sc.plant.max_substep)
    pd_values = {**pd_fmu_parameters(pd_block), "x_des": setpoint[0], "y_des": setpoint[1]}
    plant_src, pd_src = f"resources/{plant_fmu.name}", f"resources/{pd_fmu.name}"
    if plant_src == pd_src:
        raise ScenarioError([f"plant and controller FMUs have the same file name {plant_fmu.name!r}"], sc.source)
    ssd = ssd_xml(sc.name, sc.description or f"quadcosim scenario {sc.name}: plant + cascaded PD",
                  plant_src, pd_src, plant_values, pd_values, 0.0, sc.duration, sc.communication_step)
    write_reproducible_zip(out, {SSD_NAME: ssd, plant_src: plant_fmu.read_bytes(), pd_src: pd_fmu.read_bytes()})
    return out


# -------------------------------------------------------------------- load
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


def _float(text, what, problems):
    try:
        return float(text)
    except (TypeError, ValueError):
        problems.append(f"{what}: expected a number, got {text!r}")
        return None


def _parse_parameters(comp_el, cname, problems) -> dict:
    values = {}
    for pset in comp_el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if pset.get("source"):
            problems.append(f"component {cname!r}: external parameter files (source={pset.get('source')!r}) "
                            "are not supported; use inline ssd:ParameterValues")
            continue
        for p in pset.iterfind("ssd:ParameterValues/ssv:ParameterSet/ssv:Parameters/ssv:Parameter", NS):
            pname = p.get("name")
            typed = [(t, p.find(f"ssv:{t}", NS)) for t in _TYPES]
            typed = [(t, el) for t, el in typed if el is not None]
            if not typed:
                problems.append(f"component {cname!r}: parameter {pname!r} has no ssv:Real/Integer/Boolean/String value")
                continue
            t, el = typed[0]
            raw = el.get("value")
            if t == "String":
                values[pname] = raw
            elif t == "Boolean":
                values[pname] = raw in ("true", "1")
            else:
                v = _float(raw, f"component {cname!r}: parameter {pname!r}", problems)
                if v is not None:
                    values[pname] = int(v) if t == "Integer" else v
    return values


def load_ssp(path: os.PathLike | str) -> SSPSystem:
    """Parse and validate an SSP (``.ssp`` archive, folder or ``.ssd``); raise :class:`SSPError`."""
    from fmpy import read_model_description

    path = Path(path)
    source = str(path)
    tmp = None
    if not path.exists():
        raise SSPError(["no such file or folder"], source)
    if path.is_file() and path.suffix == ".ssp":
        tmp = tempfile.mkdtemp(prefix="quadcosim_ssp_")
        try:
            with zipfile.ZipFile(path) as z:
                z.extractall(tmp)
        except zipfile.BadZipFile as e:
            shutil.rmtree(tmp, ignore_errors=True)
            raise SSPError([f"not a zip archive ({e})"], source) from None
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


def _parse(ssd: Path, source: str, tmp, read_model_description) -> SSPSystem:
    if not ssd.is_file():
        raise SSPError([f"{SSD_NAME} is missing"], source)
    try:
        root = ET.parse(ssd).getroot()
    except ET.ParseError as e:
        raise SSPError([f"{SSD_NAME}: not well-formed XML ({e})"], source) from None
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise SSPError([f"{SSD_NAME}: the root element is {root.tag!r}, not ssd:SystemStructureDescription"], source)
    problems = []
    if not str(root.get("version", "")).startswith("1."):
        problems.append(f"{SSD_NAME}: version {root.get('version')!r} is not SSP 1.x")
    system = root.find("ssd:System", NS)
    if system is None:
        raise SSPError([f"{SSD_NAME}: no ssd:System element"], source)
    components = {}
    for el in system.iterfind("ssd:Elements/*", NS):
        cname = el.get("name")
        if el.tag != _q("ssd:Component"):
            problems.append(f"element {cname!r}: only ssd:Component elements are supported, got {el.tag}")
            continue
        if cname in components:
            problems.append(f"component {cname!r}: the name is used twice")
            continue
        src = el.get("source") or ""
        fmu = (ssd.parent / src).resolve()
        connectors = {c.get("name"): c.get("kind") for c in el.iterfind("ssd:Connectors/ssd:Connector", NS)}
        comp = SSPComponent(cname, src, fmu, connectors, _parse_parameters(el, cname, problems))
        components[cname] = comp
        if not src or not fmu.is_file():
            problems.append(f"component {cname!r}: FMU {src!r} not found (looked for {fmu})")
            continue
        try:
            md = read_model_description(str(fmu))
        except Exception as e:  # fmpy raises plain exceptions for broken FMUs
            problems.append(f"component {cname!r}: cannot read the modelDescription of {src!r}: {e}")
            continue
        comp.variables = {v.name: v for v in md.modelVariables}
        names = ", ".join(comp.variables)
        for con, kind in connectors.items():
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
    start_time, stop_time, step = 0.0, None, None
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        start_time = _float(exp.get("startTime", "0"), "DefaultExperiment startTime", problems) or 0.0
        if exp.get("stopTime") is not None:
            stop_time = _float(exp.get("stopTime"), "DefaultExperiment stopTime", problems)
        for alg in exp.iterfind(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/"
                                "osp:FixedStepAlgorithm", NS):
            step = _float(alg.get("baseStepSize"), "osp:FixedStepAlgorithm baseStepSize", problems)
    if problems:
        raise SSPError(problems, source)
    return SSPSystem(root.get("name", ""), source, components, connections, start_time, stop_time, step, tmp)


# --------------------------------------------------------------------- run
class FMUBlock(Block):
    """A co-simulation FMU as a block: at each sample it sets its inputs, steps one
    sample period from ``t`` and returns its outputs (controller first, Gauss-Seidel).

    Args:
        fmu: the .fmu file
        name: block (instance) name
        inputs: {FMU input variable: signal name read}
        outputs: {FMU output variable: signal name written}
        parameters: start values
        sample_period: the step the FMU takes at each call
    """

    def __init__(self, fmu, name: str, inputs: Mapping[str, str], outputs: Mapping[str, str],
                 parameters: Mapping[str, object] | None, sample_period: float):
        self.name = name
        self.inputs = tuple(inputs.values())
        self.outputs = tuple(outputs.values())
        self.sample_period = float(sample_period)
        self.parameters = dict(parameters or {})
        self.fmu = FMUInstance(fmu, instance_name=name, inputs=tuple(inputs), outputs=tuple(outputs),
                               parameters=self.parameters)
        self._fresh = True

    def initial_outputs(self) -> list[float]:
        """The outputs before the first step (the FMU's start/initial values)."""
        return self.fmu.outputs()

    def reset(self, t0: float = 0.0) -> None:
        if not self._fresh:
            self.fmu.reset(self.parameters, t0)
        self._fresh = False

    def step(self, t, u):
        return self.fmu.step(u, t, self.sample_period)

    def close(self):
        self.fmu.close()


class OneStepDelay(Block):
    """``block`` with its outputs delayed by one of its samples (Jacobi exchange order).

    At each sample it returns what ``block`` computed at the previous sample (``initial``
    at the first) and then evaluates ``block`` on the current inputs: every block then sees
    only values of the previous step, as in libcosim's fixed-step algorithm.
    """

    def __init__(self, block: Block, initial: Sequence[float]):
        self.block = block
        self.name = block.name
        self.inputs = block.inputs
        self.outputs = block.outputs
        self.sample_period = block.sample_period
        self.initial = tuple(float(v) for v in initial)
        if len(self.initial) != len(self.outputs):
            raise ValueError(f"OneStepDelay({block.name}): {len(self.initial)} initial values for "
                             f"{len(self.outputs)} outputs")
        self._held = self.initial

    def reset(self, t0: float = 0.0) -> None:
        self.block.reset(t0)
        self._held = self.initial

    def step(self, t, u):
        out = self._held
        self._held = tuple(self.block.step(t, u))
        return out


def _signal_names(system: SSPSystem, plant: str):
    """(signal written by each output endpoint, signal read by each input endpoint)."""
    out_sig = {}
    for c in system.connections:
        if c.end[0] == plant:
            out_sig[c.start] = c.end[1]
    for c in system.connections:
        if c.start not in out_sig:
            out_sig[c.start] = c.start[1] if c.start[0] == plant else f"{c.start[0]}.{c.start[1]}"
    in_sig = {c.end: out_sig[c.start] for c in system.connections}
    return out_sig, in_sig


def run_ssp(ssp, exchange: str = "gauss-seidel", step_size: float | None = None,
            stop_time: float | None = None, fmu_log=None):
    """Run an SSP system (path or :class:`SSPSystem`) in the project's master; return the Result.

    ``exchange="gauss-seidel"`` (default): at each step the blocks run from the plant outputs
    at t, then the plant steps (the master's order). ``"jacobi"``: every block output is
    delayed one step (libcosim's order).
    """
    from .master import Master

    if exchange not in EXCHANGES:
        raise SSPError([f"exchange: expected one of {', '.join(EXCHANGES)}, got {exchange!r}"])
    system = ssp if isinstance(ssp, SSPSystem) else load_ssp(ssp)
    own = system is not ssp
    blocks = []
    try:
        h = step_size if step_size is not None else system.step_size
        stop = stop_time if stop_time is not None else system.stop_time
        problems = []
        if h is None:
            problems.append("no communication step: give step_size or an osp:FixedStepAlgorithm annotation")
        if stop is None:
            problems.append("no stop time: give stop_time or ssd:DefaultExperiment stopTime")
        if problems:
            raise SSPError(problems, system.source)
        plant_name = system.plant_name()
        out_sig, in_sig = _signal_names(system, plant_name)
        for comp in system.components.values():
            if comp.name == plant_name:
                continue
            ins = {con: in_sig[(comp.name, con)] for con in comp.connectors if (comp.name, con) in in_sig}
            outs = {con: out_sig[(comp.name, con)] for con in comp.connectors if (comp.name, con) in out_sig}
            block = FMUBlock(comp.fmu, comp.name, ins, outs, comp.parameters, h)
            blocks.append(block)
        run_blocks = [OneStepDelay(b, b.initial_outputs()) for b in blocks] if exchange == "jacobi" else blocks
        pv = system.components[plant_name].parameters
        params = PlantParams(**{k: pv[k] for k in ("m", "g", "L", "J") if k in pv})
        x0 = [float(pv.get(s + "0", 0.0)) for s in PLANT_OUTPUTS]
        # one instance per run (not the process pool: an extracted archive's path is new each time)
        plant = PlantFMU(system.components[plant_name].fmu, params=params, x0=x0, integrator=pv.get("integrator"),
                         max_substep=pv.get("max_substep"), instance_name=plant_name, start_time=system.start_time)
        try:
            n_steps = max(1, int(round((stop - system.start_time) / h)))
            meta = {"ssp": system.source, "exchange": exchange, "ssp_name": system.name,
                    "components": {c.name: c.source for c in system.components.values()}}
            return Master(plant, run_blocks, h, n_steps, t0=system.start_time).run(meta)
        finally:
            plant.close()
    finally:
        for b in blocks:
            b.close()
        if own:
            system.close()


def run_ssp_libcosim(ssp_path: os.PathLike | str, step_size: float | None = None,
                     stop_time: float | None = None) -> dict[str, np.ndarray]:
    """Run an SSP package in libcosim; return ``{"time": t_1..t_n, "<component>.<var>": ...}``
    for every connected output."""
    from .libcosim_runner import LibcosimSystem

    with load_ssp(ssp_path) as system:
        h = step_size if step_size is not None else system.step_size
        stop = stop_time if stop_time is not None else system.stop_time
        if h is None or stop is None:
            raise SSPError(["libcosim needs a communication step and a stop time (give them or put them in "
                            "the SSP)"], system.source)
        record = {}
        for c in system.connections:
            record.setdefault(c.start[0], [])
            if c.start[1] not in record[c.start[0]]:
                record[c.start[0]].append(c.start[1])
        n_steps = max(1, int(round((stop - system.start_time) / h)))
    lib = LibcosimSystem.from_ssp(ssp_path, h)
    return lib.run(n_steps, record)
