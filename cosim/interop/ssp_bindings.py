"""The parameter bindings of an SSP system (:mod:`.ssp_load`): ``ssd:ParameterBinding`` elements read, inline or
from an ``.ssv`` file inside the package (read without DTD), into ``{name: value}`` with every problem listed, and
the number and path checks they share with the rest of the loader.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from fmikit.archive import ArchiveError, parse_xml, read_xml_file

from .ssp_format import NS, VALUE_TYPES, q


def _float(text, what, problems):
    """``text`` as a finite float; anything else (also inf and NaN) is a problem naming ``what``."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        problems.append(f"{what}: expected a number, got {text!r}")
        return None
    if not math.isfinite(v):
        problems.append(f"{what}: expected a finite number, got {text!r}")
        return None
    return v


def _integer(text, what, problems):
    """``text`` as an FMI Integer (a whole number in the 32-bit range); else a problem naming ``what``."""
    try:
        v = int(str(text).strip())
    except (TypeError, ValueError):
        problems.append(f"{what}: expected an integer, got {text!r}")
        return None
    if not -2**31 <= v < 2**31:
        problems.append(f"{what}: {v} is outside the 32-bit range of an FMI Integer")
        return None
    return v


#: the one parameter binding type of SSP 1.0 that is read (an .ssv parameter set, inline or a file)
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"


@dataclass
class _Binding:
    """One ``ssd:ParameterBinding`` read: its set name, where it came from and ``{name: value}`` (prefix removed)."""

    set_name: str | None
    where: str
    values: dict
    prefix: str = ""
    source: str | None = None


def _parse_bindings(el: ET.Element, owner: str, base: Path, problems: list) -> list[_Binding]:
    """The ``ssd:ParameterBindings`` of ``el`` (a component or the system), in document order.

    A binding is inline (``ssd:ParameterValues``) or an ``.ssv`` file (``source``, a relative path inside
    the SSP, read without DTD); ``prefix`` keeps only the parameters whose names start with it and
    removes it (a set written for a larger system). Parameter mappings (``ssd:ParameterMapping``,
    ``.ssm``), another binding ``type`` and ``sourceBase="component"`` are refused by name.
    """
    bindings = []
    for i, b in enumerate(el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS)):
        where = f"{owner}: ssd:ParameterBinding {i + 1}"
        btype = b.get("type", PARAMETER_SET_TYPE)
        if btype != PARAMETER_SET_TYPE:
            problems.append(f"{where}: type {btype!r} is not supported (only {PARAMETER_SET_TYPE})")
            continue
        if b.find("ssd:ParameterMapping", NS) is not None:
            problems.append(f"{where}: ssd:ParameterMapping (a .ssm parameter mapping) is not supported; "
                            "give the parameters their connector names")
            continue
        if b.get("sourceBase", "SSD") != "SSD":
            problems.append(f"{where}: sourceBase {b.get('sourceBase')!r} is not supported (only 'SSD': a "
                            "source relative to the SSD)")
            continue
        inline = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
        src = b.get("source")
        if inline is not None and src:
            problems.append(f"{where}: both a source ({src!r}) and inline ssd:ParameterValues")
            continue
        if inline is None and not src:
            if b.find("ssd:ParameterValues", NS) is not None:
                problems.append(f"{where}: ssd:ParameterValues without an ssv:ParameterSet")
            else:
                problems.append(f"{where}: neither a source nor inline ssd:ParameterValues")
            continue
        if src:
            where = f"{where} (source {src!r})"
            pset = _read_ssv(base, src, where, problems)
            if pset is None:
                continue
        else:
            pset = inline
        prefix = b.get("prefix") or ""
        values = {}
        for name, value in _parameter_values(pset, where, problems).items():
            if name.startswith(prefix):
                values[name[len(prefix):]] = value
        bindings.append(_Binding(pset.get("name"), where, values, prefix, src))
    return bindings


def _read_ssv(base: Path, src: str, where: str, problems: list) -> ET.Element | None:
    """The ``ssv:ParameterSet`` root of the ``.ssv`` file ``src`` (inside the SSP's folder), or a problem."""
    path = _relative_file(base, src, where, problems)
    if path is None:
        return None
    if not path.is_file():
        problems.append(f"{where}: no such file in the SSP")
        return None
    try:
        root = parse_xml(read_xml_file(path), src)
    except ArchiveError as e:
        problems.append(f"{where}: {e.problem}")
        return None
    if root.tag != q("ssv:ParameterSet"):
        problems.append(f"{where}: the root element is {root.tag!r}, not ssv:ParameterSet")
        return None
    return root


#: ssv value elements of SSP 1.0 that are not read
UNSUPPORTED_VALUE_TYPES = ("Enumeration", "Binary")


def _parameter_values(pset: ET.Element, where: str, problems: list) -> dict:
    """``{name: value}`` of an ``ssv:ParameterSet`` (Real/Integer -> number, Boolean -> bool, String -> str)."""
    values = {}
    for p in pset.iterfind("ssv:Parameters/ssv:Parameter", NS):
        pname = p.get("name")
        if not pname:
            problems.append(f"{where}: an ssv:Parameter without a name")
            continue
        typed = [(t, p.find(f"ssv:{t}", NS)) for t in VALUE_TYPES]
        typed = [(t, el) for t, el in typed if el is not None]
        if not typed:
            other = [t for t in UNSUPPORTED_VALUE_TYPES if p.find(f"ssv:{t}", NS) is not None]
            if other:
                problems.append(f"{where}: parameter {pname!r}: ssv:{other[0]} values are not supported "
                                "(only ssv:Real, Integer, Boolean, String)")
            else:
                problems.append(f"{where}: parameter {pname!r} has no ssv:Real/Integer/Boolean/String value")
            continue
        t, el = typed[0]
        raw = el.get("value")
        what = f"{where}: parameter {pname!r} (ssv:{t} value)"
        if raw is None:
            problems.append(f"{what}: no value attribute")
        elif t == "String":
            values[pname] = raw
        elif t == "Boolean":
            if raw not in ("true", "false", "1", "0"):
                problems.append(f"{what}: expected true or false, got {raw!r}")
            else:
                values[pname] = raw in ("true", "1")
        else:
            v = (_integer if t == "Integer" else _float)(raw, what, problems)
            if v is not None:
                values[pname] = v
    return values


def _relative_file(base: Path, src: str, where: str, problems: list) -> Path | None:
    """The file ``src`` names, a relative path inside the SSP's folder ``base``; else a problem and None."""
    if "\\" in src or src.startswith("/") or ":" in src or any(ord(c) < 32 for c in src):
        problems.append(f"{where}: must be a relative path inside the SSP (no leading '/', no '\\', ':' or URI scheme)")
        return None
    root = base.resolve()
    path = (root / src).resolve()
    if ".." in src.split("/") or root not in path.parents:
        problems.append(f"{where}: leaves the SSP's folder")
        return None
    return path
