"""Build the native (C) FMI 3.0 FMU of the planar quadrotor: Co-Simulation and Model Exchange.

It is the FMI 2.0 native FMU (:mod:`fmu_plant.native_build`) in FMI 3.0 clothes, nothing copied:

* the C model is the same ``plant_core.h`` (integrators, value checks, FMU state with checksum,
  directional derivatives from the generated Jacobians); ``planar_quadrotor_fmi3.c`` is only the FMI 3.0
  API over it, so a trajectory of this FMU is bit-identical to the FMI 2.0 FMU's (and to pythonfmu's);
  the API functions both FMUs have alike are written once, for FMI 2.0 and 3.0, in ``qc_api.h`` and
  ``plant_api.h`` (:data:`~fmu_plant.native_build.STATIC_HEADERS`, shipped in ``sources/``);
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
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

from .core.errors import FMUBuildError
from .fmu_archive import check_fmu_path, validate_or_remove, write_reproducible_zip
from .native_build import (
    CFLAGS,
    GENERATED_HEADER,
    GUID_PLACEHOLDER,
    NATIVE_DIR,
    STATIC_HEADERS,
    _platform,
    compile_binary,
    fmi_include_dir,
    native_model_description,
    python_model_description,
    variables_header,
)
from .native_build import build_inputs as fmi2_build_inputs

DEFAULT_OUT = Path("build") / "PlanarQuadrotorNative3.fmu"
MODEL_IDENTIFIER = "PlanarQuadrotorNative3"
C_SOURCES = ("planar_quadrotor_fmi3.c",)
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


def build_description() -> bytes:
    """``sources/buildDescription.xml``: how to compile the binary (FMI 3.0 source code FMUs)."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    bc = ET.SubElement(root, "BuildConfiguration", modelIdentifier=MODEL_IDENTIFIER)
    fs = ET.SubElement(bc, "SourceFileSet", language="C99")
    for name in C_SOURCES:
        ET.SubElement(fs, "SourceFile", name=name)
    ET.SubElement(bc, "Library", name="m")
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def fmi3_sources(md_python: bytes) -> tuple[bytes, dict[str, bytes], str]:
    """(modelDescription, {sources/ file name: bytes}, instantiation token) of the FMI 3.0 FMU."""
    inc = fmi3_include_dir()
    static = {name: (NATIVE_DIR / name).read_bytes() for name in (*C_SOURCES, *STATIC_HEADERS)}
    static.update({name: (inc / name).read_bytes() for name in FMI3_HEADERS})
    static["buildDescription.xml"] = build_description()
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


def build_native_fmi3_fmu(out: os.PathLike | str = DEFAULT_OUT, check: bool = True, cc: str | None = None) -> Path:
    """Build the native FMI 3.0 plant FMU at ``out`` (validated with fmpy); return its path."""
    out = check_fmu_path(out)
    platform_dir, suffix = _platform()
    platform_dir = {"linux64": "x86_64-linux", "darwin64": "x86_64-darwin"}[platform_dir]
    if sys.platform == "darwin" and os.uname().machine == "arm64":
        platform_dir = "aarch64-darwin"
    md, sources, _ = fmi3_sources(python_model_description())
    with tempfile.TemporaryDirectory(prefix="quadcosim_native3_") as td:
        stage = Path(td)
        (stage / "sources").mkdir()
        for name, data in sources.items():
            (stage / "sources" / name).write_bytes(data)
        binary = compile_binary(stage / "sources", stage / "binaries" / platform_dir / (MODEL_IDENTIFIER + suffix),
                                cc, C_SOURCES)
        entries = {"modelDescription.xml": md, f"binaries/{platform_dir}/{binary.name}": binary.read_bytes(),
                   **{f"sources/{name}": data for name, data in sources.items()}}
        write_reproducible_zip(out, entries)
    if check:
        validate_or_remove(out, "native FMI 3.0 FMU")
    return out


def build_inputs() -> list[Path]:
    """Every file the FMI 3.0 FMU is built from (the FMI 2.0 native FMU's inputs, this file, its C API)."""
    return [*fmi2_build_inputs(), Path(__file__), *(NATIVE_DIR / n for n in C_SOURCES),
            *(fmi3_include_dir() / n for n in FMI3_HEADERS)]


def build_options(cc: str | None = None) -> dict:
    return {"cc": cc or os.environ.get("CC") or "cc", "cflags": list(CFLAGS), "fmi": 3}
