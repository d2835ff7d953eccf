"""The engine's generated code: named bindings, return codes, tracebacks and dumps.

The master writes the hot parts of a run (a Jacobi phase, a batch of whole cycles, the
transfers of one period, the energy monitor's update) as Python source and compiles it
(docs/architecture.md#a-generated-phase). This module keeps that code readable:

- every object the code uses is bound by a name that says what it is (``crane_do_step``,
  ``crane_outputs_real``), as a default argument, which Python reads as a fast local;
- the codes a generated step returns on a failure are the named constants below;
- each function is compiled under a file name of its own, ``<cranesim-generated phase 3>``,
  and its source registered in :mod:`linecache` (dropped again when the function is
  collected), so a traceback through it shows the generated line;
- a :class:`GeneratedDump` writes every function to a folder as a ``.py`` file
  (``cranesim run --dump-generated DIR``).
"""

from __future__ import annotations

import itertools
import keyword
import linecache
import re
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.slaves.fmi import FMI_DISCARD, FMI_WARNING, PROCESS_DIED, STATUS_NAMES, STEP_TIMED_OUT

# What a unit's step reports besides an FMI status (which is 0..5). A step whose status is
# above FMI_WARNING or below 0 failed (:func:`step_failed`).
SET_FAILED = -1  # fmi2Set* of the step's inputs returned above FMI_WARNING
GET_FAILED = -2  # fmi2Get* of the step's outputs returned above FMI_WARNING
# PROCESS_DIED (an isolated unit's process ended) and STEP_TIMED_OUT (it did not answer within
# its step timeout) come from orchestrator.slaves.fmi, where orchestrator.slaves.isolation takes them too
NON_FINITE = None  # a generated phase's report for a non-finite output (a status is an int)

FAILURES = {SET_FAILED: "setting inputs failed", GET_FAILED: "getting outputs failed",
            PROCESS_DIED: "the unit's process died", STEP_TIMED_OUT: "doStep did not return in time"}

# The names generated code reads as globals: the constants above, by name, so that a reader
# sees `return (0, SET_FAILED)` rather than `return (0, -1)`.
CONSTANTS: dict[str, Any] = {"FMI_WARNING": FMI_WARNING, "FMI_DISCARD": FMI_DISCARD, "SET_FAILED": SET_FAILED,
                             "GET_FAILED": GET_FAILED, "NON_FINITE": NON_FINITE}


def step_failed(status: int) -> bool:
    """Whether a step's status (an FMI status or one of the codes above) is a failure."""
    return status > FMI_WARNING or status < 0


def failure_text(status: int) -> str:
    """What went wrong, for a status :func:`step_failed` holds a failure."""
    return FAILURES.get(status, f"doStep returned {STATUS_NAMES.get(status, status)}")


_numbers = itertools.count(1)  # one per generated function of this process: unique file names


def identifier(hint: str) -> str:
    """``hint`` (an instance name, a variable name...) as a Python identifier."""
    name = re.sub(r"\W", "_", hint).strip("_") or "value"
    if name[0].isdigit() or keyword.iskeyword(name):
        name = "_" + name
    return name


def comment(text: str) -> str:
    """``text`` (a name from a model description) safe inside a ``#`` comment of generated code:
    a newline or any other control character in it would end the comment and become code."""
    return text.encode("unicode_escape").decode("ascii")


def register(kind: str, source: str) -> str:
    """A unique file name for generated ``source``, its lines put into :mod:`linecache` (a
    traceback through the code then shows them; see :func:`forget_with`)."""
    filename = f"<cranesim-generated {kind} {next(_numbers)}>"
    # mtime None: linecache.checkcache keeps such entries (they have no file to compare with)
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    return filename


def forget_with(owner: Any, filename: str) -> None:
    """Drop ``filename``'s lines from :mod:`linecache` when ``owner`` is collected: a long
    sweep worker recompiles often and must not keep every source it ever made."""
    weakref.finalize(owner, linecache.cache.pop, filename, None)


def prepare_dump_folder(folder: str | Path) -> Path:
    """``folder`` made ready for :class:`GeneratedDump` (created if missing); a path that is a
    file or cannot be made is the user's error."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot make the folder for the generated code: {exc.strerror or exc}", file=str(path),
                         expected="a folder that can be written (--dump-generated DIR)") from None
    return path


class GeneratedDump:
    """Writes each generated function to ``folder`` as a readable ``.py`` file, named after
    its kind and number (``phase-3.py``), with what every bound name stood for."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.written: list[Path] = []

    def __call__(self, filename: str, source: str, bindings: dict[str, Any]) -> None:
        stem = filename.strip("<>").removeprefix("cranesim-generated ").replace(" ", "-")
        lines = [f"# {filename}: generated by cranesim's engine (docs/architecture.md#a-generated-phase).",
                 "# It runs with these default arguments bound:"]
        lines += [f"#   {name} = {_describe(value)}" for name, value in bindings.items()]
        lines += [f"# and these globals: {', '.join(f'{k} = {v!r}' for k, v in CONSTANTS.items())}", "", ""]
        path = self.folder / f"{stem}.py"
        path.write_text("\n".join(lines) + source, encoding="utf-8")
        self.written.append(path)


def _describe(value: Any) -> str:
    text = " ".join(repr(value).split())
    return text if len(text) <= 100 else text[:97] + "..."


class GeneratedCode:
    """The objects one generated function uses, bound by name as its default arguments.

    ``kind`` names the function's file (``<cranesim-generated KIND N>``); ``dump`` receives
    every function made (:class:`GeneratedDump`); ``fixed`` are bindings by exact name."""

    def __init__(self, kind: str, dump: Callable[[str, str, dict[str, Any]], None] | None = None,
                 **fixed: Any) -> None:
        self.kind = kind
        self.dump = dump
        self.args: dict[str, Any] = dict(fixed)
        # an object fixed by name keeps it when bound again (numbers are shared: never looked up)
        self._names: dict[int, str] = {id(v): k for k, v in fixed.items()
                                       if not isinstance(v, (int, float, str, type(None)))}

    def bind(self, obj: Any, hint: str) -> str:
        """The name generated code uses for ``obj``: ``hint`` made an identifier, with a
        number appended when another object already has that name."""
        key = id(obj)
        if key not in self._names:
            base = identifier(hint)
            name, n = base, 2
            while name in self.args or name in CONSTANTS:
                name, n = f"{base}_{n}", n + 1
            self._names[key] = name
            self.args[name] = obj
        return self._names[key]

    def function(self, name: str, parameters: list[str], lines: list[str]) -> Callable[..., Any]:
        """Compile ``def name(parameters, bound=bound...)`` with ``lines`` as its body."""
        signature = ", ".join(parameters + [f"{n}={n}" for n in self.args])
        source = f"def {name}({signature}):\n" + ("\n".join(lines) or "    pass") + "\n"
        namespace: dict[str, Any] = {**CONSTANTS, **self.args}
        filename = register(self.kind, source)
        exec(compile(source, filename, "exec"), namespace)  # noqa: S102 - our own generated code
        function = namespace[name]
        function.source = source
        function.filename = filename
        forget_with(function, filename)
        if self.dump is not None:
            self.dump(filename, source, self.args)
        return function
