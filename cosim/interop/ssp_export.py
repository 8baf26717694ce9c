"""A scenario's closed loop as an SSP 1.0 package: :func:`export_ssp`.

The package (a zip) holds ``SystemStructure.ssd`` describing the plant FMU and the controller FMU
(the PD controller, or a trained policy exported by :mod:`controllers.policy_fmu`), their
connections and the parameter values of the scenario, plus both FMUs under ``resources/``. The
communication step travels in the Open Simulation Platform's annotation (``osp:FixedStepAlgorithm
baseStepSize``) of ``ssd:DefaultExperiment``, which libcosim reads; libcosim loads the package
itself, so no separate ``OspSystemStructure.xml`` is needed.

``fmu="native"`` embeds the native plant and the native controller (``PDControllerNative`` or the
policy FMU): a package every FMI host runs without Python.

The values are written only in forms every engine understands (docs/decisions.md, "FMUs other tools meet"): numbers (``ssv:Real``), no
``ssv:String`` (OMSimulator's CLI aborts on one, fmpy cannot set one: a String equal to the FMU's start
value is left to the FMU, another is refused by :func:`portable_values`). They are ONE parameter set,
named :data:`~.ssp_format.PARAMETER_SET`, inline on every component, and the same values with qualified
names in :data:`~.ssp_format.PARAMETER_FILE`. Each engine of :mod:`.engines` applies them by default
(the master and libcosim the bindings as they are, ecos by the set's name, fmpy as its
``parameter_set``); what the other tools apply when called directly (fmpy's ``simulate_ssp`` without an
``.ssv``, ``ecos simulate`` without ``--parameterSet``: nothing) is in docs/using-the-fmu-in-other-tools.md.

Only scenarios that a pair of FMUs can express are exported: the plant as an FMU, the ``pd``
controller without motor limits (or a policy), a constant setpoint from t = 0 (given to the
controller FMU as start values of its inputs ``x_des, y_des``) and no disturbances; anything else
is a :class:`~fmikit.errors.ScenarioError` naming the key.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

from controllers.pd import CascadedPD
from fmikit.errors import ScenarioError
from fmikit.fmu_archive import write_reproducible_zip
from fmu_plant.plant_fmu import PLANT_OUTPUTS, plant_parameters

from .ssp_format import (
    CONTROLLER,
    FMU_TYPE,
    OSP_ANNOTATION,
    PARAMETER_FILE,
    PARAMETER_SET,
    PD_OUTPUTS,
    PLANT,
    POLICY,
    SSD_NAME,
    q,
)

CONTROLLERS = ("pd", "policy")
FMU_KINDS = ("python", "native")


# the start values of the PD controller FMU that make it behave exactly like a CascadedPD block (one
# definition: the compiled loop starts its PD twin with them)
from cosim.native_loop import pd_fmu_parameters  # noqa: E402


def _exportable(sc, controller: str = "pd", policy_given: bool = False) -> tuple[list[str], tuple[float, float]]:
    """Problems that keep ``sc`` from being an SSP of plant + controller FMU, and its constant setpoint."""
    problems = []
    if sc.plant.kind != "fmu":
        problems.append(f"plant.kind: {sc.plant.kind!r} cannot be exported (an SSP holds FMUs; use 'fmu')")
    if controller == "policy":
        if sc.controller.type != "policy" and not policy_given:
            problems.append(f"--controller policy: the scenario's controller is {sc.controller.type!r}; "
                            "give the policy folder with --policy")
    elif sc.controller.type != "pd":
        problems.append(f"controller.type: only 'pd' and 'policy' have controller FMUs, got {sc.controller.type!r}")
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


def portable_values(values: Mapping[str, object], fmu: Path, component: str, problems: list) -> dict:
    """``values`` without String parameters, which not every engine can set from an SSP.

    OMSimulator's CLI aborts on an ``ssv:String`` binding ("Unknown ParameterBinding-type", then
    ``basic_string: construction from null``) and fmpy's simulate_ssp cannot set a String: a String equal to
    the FMU's own start value is left out (the FMU keeps it); one that differs cannot be exported and is a
    problem naming the component, the parameter, both values and the FMU."""
    from fmikit.archive import read_model_description

    variables = {v.name: v for v in read_model_description(fmu).modelVariables}
    out = {}
    for key, value in values.items():
        if not isinstance(value, str):
            out[key] = value
            continue
        start = getattr(variables.get(key), "start", None)
        if start != value:
            problems.append(f"component {component!r}: String parameter {key!r} = {value!r} cannot be exported: "
                            f"{fmu.name} starts at {start!r}, and an SSP String binding is not applied by every "
                            "engine (OMSimulator aborts on it, fmpy cannot set it); use the FMU's value or run the "
                            "scenario with quadcosim run")
    return out


def _parameters(params, values: Mapping[str, object], prefix: str = "") -> None:
    for key, value in values.items():
        p = ET.SubElement(params, q("ssv:Parameter"), {"name": prefix + key})
        if isinstance(value, str):
            ET.SubElement(p, q("ssv:String"), {"value": value})
        else:
            ET.SubElement(p, q("ssv:Real"), {"value": repr(float(value))})


def parameter_file(components: Mapping[str, Mapping[str, object]]) -> bytes:
    """The package's parameter set as a stand-alone ``.ssv`` with qualified names (``plant.m``), for fmpy.

    Reals only (the exported values hold no String: :func:`portable_values`)."""
    root = ET.Element(q("ssv:ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
    params = ET.SubElement(root, q("ssv:Parameters"))
    for comp, values in components.items():
        _parameters(params, {k: v for k, v in values.items() if not isinstance(v, str)}, f"{comp}.")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _parameter_set(parent, name: str, values: Mapping[str, object]) -> None:
    """The component's binding: the package's one parameter set (:data:`PARAMETER_SET`), inline."""
    binding = ET.SubElement(ET.SubElement(parent, q("ssd:ParameterBindings")), q("ssd:ParameterBinding"))
    pset = ET.SubElement(ET.SubElement(binding, q("ssd:ParameterValues")), q("ssv:ParameterSet"),
                         {"version": "1.0", "name": PARAMETER_SET})
    _parameters(ET.SubElement(pset, q("ssv:Parameters")), values)


def _component(elements, name: str, source: str, connectors: Sequence[tuple[str, str]],
               parameters: Mapping[str, object]) -> None:
    comp = ET.SubElement(elements, q("ssd:Component"), {"name": name, "type": FMU_TYPE, "source": source})
    conns = ET.SubElement(comp, q("ssd:Connectors"))
    for var, kind in connectors:
        ET.SubElement(ET.SubElement(conns, q("ssd:Connector"), {"name": var, "kind": kind}), q("ssc:Real"))
    _parameter_set(comp, name, parameters)


def ssd_xml(name: str, description: str, plant_source: str, pd_source: str, plant_values: Mapping,
            pd_values: Mapping, start_time: float, stop_time: float, step_size: float,
            controller_name: str = CONTROLLER) -> bytes:
    """The SystemStructure.ssd of plant + controller (both FMUs referenced by ``*_source``)."""
    root = ET.Element(q("ssd:SystemStructureDescription"), {"version": "1.0", "name": name})
    system = ET.SubElement(root, q("ssd:System"), {"name": "closed_loop", "description": description})
    elements = ET.SubElement(system, q("ssd:Elements"))
    _component(elements, PLANT, plant_source,
               [(v, "input") for v in PD_OUTPUTS] + [(v, "output") for v in PLANT_OUTPUTS], plant_values)
    # the setpoints are start values of the inputs x_des, y_des (in the parameter set), not connectors: fmpy's
    # simulate_ssp sets every input connector of a component in each step, an unconnected one to 0
    _component(elements, controller_name, pd_source,
               [(v, "input") for v in PLANT_OUTPUTS] + [(v, "output") for v in PD_OUTPUTS], pd_values)
    connections = ET.SubElement(system, q("ssd:Connections"))
    for var in PLANT_OUTPUTS:
        ET.SubElement(connections, q("ssd:Connection"), {"startElement": PLANT, "startConnector": var,
                                                         "endElement": controller_name, "endConnector": var})
    for var in PD_OUTPUTS:
        ET.SubElement(connections, q("ssd:Connection"), {"startElement": controller_name, "startConnector": var,
                                                         "endElement": PLANT, "endConnector": var})
    exp = ET.SubElement(root, q("ssd:DefaultExperiment"),
                        {"startTime": repr(float(start_time)), "stopTime": repr(float(stop_time))})
    ann = ET.SubElement(ET.SubElement(exp, q("ssd:Annotations")), q("ssc:Annotation"), {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(ann, q("osp:Algorithm")), q("osp:FixedStepAlgorithm"),
                  {"baseStepSize": repr(float(step_size))})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _controller_fmu(sc, controller: str, kind: str, policy, pd_fmu, build: Path, platforms=None) -> Path:
    if pd_fmu is not None:
        return Path(pd_fmu)
    if controller == "policy":
        from controllers.policy_fmu import ensure_policy_fmu

        return ensure_policy_fmu(policy if policy is not None else sc.controller.policy, build, platforms)
    if kind == "native":
        from controllers.native_build import ensure_native_pd_fmu

        return ensure_native_pd_fmu(build, platforms)
    from controllers.fmu_build import ensure_pd_fmu

    return ensure_pd_fmu(build)


def export_ssp(scenario, out: os.PathLike | str, plant_fmu: os.PathLike | str | None = None,
               pd_fmu: os.PathLike | str | None = None, fmu: str | None = None, controller: str | None = None,
               policy: os.PathLike | str | None = None, platforms=None) -> Path:
    """Write ``scenario`` (path, mapping or Scenario) as an SSP 1.0 package at ``out`` (``.ssp``).

    ``fmu``: ``"native"`` or ``"python"`` (default: the scenario's ``plant.fmu``) chooses the plant and,
    for the PD, the controller FMU; ``controller``: ``"pd"`` or ``"policy"`` (default: the scenario's);
    ``policy``: the policy folder (default: the scenario's ``controller.policy``); ``plant_fmu`` and
    ``pd_fmu`` (the controller FMU) override the built ones; ``platforms`` (``--platforms``, with ``fmu``
    native): the built FMUs carry a binary per platform (:mod:`fmikit.cross`).
    """
    from ..blocks import build_blocks
    from ..master import default_build_dir, plant_fmu_path
    from ..scenario import load_scenario

    sc = load_scenario(scenario)
    out = Path(out)
    kind = fmu or sc.plant.fmu
    ctrl = controller or ("policy" if sc.controller.type == "policy" else "pd")
    problems = []
    if kind not in FMU_KINDS:
        problems.append(f"--fmu: expected one of {', '.join(FMU_KINDS)}, got {kind!r}")
    if ctrl not in CONTROLLERS:
        problems.append(f"--controller: expected one of {', '.join(CONTROLLERS)}, got {ctrl!r}")
    if platforms is not None and kind != "native":
        problems.append("--platforms: only the native FMUs have binaries per platform; add --fmu native")
    if policy is not None and ctrl != "policy":
        problems.append("--policy: given without --controller policy")
    more, setpoint = _exportable(sc, ctrl, policy is not None)
    problems += more
    if out.suffix != ".ssp":
        problems.append(f"--out: an SSP package must end in .ssp, got {str(out)!r}")
    if problems:
        raise ScenarioError(problems, sc.source)
    if plant_fmu is None and platforms is not None:
        from fmu_plant.build import ensure_fmu

        plant_fmu = ensure_fmu(kind, default_build_dir(), platforms=platforms)
    plant_fmu = Path(plant_fmu) if plant_fmu is not None else plant_fmu_path(kind)
    ctrl_fmu = _controller_fmu(sc, ctrl, kind, policy, pd_fmu, default_build_dir(), platforms)
    for what, path in (("plant", plant_fmu), ("controller", ctrl_fmu)):
        if not path.is_file():
            raise ScenarioError([f"{what} FMU: no such file {str(path)!r}"], sc.source)
    plant_values = plant_parameters(sc.plant_params(), sc.initial_state.as_tuple(), sc.plant.integrator,
                                    sc.plant.max_substep)
    if ctrl == "pd":
        pd_block = next(b for b in build_blocks(sc) if isinstance(b, CascadedPD))
        ctrl_values = {**pd_fmu_parameters(pd_block), "x_des": setpoint[0], "y_des": setpoint[1]}
        name, what = CONTROLLER, "cascaded PD"
    else:
        ctrl_values = {"x_des": setpoint[0], "y_des": setpoint[1]}
        name, what = POLICY, "trained policy"
    problems = []
    plant_values = portable_values(plant_values, plant_fmu, PLANT, problems)
    ctrl_values = portable_values(ctrl_values, ctrl_fmu, name, problems)
    if problems:
        raise ScenarioError(problems, sc.source)
    plant_src, ctrl_src = f"resources/{plant_fmu.name}", f"resources/{ctrl_fmu.name}"
    if plant_src == ctrl_src:
        raise ScenarioError([f"plant and controller FMUs have the same file name {plant_fmu.name!r}"], sc.source)
    ssd = ssd_xml(sc.name, sc.description or f"quadcosim scenario {sc.name}: plant + {what}",
                  plant_src, ctrl_src, plant_values, ctrl_values, 0.0, sc.duration, sc.communication_step, name)
    write_reproducible_zip(out, {SSD_NAME: ssd, plant_src: plant_fmu.read_bytes(), ctrl_src: ctrl_fmu.read_bytes(),
                                 PARAMETER_FILE: parameter_file({PLANT: plant_values, name: ctrl_values})})
    return out
