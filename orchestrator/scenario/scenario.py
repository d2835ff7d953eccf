"""Scenario files: a system, the operator's inputs over time, events, outputs, KPIs, assertions.

    system: systems/ideal/SystemStructure.ssd   # relative to this file
    stop_time: 60
    base_step: 0.001                             # optional
    step_sizes: {control: 0.01}                  # optional, per instance
    parameters: {ship.heave.amplitude: 1.0}
    initial: {crane.boom.angle0: 0.6}            # initial conditions (start values)
    operator:                                    # piecewise-linear [time, value] points
      control.cmd.vz: [[0, 0], [5, 0.3], [20, 0.3], [22, 0]]
    events:
      - {time: 10, model: control, variable: mode.ahc, action: override, value: 2}
      - {when: "crane.load.z < 0.5", model: control, variable: cmd.vz, action: override, value: 0}
    outputs: {interval: 0.01, variables: ["crane.*", "control.*"]}
    kpis: {window: [20, 60]}
    assert: ["heave_compensation_efficiency > 0.95"]

``parameter_set: NAME`` (optional) reads several ParameterBindings of a component as libcosim
does: only the sets of that name ('' : each component's first; see Simulation.from_ssd).

Every mistake is an :class:`InputError` naming the file, the line and the field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.crane.kpis import KPI_NAMES, signals_needed
from orchestrator.errors import InputError, InputErrors
from orchestrator.formats.expressions import ExpressionError, compile_expression
from orchestrator.formats.yaml_check import YamlCheck, is_number, load_mapping
from orchestrator.formats.yaml_lines import LineDict, LineList
from orchestrator.manipulators.events import (
    ACTIONS,
    Action,
    ConditionEvent,
    EventLog,
    EventManipulator,
    TimeEvent,
    Timeline,
    TimelineManipulator,
)

_FIELDS = ("name", "description", "system", "stop_time", "base_step", "step_sizes", "algorithm", "ecco",
           "parameter_set", "parameters", "initial", "operator", "events", "outputs", "kpis", "assert")
_ECCO_FIELDS = ("initial_step", "min_step", "max_step", "abs_tolerance", "rel_tolerance", "safety_factor", "p_gain",
                "i_gain", "min_change_rate", "max_change_rate", "rollback", "max_retries")


@dataclass


class Assertion:
    source: str
    line: int | None


@dataclass


class Scenario:
    path: Path
    name: str
    description: str
    system: Path
    stop_time: float
    base_step: float | None = None
    step_sizes: dict[str, float] = field(default_factory=dict)
    algorithm: str | None = None  # None: what the system file asks for (an OSP <Algorithm>), else jacobi
    ecco: dict[str, float | bool | int] = field(default_factory=dict)
    parameter_set: str | None = None  # libcosim's reading of several ParameterBindings (Simulation.from_ssd)
    parameters: dict[str, Any] = field(default_factory=dict)
    timelines: list[Timeline] = field(default_factory=list)
    time_events: list[TimeEvent] = field(default_factory=list)
    condition_events: list[ConditionEvent] = field(default_factory=list)
    output_interval: float | None = None
    output_patterns: list[str] | None = None
    kpi_window: tuple[float, float | None] = (0.0, None)
    kpi_windows: dict[str, tuple[float, float | None]] = field(default_factory=dict)
    kpi_names: list[str] | None = None
    assertions: list[Assertion] = field(default_factory=list)
    lines: dict[str, int] = field(default_factory=dict)
    parameter_lines: dict[str, int] = field(default_factory=dict)  # parameters:/initial: key -> its line

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Read and check a scenario file; every mistake in it is reported (:class:`InputErrors`
        when there are several), each with its line."""
        path = Path(path)
        doc = load_mapping(path, _FIELDS, "a scenario", "system:, stop_time:, operator:")
        problems: list[InputError] = []
        left_out: set[str] = set()
        while True:  # a section with a mistake is left out and the rest read again, until clean
            try:
                sc = cls._from_doc(path, _without(doc, left_out))
            except InputError as exc:
                section = _section_of(doc, exc.line)
                problems.append(exc)
                if section is None or section in ("system", "stop_time") or section in left_out:
                    break
                left_out.add(section)
                continue
            if not problems:
                return sc
            break
        raise problems[0] if len(problems) == 1 else InputErrors(problems)

    @classmethod
    def _from_doc(cls, path: Path, doc: LineDict) -> Scenario:
        file = str(path)
        for required in ("system", "stop_time"):
            if required not in doc:
                raise InputError(f"missing field {required!r}", file=file, line=doc.line,
                                 expected=f"{required}: ..." )
        v = YamlCheck(file)

        def section(key: str) -> LineDict:
            return v.mapping(doc, key, f"{key}: {{name: value, ...}}")

        system = path.parent / v.text(doc, "system", "a relative path")
        if not system.exists():
            raise InputError(f"system {doc['system']!r} not found (looked in {path.parent})", file=file,
                             line=doc.lines["system"], expected="an .ssd/.ssp path relative to the scenario")
        from orchestrator.scenario.outdir import safe_name

        sc = cls(path=path, name=safe_name(str(doc.get("name", path.stem)), path.stem),
                 description=str(doc.get("description", "")),
                 system=system, stop_time=v.positive(doc, "stop_time"), lines=dict(doc.lines))
        if "base_step" in doc:
            sc.base_step = v.positive(doc, "base_step")
        if "step_sizes" in doc:
            sizes = section("step_sizes")
            sc.step_sizes = {k: v.positive(sizes, k, f"step_sizes.{k}") for k in sizes}
        if "algorithm" in doc:
            sc.algorithm = v.choice(doc, "algorithm", ("jacobi", "gauss-seidel", "ecco"))
        if "parameter_set" in doc:
            sc.parameter_set = v.text(doc, "parameter_set", "the name of a parameter set, or '' for each "
                                      "component's first binding", empty=True)
        if "ecco" in doc:
            ecco = section("ecco")
            v.known_keys(ecco, _ECCO_FIELDS, "ecco")
            sc.ecco = {key: _ecco_value(v, ecco, key) for key in ecco}
        for name in ("parameters", "initial"):
            if name in doc:
                params = v.mapping(doc, name, f"{name}: {{name: value, ...}}")
                for key, value in params.items():
                    v.dotted(key, f"{name} key", params.lines[key], "e.g. crane.load.mass")
                    sc.parameters[key] = v.scalar(value, f"{name}.{key}", params.lines[key])
                    sc.parameter_lines[key] = params.lines[key]
        if "operator" in doc:
            sc.timelines = [_timeline(v, k, doc["operator"]) for k in section("operator")]
        if "events" in doc:
            _events(v, doc, sc)
        if "outputs" in doc:
            outputs = section("outputs")
            v.known_keys(outputs, ("interval", "variables"), "outputs")
            if "interval" in outputs:
                sc.output_interval = v.positive(outputs, "interval", "outputs.interval")
            if "variables" in outputs:
                patterns = outputs["variables"]
                if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
                    raise InputError("outputs.variables must be a list of patterns", file=file,
                                     line=outputs.lines["variables"], expected="e.g. ['crane.*', 'control.mode.*']")
                sc.output_patterns = list(patterns)
        if "kpis" in doc:
            kpis = section("kpis")
            v.known_keys(kpis, ("window", "windows", "compute"), "kpis")
            if "window" in kpis:
                sc.kpi_window = _window(kpis["window"], file, kpis.lines["window"], "kpis.window")
            if "windows" in kpis:
                windows = kpis["windows"]
                if not isinstance(windows, LineDict):
                    raise InputError("kpis.windows must map KPI names to [start, end]", file=file,
                                     line=kpis.lines["windows"], expected="e.g. {sway_settle_time_s: [0, 20]}")
                v.known_keys(windows, KPI_NAMES, "kpis.windows")
                sc.kpi_windows = {name: _window(w, file, windows.lines[name], f"kpis.windows.{name}")
                                  for name, w in windows.items()}
            if "compute" in kpis:
                names = kpis["compute"]
                if not isinstance(names, list) or any(n not in KPI_NAMES for n in names):
                    raise InputError(f"kpis.compute has unknown KPI names: {names}", file=file,
                                     line=kpis.lines["compute"], expected="names from " + ", ".join(KPI_NAMES))
                sc.kpi_names = list(names)
        if "assert" in doc:
            items = doc["assert"]
            if not isinstance(items, LineList):
                raise InputError("assert must be a list of expressions", file=file, line=doc.lines["assert"],
                                 expected="e.g. ['peak_sway_deg < 5']")
            for expr, line in zip(items, items.lines, strict=True):
                if not isinstance(expr, str):
                    raise InputError(f"assertion {expr!r} is not text", file=file, line=line,
                                     expected="an expression such as 'peak_sway_deg < 5'")
                try:
                    compiled = compile_expression(expr)
                except ExpressionError as exc:
                    raise InputError(f"assertion {expr!r}: {exc}", file=file, line=line) from None
                unknown = [n for n in compiled.names if n not in KPI_NAMES]
                if unknown:
                    raise InputError(f"assertion {expr!r} names {', '.join(unknown)}, not KPIs", file=file,
                                     line=line, expected="KPI names: " + ", ".join(KPI_NAMES))
                sc.assertions.append(Assertion(expr, line))
        return sc

    # ------------------------------------------------------------------ running
    def simulation(self, overrides: dict[str, Any] | None = None, isolate: bool = False,
                   direct: bool = False, step_timeout: float | None = None):
        from orchestrator.scenario.simulation import Simulation

        params = dict(self.parameters)
        params.update(overrides or {})
        # a wrong value is blamed where it was written: its line here, or the command line (--set)
        origins: dict[str, tuple[str | None, int | None]] = {
            k: (str(self.path), self.parameter_lines.get(k)) for k in self.parameters}
        origins.update({k: (None, None) for k in overrides or {}})
        try:
            sim = Simulation.from_ssd(self.system, params, base_step=self.base_step, step_sizes=self.step_sizes,
                                      algorithm=self.algorithm, parameter_source=str(self.path), isolate=isolate,
                                      direct=direct, ecco=self.ecco, parameter_origins=origins,
                                      step_timeout=step_timeout, parameter_set=self.parameter_set)
        except InputError as exc:
            if exc.file == str(self.path) and exc.line is None and "parameter_set" in self.lines \
                    and "parameter set" in exc.message:
                raise InputError(exc.message, file=exc.file, line=self.lines["parameter_set"],
                                 expected=exc.expected) from None
            raise
        self._check_against(sim.system)
        return sim

    def _check_against(self, system) -> None:
        file = str(self.path)
        if self.output_interval is not None:
            ratio = self.output_interval / system.base_step
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise InputError(f"outputs.interval {self.output_interval} is not a multiple of the base step "
                                 f"{system.base_step}", file=file, line=self.lines.get("outputs"),
                                 expected=f"a multiple of {system.base_step} s")
        problems: list[InputError] = []
        gather = _Gather(problems)  # each name the system lacks is reported, not only the first
        for tl in self.timelines:
            with gather:
                line = getattr(tl, "line", None) or self.lines.get("operator")
                _check_input(system, tl.instance, tl.variable, file, line)
                for value in tl.values:
                    _check_value(system, tl.instance, tl.variable, value, file, line)
        for ev in self.time_events:
            with gather:
                _check_input(system, ev.action.instance, ev.action.variable, file, ev.action.line)
                _check_value(system, ev.action.instance, ev.action.variable, ev.action.value, file,
                             ev.action.line)
        for ev in self.condition_events:
            for a in ev.actions:
                with gather:
                    _check_input(system, a.instance, a.variable, file, a.line)
                    _check_value(system, a.instance, a.variable, a.value, file, a.line)
            for name in ev.when.names:
                inst, _, var = name.partition(".")
                if inst not in system.units or var not in system.units[inst].variables:
                    problems.append(InputError(f"condition {ev.when.source!r} names {name}, not a variable of the "
                                               "system", file=file, line=ev.actions[0].line,
                                               expected="instance.variable"))
        if problems:
            raise problems[0] if len(problems) == 1 else InputErrors(problems)

    def run(self, out_dir: Path, stop_time: float | None = None, overrides: dict[str, Any] | None = None,
            progress: Any = None, plots: bool = True, isolate: bool = False,
            direct: bool = False, realtime: Any = None, start_time: float | None = None,
            step_timeout: float | None = None, codegen: bool = True, dump_generated: str | Path | None = None):
        """Run the scenario into ``out_dir``; the result has ``arrays``, ``kpis``, ``assertions``,
        ``summary`` and ``to_pandas()`` (:class:`orchestrator.scenario.simulation.RunResult`). ``codegen``
        and ``dump_generated``: see :class:`orchestrator.scenario.simulation.Simulation`."""
        from orchestrator.scenario import outdir

        outdir.check_out_dir(out_dir, make=False)
        sim = self.simulation(overrides, isolate, direct, step_timeout)
        sim.codegen, sim.dump_generated = codegen, dump_generated
        # the folder stays this run's until its summary, KPIs and plots are written
        outdir.claim(out_dir)
        try:
            return self._run(sim, out_dir, stop_time, progress, plots, realtime, start_time)
        finally:
            outdir.release(out_dir)

    def _run(self, sim: Any, out_dir: Path, stop_time: float | None, progress: Any, plots: bool,
             realtime: Any, start_time: float | None):
        from orchestrator.scenario.simulation import write_summary, write_summary_or_report

        stop = stop_time if stop_time is not None else self.stop_time
        for tl in self.timelines:
            var = sim.system.units[tl.instance].variables[tl.variable]
            tl.stepwise = var.type_name in ("Integer", "Boolean")
        log = EventLog()
        manipulators = [TimelineManipulator(self.timelines),
                        EventManipulator(self.time_events, self.condition_events, log)]
        observers: list[Any] = []
        if realtime is not None:
            # After the scenario's own manipulators: the live operator wins on the inputs it maps.
            manipulators += list(realtime.manipulators)
            observers += list(realtime.observers)
        patterns = None
        if self.output_patterns is not None:
            patterns = list(self.output_patterns) + [p for p in signals_needed() if _matches_any(sim.system, p)]
        result = sim.run(stop_time=stop, out_dir=out_dir, outputs=patterns, output_interval=self.output_interval,
                         manipulators=manipulators, observers=observers, keep_in_memory=False, progress=progress,
                         start_time=start_time)
        if realtime is not None:
            result.summary.update(realtime.summary())
        from orchestrator.crane.kpis import evaluate_kpis, judge_assertions, load_mass_of

        arrays = result.arrays  # read back from results.csv: the run kept nothing in memory
        summary = result.summary
        kpis, not_evaluated = evaluate_kpis(arrays, self.kpi_window, self.kpi_windows, load_mass_of(sim.system),
                                            summary["start_time"], summary["end_time"], stop, self.kpi_names)
        if summary.get("worst_bond_energy_residual_J") is not None and \
                (self.kpi_names is None or "worst_bond_energy_residual_J" in self.kpi_names):
            kpis["worst_bond_energy_residual_J"] = summary["worst_bond_energy_residual_J"]
        assertions = judge_assertions([(a.source, compile_expression(a.source)) for a in self.assertions],
                                      kpis, not_evaluated)
        summary = result.summary
        summary.update({"scenario": str(self.path), "scenario_name": self.name, "kpis": kpis,
                        "kpis_not_evaluated": not_evaluated,
                        "kpi_window": list(self.kpi_window),
                        "kpi_windows": {k: list(w) for k, w in self.kpi_windows.items()},
                        "assertions": assertions, "events": log.fired})
        if plots:
            from orchestrator.reports.plots import make_plots

            try:
                summary["plots"] = [p.name for p in make_plots(arrays, Path(out_dir), self.name)]
                write_summary(Path(out_dir), summary)  # the replay page takes its title from the scenario's name
                replay = write_replay_if_possible(Path(out_dir))
                if replay is not None:
                    summary["replay"] = replay.name
            except OSError as exc:  # a full disk: the summary says so, where it still fits
                summary.setdefault("warnings", []).append(f"plots not written: {exc.strerror or exc}")
        result.summary_written = write_summary_or_report(Path(out_dir), summary)
        from orchestrator.scenario.simulation import RunResult

        return RunResult(result.status, summary, Path(out_dir), arrays, kpis, assertions)


def write_replay_if_possible(out_dir: Path) -> Path | None:
    """The run's 3D replay page, when the system has a crane to draw (None otherwise)."""
    import logging

    from orchestrator.reports.replay import write_replay

    try:
        return write_replay(out_dir)
    except InputError as exc:
        logging.getLogger("cranesim").info("no replay page: %s", exc)
        return None


def _matches_any(system, pattern: str) -> bool:
    import fnmatch

    return any(fnmatch.fnmatchcase(f"{u}.{v}", pattern) for u, unit in system.units.items()
               for v, info in unit.variables.items() if info.causality == "output")


def _check_input(system, instance: str, variable: str, file: str, line: int | None) -> None:
    if instance not in system.units:
        raise InputError(f"instance {instance!r} is not in the system", file=file, line=line,
                         expected="one of " + ", ".join(system.units))
    var = system.units[instance].variables.get(variable)
    if var is None:
        raise InputError(f"{instance} has no variable {variable!r}", file=file, line=line,
                         expected="an input of " + system.units[instance].model_name)
    if var.causality != "input":
        raise InputError(f"{instance}.{variable} is a {var.causality}; timelines and events act on inputs",
                         file=file, line=line, expected="an input")


class _Gather:
    """``with gather:`` keeps an :class:`InputError` raised in the block and goes on with the next."""

    def __init__(self, problems: list[InputError]) -> None:
        self.problems = problems

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> bool:
        if isinstance(exc, InputError):
            self.problems.append(exc)
            return True
        return False


def _section_of(doc: LineDict, line: int | None) -> str | None:
    """The top-level key of ``doc`` whose lines hold ``line`` (None: not in the file's body)."""
    if line is None:
        return None
    starts = sorted((ln, key) for key, ln in doc.lines.items())
    section = None
    for start, key in starts:
        if start > line:
            break
        section = key
    return section


def _without(doc: LineDict, keys: set[str]) -> LineDict:
    """``doc`` without ``keys`` (their lines too)."""
    if not keys:
        return doc
    out = LineDict({k: v for k, v in doc.items() if k not in keys})
    out.line = doc.line
    out.lines = {k: v for k, v in doc.lines.items() if k not in keys}
    return out


def _check_value(system, instance: str, variable: str, value: Any, file: str,
                 line: int | None) -> None:
    """An Integer input takes whole numbers within 32 bits (fmi2Integer is a C int)."""
    from orchestrator.model.system import INT32_MAX, INT32_MIN

    var = system.units[instance].variables[variable]
    if var.type_name != "Integer" or value is None or isinstance(value, bool):
        return
    if not (isinstance(value, (int, float)) and float(value).is_integer() and INT32_MIN <= value <= INT32_MAX):
        raise InputError(f"value {value!r} for {instance}.{variable} is not a 32-bit integer", file=file, line=line,
                         expected=f"a whole number from {INT32_MIN} to {INT32_MAX}")


def _window(window: Any, file: str, line: int, name: str) -> tuple[float, float | None]:
    ok = isinstance(window, list) and len(window) == 2 and is_number(window[0]) and \
        (window[1] is None or is_number(window[1]))
    if not ok or (window[1] is not None and window[1] <= window[0]):
        raise InputError(f"{name} must be [start, end] seconds with end > start", file=file, line=line,
                         expected="e.g. [20, 60] or [20, null]")
    return float(window[0]), None if window[1] is None else float(window[1])


def _ecco_value(v: YamlCheck, ecco: LineDict, key: str) -> float | bool | int:
    """An ``ecco:`` entry: ``rollback`` true or false, ``max_retries`` a whole number >= 0, every
    other one a positive number."""
    value, line = ecco[key], ecco.lines[key]
    if key == "rollback":
        if not isinstance(value, bool):
            raise v.fail(f"ecco.rollback is {value!r}", line, "true or false")
        return value
    if key == "max_retries":
        return v.whole(value, "ecco.max_retries", line, expected="a whole number of retakes >= 0")
    return v.positive(ecco, key, f"ecco.{key}")


def _timeline(v: YamlCheck, key: str, operator: LineDict) -> Timeline:
    line = operator.lines[key]
    instance, variable = v.dotted(key, "operator key", line, "e.g. crane.load.mass")
    points = operator[key]
    if is_number(points) or isinstance(points, bool):
        return Timeline(instance, variable, [0.0], [float(points)], line=line)
    if not isinstance(points, list) or not points:
        raise InputError(f"operator.{key} must be a list of [time, value] points", file=v.file, line=line,
                         expected="e.g. [[0, 0], [5, 0.3], [20, 0.3], [22, 0]]")
    times, values = [], []
    for point in points:
        if not (isinstance(point, list) and len(point) == 2 and is_number(point[0])
                and (is_number(point[1]) or isinstance(point[1], bool))):
            raise InputError(f"operator.{key}: point {point!r} is not [time, value]", file=v.file,
                             line=getattr(point, "line", line), expected="[seconds, number]")
        if times and point[0] < times[-1]:
            raise InputError(f"operator.{key}: time {point[0]} comes before {times[-1]}", file=v.file,
                             line=getattr(point, "line", line), expected="points in increasing time")
        times.append(float(point[0]))
        values.append(float(point[1]))
    return Timeline(instance, variable, times, values, line=line)


def _events(v: YamlCheck, doc: LineDict, sc: Scenario) -> None:
    items = doc["events"]
    if not isinstance(items, LineList):
        raise InputError("events must be a list", file=v.file, line=doc.lines["events"],
                         expected="- {time: 10, model: control, variable: mode.ahc, action: override, value: 2}")
    for item, line in zip(items, items.lines, strict=True):
        if not isinstance(item, LineDict):
            raise InputError("an event must be a mapping", file=v.file, line=line,
                             expected="{time: ..., model: ..., variable: ..., action: ..., value: ...}")
        v.known_keys(item, ("time", "when", "model", "variable", "action", "value"), word="event field")
        if ("time" in item) == ("when" in item):
            raise InputError("an event needs exactly one of time: or when:", file=v.file, line=line,
                             expected="time: SECONDS or when: 'crane.load.z < 0.5'")
        for key in ("model", "variable", "action"):
            if key not in item or not isinstance(item[key], str):
                raise InputError(f"event field {key!r} is missing or not text", file=v.file, line=line,
                                 expected=f"{key}: NAME")
        if item["action"] not in ACTIONS:
            raise InputError(f"event action {item['action']!r}", file=v.file, line=item.lines["action"],
                             expected="one of " + ", ".join(ACTIONS))
        if item["action"] != "reset":
            if "value" not in item or not (is_number(item["value"]) or isinstance(item["value"], bool)):
                raise InputError(f"event value {item.get('value')!r}", file=v.file, line=item.lines.get("value", line),
                                 expected=f"a number for action {item['action']}")
        action = Action(item["model"], item["variable"], item["action"], item.get("value"), line)
        if "time" in item:
            t = item["time"]
            if not is_number(t) or t < 0:
                raise InputError(f"event time {t!r}", file=v.file, line=item.lines["time"],
                                 expected="seconds >= 0")
            sc.time_events.append(TimeEvent(float(t), action))
        else:
            try:
                expr = compile_expression(str(item["when"]))
            except ExpressionError as exc:
                raise InputError(f"event condition {item['when']!r}: {exc}", file=v.file,
                                 line=item.lines["when"]) from None
            sc.condition_events.append(ConditionEvent(expr, [action]))
