"""One validator for the YAML files cranesim reads: scenarios, sweeps and operator mappings.

The files are read by :func:`orchestrator.formats.yaml_lines.load_yaml`, which remembers the line
of every key and item; a :class:`YamlCheck` then checks their fields, and each check that fails
raises one :class:`InputError` naming the file, the line and what was expected
(docs/architecture.md, "Layers"). The readers of the three files keep only what is theirs: which
fields there are and what they mean.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.formats.yaml_lines import LineDict, load_yaml

_DOTTED = re.compile(r"[^.\s]+\.[^\s]*[^.\s]")


def is_number(value: Any) -> bool:
    """A finite int or float; YAML's true/false are not numbers here."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class YamlCheck:
    """Checks on the values of one file; ``what`` is how a message names the field."""

    def __init__(self, file: str) -> None:
        self.file = file

    def fail(self, message: str, line: int | None, expected: str | None = None) -> InputError:
        return InputError(message, file=self.file, line=line, expected=expected)

    def known_keys(self, mapping: LineDict, allowed: Iterable[str], section: str | None = None, *,
                   word: str = "field", quoted: bool = True, sort: bool = False) -> None:
        """Refuse a key ``allowed`` does not hold, naming its line and the keys there are."""
        allowed = tuple(allowed)
        for key in mapping:
            if key not in allowed:
                name = f"{section}.{key}" if section else str(key)
                raise self.fail(f"unknown {word} {name!r}" if quoted else f"unknown {word} {name}",
                                mapping.lines.get(key), "one of " + ", ".join(sorted(allowed) if sort else allowed))

    def mapping(self, parent: LineDict, key: str, expected: str) -> LineDict:
        value = parent[key]
        if not isinstance(value, LineDict):
            raise self.fail(f"{key} must be a mapping", parent.lines[key], expected)
        return value

    def text(self, parent: LineDict, key: str, expected: str, empty: bool = False) -> str:
        value = parent[key]
        if not isinstance(value, str) or not (value or empty):
            raise self.fail(f"{key} must be text", parent.lines[key], expected)
        return value

    def positive(self, parent: LineDict, key: str, what: str | None = None, unit: str = "seconds") -> float:
        value = parent[key]
        if not is_number(value) or value <= 0:
            raise self.fail(f"{what or key} is {value!r}", parent.lines[key], f"a positive number of {unit}")
        return float(value)

    def choice(self, parent: LineDict, key: str, options: tuple[str, ...]) -> str:
        value = parent[key]
        if value not in options:
            raise self.fail(f"{key} is {value!r}", parent.lines[key], "one of " + ", ".join(options))
        return value

    def number(self, value: Any, what: str, line: int | None, expected: str = "a finite number",
               booleans: bool = False) -> float:
        """A finite number (with ``booleans``, true/false count as 1 and 0)."""
        if booleans and isinstance(value, bool):
            return 1.0 if value else 0.0
        if not is_number(value):
            raise self.fail(f"{what} is {value!r}", line, expected)
        return float(value)

    def whole(self, value: Any, what: str, line: int | None, low: int = 0, high: int | None = None,
              expected: str | None = None) -> int:
        """An int from ``low`` to ``high`` (true/false are not)."""
        if not isinstance(value, int) or isinstance(value, bool) or value < low or (high is not None and value > high):
            raise self.fail(f"{what} is {value!r}", line, expected or (
                f"a whole number from {low} to {high}" if high is not None else f"a whole number >= {low}"))
        return value

    def scalar(self, value: Any, what: str, line: int | None) -> Any:
        """A number, true/false or text: what a parameter can be set to."""
        if isinstance(value, (dict, list)) or value is None:
            raise self.fail(f"{what} must be a number, true/false or text", line, "a scalar value")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(f"{what} is {value}", line, "a finite number")
        return value

    def dotted(self, key: Any, what: str, line: int | None, example: str) -> tuple[str, str]:
        """``instance.variable`` (no blanks, a dot neither first nor last): (instance, variable)."""
        if not isinstance(key, str) or not _DOTTED.fullmatch(key):
            raise self.fail(f"{what} {key!r} is not instance.variable", line, example)
        instance, _, variable = key.partition(".")
        return instance, variable


def check_keys(mapping: LineDict, allowed: tuple[str, ...], file: str, section: str | None = None) -> None:
    """Refuse keys a mapping does not know, naming the line and the keys it does know."""
    YamlCheck(file).known_keys(mapping, allowed, section)


def load_mapping(path: Path, allowed: tuple[str, ...], what: str, example: str) -> LineDict:
    """A YAML file that must be a mapping of known fields (a scenario, a sweep)."""
    doc = load_yaml(path)
    if not isinstance(doc, LineDict):
        raise InputError(f"{what} is a YAML mapping", file=str(path), line=getattr(doc, "line", 1),
                         expected=f"keys such as {example}")
    check_keys(doc, allowed, str(path))
    return doc
