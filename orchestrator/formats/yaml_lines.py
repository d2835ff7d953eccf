"""Safe YAML loading that remembers where each value came from.

Only plain data is constructed (``yaml.SafeLoader``): tags that would build Python
objects are refused, and so are aliases that expand beyond ``ALIAS_EXPANSION_BUDGET``
values (a "billion laughs" of a few hundred bytes), integers beyond 64 bits and nesting
deeper than the parser's recursion. Mappings and lists carry the line of each entry, so a scenario
error can name the file, the line and the field.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from orchestrator.errors import InputError

MAX_YAML_BYTES = 2 * 1024 * 1024
# values that aliases may add to a document beyond the ones written out: anchors for a few
# shared settings cost a few hundred; an alias bomb needs billions
ALIAS_EXPANSION_BUDGET = 10_000
MAX_INT_DIGITS = 19  # 2**63 has 19 digits


class LineDict(dict):
    """A mapping with ``line`` (its own, 1-based) and ``lines[key]`` (each key's)."""

    line: int = 0
    lines: dict[Any, int]


class LineList(list):
    line: int = 0
    lines: list[int]


class _Loader(yaml.SafeLoader):
    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.alias_lines: list[int] = []

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self.alias_lines.append(self.peek_event().start_mark.line + 1)
        return super().compose_node(parent, index)

    def get_single_node(self) -> Any:
        node = super().get_single_node()
        if node is not None and self.alias_lines:
            _check_expansion(node, self.alias_lines[0])
        return node


def _check_expansion(root: yaml.Node, first_alias: int) -> None:
    """Refuse a document whose aliases expand it beyond the budget (counted without expanding:
    each distinct node once, its expanded size from its children's)."""
    size: dict[int, int] = {}
    distinct = 0
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        key = id(node)
        if children_done:
            children = _children(node)
            size[key] = 1 + sum(size[id(c)] for c in children)
            if size[key] > distinct + ALIAS_EXPANSION_BUDGET:
                break
            continue
        if key in size:
            continue
        distinct += 1
        size[key] = -1  # in progress: reaching it again below is a cycle
        stack.append((node, True))
        for child in _children(node):
            state = size.get(id(child))
            if state == -1:
                raise InputError("an alias refers to a mapping or list that contains it", line=first_alias,
                                 expected="aliases of finished values only")
            if state is None:
                stack.append((child, False))
    total = size.get(id(root), 0)
    if total == -1 or total > distinct + ALIAS_EXPANSION_BUDGET:
        raise InputError(f"aliases expand the document beyond {distinct + ALIAS_EXPANSION_BUDGET} values",
                         line=first_alias, expected=f"aliases adding at most {ALIAS_EXPANSION_BUDGET} values")


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _construct_int(loader: _Loader, node: yaml.ScalarNode) -> int:
    text = str(node.value).replace("_", "").lstrip("+-")
    digits = sum(ch.isalnum() for ch in text)
    if digits > MAX_INT_DIGITS:
        raise InputError(f"an integer of {digits} digits", line=node.start_mark.line + 1,
                         expected="an integer within 64 bits, or a decimal number such as 1e6")
    value = loader.construct_yaml_int(node)
    if not -(2**63) <= value < 2**63:
        raise InputError(f"an integer of {value.bit_length()} bits", line=node.start_mark.line + 1,
                         expected="an integer within 64 bits")
    return value


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)
    out = LineDict()
    out.line = node.start_mark.line + 1
    out.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise InputError("a mapping key is not a plain value", line=key_node.start_mark.line + 1) from None
        if key in out:
            raise InputError(f"key {key!r} appears twice", line=key_node.start_mark.line + 1,
                             expected="each key once per mapping")
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = key_node.start_mark.line + 1
    return out


def _construct_sequence(loader: _Loader, node: yaml.SequenceNode) -> LineList:
    out = LineList(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out.lines = [child.start_mark.line + 1 for child in node.value]
    return out


# YAML 1.1 (PyYAML) reads 1e6 and 2.0e-3 without a sign in the exponent as text; engineers
# write them as numbers, as YAML 1.2 and JSON read them. Tried after PyYAML's own resolvers.
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"""^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?
                                                                   |\.[0-9_]+)[eE][-+]?[0-9]+$""", re.X),
                              list("-+0123456789."))
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)


def load_yaml(path: Path) -> Any:
    """Parse a YAML file into plain data with line information; errors name file and line."""
    path = Path(path)
    if not path.is_file():
        raise InputError("file not found", file=str(path))
    data = path.read_bytes()
    if len(data) > MAX_YAML_BYTES:
        raise InputError(f"file is {len(data)} bytes", file=str(path), expected=f"at most {MAX_YAML_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", file=str(path)) from None
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader derives from SafeLoader
    except InputError as exc:
        exc.file = str(path)
        raise InputError(exc.message, file=str(path), line=exc.line, expected=exc.expected) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or str(exc)
        if isinstance(exc, yaml.constructor.ConstructorError):
            problem = f"{problem} (tags that construct objects are refused)"
        raise InputError(f"YAML error: {problem}", file=str(path), line=line) from None
    except yaml.YAMLError as exc:
        raise InputError(f"YAML error: {exc}", file=str(path)) from None
    except RecursionError:
        raise InputError("YAML nested too deeply", file=str(path),
                         expected="mappings and lists nested a few levels deep") from None
