"""Build the native (C) FMI 3.0 FMU of the planar quadrotor: Co-Simulation and Model Exchange.

It is the FMI 2.0 native FMU (:mod:`fmu_plant.native_build`) in FMI 3.0 clothes, nothing copied:

* the C model is the same ``planar_quadrotor.c`` (integrators, value checks, FMU state with checksum,
  directional derivatives from the generated Jacobians) compiled with the shared FMI 3.0 glue
  ``fmi3_glue.c`` instead of ``fmi2_glue.c`` (:data:`~fmu_plant.native_build.GLUE_SOURCES`, shipped in
  ``sources/``), so a trajectory of this FMU is bit-identical to the FMI 2.0 FMU's (and to pythonfmu's);
* the modelDescription is the FMI 2.0 native one translated: ``Float64``/``String`` variables with the same
  names, value references, causality, variability, units and start values, the independent variable
  ``time``, ``derivative`` given as a value reference, ``ModelStructure`` as ``Output``,
  ``ContinuousStateDerivative`` and ``InitialUnknown`` elements on value references;
* ``fmi3GetDirectionalDerivative`` and ``fmi3GetAdjointDerivative`` (the transpose product, cheap with the
  Jacobian at hand) are provided in both interfaces.

The sources travel in ``sources/`` with a ``buildDescription.xml`` (FMI 3.0 lists the sources there).
"""

from __future__ import annotations

import hashlib
import os
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

from fmikit.errors import FMUBuildError
from fmikit.fmu_archive import check_fmu_path

from .native_build import (
    CFLAGS,
    GENERATED_HEADER,
    GLUE_SOURCES,
    GUID_PLACEHOLDER,
    MODEL_SOURCE,
    NATIVE_DIR,
    STATIC_HEADERS,
    build_description,
    fmi_include_dir,
    native_model_description,
    package_c_fmu,
    python_model_description,
    variables_header,
)
from .native_build import build_inputs as fmi2_build_inputs

DEFAULT_OUT = Path("build") / "PlanarQuadrotorNative3.fmu"
MODEL_IDENTIFIER = "PlanarQuadrotorNative3"
C_SOURCES = (MODEL_SOURCE, *GLUE_SOURCES[3])
FMI3_HEADERS = ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")
#: FMI 2.0 ScalarVariable attributes that FMI 3.0 variables keep as they are
_KEPT = ("name", "valueReference", "description", "causality", "variability", "initial")


def fmi3_include_dir() -> Path:
    d = fmi_include_dir()
    missing = [h for h in FMI3_HEADERS if not (d / h).exists()]
    if missing:
        raise FMUBuildError(f"fmpy's FMI 3.0 headers {', '.join(missing)} not found in {d}")
    return d


def fmi3_model_description(md2: bytes, token: str = GUID_PLACEHOLDER) -> bytes:
    """The FMI 2.0 native modelDescription (Co-Simulation + Model Exchange) as an FMI 3.0 one."""
    r2 = ET.fromstring(md2)
    svs = list(r2.find("ModelVariables"))
    vr_of_index = {i + 1: sv.get("valueReference") for i, sv in enumerate(svs)}
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=MODEL_IDENTIFIER,
                      instantiationToken=token)
    for a in ("description", "author", "version", "license", "variableNamingConvention"):
        if r2.get(a) is not None:
            root.set(a, r2.get(a))
    root.set("generationTool", "quadcosim native_fmi3 (from the FMI 2.0 native FMU's description)")
    common = {"modelIdentifier": MODEL_IDENTIFIER, "needsExecutionTool": "false",
              "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
              "canSerializeFMUState": "true", "providesDirectionalDerivatives": "true",
              "providesAdjointDerivatives": "true"}
    ET.SubElement(root, "ModelExchange", **common, needsCompletedIntegratorStep="false")
    ET.SubElement(root, "CoSimulation", **common, canHandleVariableCommunicationStepSize="true",
                  hasEventMode="false", canReturnEarlyAfterIntermediateUpdate="false")
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment"):
        el = r2.find(tag)
        if el is not None:
            root.append(el)
    for cat in root.iterfind("LogCategories/Category"):
        cat.set("description", cat.get("description", "").replace("fmi2", "fmi3"))
    mv = ET.SubElement(root, "ModelVariables")
    der_vrs = [int(sv.get("valueReference")) for sv in svs if sv.find("Real") is not None
               and sv.find("Real").get("derivative")]
    ET.SubElement(mv, "Float64", name="time", valueReference=str(der_vrs[-1] + 1),
                  description="Simulation time", causality="independent", variability="continuous", unit="s")
    for sv in svs:
        attrs = {a: sv.get(a) for a in _KEPT if sv.get(a) is not None}
        if sv.find("Real") is not None:
            real = sv.find("Real")
            for a in ("unit", "start"):
                if real.get(a) is not None:
                    attrs[a] = real.get(a)
            if real.get("derivative"):
                attrs["derivative"] = vr_of_index[int(real.get("derivative"))]
            ET.SubElement(mv, "Float64", **attrs)
        elif sv.find("String") is not None:
            s = ET.SubElement(mv, "String", **attrs)
            ET.SubElement(s, "Start", value=sv.find("String").get("start"))
        else:
            raise FMUBuildError(f"variable {sv.get('name')!r}: only Real and String variables are translated")
    ms = ET.SubElement(root, "ModelStructure")
    for tag2, tag3 in (("Outputs", "Output"), ("Derivatives", "ContinuousStateDerivative"),
                       ("InitialUnknowns", "InitialUnknown")):
        for unk in r2.iterfind(f"ModelStructure/{tag2}/Unknown"):
            attrs = {"valueReference": vr_of_index[int(unk.get("index"))]}
            if unk.get("dependencies") is not None:
                attrs["dependencies"] = " ".join(vr_of_index[int(i)] for i in unk.get("dependencies").split())
                if unk.get("dependenciesKind") and attrs["dependencies"]:
                    attrs["dependenciesKind"] = unk.get("dependenciesKind")
            ET.SubElement(ms, tag3, **attrs)
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def fmi3_sources(md_python: bytes) -> tuple[bytes, dict[str, bytes], str]:
    """(modelDescription, {sources/ file name: bytes}, instantiation token) of the FMI 3.0 FMU."""
    inc = fmi3_include_dir()
    static = {name: (NATIVE_DIR / name).read_bytes() for name in (*C_SOURCES, *STATIC_HEADERS)}
    static.update({name: (inc / name).read_bytes() for name in FMI3_HEADERS})
    static["buildDescription.xml"] = build_description(MODEL_IDENTIFIER, C_SOURCES)
    md2 = native_model_description(md_python)
    md0 = fmi3_model_description(md2)
    h = hashlib.sha256(md0 + variables_header(md2, GUID_PLACEHOLDER, MODEL_IDENTIFIER).encode())
    for name in sorted(static):
        h.update(name.encode())
        h.update(static[name])
    token = f"{{{uuid.UUID(bytes=h.digest()[:16])}}}"
    sources = dict(static)
    sources[GENERATED_HEADER] = variables_header(md2, token, MODEL_IDENTIFIER).encode()
    return fmi3_model_description(md2, token), sources, token


def build_native_fmi3_fmu(out: os.PathLike | str = DEFAULT_OUT, check: bool = True, cc: str | None = None,
                          platforms=None) -> Path:
    """Build the native FMI 3.0 plant FMU at ``out`` (validated with fmpy) with a binary per platform of
    ``platforms`` (None: the host's); return its path."""
    out = check_fmu_path(out)
    md, sources, token = fmi3_sources(python_model_description())
    return package_c_fmu(out, md, sources, C_SOURCES, token, "native FMI 3.0 FMU", 3, check, cc,
                         platforms=platforms)


def build_inputs() -> list[Path]:
    """Every file the FMI 3.0 FMU is built from (the FMI 2.0 native FMU's inputs, this file, its C API)."""
    return [*fmi2_build_inputs(), Path(__file__), *(NATIVE_DIR / n for n in C_SOURCES),
            *(fmi3_include_dir() / n for n in FMI3_HEADERS)]


def build_options(cc: str | None = None) -> dict:
    return {"cc": cc or os.environ.get("CC") or "cc", "cflags": list(CFLAGS), "fmi": 3}
