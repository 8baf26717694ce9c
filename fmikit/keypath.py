"""Key paths into nested mappings and lists: ``a.b[2].c`` (the one implementation).

The form of the scenario's own error messages: dotted keys, list items as ``[i]`` (``.i``
is accepted too). Used by :meth:`cosim.scenario.Scenario.with_changes`, the sweeps and
the report, so a path that works in one works in all.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping

from .errors import ScenarioError

_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")
_PATH = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[\d+\]|\.[A-Za-z_][A-Za-z0-9_]*|\.\d+)*$")


def split(path: str) -> list:
    """``"disturbances[0].value"`` (or ``"disturbances.0.value"``) -> ["disturbances", 0, "value"]."""
    parts = []
    for name, index in _PART.findall(path):
        if index:
            parts.append(int(index))
        else:
            parts.append(int(name) if name.isdigit() else name)
    return parts


_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def fmt(parts) -> str:
    """The inverse of :func:`split`: ["a", 0, "b"] -> ``a[0].b`` (``(top level)`` when empty)."""
    out = ""
    for p in parts:
        if isinstance(p, int) and not isinstance(p, bool):
            out += f"[{p}]"
        else:  # a key that is not a plain name (a number, spaces, empty) is quoted: '0', 'a b'
            key = str(p) if isinstance(p, str) and _NAME.match(p) else repr(p if len(str(p)) <= 40 else f"{p!s:.37}...")
            out += ("." if out else "") + key
    return out or "(top level)"


def valid_path(path) -> bool:
    """A dotted key path, list items as ``[i]`` (``disturbances[0].value``) or ``.i``."""
    return isinstance(path, str) and bool(_PATH.match(path))


def get_path(mapping, path: str, default=KeyError):
    """The value at ``path`` in nested mappings/lists (``default`` if absent, else KeyError)."""
    node = mapping
    for part in split(path):
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            if default is KeyError:
                raise KeyError(path) from None
            return default
    return node


def set_path(mapping: dict, path: str, value) -> dict:
    """A deep copy of ``mapping`` with ``value`` at ``path`` (missing mappings created).

    A list index past the end, or a step into a scalar, is a :class:`ScenarioError` naming
    the path.
    """
    return _set_in(copy.deepcopy(mapping), path, value)


def _set_in(out: dict, path: str, value) -> dict:
    """:func:`set_path` on ``out`` itself (no copy)."""
    if not valid_path(path):
        raise ScenarioError(f"{path!r}: not a key path (expected e.g. 'controller.gains.kp_x' or 'disturbances[0].value')")
    parts = split(path)
    node = out
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        try:
            child = node[part]
        except (KeyError, IndexError):
            if isinstance(part, int):
                raise ScenarioError(f"{fmt(parts[:i + 1])}: index out of range") from None
            child = node[part] = {} if not isinstance(nxt, int) else []
        except TypeError:
            raise ScenarioError(
                f"{fmt(parts[:i])}: is a {type(node).__name__}, cannot hold {part!r}"
            ) from None
        if not isinstance(child, (dict, list)):
            raise ScenarioError(f"{fmt(parts[:i + 1])}: is a {type(child).__name__}, cannot hold {nxt!r}")
        node = child
    last = parts[-1]
    try:
        node[last] = value
    except (IndexError, TypeError):
        where = fmt(parts[:-1])
        raise ScenarioError(f"{where}: cannot set {last!r} (is a {type(node).__name__})") from None
    return out


def apply_values(base: Mapping, values: Mapping) -> dict:
    """``base`` (deep-copied) with every ``path: value`` of ``values`` set, in order."""
    out = copy.deepcopy(dict(base))
    for path, value in values.items():  # one copy of the base, not one per value (a sweep point's cost)
        out = _set_in(out, path, value)
    return out
