"""Sweep files: a base scenario, axes over its parameters, seeds, criteria, the operability table.

    name: weather-window                 # optional (default: the file name)
    scenario: lift.yaml                  # relative to this file
    stop_time: 120                       # optional, replaces the scenario's
    parameters: {ship.sea.kind: 3}       # optional, fixed for every case
    axes:
      ship.sea.Hs: {start: 0.5, stop: 4.0, step: 0.5}   # range, stop included when on the step
      ship.sea.Tp: {start: 5, stop: 14, num: 10}        # range by number of points
      ship.sea.heading: [2.356, 3.1416]                 # list
      control.mode.ahc: [0, 1]
      crane.load.mass: {random: uniform, low: 5000, high: 20000, n: 4, seed: 7}
      latin_hypercube:                                  # several parameters sampled together
        n: 20
        seed: 3
        parameters: {crane.wire.EA: [1.0e8, 5.0e8], ship.mru.delay: [0, 0.2]}
    combination: grid                    # grid (cartesian, default) or zip (axes side by side)
    seeds: 5                             # or {n: 5, parameter: ship.sea.seed, first: 1}
    criteria: ["residual_heave_m < 0.2", "dynamic_amplification_factor < 1.3"]
    operability: {x: ship.sea.Tp, y: ship.sea.Hs, compare: control.mode.ahc,
                  labels: {0: without AHC, 1: with AHC}}
    plots: false                         # per-case PNG plots (default off: they cost time per case)

Every mistake is an :class:`InputError` naming the sweep file, the line and what was expected.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from orchestrator.crane.kpis import KPI_NAMES
from orchestrator.errors import InputError
from orchestrator.formats.expressions import Expression, ExpressionError, compile_expression
from orchestrator.formats.yaml_check import YamlCheck, is_number, load_mapping
from orchestrator.formats.yaml_lines import LineDict, LineList

if TYPE_CHECKING:
    from orchestrator.sweeps.cases import CaseList

FIELDS = ("name", "description", "scenario", "stop_time", "parameters", "axes", "combination", "seeds",
          "criteria", "operability", "plots")
COMBINATIONS = ("grid", "zip")
RANDOM_KINDS = ("uniform", "normal")
DEFAULT_SEED_PARAMETER = "ship.sea.seed"
MAX_AXIS_POINTS = 100_000
# Cases are made as they run (orchestrator.sweeps.cases): a sweep of 10^6 starts its first case in
# about a second (benchmarks/sweep_start.py); each still gets a folder and a row of sweep.csv,
# which is rewritten whole as cases finish (10^7 rows: a file of a gigabyte).
MAX_CASES = 10_000_000


def max_cases() -> int:
    """The most cases a sweep may have: ``CRANESIM_MAX_SWEEP_CASES`` or :data:`MAX_CASES`."""
    import os

    raw = os.environ.get("CRANESIM_MAX_SWEEP_CASES", "")
    if raw.strip():
        try:
            value = int(raw)
        except ValueError:
            value = 0
        if value < 1:
            raise InputError(f"CRANESIM_MAX_SWEEP_CASES={raw!r} is not a positive integer", place="environment",
                             expected=f"a number of cases (default {MAX_CASES})")
        return value
    return MAX_CASES


@dataclass(frozen=True)
class Axis:
    """One dimension of a sweep: one parameter, or several (a Latin hypercube) that move together."""

    name: str
    kind: str  # list, range, random, latin_hypercube
    parameters: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]  # one value per parameter at each point
    line: int

    @property
    def discrete(self) -> bool:
        """True when the values are chosen (list, range): such an axis has cells a table can show."""
        return self.kind in ("list", "range")

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class Seeds:
    parameter: str
    values: tuple[int, ...]
    line: int


@dataclass(frozen=True)
class Criterion:
    source: str
    expression: Expression
    line: int


@dataclass(frozen=True)
class OperabilitySpec:
    x: str
    y: str
    compare: str | None = None
    labels: dict[Any, str] = field(default_factory=dict)
    line: int = 0


@dataclass(frozen=True)
class Case:
    """One run of the base scenario: ``parameters`` are the swept values (axes and seed)."""

    index: int
    id: str
    parameters: dict[str, Any]


@dataclass
class SweepSpec:
    path: Path
    name: str
    description: str
    scenario: Path
    axes: list[Axis]
    combination: str = "grid"
    seeds: Seeds | None = None
    stop_time: float | None = None
    parameters: dict[str, Any] = field(default_factory=dict)
    criteria: list[Criterion] = field(default_factory=list)
    operability: OperabilitySpec | None = None
    plots: bool = False
    lines: dict[str, int] = field(default_factory=dict)

    @property
    def swept_parameters(self) -> list[str]:
        """Every parameter a case sets besides the fixed ones: axes in file order, then the seed."""
        names = [p for axis in self.axes for p in axis.parameters]
        return names + ([self.seeds.parameter] if self.seeds else [])

    @property
    def axis_of(self) -> dict[str, Axis]:
        return {p: axis for axis in self.axes for p in axis.parameters}

    def cases(self) -> list[Case]:
        """Every case in a fixed order: axes combined as the file says, seeds innermost."""
        return list(self.lazy_cases())

    def lazy_cases(self) -> CaseList:
        """The same cases as :meth:`cases`, each made when read (:mod:`orchestrator.sweeps.cases`)."""
        from orchestrator.sweeps.cases import CaseList

        return CaseList(self, lambda index, params: Case(index, case_id(params), params))

    def case_count(self) -> int:
        n = len(self.seeds.values) if self.seeds else 1
        if not self.axes:
            return n
        if self.combination == "zip":
            return len(self.axes[0]) * n
        return math.prod(len(a) for a in self.axes) * n


# ---------------------------------------------------------------------------- case names
def case_id(parameters: dict[str, Any]) -> str:
    """A folder name from the parameter values alone (not their order or the case's index), so
    editing the sweep (adding a value, reordering axes) keeps the names of the cases that stay."""
    canon = json.dumps(parameters, sort_keys=True, separators=(",", ":"))
    digest = hashlib.sha256(canon.encode()).hexdigest()[:10]
    slug = "_".join(f"{_short(k)}={_fmt(parameters[k])}" for k in sorted(parameters))
    slug = re.sub(r"[^A-Za-z0-9=._+-]", "-", slug)[:60].rstrip("_")
    return f"{slug}-{digest}" if slug else f"case-{digest}"


def _short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


# ---------------------------------------------------------------------------- loading
def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (not yet against the system: see :func:`check_against_system`)."""
    path = Path(path)
    doc = load_mapping(path, FIELDS, "a sweep file", "scenario:, axes:, seeds:, criteria:")
    file = str(path)
    if "scenario" not in doc:
        raise InputError("missing field 'scenario'", file=file, line=doc.line,
                         expected="scenario: a scenario .yaml path relative to the sweep file")
    r = _Reader(file)
    scenario_text = doc["scenario"]
    if not isinstance(scenario_text, str) or not scenario_text:
        raise InputError("scenario must be text", file=file, line=doc.lines["scenario"],
                         expected="a scenario .yaml path relative to the sweep file")
    scenario = path.parent / scenario_text
    if not scenario.is_file():
        raise InputError(f"scenario {scenario_text!r} not found (looked in {path.parent})", file=file,
                         line=doc.lines["scenario"], expected="a scenario .yaml path relative to the sweep file")
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        raise InputError(f"name {name!r} is not usable as a folder name", file=file, line=doc.lines.get("name"),
                         expected="letters, digits, '.', '_' or '-'")
    spec = SweepSpec(path=path, name=name, description=str(doc.get("description", "")), scenario=scenario,
                     axes=[], lines=dict(doc.lines))
    if "stop_time" in doc:
        spec.stop_time = r.positive(doc, "stop_time")
    if "parameters" in doc:
        params = r.mapping(doc, "parameters", "parameters: {instance.variable: value}")
        for key, value in params.items():
            r.dotted(key, "parameters", params.lines[key])
            spec.parameters[key] = r.scalar(value, f"parameters.{key}", params.lines[key])
    if "axes" in doc:
        axes = r.mapping(doc, "axes", "axes: {ship.sea.Hs: [1, 2, 3], ...}")
        for key, value in axes.items():
            line = axes.lines[key]
            if key == "latin_hypercube":
                spec.axes.append(_latin_hypercube(r, value, line))
            else:
                r.dotted(key, "axes", line)
                spec.axes.append(_axis(r, key, value, line))
    if "combination" in doc:
        spec.combination = doc["combination"]
        if spec.combination not in COMBINATIONS:
            raise InputError(f"combination is {spec.combination!r}", file=file, line=doc.lines["combination"],
                             expected="grid (every combination of the axes) or zip (the axes side by side)")
    if "seeds" in doc:
        spec.seeds = _seeds(r, doc["seeds"], doc.lines["seeds"])
    _check_names(spec, file)
    if spec.combination == "zip" and len({len(a) for a in spec.axes}) > 1:
        lengths = ", ".join(f"{a.name}: {len(a)}" for a in spec.axes)
        raise InputError(f"combination zip needs axes of one length; they have {lengths}", file=file,
                         line=doc.lines["combination"], expected="as many values on each axis")
    _check_duplicates(spec, file)
    count, limit = spec.case_count(), max_cases()
    if count > limit:
        raise InputError(f"the axes make {count} cases", file=file, line=doc.lines.get("axes", doc.line),
                         expected=f"at most {limit} cases (coarser ranges, fewer seeds, or "
                         "CRANESIM_MAX_SWEEP_CASES)")
    if "criteria" in doc:
        spec.criteria = _criteria(r, doc["criteria"], doc.lines["criteria"])
    if "operability" in doc:
        spec.operability = _operability(r, spec, doc["operability"], doc.lines["operability"])
    if "plots" in doc:
        if not isinstance(doc["plots"], bool):
            raise InputError(f"plots is {doc['plots']!r}", file=file, line=doc.lines["plots"],
                             expected="true or false")
        spec.plots = doc["plots"]
    return spec


def check_against_system(spec: SweepSpec) -> None:
    """Check that every parameter the sweep sets exists in the scenario's system and can be set.

    A misspelt name would otherwise fail every case, one by one; values are left to the cases
    (a value that does not fit is one failed case with its reason)."""
    from orchestrator.crane.resolver import load_system
    from orchestrator.scenario.scenario import Scenario

    scenario = Scenario.load(spec.scenario)
    # The scenario's own checks (its timelines and events against the system): a mistake there
    # would fail every case alike.
    system = scenario.simulation().system
    file = str(spec.path)
    if spec.parameters:  # fixed values go to every case: check them once, here
        origins = {k: (str(scenario.path), scenario.parameter_lines.get(k)) for k in scenario.parameters
                   if k not in spec.parameters}
        try:
            load_system(scenario.system, {**scenario.parameters, **spec.parameters}, base_step=scenario.base_step,
                        step_sizes=scenario.step_sizes, override_source=file, override_origins=origins)
        except InputError as exc:
            if exc.file != file:
                raise
            raise InputError(f"parameters: {exc.message}", file=file, line=spec.lines.get("parameters"),
                             expected=exc.expected) from None
    where: list[tuple[str, int | None, str]] = [(k, spec.lines.get("parameters"), "parameters") for k in
                                                spec.parameters]
    where += [(p, a.line, "axes") for a in spec.axes for p in a.parameters]
    if spec.seeds is not None:
        where.append((spec.seeds.parameter, spec.seeds.line, "seeds"))
    for name, line, section in where:
        instance, _, variable = name.partition(".")
        unit = system.units.get(instance)
        hint = " (or seeds: {n: N, parameter: INSTANCE.VARIABLE} for the system's seed)" if section == "seeds" else ""
        if unit is None:
            raise InputError(f"{section}: {name!r} names instance {instance!r}, which is not in the system "
                             f"{system.file}", file=file, line=line,
                             expected="one of " + ", ".join(system.units) + hint)
        var = unit.variables.get(variable)
        if var is None:
            import difflib

            close = difflib.get_close_matches(variable, list(unit.variables), n=3)
            raise InputError(f"{section}: {instance} ({unit.model_name}) has no variable {variable!r}", file=file,
                             line=line, expected=(("one of " + ", ".join(f"{instance}.{c}" for c in close)) if close
                                                  else "a parameter of the unit (see `cranesim inspect`)") + hint)
        if var.causality not in ("parameter", "input"):
            raise InputError(f"{section}: {name} is an {var.causality} and cannot be set", file=file, line=line,
                             expected="a parameter or an input")
        if section == "seeds" and var.type_name != "Integer":
            raise InputError(f"seeds: {name} is a {var.type_name} variable", file=file, line=line,
                             expected="an Integer seed parameter (seeds: {n: 5, parameter: INSTANCE.VARIABLE})")


class _Reader(YamlCheck):
    """The shared checks (orchestrator.formats.yaml_check) and what only a sweep file has: numbers
    written as 1e3 in YAML 1.1 text, counts, seeds, required fields by section."""

    def number(self, mapping: LineDict, key: str, section: str) -> float | int:
        if key not in mapping:
            raise self.fail(f"{section}: missing {key!r}", mapping.line, f"{key}: NUMBER")
        value = _exponent_number(mapping[key])
        if not is_number(value):
            raise self.fail(f"{section}.{key} is {value!r}", mapping.lines[key], "a finite number")
        return value

    def count(self, mapping: LineDict, key: str, section: str, limit: int = MAX_AXIS_POINTS) -> int:
        if key not in mapping:
            raise self.fail(f"{section}: missing {key!r}", mapping.line, f"{key}: a whole number >= 1")
        return self.whole(mapping[key], f"{section}.{key}", mapping.lines[key], 1, limit)

    def seed(self, mapping: LineDict, section: str, why: str) -> int:
        if "seed" not in mapping:
            raise self.fail(f"{section} has no seed", mapping.line, f"seed: N ({why})")
        return self.whole(mapping["seed"], f"{section}.seed", mapping.lines["seed"])

    def only(self, mapping: LineDict, allowed: tuple[str, ...], section: str) -> None:
        self.known_keys(mapping, allowed, section, quoted=False)

    def dotted(self, key: Any, section: str, line: int) -> None:
        super().dotted(key, f"{section} key", line, "e.g. ship.sea.Hs" + (" or latin_hypercube" if section == "axes"
                                                                           else ""))

    def scalar(self, value: Any, what: str, line: int) -> Any:
        return super().scalar(_exponent_number(value), what, line)


_RANGE_BY_STEP = ("start", "stop", "step")
_RANGE_BY_NUM = ("start", "stop", "num")


def _axis(r: _Reader, name: str, value: Any, line: int) -> Axis:
    if isinstance(value, LineList):
        if not value:
            raise r.fail(f"axes.{name} is an empty list", line, "at least one value")
        if len(value) > MAX_AXIS_POINTS:
            raise r.fail(f"axes.{name} has {len(value)} values", line, f"at most {MAX_AXIS_POINTS}")
        values = [r.scalar(v, f"axes.{name} value", vl) for v, vl in zip(value, value.lines, strict=True)]
        return Axis(name, "list", (name,), tuple((v,) for v in values), line)
    if not isinstance(value, LineDict):
        raise r.fail(f"axes.{name} must be a list or a mapping", line,
                     "[v1, v2, ...], {start, stop, step}, {start, stop, num} or {random: uniform, low, high, n, seed}")
    section = f"axes.{name}"
    if "random" in value:
        kind = value["random"]
        if kind not in RANDOM_KINDS:
            raise r.fail(f"{section}.random is {kind!r}", value.lines["random"], "uniform or normal")
        names = ("low", "high") if kind == "uniform" else ("mean", "std")
        r.only(value, ("random", *names, "n", "seed"), section)
        a, b = (r.number(value, k, section) for k in names)
        if kind == "uniform" and not b > a:
            raise r.fail(f"{section}: high {b} is not above low {a}", value.lines["high"], "low < high")
        if kind == "normal" and not b >= 0:
            raise r.fail(f"{section}.std is {b}", value.lines["std"], "std >= 0")
        n = r.count(value, "n", section)
        seed = r.seed(value, section, "random values need a seed, so that a re-run draws the same cases and resumes")
        import numpy as np

        rng = np.random.default_rng(seed)
        drawn = rng.uniform(a, b, n) if kind == "uniform" else rng.normal(a, b, n)
        return Axis(name, "random", (name,), tuple((float(v),) for v in drawn), line)
    keys = tuple(k for k in ("start", "stop", "step", "num") if k in value)
    if keys not in (_RANGE_BY_STEP, _RANGE_BY_NUM):
        r.only(value, ("start", "stop", "step", "num"), section)
        raise r.fail(f"{section} has {', '.join(keys) or 'no range fields'}", value.line,
                     "{start, stop, step} or {start, stop, num} (or a list, or {random: ...})")
    r.only(value, keys, section)
    start, stop = r.number(value, "start", section), r.number(value, "stop", section)
    if "num" in value:
        num = r.count(value, "num", section)
        if num == 1:
            points = [start]
        else:
            points = [start + (stop - start) * i / (num - 1) for i in range(num)]
        return Axis(name, "range", (name,), tuple((_tidy(p, start, stop),) for p in points), line)
    step = r.number(value, "step", section)
    if step == 0 or (stop - start) * step < 0:
        raise r.fail(f"{section}: step {step} does not lead from {start} to {stop}", value.lines["step"],
                     "a step with the sign of stop - start, not 0")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > MAX_AXIS_POINTS:
        raise r.fail(f"{section} makes {count} values", value.lines["step"], f"at most {MAX_AXIS_POINTS}")
    whole = all(isinstance(v, int) for v in (start, stop, step))
    # start + i * step (not repeated addition) keeps the error from growing along the range.
    points = [start + i * step for i in range(count)]
    return Axis(name, "range", (name,), tuple(((p if whole else _tidy(p, start, stop, step)),) for p in points),
                line)


def _tidy(value: float, *inputs: float) -> float | int:
    """Round away the last-bit noise of range arithmetic (0.30000000000000004 -> 0.3), so values
    print as typed and case names are the ones a person expects; ints stay ints."""
    if all(isinstance(v, int) for v in inputs) and float(value).is_integer():
        return int(value)
    return float(f"{value:.12g}")


def _latin_hypercube(r: _Reader, value: Any, line: int) -> Axis:
    section = "axes.latin_hypercube"
    if not isinstance(value, LineDict):
        raise r.fail(f"{section} must be a mapping", line, "{n: 20, seed: 1, parameters: {a.b: [low, high], ...}}")
    r.only(value, ("n", "seed", "parameters"), section)
    n = r.count(value, "n", section)
    seed = r.seed(value, section, "the sample needs a seed, so that a re-run draws the same cases and resumes")
    if "parameters" not in value or not isinstance(value["parameters"], LineDict) or not value["parameters"]:
        raise r.fail(f"{section} needs parameters", value.lines.get("parameters", value.line),
                     "parameters: {ship.sea.Hs: [0.5, 4], ship.sea.Tp: [5, 14]}")
    params = value["parameters"]
    names, bounds = [], []
    for key, b in params.items():
        pline = params.lines[key]
        r.dotted(key, f"{section}.parameters", pline)
        if isinstance(b, list):
            b = [_exponent_number(x) for x in b]
        ok = isinstance(b, list) and len(b) == 2 and all(is_number(x) for x in b) and b[1] > b[0]
        if not ok:
            raise r.fail(f"{section}.parameters.{key} is {b!r}", pline, "[low, high] with low < high")
        names.append(key)
        bounds.append((float(b[0]), float(b[1])))
    import numpy as np

    # One stratum per sample in every dimension, strata paired by independent permutations:
    # each parameter's range is covered evenly, whatever n is.
    rng = np.random.default_rng(seed)
    columns = []
    for low, high in bounds:
        u = (rng.permutation(n) + rng.random(n)) / n
        columns.append(low + u * (high - low))
    points = tuple(tuple(float(col[i]) for col in columns) for i in range(n))
    return Axis("latin_hypercube", "latin_hypercube", tuple(names), points, line)


def _seeds(r: _Reader, value: Any, line: int) -> Seeds:
    expected = "seeds: N, or seeds: {n: N, parameter: ship.sea.seed, first: 1}"
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_AXIS_POINTS:
            raise r.fail(f"seeds is {value}", line, f"a whole number from 1 to {MAX_AXIS_POINTS}")
        return Seeds(DEFAULT_SEED_PARAMETER, tuple(range(1, value + 1)), line)
    if not isinstance(value, LineDict):
        raise r.fail(f"seeds is {value!r}", line, expected)
    r.only(value, ("n", "parameter", "first"), "seeds")
    n = r.count(value, "n", "seeds")
    parameter = value.get("parameter", DEFAULT_SEED_PARAMETER)
    r.dotted(parameter, "seeds.parameter", value.lines.get("parameter", line))
    first = value.get("first", 1)
    if not isinstance(first, int) or isinstance(first, bool):
        raise r.fail(f"seeds.first is {first!r}", value.lines["first"], "a whole number")
    # The same seeds in every cell (common random numbers): cells differ by their parameters,
    # not by the waves drawn, so with/without compensation is compared on the same seas.
    return Seeds(parameter, tuple(range(first, first + n)), line)


def _check_names(spec: SweepSpec, file: str) -> None:
    seen: dict[str, int] = {}
    for axis in spec.axes:
        for p in axis.parameters:
            if p in seen:
                raise InputError(f"axes: {p} is swept twice (first at line {seen[p]})", file=file, line=axis.line,
                                 expected="each parameter on one axis")
            seen[p] = axis.line
    if spec.seeds is not None and spec.seeds.parameter in seen:
        raise InputError(f"seeds: {spec.seeds.parameter} is also an axis (line {seen[spec.seeds.parameter]})",
                         file=file, line=spec.seeds.line, expected="a seed parameter that no axis sets")
    fixed = set(spec.parameters) & (set(seen) | ({spec.seeds.parameter} if spec.seeds else set()))
    if fixed:
        name = sorted(fixed)[0]
        raise InputError(f"parameters: {name} is fixed and swept at once", file=file,
                         line=spec.lines.get("parameters"), expected="each parameter either fixed or swept")


def _check_duplicates(spec: SweepSpec, file: str) -> None:
    """Two cases with the same values would share a folder (and one would be lost)."""
    if spec.combination == "grid":
        for axis in spec.axes:
            seen: dict[str, int] = {}
            for i, point in enumerate(axis.points):
                key = json.dumps(point)
                if key in seen:
                    raise InputError(f"axes.{axis.name}: value {point[0] if len(point) == 1 else point!r} appears "
                                     f"twice (positions {seen[key] + 1} and {i + 1})", file=file, line=axis.line,
                                     expected="each value once")
                seen[key] = i
    elif spec.axes:
        seen = {}
        for i, combo in enumerate(zip(*(a.points for a in spec.axes), strict=True)):
            key = json.dumps(combo)
            if key in seen:
                raise InputError(f"combination zip makes the same case at positions {seen[key] + 1} and {i + 1}",
                                 file=file, line=spec.lines.get("combination"), expected="distinct cases")
            seen[key] = i


def _criteria(r: _Reader, value: Any, line: int) -> list[Criterion]:
    if not isinstance(value, LineList) or not value:
        raise r.fail("criteria must be a list of expressions", line, "e.g. ['residual_heave_m < 0.2']")
    out = []
    for item, iline in zip(value, value.lines, strict=True):
        if not isinstance(item, str):
            raise r.fail(f"criterion {item!r} is not text", iline, "an expression such as 'residual_heave_m < 0.2'")
        try:
            expr = compile_expression(item)
        except ExpressionError as exc:
            raise r.fail(f"criterion {item!r}: {exc}", iline) from None
        unknown = [n for n in expr.names if n not in KPI_NAMES]
        if unknown:
            raise r.fail(f"criterion {item!r} names {', '.join(unknown)}, not KPIs", iline,
                         "KPI names: " + ", ".join(KPI_NAMES))
        if not expr.names:
            raise r.fail(f"criterion {item!r} names no KPI", iline, "an expression over KPIs")
        out.append(Criterion(item, expr, iline))
    return out


def _operability(r: _Reader, spec: SweepSpec, value: Any, line: int) -> OperabilitySpec:
    if not isinstance(value, LineDict):
        raise r.fail("operability must be a mapping", line, "{x: ship.sea.Tp, y: ship.sea.Hs, compare: ...}")
    r.only(value, ("x", "y", "compare", "labels"), "operability")
    if not spec.criteria:
        raise r.fail("operability needs criteria", line, "criteria: ['residual_heave_m < 0.2', ...]")
    axis_of = spec.axis_of
    chosen: dict[str, str] = {}
    for key in ("x", "y", "compare"):
        if key not in value:
            if key == "compare":
                continue
            raise r.fail(f"operability: missing {key!r}", line, f"{key}: a swept parameter")
        name = value[key]
        kline = value.lines[key]
        axis = axis_of.get(name) if isinstance(name, str) else None
        if axis is None:
            raise r.fail(f"operability.{key} {name!r} is not a swept parameter", kline,
                         "one of " + ", ".join(axis_of) if axis_of else "a parameter with an axis")
        if not axis.discrete:
            raise r.fail(f"operability.{key} {name} is a {axis.kind.replace('_', ' ')} axis, without cells", kline,
                         "a list or range axis (sampled values would give one case per cell)")
        if name in chosen.values():
            keys = "x, y and compare" if "compare" in value else "x and y"
            raise r.fail(f"operability.{key} is {name}, already the table's "
                         f"{next(k for k, v in chosen.items() if v == name)}", kline,
                         f"a different swept parameter for each of {keys}")
        chosen[key] = name
    labels: dict[Any, str] = {}
    if "labels" in value:
        if "compare" not in chosen:
            raise r.fail("operability.labels name compare values, but there is no compare", value.lines["labels"],
                         "compare: a swept parameter")
        raw = value["labels"]
        if not isinstance(raw, LineDict):
            raise r.fail("operability.labels must be a mapping", value.lines["labels"],
                         "{0: without AHC, 1: with AHC}")
        values = {p[axis_of[chosen['compare']].parameters.index(chosen['compare'])]
                  for p in axis_of[chosen["compare"]].points}
        for k, text in raw.items():
            if k not in values:
                raise r.fail(f"operability.labels: {k!r} is not a value of {chosen['compare']}", raw.lines[k],
                             "one of " + ", ".join(map(str, sorted(values, key=str))))
            labels[k] = str(text)
    return OperabilitySpec(chosen["x"], chosen["y"], chosen.get("compare"), labels, line)


_EXPONENT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+")


def _exponent_number(value: Any) -> Any:
    """``1e6`` as a number: PyYAML follows YAML 1.1, which reads it as text (``1.0e6`` it reads
    as a number), and a sweep over stiffnesses or masses is where people write it."""
    if isinstance(value, str) and _EXPONENT.fullmatch(value.strip()):
        return float(value)
    return value
