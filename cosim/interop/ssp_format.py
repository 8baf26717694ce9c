"""The SSP 1.0 names shared by export, load and run: XML namespaces, file and component names.

The closed loop is two components, :data:`PLANT` (the plant FMU) and :data:`CONTROLLER` (the PD
controller FMU); the communication step travels in the Open Simulation Platform's annotation
(``osp:FixedStepAlgorithm baseStepSize``), which libcosim reads.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from fmikit.errors import ScenarioError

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
#: the component name of a policy controller
POLICY = "policy"
#: the name of the one parameter set every component of an exported package binds (ecos applies one named
#: set per run, ``--parameterSet default``; libcosim and the project's master apply the bindings as they are)
PARAMETER_SET = "default"
#: the same values with qualified names (``plant.m``) for fmpy's simulate_ssp(parameter_set=read_ssv(...)),
#: which applies no binding of the SSD
PARAMETER_FILE = "resources/default.ssv"
PD_OUTPUTS = ("u1", "u2")
SETPOINTS = ("x_des", "y_des")
#: the engines of :data:`cosim.interop.engines.ENGINES`, by name (for the command line, which imports no engine)
ENGINE_NAMES = ("master", "libcosim", "ecos", "ecos-cli", "fmpy", "toolbox")
#: the value elements of an ssv:Parameter
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")


class SSPError(ScenarioError):
    """An SSP package is invalid (``problems`` lists each problem; ``source`` names the file)."""


def q(tag: str) -> str:
    """``"ssd:System"`` -> ``"{http://...SystemStructureDescription}System"`` (ElementTree's notation)."""
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"
