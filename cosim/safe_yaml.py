"""Reading the project's YAML files (scenarios, sweeps) with bounded work and one-line errors.

:func:`read_yaml` reads one document with a :class:`yaml.SafeLoader` (no Python objects) that
also

* reads at most :data:`MAX_YAML_BYTES` bytes (so ``/dev/zero`` or a huge file is refused, not
  read into memory) and refuses text that is not UTF-8, naming the byte and its line;
* refuses nesting deeper than :data:`MAX_YAML_DEPTH` levels (instead of a RecursionError);
* counts the nodes of the document *with every alias expanded*, before building any Python
  object, and refuses more than :data:`MAX_YAML_NODES` of them or more than
  :data:`MAX_YAML_ALIASES` aliases (a 600-byte "billion laughs" file expands to 10^9 nodes),
  and refuses recursive aliases;
* refuses duplicate keys (``safe_load`` silently keeps the last one) and reads ``1e5`` as a
  number as YAML 1.2 does (YAML 1.1 reads it as a string);
* scans in time linear in the text: PyYAML's scanner keeps one possible simple key per flow level and
  looks at every one of them on every token (quadratic in the nesting: a 1000-deep ``[[[...`` took
  seconds before the depth bound could refuse it); :class:`_LinearSimpleKeys` finds the stale and the
  nearest of them from the lowest level up instead, with the same tokens and errors.

Every problem is a :class:`~fmikit.errors.ScenarioError` naming the file, with the
line and column where the YAML parser knows them.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.scanner import ScannerError

from fmikit.errors import ScenarioError

#: the largest YAML file read (bytes); the project's scenario and sweep files are a few KB
MAX_YAML_BYTES = 4 * 1024 * 1024
#: the deepest nesting of mappings and lists (a scenario needs 5)
MAX_YAML_DEPTH = 50
#: the most aliases (``*name``) in one document
MAX_YAML_ALIASES = 100
#: the most nodes (scalars, lists, mappings) of one document, with every alias expanded
MAX_YAML_NODES = 200_000


#: PyYAML's bound on a simple key's length (characters), as its scanner has it
SIMPLE_KEY_CHARS = 1024


class _LinearSimpleKeys:
    """PyYAML's possible-simple-key bookkeeping in amortised constant work per token.

    The scanner holds at most one possible simple key per flow level (``possible_simple_keys``:
    level -> key) and, on every token, drops the stale ones (another line, or more than 1024
    characters back) and asks for the lowest token number among them, each by a loop over every
    level: a document nested n levels deep costs n per token. The keys present are ordered by
    level the way they were saved (a key is saved at the current level, and every deeper level's
    key was removed when its collection closed), so their positions and token numbers grow with
    the level: the stale ones are the lowest levels, and the nearest key is at the lowest level.
    ``_lo`` is a level at or below the lowest one present; both methods start there."""

    _lo = 0

    def save_possible_simple_key(self):
        self._lo = min(self._lo, self.flow_level)
        super().save_possible_simple_key()

    def _lowest(self):
        """The lowest flow level holding a possible simple key, or None (``_lo`` moved up to it)."""
        keys, lo, top = self.possible_simple_keys, self._lo, self.flow_level
        while lo <= top and lo not in keys:
            lo += 1
        self._lo = lo
        return lo if lo <= top else None

    def stale_possible_simple_keys(self):
        keys = self.possible_simple_keys
        while (level := self._lowest()) is not None:
            key = keys[level]
            if key.line == self.line and self.index - key.index <= SIMPLE_KEY_CHARS:
                return  # this one is not stale, and neither is any at a deeper level
            if key.required:
                raise ScannerError("while scanning a simple key", key.mark, "could not find expected ':'",
                                   self.get_mark())
            del keys[level]

    def next_possible_simple_key(self):
        level = self._lowest()
        return None if level is None else self.possible_simple_keys[level].token_number


class _BoundedLoader(_LinearSimpleKeys, yaml.SafeLoader):
    """SafeLoader with the bounds above, duplicate keys rejected and a linear scanner."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0
        self.dup_problems: list[str] = []

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise ComposerError(None, None, f"more than {MAX_YAML_ALIASES} aliases", event.start_mark)
        if self._depth >= MAX_YAML_DEPTH:
            raise ComposerError(None, None, f"nested deeper than {MAX_YAML_DEPTH} levels", event.start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, OverflowError) as e:  # e.g. an integer of 5000 digits, a bad date
            raise ConstructorError(None, None, f"cannot read the value: {_short(str(e))}", node.start_mark) \
                from None


def _construct_mapping(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:  # unhashable key: the base constructor's message
            break
        if first is not None:
            loader.dup_problems.append(
                f"line {key_node.start_mark.line + 1}: duplicate key {_short(repr(key))} (first at line {first})")
        else:
            seen[key] = key_node.start_mark.line + 1
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_BoundedLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.1 (PyYAML) reads 1e-3 as a float but 1e5 or 1.0e307 as strings; accept them as
# numbers as YAML 1.2 does.
_BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"))


def _short(text: str, limit: int = 80) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def expanded_size(root) -> int:
    """The number of nodes of a composed YAML document with every alias expanded.

    Raises ComposerError above :data:`MAX_YAML_NODES` nodes, :data:`MAX_YAML_DEPTH` levels
    or for a recursive alias; shared nodes are counted once per use but visited once.
    """
    sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded size, expanded depth)
    active: set[int] = set()

    def visit(node, depth):
        key = id(node)
        if key in active:
            raise ComposerError(None, None, "a recursive alias (a node that contains itself)", node.start_mark)
        if key not in sizes:
            if isinstance(node, yaml.ScalarNode):
                sizes[key] = (1, 1)
            else:
                children = node.value if isinstance(node, yaml.SequenceNode) else \
                    [n for pair in node.value for n in pair]
                active.add(key)
                size, sub = 1, 0
                for child in children:
                    s, d = visit(child, depth + 1)
                    size, sub = size + s, max(sub, d)
                    if size > MAX_YAML_NODES:
                        break
                active.discard(key)
                sizes[key] = (size, sub + 1)
        size, sub = sizes[key]
        if size > MAX_YAML_NODES:
            raise ComposerError(None, None, f"more than {MAX_YAML_NODES} values once its aliases are expanded",
                                node.start_mark)
        if depth + sub > MAX_YAML_DEPTH:
            raise ComposerError(None, None, f"nested deeper than {MAX_YAML_DEPTH} levels once its aliases are "
                                "expanded", node.start_mark)
        return size, sub

    return visit(root, 0)[0] if root is not None else 0


def _read_text(path: Path) -> str:
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_YAML_BYTES + 1)
    except OSError as e:
        raise ScenarioError([f"cannot read the file: {e.strerror}"], str(path)) from None
    if len(data) > MAX_YAML_BYTES:
        raise ScenarioError([f"the file is larger than {MAX_YAML_BYTES // (1024 * 1024)} MiB (the limit for a "
                             "YAML file)"], str(path))
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise ScenarioError([f"line {line}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}); "
                             "save the file as UTF-8"], str(path)) from None
    return text[1:] if text.startswith("\ufeff") else text


def _yaml_problem(e: yaml.YAMLError, text: str) -> str:
    if isinstance(e, yaml.reader.ReaderError):
        line = text.count("\n", 0, e.position) + 1
        return f"line {line}: invalid YAML: unacceptable character #x{e.character:04x} (a control character)"
    mark = getattr(e, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    return f"{where}invalid YAML: {_short(str(getattr(e, 'problem', None) or e), 160)}"


def read_yaml(path):
    """Read one YAML document safely and with bounded work (see the module); every problem is a
    ScenarioError naming ``path``. An empty document is None."""
    text = _read_text(Path(path))
    loader = None
    try:
        loader = _BoundedLoader(text)  # the reader checks the characters here
        node = loader.get_single_node()
        expanded_size(node)
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as e:
        raise ScenarioError([_yaml_problem(e, text)], str(path)) from None
    except RecursionError:  # not expected within the bounds above; never a traceback
        raise ScenarioError([f"invalid YAML: nested too deeply (limit {MAX_YAML_DEPTH} levels)"], str(path)) \
            from None
    finally:
        if loader is not None:
            loader.dispose()
    if loader.dup_problems:
        raise ScenarioError(loader.dup_problems, str(path))
    return data
