"""``fmu_variables.h`` of the native plant FMU (:mod:`fmu_plant.native_build`): the C variable table, generated
from the native modelDescription and checked against what the C code handles (Real variables with value
references 0..n-1, the String ``integrator``, the state derivatives after them). The validation kind of each
parameter is read off :func:`fmu_plant.core.params.check_value` and :func:`fmu_plant.core.integrators.substeps`
by probing them. The variable names come from the generated :mod:`fmu_plant.core._generated` (written from
:mod:`fmu_plant.symbolic` by ``quadcosim codegen``), so checking or using the native FMU does not import SymPy.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from fmikit.errors import FMUBuildError, PlantParameterError

# fmu_plant/symbolic.py's names, from the module generated from it: checking the FMU does not import SymPy
from .core._generated import INPUT_NAMES, PARAM_NAMES, STATE_NAMES
from .core.integrators import substeps
from .core.params import check_value

MODEL_IDENTIFIER = "PlanarQuadrotorNative"
#: the non-physical parameters the C code addresses by name (interface names of the plant FMU)
MAX_SUBSTEP, INTEGRATOR = "max_substep", "integrator"
KINDS = ("QC_OUTPUT", "QC_INPUT", "QC_FINITE", "QC_POSITIVE", "QC_NONNEGATIVE")
_C_TEXT = re.compile(r"[A-Za-z0-9_./() ]*")


def _rule(check) -> str:
    """Validation kind of a parameter, read off its Python check (``check(value)`` raises or not)."""
    def rejects(v):
        try:
            check(v)
        except PlantParameterError:
            return True
        return False

    if not (rejects(float("nan")) and rejects(float("inf")) and rejects(-1.0)):
        raise FMUBuildError(f"unexpected validation rule {check!r}: the C code knows > 0 and >= 0 only")
    return "QC_POSITIVE" if rejects(0.0) else "QC_NONNEGATIVE"


def _c_string(text: str) -> str:
    if not _C_TEXT.fullmatch(text):
        raise FMUBuildError(f"{text!r} cannot be written as a plain C string")
    return f'"{text}"'


def _derivatives(root) -> list:
    """The der(state) variables of the description, checked: in state order, consecutive value references."""
    svs = list(root.find("ModelVariables"))
    ders = [sv for sv in svs if sv.find("Real") is not None and sv.find("Real").get("derivative")]
    names = [svs[int(sv.find("Real").get("derivative")) - 1].get("name") for sv in ders]
    vrs = [int(sv.get("valueReference")) for sv in ders]
    if names != list(STATE_NAMES) or vrs != list(range(vrs[0] if vrs else 0, (vrs[0] if vrs else 0)
                                                               + len(vrs))):
        raise FMUBuildError(f"the derivatives must be of {STATE_NAMES} in order with consecutive "
                            f"value references, got {names} {vrs}")
    return ders


def _interface(root) -> tuple[list, list, dict]:
    """(Real variables, String variables, value reference by name) of the description, checked
    against what the C code handles: Reals with value references 0..n-1 and one String, then the
    derivatives (handled apart)."""
    svs = [sv for sv in root.find("ModelVariables") if sv not in _derivatives(root)]
    reals = [sv for sv in svs if sv.find("Real") is not None]
    strings = [sv for sv in svs if sv.find("String") is not None]
    others = [sv.get("name") for sv in svs if sv not in reals and sv not in strings]
    if others or [sv.get("name") for sv in strings] != [INTEGRATOR]:
        raise FMUBuildError(f"the C code handles Real variables and the String {INTEGRATOR!r} only, "
                            f"got also {others + [sv.get('name') for sv in strings]}")
    vrs = [int(sv.get("valueReference")) for sv in reals]
    if vrs != list(range(len(reals))):
        raise FMUBuildError(f"Real value references must be 0..{len(reals) - 1} in order, got {vrs}")
    vr = {sv.get("name"): int(sv.get("valueReference")) for sv in svs}
    for name in (*STATE_NAMES, *INPUT_NAMES, *PARAM_NAMES, MAX_SUBSTEP):
        if name not in vr or name == INTEGRATOR:
            raise FMUBuildError(f"the plant modelDescription has no Real variable {name!r}")
    return reals, strings, vr


def _initial_parameters(root) -> dict[str, str]:
    """Output name -> the start parameter its initial value is (from ModelStructure/InitialUnknowns)."""
    by_index = {i + 1: sv for i, sv in enumerate(root.find("ModelVariables"))}
    initial = {}
    iu = root.find("ModelStructure/InitialUnknowns")
    ders = {id(sv) for sv in _derivatives(root)}
    for unk in (iu if iu is not None else []):
        if id(by_index[int(unk.get("index"))]) in ders:  # derivatives: calculated from everything
            continue
        deps = (unk.get("dependencies") or "").split()
        if len(deps) != 1:
            raise FMUBuildError(f"initial unknown {by_index[int(unk.get('index'))].get('name')!r} must depend "
                                f"on exactly one start parameter, got {deps}")
        initial[by_index[int(unk.get("index"))].get("name")] = by_index[int(deps[0])].get("name")
    missing = [s for s in STATE_NAMES if s not in initial]
    if missing:
        raise FMUBuildError(f"no InitialUnknowns entry for the state(s) {missing}")
    return initial


def _kind(sv, initial: dict[str, str]) -> str:
    """The C validation kind of one Real variable."""
    name, causality = sv.get("name"), sv.get("causality")
    if causality == "output":
        return "QC_OUTPUT"
    if causality == "input":
        return "QC_INPUT"
    if name in PARAM_NAMES:
        return _rule(lambda v: check_value(name, v))
    if name == MAX_SUBSTEP:
        return _rule(lambda v: substeps(1.0, v))
    if name in initial.values():
        return "QC_FINITE"
    raise FMUBuildError(f"no validation rule for the Real variable {name!r} ({causality})")


def _table(ctype, cname, values, size="QC_NR") -> str:
    return f"static const {ctype} {cname}[{size}] = {{{', '.join(values)}}};"


def _real_tables(reals, initial: dict[str, str], vr: dict[str, int]) -> list[str]:
    """The per-Real C tables, indexed by value reference."""
    starts = [sv.find("Real").get("start") for sv in reals]
    return [
        f"/* Real variables, indexed by value reference 0..{len(reals) - 1} */",
        f"#define QC_NR {len(reals)}",
        _table("char *const", "qc_name", [_c_string(sv.get("name")) for sv in reals]),
        _table("char *const", "qc_unit", [_c_string(sv.find("Real").get("unit", "")) for sv in reals]),
        _table("int", "qc_kind", [_kind(sv, initial) for sv in reals]),
        _table("int", "qc_fixed", ["1" if sv.get("variability") == "fixed" else "0" for sv in reals]),
        _table("double", "qc_start", [repr(float(v) if v is not None else 0.0) for v in starts]),
        "/* value reference of the start parameter an output equals before initialization ends, or -1 */",
        _table("int", "qc_initial_vr", [str(vr[initial[sv.get("name")]]) if sv.get("name") in initial else "-1"
                                        for sv in reals]),
    ]


def variables_header(md: bytes, guid: str, model_identifier: str = MODEL_IDENTIFIER) -> str:
    """``fmu_variables.h``: the C variable table, generated from the native modelDescription."""
    root = ET.fromstring(md)
    reals, strings, vr = _interface(root)
    ders = _derivatives(root)
    if not ders:
        raise FMUBuildError("the native modelDescription has no state derivatives")
    initial = _initial_parameters(root)
    integ = next(sv for sv in strings if sv.get("name") == INTEGRATOR).find("String").get("start")
    lines = [
        "/* GENERATED by fmu_plant/native_build.py from the modelDescription of the pythonfmu plant FMU"
        " -- do not edit. */",
        "#ifndef QUADCOSIM_FMU_VARIABLES_H",
        "#define QUADCOSIM_FMU_VARIABLES_H",
        "",
        f"#define QC_MODEL_IDENTIFIER {_c_string(model_identifier)}",
        f'#define QC_GUID "{guid}"',
        "",
        f"enum {{ {', '.join(KINDS)} }};",
        "",
        *_real_tables(reals, initial, vr),
        "",
        "/* in the argument order of qc_rhs (fmu_plant/symbolic.py) */",
        _table("int", "qc_state_vr", [str(vr[n]) for n in STATE_NAMES], "QC_NX"),
        _table("int", "qc_state0_vr", [str(vr[initial[n]]) for n in STATE_NAMES], "QC_NX"),
        _table("int", "qc_input_vr", [str(vr[n]) for n in INPUT_NAMES], "QC_NU"),
        _table("int", "qc_param_vr", [str(vr[n]) for n in PARAM_NAMES], "QC_NP"),
        "",
        f"#define QC_VR_MAX_SUBSTEP {vr[MAX_SUBSTEP]}",
        f"#define QC_VR_INTEGRATOR {vr[INTEGRATOR]}",
        f"#define QC_NAME_INTEGRATOR {_c_string(INTEGRATOR)}",
        f"#define QC_START_INTEGRATOR {_c_string(integ)}",
        "",
        "/* the state derivatives der(x)...: value references QC_VR_DER0 + i, in state order; then time (FMI 3) */",
        f"#define QC_VR_DER0 {ders[0].get('valueReference')}u",
        f"#define QC_VR_TIME {int(ders[0].get('valueReference')) + len(ders)}u",
        _table("char *const", "qc_der_name", [_c_string(sv.get("name")) for sv in ders], "QC_NX"),
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)
