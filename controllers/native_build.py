"""Native (C) FMI 2.0 co-simulation FMUs of the controllers, for hosts without Python.

:func:`build_native_pd_fmu` builds ``PDControllerNative.fmu``, the cascaded PD controller of
``controllers/native/pd_controller.c``. Its interface is the pythonfmu PD FMU's own completed
modelDescription (built on the fly by :func:`controllers.fmu_build.build_pd_fmu`): this module changes
only the model identifier, declares that no execution tool is needed, lists the C sources and writes
start values as the law's own Python values (``controllers.pd_law.PAPER_GAINS``/``MODEL_DEFAULTS``;
pythonfmu prints 0.56 as 0.5600000000000001). The C variable table ``pd_variables.h`` is generated
from that description, the validation rule of each parameter is read off :class:`PDLaw` by probing
it, and the String choices come from ``pd_law``/``pd``. The law in the C file repeats
``PDLaw.__call__`` operation for operation; tests/test_native_loop.py fails on any drift.

Every native FMU of this project ships ``sources/buildDescription.xml`` (the FMI 3.0 build
description, which lists libm) and is compiled here with ``-lm``; ``fmpy compile`` of an FMI 2.0
FMU ignores build descriptions, so rebuild with the documented line
``fmpy compile --cmake-options CMAKE_SHARED_LINKER_FLAGS=-lm X.fmu`` (see
docs/using-the-fmu-in-other-tools.md; tests/test_native_loop.py runs it and loads the result in a plain
C host).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from fmikit.errors import FMUBuildError
from fmikit.fmu_archive import check_fmu_path, pythonfmu_options
from fmikit.stamp import ensure_built
from fmu_plant.native_build import (
    CFLAGS,
    FMI_HEADERS,
    GLUE_HEADERS,
    GLUE_SOURCES,
    build_description,
    fmi_include_dir,
    native_cs_description,
    package_c_fmu,
)
from fmu_plant.native_build import NATIVE_DIR as PLANT_NATIVE_DIR

from .pd import FIRST_SAMPLE_MODES, PD_INPUTS
from .pd_law import MODEL_DEFAULTS, PAPER_GAINS, PHIDOT_DES_MODES, X_LOOP_SIGNS, PDLaw, PDLawError

HERE = Path(__file__).resolve().parent
NATIVE_DIR = HERE / "native"
PD_IDENTIFIER = "PDControllerNative"
PD_SOURCE = "pd_controller.c"
PD_HEADER = "pd_variables.h"
#: what every controller FMU compiles with, copied into its sources/ beside its C file: fmu_plant's shared
#: FMI glue (qc_model.h; the plant FMU's too) and the sampled controllers' clock (sampled.h)
CONTROLLER_GLUE = (*(PLANT_NATIVE_DIR / n for n in (*GLUE_HEADERS, *GLUE_SOURCES[2])), NATIVE_DIR / "sampled.h")
DEFAULT_PD_OUT = Path("build") / f"{PD_IDENTIFIER}.fmu"
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
#: relative tolerance on sample instants, the same number as the pythonfmu PD FMU's
TIME_REL_TOL = 1e-6
#: the String parameters of the PD FMU and their choices (index = the C code's choice number)
PD_STRINGS = {"phidot_des": PHIDOT_DES_MODES, "x_loop_sign": X_LOOP_SIGNS, "first_sample": FIRST_SAMPLE_MODES}
#: the Real parameters of the law, in the order the C code names them (QC_VR_<NAME>)
LAW_REALS = (*PAPER_GAINS, *MODEL_DEFAULTS)
PD_OUTPUTS = ("u1", "u2")


# ------------------------------------------------------------------ shared helpers
def c_string(text: str) -> str:
    if not all(c.isalnum() or c in "_./ -'(),:=+*" for c in text):
        raise FMUBuildError(f"{text!r} cannot be written as a plain C string")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def guid_of(md0: bytes, files: Mapping[str, bytes]) -> str:
    """A GUID derived from the description (with the placeholder GUID) and every source."""
    h = hashlib.sha256(md0)
    for name in sorted(files):
        h.update(name.encode())
        h.update(files[name])
    return f"{{{uuid.UUID(bytes=h.digest()[:16])}}}"


def package_native(out: Path, model_identifier: str, md: bytes, sources: Mapping[str, bytes],
                   c_sources: Sequence[str], guid: str, what: str, check: bool = True,
                   cc: str | None = None, resources: Mapping[str, bytes] | None = None, platforms=None) -> Path:
    """Compile ``sources`` for ``platforms`` (None: the host) and write the FMU at ``out`` (reproducible,
    validated with fmpy)."""
    del model_identifier  # named by the description's modelIdentifier
    return package_c_fmu(out, md, dict(sources), c_sources, guid, what, 2, check, cc, dict(resources or {}),
                         platforms)


def c_sources_of(model_c: str) -> list[str]:
    """The C files compiled into a controller FMU: its model file and the FMI 2.0 glue."""
    return [model_c, *GLUE_SOURCES[2]]


def c_headers() -> dict[str, bytes]:
    """{sources/ name: bytes} of what a controller FMU compiles with besides its model file: fmpy's FMI 2.0
    headers and :data:`CONTROLLER_GLUE`."""
    inc = fmi_include_dir()
    return {**{name: (inc / name).read_bytes() for name in FMI_HEADERS},
            **{path.name: path.read_bytes() for path in CONTROLLER_GLUE}}


def native_description(md_python: bytes, model_identifier: str, c_sources: Sequence[str], guid: str,
                       starts: Mapping[str, float] | None = None) -> bytes:
    """A pythonfmu description turned into a native FMU's: same variables and structure, another
    model identifier, no execution tool, C sources listed, ``starts`` written as Python's repr."""
    root, _ = native_cs_description(md_python, model_identifier, c_sources, guid,
                                    "quadcosim controllers.native_build", "controller")
    for sv in root.find("ModelVariables"):
        real = sv.find("Real")
        if real is not None and starts and sv.get("name") in starts:
            real.set("start", repr(float(starts[sv.get("name")])))
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# ---------------------------------------------------------------------- PD FMU
def _law_rule(name: str) -> str:
    """QC_FINITE or QC_POSITIVE, read off PDLaw's validation of ``name``."""
    def rejects(v):
        try:
            PDLaw(**{name: v})
        except PDLawError:
            return True
        return False

    if not (rejects(float("nan")) and rejects(float("inf"))) or rejects(1.0):
        raise FMUBuildError(f"unexpected validation rule of {name!r}: the C code knows finite and > 0 only")
    return "QC_POSITIVE" if rejects(0.0) else "QC_FINITE"


def _table(ctype: str, cname: str, values, size: str) -> str:
    return f"static const {ctype} {cname}[{size}] = {{{', '.join(values)}}};"


def pd_variables_header(md: bytes, guid: str) -> str:
    """``pd_variables.h``: the C variable table of the native PD FMU, from its modelDescription."""
    root = ET.fromstring(md)
    svs = list(root.find("ModelVariables"))
    reals = [sv for sv in svs if sv.find("Real") is not None]
    strings = [sv for sv in svs if sv.find("String") is not None]
    vrs = [int(sv.get("valueReference")) for sv in reals]
    if vrs != list(range(len(reals))):
        raise FMUBuildError(f"Real value references must be 0..{len(reals) - 1} in order, got {vrs}")
    if [sv.get("name") for sv in strings] != list(PD_STRINGS):
        raise FMUBuildError(f"the PD FMU's Strings must be {list(PD_STRINGS)}, got {[sv.get('name') for sv in strings]}")
    vr = {sv.get("name"): int(sv.get("valueReference")) for sv in svs}
    missing = [n for n in (*PD_INPUTS, *PD_OUTPUTS, *LAW_REALS) if n not in vr]
    if missing or len(reals) != len(PD_INPUTS) + len(PD_OUTPUTS) + len(LAW_REALS):
        raise FMUBuildError(f"the PD modelDescription lacks {missing} or has other Real variables")

    def kind(sv):
        c = sv.get("causality")
        return {"input": "QC_INPUT", "output": "QC_OUTPUT"}.get(c) or _law_rule(sv.get("name"))

    starts = [repr(float(sv.find("Real").get("start", "0"))) for sv in reals]
    choices = list(PD_STRINGS.values())
    width = max(len(c) for c in choices)
    s_start = [str(PD_STRINGS[sv.get("name")].index(sv.find("String").get("start"))) for sv in strings]
    lines = [
        "/* GENERATED by controllers/native_build.py from the PD FMU's modelDescription and controllers/pd_law.py"
        " -- do not edit. */",
        "#ifndef QUADCOSIM_PD_VARIABLES_H",
        "#define QUADCOSIM_PD_VARIABLES_H",
        "",
        f"#define QC_MODEL_IDENTIFIER {c_string(PD_IDENTIFIER)}",
        f'#define QC_GUID "{guid}"',
        f"#define QC_TIME_REL_TOL {TIME_REL_TOL!r}",
        "",
        "enum { QC_OUTPUT, QC_INPUT, QC_FINITE, QC_POSITIVE };",
        f"#define QC_NR {len(reals)}",
        _table("char *const", "qc_name", [c_string(sv.get("name")) for sv in reals], "QC_NR"),
        _table("int", "qc_kind", [kind(sv) for sv in reals], "QC_NR"),
        _table("int", "qc_fixed", ["1" if sv.get("variability") == "fixed" else "0" for sv in reals], "QC_NR"),
        _table("double", "qc_start", starts, "QC_NR"),
        "",
        f"/* the law's inputs in the order of PDLaw.__call__: {', '.join(PD_INPUTS)} */",
        f"#define QC_NIN {len(PD_INPUTS)}",
        _table("int", "qc_in_vr", [str(vr[n]) for n in PD_INPUTS], "QC_NIN"),
        *(f"#define QC_VR_{n.upper()} {vr[n]}" for n in (*PD_OUTPUTS, *LAW_REALS)),
        "",
        f"#define QC_NS {len(strings)}",
        _table("unsigned int", "qc_svr", [str(vr[n]) for n in PD_STRINGS], "QC_NS"),
        _table("char *const", "qc_sname", [c_string(n) for n in PD_STRINGS], "QC_NS"),
        _table("int", "qc_nchoice", [str(len(c)) for c in choices], "QC_NS"),
        f"static const char *const qc_choice[QC_NS][{width}] = {{"
        + ", ".join("{" + ", ".join(c_string(x) for x in c) + "}" for c in choices) + "};",
        _table("char *const", "qc_choice_text", [c_string(", ".join(c)) for c in choices], "QC_NS"),
        _table("int", "qc_sstart", s_start, "QC_NS"),
        *(f"#define QC_S_{n.upper()} {i}" for i, n in enumerate(PD_STRINGS)),
        f"#define QC_PHIDOT_ANALYTIC {PHIDOT_DES_MODES.index('analytic')}",
        f"#define QC_SIGN_PRINTED {X_LOOP_SIGNS.index('printed')}",
        f"#define QC_FIRST_ZERO {FIRST_SAMPLE_MODES.index('zero')}",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def pd_python_description() -> bytes:
    """The completed modelDescription.xml of the pythonfmu PD FMU (built in a temporary folder)."""
    from .fmu_build import build_pd_fmu

    with tempfile.TemporaryDirectory(prefix="quadcosim_pd_md_") as td:
        fmu = build_pd_fmu(Path(td) / "PDController.fmu", check=False)
        with zipfile.ZipFile(fmu) as z:
            return z.read("modelDescription.xml")


def pd_native_sources(md_python: bytes) -> tuple[bytes, dict[str, bytes], str]:
    """(modelDescription, {sources/ name: bytes}, GUID) of the native PD FMU."""
    starts = {**PAPER_GAINS, **MODEL_DEFAULTS}
    srcs = c_sources_of(PD_SOURCE)
    static = {PD_SOURCE: (NATIVE_DIR / PD_SOURCE).read_bytes(), **c_headers(),
              "buildDescription.xml": build_description(PD_IDENTIFIER, srcs)}
    md0 = native_description(md_python, PD_IDENTIFIER, srcs, GUID_PLACEHOLDER, starts)
    guid = guid_of(md0 + pd_variables_header(md0, GUID_PLACEHOLDER).encode(), static)
    md = native_description(md_python, PD_IDENTIFIER, srcs, guid, starts)
    return md, {**static, PD_HEADER: pd_variables_header(md, guid).encode()}, guid


def build_native_pd_fmu(out: os.PathLike | str = DEFAULT_PD_OUT, check: bool = True,
                        cc: str | None = None, platforms=None) -> Path:
    """Build the native PD controller FMU at ``out`` (validated with fmpy) with a binary per platform of
    ``platforms`` (None: the host's); return its path."""
    out = check_fmu_path(out, "native PD FMU output")
    md, sources, guid = pd_native_sources(pd_python_description())
    return package_native(out, PD_IDENTIFIER, md, sources, c_sources_of(PD_SOURCE), guid, "native PD controller FMU",
                          check, cc, platforms=platforms)


def pd_build_inputs() -> list[Path]:
    from . import fmu_build

    return [NATIVE_DIR / PD_SOURCE, *CONTROLLER_GLUE, *fmu_build.build_inputs(), Path(__file__),
            *(fmi_include_dir() / n for n in FMI_HEADERS)]


def build_options(cc: str | None = None) -> dict:
    """The build settings besides the files: compiler, flags, libm, and pythonfmu's (the interface)."""
    return {"cc": cc or os.environ.get("CC") or "cc", "cflags": list(CFLAGS), "libs": ["-lm"],
            **pythonfmu_options()}


def ensure_native_pd_fmu(build_dir: os.PathLike | str | None = None, platforms=None) -> Path:
    """Path of an up-to-date native PD controller FMU in ``build_dir`` (default
    :func:`fmikit.locations.default_build_dir`), (re)built when its sources changed; with a binary per
    platform of ``platforms`` (None: the host's; :func:`fmikit.cross.with_platforms`)."""
    from fmikit.cross import with_platforms

    if build_dir is None:
        from fmikit.locations import default_build_dir

        build_dir = default_build_dir()
    build, options, build_dir = with_platforms(build_native_pd_fmu, build_options(), platforms, build_dir)
    return ensure_built(Path(build_dir) / DEFAULT_PD_OUT.name, pd_build_inputs(), build, options)


# ------------------------------------------------------------------ rebuilding elsewhere
#: what ``fmpy compile`` needs to link libm (fmpy 0.3's CLI drops --cmake-options, so use the Python API):
#: the libraries CMake appends after the objects (flags in CMAKE_SHARED_LINKER_FLAGS come before the
#: objects, where --as-needed drops libm)
FMPY_CMAKE_OPTIONS = {"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"}


def rebuild_with_fmpy(fmu: os.PathLike | str, out: os.PathLike | str) -> Path:
    """Rebuild the platform binary of a native FMU from its ``sources/`` with fmpy's CMake build, linking
    libm, and write the FMU to ``out``: the documented compile line for another platform
    (``fmpy.build.build_platform_binary(unzipdir, cmake_options=FMPY_CMAKE_OPTIONS)``)."""
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    from fmikit.archive import safe_extract

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="quadcosim_rebuild_") as td:
        unzipped = safe_extract(fmu, Path(td) / "fmu")
        build_dir = Path(td) / "build"
        build_dir.mkdir()
        build_platform_binary(unzipdir=unzipped, build_dir=build_dir, cmake_options=dict(FMPY_CMAKE_OPTIONS))
        create_zip_archive(str(out), str(unzipped))
    return out
