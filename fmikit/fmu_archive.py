"""FMU packaging shared by every FMU this project builds (plant, native plant, PD controller).

* :func:`pythonfmu_build`: run ``pythonfmu build`` in a subprocess on a staged script;
* :func:`complete_model_description`: pythonfmu 0.7.0 writes neither units nor
  ModelStructure/InitialUnknowns, so a raw FMU fails ``fmpy validate``; this adds
  UnitDefinitions, a unit on every Real, ModelStructure Outputs and InitialUnknowns and
  drops the generation date;
* :func:`reproducible_archive` / :func:`write_reproducible_zip`: the same bytes for the same
  content (sorted entries, fixed timestamps and permissions, a GUID derived from the
  content), written atomically;
* :func:`validate` / :func:`validate_or_remove`: fmpy's validation; a problem is an
  :class:`~fmikit.errors.FMUBuildError`.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from importlib.metadata import version
from pathlib import Path

from .errors import FMUBuildError

#: unit name -> SI base-unit exponents
UNIT_DEFINITIONS = {
    "m": {"m": 1},
    "rad": {"rad": 1},
    "s": {"s": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    # PD controller gains
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "rad/m": {"rad": 1, "m": -1},
    "rad.s/m": {"rad": 1, "m": -1, "s": 1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
}


def _indent(elem, level=0):
    pad = "\n" + "  " * level
    if len(elem):
        if not (elem.text or "").strip():
            elem.text = pad + "  "
        for child in elem:
            _indent(child, level + 1)
        if not (child.tail or "").strip():
            child.tail = pad
    if level and not (elem.tail or "").strip():
        elem.tail = pad


def shortest_real(text: str) -> str:
    """The shortest decimal that reads back as the same double as ``text`` (Python's repr: 9.8, not
    pythonfmu's %.16g 9.800000000000001); the value is unchanged, bit for bit."""
    v = float(text)
    out = repr(v)
    return out[:-2] if out.endswith(".0") and "e" not in out else out


def complete_model_description(xml_bytes: bytes, units: dict, initial_deps: dict) -> bytes:
    """Return a standards-complete modelDescription (units, ModelStructure, no date)."""
    root = ET.fromstring(xml_bytes)
    root.attrib.pop("generationDateAndTime", None)
    mv = root.find("ModelVariables")
    variables = list(mv)
    index = {sv.get("name"): i + 1 for i, sv in enumerate(variables)}

    used = set()
    for sv in variables:
        real = sv.find("Real")
        if real is None:
            continue
        name = sv.get("name")
        if name not in units:
            raise FMUBuildError(f"no unit declared for Real variable {name!r}")
        real.set("unit", units[name])
        if real.get("start") is not None:  # pythonfmu writes %.16g (9.800000000000001): the shortest that round-trips
            real.set("start", shortest_real(real.get("start")))
        used.add(units[name])

    # UnitDefinitions: right after CoSimulation (FMI 2.0 schema order)
    old = root.find("UnitDefinitions")
    if old is not None:
        root.remove(old)
    ud = ET.Element("UnitDefinitions")
    for uname in sorted(used):
        u = ET.SubElement(ud, "Unit", name=uname)
        ET.SubElement(u, "BaseUnit", {k: str(v) for k, v in UNIT_DEFINITIONS[uname].items()})
    children = list(root)
    pos = [c.tag for c in children].index("CoSimulation") + 1
    root.insert(pos, ud)

    # ModelStructure: Outputs (no direct feed-through) and InitialUnknowns
    ms = root.find("ModelStructure")
    if ms is not None:
        root.remove(ms)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [sv for sv in variables if sv.get("causality") == "output"]
    if outputs:
        out_el = ET.SubElement(ms, "Outputs")
        for sv in outputs:
            ET.SubElement(out_el, "Unknown", index=str(index[sv.get("name")]), dependencies="")
    calculated = [
        sv for sv in variables
        if sv.get("causality") == "output" and sv.get("initial", "calculated") in ("calculated", "approx")
    ]
    if calculated:
        iu = ET.SubElement(ms, "InitialUnknowns")
        for sv in calculated:
            deps = initial_deps.get(sv.get("name"), [])
            attrs = {"index": str(index[sv.get("name")])}
            attrs["dependencies"] = " ".join(str(index[d]) for d in deps)
            attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
            ET.SubElement(iu, "Unknown", attrs)
    _indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def reproducible_archive(src: Path, dest: Path, md_transform, guid: str | None = None) -> None:
    """Rewrite ``src`` to ``dest``: transformed modelDescription, content-derived GUID (or
    ``guid``, e.g. one compiled into a native binary), sorted entries with fixed timestamps,
    written atomically."""
    with zipfile.ZipFile(src) as z:
        entries = {n: z.read(n) for n in z.namelist() if not n.endswith("/")}
    md = md_transform(entries.pop("modelDescription.xml"))
    digest = hashlib.sha256()
    for name in sorted(entries):
        digest.update(name.encode())
        digest.update(entries[name])
    root = ET.fromstring(md)
    root.set("guid", guid or "{{{}}}".format(uuid.UUID(bytes=hashlib.sha256(md.replace(
        root.get("guid").encode(), b"") + digest.digest()).digest()[:16])))
    _indent(root)
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"
    write_reproducible_zip(dest, entries)


def write_reproducible_zip(dest: Path, entries: dict) -> None:
    """Write ``entries`` ({name: bytes}) as a zip at ``dest``: sorted names, fixed timestamps
    and permissions (the same bytes for the same content), written atomically."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, entries[name])
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f"{dest.name}.{os.getpid()}.tmp")  # one per process: concurrent builds do not mix
    tmp.write_bytes(buf.getvalue())
    os.replace(tmp, dest)


def validate(path: Path) -> list[str]:
    """Problems reported by fmpy's validation (empty list: valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


def pythonfmu_build(script: Path, packages: dict[str, Path], out_dir: Path, extra_files=()) -> Path:
    """Run ``pythonfmu build`` on ``script`` in a subprocess with ``packages`` staged beside it.

    ``packages`` maps the package name inside the FMU to the source folder to copy.
    """
    with tempfile.TemporaryDirectory(prefix="quadcosim_stage_") as td:
        stage = Path(td)
        shutil.copy2(script, stage / script.name)
        names = []
        for name, src in packages.items():
            shutil.copytree(src, stage / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
            names.append(name)
        for f in extra_files:
            shutil.copy2(f, stage / Path(f).name)
            names.append(Path(f).name)
        out_dir.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, "-m", "pythonfmu", "build", "-f", script.name, "-d", str(out_dir.resolve()),
               "--handle-state", "--serialize-state", *names]
        proc = subprocess.run(cmd, cwd=stage, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FMUBuildError(f"pythonfmu build failed ({' '.join(cmd)}):\n{proc.stdout}\n{proc.stderr}")
    fmus = sorted(out_dir.glob("*.fmu"))
    if len(fmus) != 1:
        raise FMUBuildError(f"pythonfmu build produced {len(fmus)} FMUs in {out_dir}")
    return fmus[0]


def validate_or_remove(path: Path, what: str = "FMU") -> Path:
    """Validate ``path`` with fmpy; on any problem delete it and raise :class:`FMUBuildError`."""
    problems = validate(path)
    if problems:
        Path(path).unlink(missing_ok=True)
        raise FMUBuildError(f"{path}: {what} validation failed:\n" + "\n".join(problems))
    return Path(path)


def check_fmu_path(out: os.PathLike | str, what: str = "--out") -> Path:
    """``out`` as a Path; an :class:`FMUBuildError` unless it names a ``.fmu`` file."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise FMUBuildError(f"{what} must name a .fmu file, got {str(out)!r}")
    return out


def pythonfmu_options() -> dict:
    """The build setting of a pythonfmu FMU besides its files: pythonfmu's version (its
    binaries and slave wrapper go into the FMU)."""
    return {"pythonfmu": version("pythonfmu")}
