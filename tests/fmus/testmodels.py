"""The project's own C test FMUs (contract: /tmp/team/TESTFMUS.md; docs/which-fmu.md).

Each model is one small C file in ``tests/fmus/c/`` over the shared FMI glue of the native FMUs
(``fmu_plant/native/qc_model.h``) and ``tm_support.h``; its variable table below is the one source of both
its ``modelDescription.xml`` (FMI 2.0 or FMI 3.0 Co-Simulation) and its C table ``tm_variables.h``. The
FMU is compiled with the host ``cc`` and the flags of the native plant by
:func:`fmu_plant.native_build.package_c_fmu` and validated with fmpy.

    build_test_fmu("msd", out_dir, fmi=3) -> out_dir / "MassSpringDamper_fmi3.fmu"
"""

from __future__ import annotations

import hashlib
import uuid
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from fmu_plant.native_build import (
    FMI_HEADERS,
    GLUE_HEADERS,
    GLUE_SOURCES,
    GUID_PLACEHOLDER,
    NATIVE_DIR,
    build_description,
    fmi_include_dir,
    package_c_fmu,
)
from fmu_plant.native_fmi3 import FMI3_HEADERS

C_DIR = Path(__file__).resolve().parent / "c"
MODELS = ("vanderpol", "msd", "feedthrough", "bouncing_ball", "params")
#: the largest RK4 sub-step inside doStep (a communication step is cut into ceil(h / MAX_SUBSTEP) of them)
MAX_SUBSTEP = 1e-3


@dataclass(frozen=True)
class Var:
    name: str
    causality: str  # parameter | input | output
    variability: str  # fixed | tunable | continuous | discrete
    start: float = 0.0
    unit: str = ""
    type: str = "Float64"  # Float64 | Int32 | Boolean
    depends: tuple[str, ...] = ()  # an output's direct dependencies on inputs
    description: str = ""


@dataclass(frozen=True)
class Model:
    identifier: str
    description: str
    variables: tuple[Var, ...]
    stop_time: float
    units: tuple[str, ...] = ()


TABLE = {
    "vanderpol": Model("VanDerPol", "Van der Pol oscillator: dx0 = x1, dx1 = mu (1 - x0^2) x1 - x0 + u", (
        Var("mu", "parameter", "tunable", 1.0, description="damping"),
        Var("x0_init", "parameter", "fixed", 2.0), Var("x1_init", "parameter", "fixed", 0.0),
        Var("u", "input", "continuous", 0.0), Var("x0", "output", "continuous", 2.0),
        Var("x1", "output", "continuous", 0.0)), 20.0),
    "msd": Model("MassSpringDamper", "Mass-spring-damper: dx = v, dv = (F - k x - c v) / m", (
        Var("F", "input", "continuous", 0.0, "N"), Var("x", "output", "continuous", 0.0, "m"),
        Var("v", "output", "continuous", 0.0, "m/s"), Var("m", "parameter", "tunable", 1.0, "kg"),
        Var("k", "parameter", "tunable", 10.0, "N/m"), Var("c", "parameter", "tunable", 0.5, "N.s/m"),
        Var("x_init", "parameter", "fixed", 0.0, "m"), Var("v_init", "parameter", "fixed", 0.0, "m/s")), 10.0),
    "feedthrough": Model("Feedthrough", "Direct feedthrough of a Real, an Integer and a Boolean", (
        Var("real_in", "input", "continuous", 0.0), Var("int_in", "input", "discrete", 0, type="Int32"),
        Var("bool_in", "input", "discrete", 0, type="Boolean"),
        Var("real_out", "output", "continuous", 0.0, depends=("real_in",)),
        Var("int_out", "output", "discrete", 0, type="Int32", depends=("int_in",)),
        Var("bool_out", "output", "discrete", 0, type="Boolean", depends=("bool_in",))), 1.0),
    "bouncing_ball": Model("BouncingBall", "Bouncing ball: free fall, v := -e v at h = 0 inside a step; at rest "
                           "once |v| after a bounce < 1e-6", (
        Var("h", "output", "continuous", 1.0, "m"), Var("v", "output", "continuous", 0.0, "m/s"),
        Var("g", "parameter", "fixed", 9.81, "m/s2"),
        Var("e", "parameter", "tunable", 0.7, description="coefficient of restitution"),
        Var("h_init", "parameter", "fixed", 1.0, "m")), 3.0),
    "params": Model("Params", "y = a u + b: a fixed, b tunable", (
        Var("a", "parameter", "fixed", 2.0), Var("b", "parameter", "tunable", 0.5),
        Var("u", "input", "continuous", 0.0), Var("y", "output", "continuous", 0.0, depends=("u",))), 1.0),
}

_UNIT_BASE = {"N": {"kg": "1", "m": "1", "s": "-2"}, "m": {"m": "1"}, "m/s": {"m": "1", "s": "-1"},
              "kg": {"kg": "1"}, "N/m": {"kg": "1", "s": "-2"}, "N.s/m": {"kg": "1", "s": "-1"},
              "m/s2": {"m": "1", "s": "-2"}, "s": {"s": "1"}}
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}


def _start_text(var: Var) -> str:
    if var.type == "Boolean":
        return "true" if var.start else "false"
    return str(int(var.start)) if var.type == "Int32" else repr(float(var.start))


def _common(root, model: Model, fmi: int) -> None:
    units = sorted({v.unit for v in model.variables if v.unit} | ({"s"} if fmi == 3 else set()))
    if units:
        ud = ET.SubElement(root, "UnitDefinitions")
        for u in units:
            ET.SubElement(ET.SubElement(ud, "Unit", name=u), "BaseUnit", **_UNIT_BASE[u])
    lc = ET.SubElement(root, "LogCategories")
    ET.SubElement(lc, "Category", name="logStatusError", description="errors")
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime=repr(model.stop_time), stepSize="0.001")


def model_description(model: Model, fmi: int, guid: str, c_sources) -> bytes:
    """The modelDescription.xml (FMI ``fmi``.0 Co-Simulation) of ``model``."""
    attrs = {"modelName": model.identifier, "description": model.description,
             "generationTool": "quadcosim tests/fmus/testmodels.py", "variableNamingConvention": "flat"}
    cs = {"modelIdentifier": model.identifier, "needsExecutionTool": "false",
          "canHandleVariableCommunicationStepSize": "true", "canBeInstantiatedOnlyOncePerProcess": "false"}
    index = {v.name: i for i, v in enumerate(model.variables, start=1)}  # vr; FMI 2.0 index too
    if fmi == 2:
        root = ET.Element("fmiModelDescription", fmiVersion="2.0", guid=guid, **attrs,
                          numberOfEventIndicators="0")
        el = ET.SubElement(root, "CoSimulation", **cs, canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                           canNotUseMemoryManagementFunctions="true")
        sf = ET.SubElement(el, "SourceFiles")
        for name in c_sources:
            ET.SubElement(sf, "File", name=name)
        _common(root, model, 2)
        mv = ET.SubElement(root, "ModelVariables")
        for v in model.variables:
            sv = ET.SubElement(mv, "ScalarVariable", name=v.name, valueReference=str(index[v.name]),
                               causality=v.causality, variability=v.variability,
                               **({"initial": "calculated"} if v.causality == "output" else {}),
                               **({"description": v.description} if v.description else {}))
            t = ET.SubElement(sv, FMI2_TYPES[v.type], **({"unit": v.unit} if v.unit else {}))
            if v.causality != "output":
                t.set("start", _start_text(v))
        ms = ET.SubElement(root, "ModelStructure")
        outs = ET.SubElement(ms, "Outputs")
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in model.variables:
            if v.causality == "output":
                deps = " ".join(str(index[d]) for d in v.depends)
                ET.SubElement(outs, "Unknown", index=str(index[v.name]), dependencies=deps)
                ET.SubElement(iu, "Unknown", index=str(index[v.name]))
    else:
        root = ET.Element("fmiModelDescription", fmiVersion="3.0", instantiationToken=guid, **attrs)
        ET.SubElement(root, "CoSimulation", **cs, canGetAndSetFMUState="true", canSerializeFMUState="true",
                      hasEventMode="false")
        _common(root, model, 3)
        mv = ET.SubElement(root, "ModelVariables")
        ET.SubElement(mv, "Float64", name="time", valueReference="0", causality="independent",
                      variability="continuous", unit="s", description="Simulation time")
        for v in model.variables:
            el = ET.SubElement(mv, v.type, name=v.name, valueReference=str(index[v.name]), causality=v.causality,
                               variability=v.variability,
                               **({"initial": "calculated"} if v.causality == "output" else {}),
                               **({"description": v.description} if v.description else {}),
                               **({"unit": v.unit} if v.unit else {}))
            if v.causality != "output":
                el.set("start", _start_text(v))
        ms = ET.SubElement(root, "ModelStructure")
        for v in model.variables:
            if v.causality == "output":
                ET.SubElement(ms, "Output", valueReference=str(index[v.name]),
                              dependencies=" ".join(str(index[d]) for d in v.depends))
        for v in model.variables:
            if v.causality == "output":
                ET.SubElement(ms, "InitialUnknown", valueReference=str(index[v.name]))
    ET.indent(root, "  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def variables_header(model: Model, guid: str) -> str:
    """``tm_variables.h``: the C table of ``model``, by value reference (0: time)."""
    vs = model.variables
    kinds = {("parameter", "fixed"): "TM_FIXED", ("parameter", "tunable"): "TM_TUNABLE"}

    def kind(v):
        return kinds.get((v.causality, v.variability)) or {"input": "TM_INPUT", "output": "TM_OUTPUT"}[v.causality]

    def table(ctype, name, values):
        return f"static const {ctype} {name}[TM_NV + 1] = {{{', '.join(values)}}};"

    return "\n".join([
        "/* GENERATED by tests/fmus/testmodels.py from the model's variable table -- do not edit. */",
        "#ifndef QUADCOSIM_TM_VARIABLES_H", "#define QUADCOSIM_TM_VARIABLES_H", "",
        f'#define QC_MODEL_IDENTIFIER "{model.identifier}"', f'#define QC_GUID "{guid}"',
        f"#define TM_MAX_SUBSTEP {MAX_SUBSTEP!r}", f"#define TM_NV {len(vs)}",
        f"#define TM_HAS_INT32 {int(any(v.type == 'Int32' for v in vs))}",
        f"#define TM_HAS_BOOLEAN {int(any(v.type == 'Boolean' for v in vs))}",
        "enum { TM_FLOAT64, TM_INT32, TM_BOOLEAN };", "enum { TM_FIXED, TM_TUNABLE, TM_INPUT, TM_OUTPUT };",
        table("char *const", "tm_name", ['"time"', *(f'"{v.name}"' for v in vs)]),
        table("int", "tm_type", ["TM_FLOAT64", *(f"TM_{v.type.upper()}" for v in vs)]),
        table("int", "tm_kind", ["TM_INPUT", *(kind(v) for v in vs)]),
        table("double", "tm_start", ["0.0", *(repr(float(v.start)) for v in vs)]),
        *(f"#define VR_{v.name.upper()} {i}" for i, v in enumerate(vs, start=1)), "", "#endif", ""])


def test_fmu_sources(model_name: str, fmi: int = 2) -> tuple[bytes, dict[str, bytes], list[str], str]:
    """(modelDescription, {sources/ name: bytes}, C files compiled, GUID) of a test model."""
    if model_name not in TABLE:
        raise ValueError(f"unknown test model {model_name!r}; one of {', '.join(MODELS)}")
    if fmi not in (2, 3):
        raise ValueError(f"fmi must be 2 or 3, not {fmi!r}")
    model = TABLE[model_name]
    c_file = f"{model_name}.c"
    c_sources = [c_file, *GLUE_SOURCES[fmi]]
    inc = fmi_include_dir()
    static = {c_file: (C_DIR / c_file).read_bytes(), "tm_support.h": (C_DIR / "tm_support.h").read_bytes(),
              **{n: (NATIVE_DIR / n).read_bytes() for n in (*GLUE_HEADERS, *GLUE_SOURCES[fmi])},
              **{n: (inc / n).read_bytes() for n in (FMI_HEADERS if fmi == 2 else FMI3_HEADERS)}}
    if fmi == 3:
        static["buildDescription.xml"] = build_description(model.identifier, c_sources)
    h = hashlib.sha256(model_description(model, fmi, GUID_PLACEHOLDER, c_sources))
    for name in sorted(static):
        h.update(name.encode() + static[name])
    guid = f"{{{uuid.UUID(bytes=h.digest()[:16])}}}"
    sources = {**static, "tm_variables.h": variables_header(model, guid).encode()}
    return model_description(model, fmi, guid, c_sources), sources, c_sources, guid


def build_test_fmu(model: str, out_dir: Path, fmi: int = 2) -> Path:
    """Build the test model ``model`` (one of :data:`MODELS`) as an FMI ``fmi``.0 Co-Simulation FMU in
    ``out_dir`` (validated with fmpy); return its path."""
    md, sources, c_sources, guid = test_fmu_sources(model, fmi)
    out = Path(out_dir) / f"{TABLE[model].identifier}{'' if fmi == 2 else '_fmi3'}.fmu"
    return package_c_fmu(out, md, sources, c_sources, guid, f"test FMU {model}", fmi)
