"""The project's error types: each says which file, where, and what was expected."""

from __future__ import annotations


class CranesimError(Exception):
    """Base of every error cranesim raises on purpose (the CLI turns these into exit 2)."""

    exit_code = 2

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 place: str | None = None, expected: str | None = None) -> None:
        self.message = message
        self.file = file
        self.line = line
        self.place = place
        self.expected = expected
        super().__init__(self.format())

    def format(self) -> str:
        where = ""
        if self.file:
            where = str(self.file)
            if self.line is not None:
                where += f":{self.line}"
            where += ": "
        text = where + self.message
        if self.place:
            text += f" (at {self.place})"
        if self.expected:
            text += f"; expected {self.expected}"
        return text


class InputError(CranesimError):
    """A file, name, type or value given by the user is wrong."""


class InputErrors(InputError):
    """Several problems found in one pass over a file and the values given to it, one a line."""

    def __init__(self, problems: list[InputError]) -> None:
        self.problems = list(problems)
        first = self.problems[0]
        super().__init__(f"{len(self.problems)} problems:\n" + "\n".join(f"  {p}" for p in self.problems))
        self.file, self.line = first.file, first.line  # the first one's place, for callers that read it


class BuildError(CranesimError):
    """An FMU could not be built."""


class SimulationError(CranesimError):
    """A run failed after it started (a unit reported an error, a value became NaN, ...)."""

    exit_code = 1

    def __init__(self, message: str, *, instance: str | None = None, variable: str | None = None,
                 time: float | None = None, detail: str | None = None, **kwargs) -> None:
        self.detail = detail
        self.instance = instance
        self.variable = variable
        self.time = time
        super().__init__(message, **kwargs)
