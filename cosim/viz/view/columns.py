"""The roles and units of a result's columns for ``quadcosim view`` (:mod:`cosim.viz.view.sources`): the unit of
each column (from the run's metadata, the FMU's ``modelDescription.xml`` or the project plant), which columns are
setpoints of which signals, and which draw the vehicle in the flight replay.

The ``modelDescription.xml`` is read from the FMU's zip without entity expansion; nothing read here is executed.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path


def model_units(fmu_path) -> dict:
    """Variable name -> unit declared in an FMU's modelDescription.xml (FMI 2 or 3); {} if unreadable."""
    from xml.etree import ElementTree

    try:
        with zipfile.ZipFile(fmu_path) as z:
            text = z.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        return {}
    if b"<!ENTITY" in text or b"<!DOCTYPE" in text:  # no entity expansion of any kind
        return {}
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError:
        return {}
    units = {}
    for v in root.iter("ScalarVariable"):  # FMI 2: <ScalarVariable name=...><Real unit=.../>
        for child in v:
            if child.get("unit"):
                units[v.get("name")] = child.get("unit")
        if v.get("name") not in units and v.find("Real") is not None and v.find("Real").get("declaredType"):
            units[v.get("name")] = ""
    for tag in ("Float64", "Float32"):  # FMI 3: <Float64 name=... unit=.../>
        for v in root.iter(tag):
            if v.get("name") and v.get("unit"):
                units[v.get("name")] = v.get("unit")
    return {k: u for k, u in units.items() if k and u}


def column_units(columns, metadata: dict) -> dict:
    """Unit of each column: the metadata's ``units`` mapping, else the plant FMU's modelDescription, else the
    project plant's declared units (:data:`fmu_plant.python_build.PLANT_UNITS`); a setpoint ``s_des`` takes
    the unit of ``s``, a ``component.variable`` column the unit of ``variable`` in that component's FMU."""
    from fmu_plant.python_build import PLANT_UNITS

    known: dict = {}
    plant = metadata.get("plant") if isinstance(metadata.get("plant"), dict) else {}
    if plant.get("path") and Path(str(plant["path"])).is_file():
        known.update(model_units(plant["path"]))
    if not known and plant.get("kind", "fmu") in ("fmu", "linear"):
        known.update(PLANT_UNITS)
    by_component = {}
    comps = metadata.get("components")
    if isinstance(comps, dict):
        comps = [dict(c, name=n) for n, c in comps.items() if isinstance(c, dict)]
    for c in comps if isinstance(comps, list) else []:
        fmu = c.get("path") or c.get("fmu") if isinstance(c, dict) else None  # cosim.system writes "fmu"
        if c.get("name") and fmu and str(fmu).endswith(".fmu") and Path(str(fmu)).is_file():
            by_component[str(c["name"])] = model_units(fmu)
    given = metadata.get("units") if isinstance(metadata.get("units"), dict) else {}
    out = {}
    for col in columns:
        unit = given.get(col)
        if unit is None and "." in col:
            comp, var = col.split(".", 1)
            unit = by_component.get(comp, {}).get(var)
        if unit is None:
            base = col[:-4] if col.endswith("_des") else col
            unit = known.get(col, known.get(base))
        out[col] = str(unit) if unit else ""
    return out


def setpoint_columns(columns) -> dict:
    """Setpoint column -> the signal it is the setpoint of: ``s_des`` of ``s`` (also ``C.s_des`` of ``C.s``), or
    in a system the one output ``s_des.V`` of a component named ``s_des`` for the signal ``s`` or ``C.s`` of
    exactly one component ``C``."""
    cols = list(columns)
    out = {}
    for c in cols:
        if c.endswith("_des") and c[:-4] in cols:
            out[c] = c[:-4]
            continue
        m = re.fullmatch(r"([A-Za-z_]\w*)_des\.[^.]+", c)
        if not m or sum(x.startswith(m.group(1) + "_des.") for x in cols) != 1:
            continue
        base = m.group(1)
        targets = [x for x in cols if (x == base or x.endswith("." + base)) and not re.match(r"\w+_des\.", x)]
        if len(targets) == 1:
            out[c] = targets[0]
    return out


def vehicle_columns(columns) -> dict | None:
    """The state columns the flight replay draws, or None when the run has no planar quadrotor: ``x``, ``y``,
    ``phi`` (or ``C.x``, ``C.y``, ``C.phi`` of exactly one component ``C``), with ``x_des``/``y_des``."""
    cols = set(columns)
    if {"x", "y", "phi"} <= cols:
        prefix = ""
    else:
        prefixes = sorted({c.rsplit(".", 1)[0] for c in cols if c.endswith(".phi")})
        prefixes = [p for p in prefixes if {f"{p}.x", f"{p}.y"} <= cols]
        if len(prefixes) != 1:
            return None
        prefix = prefixes[0] + "."
    names = {k: prefix + k for k in ("x", "y", "phi")}
    for k in ("u1", "u2"):
        ends = [c for c in cols if c.endswith("." + k)]
        if prefix + k in cols:
            names[k] = prefix + k
        elif k in cols:
            names[k] = k
        elif len(ends) == 1:  # a system: the controller's output feeding the plant
            names[k] = ends[0]
    for sp, signal in setpoint_columns(columns).items():
        if signal in (names["x"], names["y"]):
            names[f"{'x' if signal == names['x'] else 'y'}_des"] = sp
    return names
