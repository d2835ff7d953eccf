"""Scenario files: a system, the operator's inputs over time, events, outputs, KPIs, assertions.

    system: systems/ideal/SystemStructure.ssd   # relative to this file
    stop_time: 60
    base_step: 0.001                             # optional
    step_sizes: {control: 0.01}                  # optional, per instance
    parameter_set: calm                          # optional: libcosim's reading of several
                                                 # ParameterBindings (Simulation.from_ssd)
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

Every mistake is an :class:`InputError` naming the file, the line and the field.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.events import (
    ACTIONS,
    Action,
    ConditionEvent,
    EventLog,
    EventManipulator,
    TimeEvent,
    Timeline,
    TimelineManipulator,
)
from orchestrator.expressions import ExpressionError, compile_expression
from orchestrator.kpis import KPI_NAMES, compute_kpis, signals_needed
from orchestrator.yaml_lines import LineDict, LineList, check_keys, load_mapping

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
    ecco: dict[str, float] = field(default_factory=dict)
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

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        path = Path(path)
        doc = load_mapping(path, _FIELDS, "a scenario", "system:, stop_time:, operator:")
        file = str(path)
        for required in ("system", "stop_time"):
            if required not in doc:
                raise InputError(f"missing field {required!r}", file=file, line=doc.line,
                                 expected=f"{required}: ..." )
        v = _Validator(file, doc)
        system = path.parent / v.text("system")
        if not system.exists():
            raise InputError(f"system {doc['system']!r} not found (looked in {path.parent})", file=file,
                             line=doc.lines["system"], expected="an .ssd/.ssp path relative to the scenario")
        sc = cls(path=path, name=str(doc.get("name", path.stem)), description=str(doc.get("description", "")),
                 system=system, stop_time=v.positive("stop_time"), lines=dict(doc.lines))
        if "base_step" in doc:
            sc.base_step = v.positive("base_step")
        if "step_sizes" in doc:
            sc.step_sizes = {k: v.positive_in(doc["step_sizes"], k, "step_sizes") for k in v.mapping("step_sizes")}
        if "algorithm" in doc:
            sc.algorithm = v.choice("algorithm", ("jacobi", "gauss-seidel", "ecco"))
        if "parameter_set" in doc:
            if not isinstance(doc["parameter_set"], str):
                raise InputError("parameter_set must be text", file=file, line=doc.lines["parameter_set"],
                                 expected="the name of a parameter set, or '' for each component's first binding")
            sc.parameter_set = doc["parameter_set"]
        if "ecco" in doc:
            ecco = v.mapping("ecco")
            check_keys(ecco, _ECCO_FIELDS, file, "ecco")
            sc.ecco = {key: v.positive_in(ecco, key, "ecco") for key in ecco}
        for section in ("parameters", "initial"):
            if section in doc:
                params = v.mapping(section)
                for key, value in params.items():
                    v.dotted(key, section, params.lines[key])
                    if isinstance(value, (dict, list)) or value is None:
                        raise InputError(f"{section}.{key} must be a number, true/false or text", file=file,
                                         line=params.lines[key], expected="a scalar value")
                    if isinstance(value, float) and not math.isfinite(value):
                        raise InputError(f"{section}.{key} is {value}", file=file, line=params.lines[key],
                                         expected="a finite number")
                    sc.parameters[key] = value
        if "operator" in doc:
            sc.timelines = [_timeline(v, k, doc["operator"]) for k in v.mapping("operator")]
        if "events" in doc:
            _events(v, sc)
        if "outputs" in doc:
            outputs = v.mapping("outputs")
            check_keys(outputs, ("interval", "variables"), file, "outputs")
            if "interval" in outputs:
                sc.output_interval = v.positive_in(outputs, "interval", "outputs")
            if "variables" in outputs:
                patterns = outputs["variables"]
                if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
                    raise InputError("outputs.variables must be a list of patterns", file=file,
                                     line=outputs.lines["variables"], expected="e.g. ['crane.*', 'control.mode.*']")
                sc.output_patterns = list(patterns)
        if "kpis" in doc:
            kpis = v.mapping("kpis")
            check_keys(kpis, ("window", "windows", "compute"), file, "kpis")
            if "window" in kpis:
                sc.kpi_window = _window(kpis["window"], file, kpis.lines["window"], "kpis.window")
            if "windows" in kpis:
                windows = kpis["windows"]
                if not isinstance(windows, LineDict):
                    raise InputError("kpis.windows must map KPI names to [start, end]", file=file,
                                     line=kpis.lines["windows"], expected="e.g. {sway_settle_time_s: [0, 20]}")
                check_keys(windows, KPI_NAMES, file, "kpis.windows")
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
                   direct: bool = False):  # noqa: ANN201
        from orchestrator.simulation import Simulation

        params = dict(self.parameters)
        params.update(overrides or {})
        try:
            sim = Simulation.from_ssd(self.system, params, base_step=self.base_step, step_sizes=self.step_sizes,
                                      algorithm=self.algorithm, parameter_source=str(self.path), isolate=isolate,
                                      direct=direct, ecco=self.ecco, parameter_set=self.parameter_set)
        except InputError as exc:
            if exc.file == str(self.path) and exc.line is None and "parameter_set" in self.lines \
                    and "parameter set" in exc.message:
                raise InputError(exc.message, file=exc.file, line=self.lines["parameter_set"],
                                 expected=exc.expected) from None
            raise
        self._check_against(sim.system)
        apply_holding_efforts(sim.system, set(params))
        return sim

    def _check_against(self, system) -> None:  # noqa: ANN001
        file = str(self.path)
        if self.output_interval is not None:
            ratio = self.output_interval / system.base_step
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise InputError(f"outputs.interval {self.output_interval} is not a multiple of the base step "
                                 f"{system.base_step}", file=file, line=self.lines.get("outputs"),
                                 expected=f"a multiple of {system.base_step} s")
        for tl in self.timelines:
            _check_input(system, tl.instance, tl.variable, file, self.lines.get("operator"))
        for ev in self.time_events:
            _check_input(system, ev.action.instance, ev.action.variable, file, ev.action.line)
        for ev in self.condition_events:
            for a in ev.actions:
                _check_input(system, a.instance, a.variable, file, a.line)
            for name in ev.when.names:
                inst, _, var = name.partition(".")
                if inst not in system.units or var not in system.units[inst].variables:
                    raise InputError(f"condition {ev.when.source!r} names {name}, not a variable of the system",
                                     file=file, line=ev.actions[0].line, expected="instance.variable")

    def run(self, out_dir: Path, stop_time: float | None = None, overrides: dict[str, Any] | None = None,
            progress: Any = None, plots: bool = True, isolate: bool = False,
            direct: bool = False, realtime: Any = None):  # noqa: ANN201
        from orchestrator.simulation import write_summary

        sim = self.simulation(overrides, isolate, direct)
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
                         manipulators=manipulators, observers=observers, keep_in_memory=False, progress=progress)
        if realtime is not None:
            result.summary.update(realtime.summary())
        from orchestrator.recording import read_csv

        arrays = read_csv(Path(out_dir) / "results.csv")
        load_mass = _load_mass(sim.system)
        kpis = compute_kpis(arrays, self.kpi_window, load_mass)
        for name, window in self.kpi_windows.items():  # a KPI measured over its own window
            own = compute_kpis(arrays, window, load_mass)
            if name in own:
                kpis[name] = own[name]
            else:
                kpis.pop(name, None)
        if result.summary.get("worst_bond_energy_residual_J") is not None:
            kpis["worst_bond_energy_residual_J"] = result.summary["worst_bond_energy_residual_J"]
        if self.kpi_names is not None:
            kpis = {k: v for k, v in kpis.items() if k in self.kpi_names}
        assertions = []
        for a in self.assertions:
            expr = compile_expression(a.source)
            missing = [n for n in expr.names if n not in kpis]
            if missing:
                assertions.append({"assert": a.source, "passed": False,
                                   "reason": f"KPI {', '.join(missing)} not available for this system"})
                continue
            passed = bool(expr(kpis))
            assertions.append({"assert": a.source, "passed": passed,
                               "values": {n: kpis[n] for n in expr.names}})
        summary = result.summary
        summary.update({"scenario": str(self.path), "scenario_name": self.name, "kpis": kpis,
                        "kpi_window": list(self.kpi_window),
                        "kpi_windows": {k: list(w) for k, w in self.kpi_windows.items()},
                        "assertions": assertions, "events": log.fired})
        if plots:
            from orchestrator.plots import make_plots

            summary["plots"] = [p.name for p in make_plots(arrays, Path(out_dir), self.name)]
            replay = write_replay_if_possible(Path(out_dir))
            if replay is not None:
                summary["replay"] = replay.name
        write_summary(Path(out_dir), summary)
        return result, kpis, assertions


HOLDING_EFFORTS = ("slew.torque0", "boom_cyl.force0", "jib_cyl.force0")


def apply_holding_efforts(system, given: set[str]) -> None:  # noqa: ANN001
    """Start efforts of the actuator units that hold the crane and its payload still at the
    start attitude, unless the scenario gives them: a run at another attitude or payload then
    starts without a sag (the shipped systems bind the values of the default attitude)."""
    crane = next((u for u in system.units.values() if u.model_name == "CraneMultibody"), None)
    if crane is None:
        return

    def value(name: str) -> float:
        return float(crane.start_values.get(name, crane.variables[name].start))

    locked = crane.variables.get("crane.locked")
    if locked is not None and crane.start_values.get("crane.locked", locked.start) in (True, 1, "true", "1"):
        return  # a locked crane carries the load in its structure, not in the actuators
    angles = (value("slew.angle0"), value("boom.angle0"), value("jib.angle0"))
    efforts = None
    for unit in system.units.values():
        names = [n for n in HOLDING_EFFORTS if n in unit.variables and f"{unit.name}.{n}" not in given]
        if not names:
            continue
        if efforts is None:
            from orchestrator.shipped import holding_efforts

            efforts = holding_efforts(angles, value("load.mass"))
        for name in names:
            unit.start_values[name] = efforts[name]


def write_replay_if_possible(out_dir: Path) -> Path | None:
    """The run's 3D replay page, when the system has a crane to draw (None otherwise)."""
    import logging

    from orchestrator.replay import write_replay

    try:
        return write_replay(out_dir)
    except InputError as exc:
        logging.getLogger("cranesim").info("no replay page: %s", exc)
        return None


def _matches_any(system, pattern: str) -> bool:  # noqa: ANN001
    import fnmatch

    return any(fnmatch.fnmatchcase(f"{u}.{v}", pattern) for u, unit in system.units.items()
               for v, info in unit.variables.items() if info.causality == "output")


def _load_mass(system) -> float | None:  # noqa: ANN001
    for unit in system.units.values():
        if "load.mass" in unit.variables:
            value = unit.start_values.get("load.mass", unit.variables["load.mass"].start)
            return float(value) if value is not None else None
    return None


def _check_input(system, instance: str, variable: str, file: str, line: int | None) -> None:  # noqa: ANN001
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


def _window(window: Any, file: str, line: int, name: str) -> tuple[float, float | None]:
    ok = isinstance(window, list) and len(window) == 2 and _is_number(window[0]) and \
        (window[1] is None or _is_number(window[1]))
    if not ok or (window[1] is not None and window[1] <= window[0]):
        raise InputError(f"{name} must be [start, end] seconds with end > start", file=file, line=line,
                         expected="e.g. [20, 60] or [20, null]")
    return float(window[0]), None if window[1] is None else float(window[1])


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class _Validator:
    def __init__(self, file: str, doc: LineDict) -> None:
        self.file = file
        self.doc = doc

    def text(self, key: str) -> str:
        value = self.doc[key]
        if not isinstance(value, str) or not value:
            raise InputError(f"{key} must be text", file=self.file, line=self.doc.lines[key],
                             expected="a relative path")
        return value

    def positive(self, key: str) -> float:
        return self.positive_in(self.doc, key, None)

    def positive_in(self, mapping: LineDict, key: str, section: str | None) -> float:
        value = mapping[key]
        name = f"{section}.{key}" if section else key
        if not _is_number(value) or value <= 0:
            raise InputError(f"{name} is {value!r}", file=self.file, line=mapping.lines[key],
                             expected="a positive number of seconds")
        return float(value)

    def mapping(self, key: str) -> LineDict:
        value = self.doc[key]
        if not isinstance(value, LineDict):
            raise InputError(f"{key} must be a mapping", file=self.file, line=self.doc.lines[key],
                             expected=f"{key}: {{name: value, ...}}")
        return value

    def choice(self, key: str, options: tuple[str, ...]) -> str:
        value = self.doc[key]
        if value not in options:
            raise InputError(f"{key} is {value!r}", file=self.file, line=self.doc.lines[key],
                             expected="one of " + ", ".join(options))
        return value

    def dotted(self, key: Any, section: str, line: int) -> tuple[str, str]:
        if not isinstance(key, str) or "." not in key or key.startswith(".") or key.endswith("."):
            raise InputError(f"{section} key {key!r} is not instance.variable", file=self.file, line=line,
                             expected="e.g. crane.load.mass")
        instance, _, variable = key.partition(".")
        return instance, variable


def _timeline(v: _Validator, key: str, operator: LineDict) -> Timeline:
    line = operator.lines[key]
    instance, variable = v.dotted(key, "operator", line)
    points = operator[key]
    if _is_number(points) or isinstance(points, bool):
        return Timeline(instance, variable, [0.0], [float(points)])
    if not isinstance(points, list) or not points:
        raise InputError(f"operator.{key} must be a list of [time, value] points", file=v.file, line=line,
                         expected="e.g. [[0, 0], [5, 0.3], [20, 0.3], [22, 0]]")
    times, values = [], []
    for point in points:
        if not (isinstance(point, list) and len(point) == 2 and _is_number(point[0])
                and (_is_number(point[1]) or isinstance(point[1], bool))):
            raise InputError(f"operator.{key}: point {point!r} is not [time, value]", file=v.file,
                             line=getattr(point, "line", line), expected="[seconds, number]")
        if times and point[0] < times[-1]:
            raise InputError(f"operator.{key}: time {point[0]} comes before {times[-1]}", file=v.file,
                             line=getattr(point, "line", line), expected="points in increasing time")
        times.append(float(point[0]))
        values.append(float(point[1]))
    return Timeline(instance, variable, times, values)


def _events(v: _Validator, sc: Scenario) -> None:
    items = v.doc["events"]
    if not isinstance(items, LineList):
        raise InputError("events must be a list", file=v.file, line=v.doc.lines["events"],
                         expected="- {time: 10, model: control, variable: mode.ahc, action: override, value: 2}")
    for item, line in zip(items, items.lines, strict=True):
        if not isinstance(item, LineDict):
            raise InputError("an event must be a mapping", file=v.file, line=line,
                             expected="{time: ..., model: ..., variable: ..., action: ..., value: ...}")
        allowed = ("time", "when", "model", "variable", "action", "value")
        for key in item:
            if key not in allowed:
                raise InputError(f"unknown event field {key!r}", file=v.file, line=item.lines[key],
                                 expected="one of " + ", ".join(allowed))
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
            if "value" not in item or not (_is_number(item["value"]) or isinstance(item["value"], bool)):
                raise InputError(f"event value {item.get('value')!r}", file=v.file, line=item.lines.get("value", line),
                                 expected=f"a number for action {item['action']}")
        action = Action(item["model"], item["variable"], item["action"], item.get("value"), line)
        if "time" in item:
            t = item["time"]
            if not _is_number(t) or t < 0:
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


def run_scenario_file(path: Path, args: argparse.Namespace, overrides: dict[str, Any]) -> int:
    """``cranesim run SCENARIO.yaml``: exit 0 when the run completes and every assertion holds."""
    import datetime as _dt

    scenario = Scenario.load(path)
    out_dir = Path(args.out) if args.out else Path("results") / \
        f"{scenario.name}-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    stop = args.stop_time if args.stop_time is not None else scenario.stop_time
    progress = None
    if sys.stderr.isatty() and not args.quiet:
        from orchestrator.cli import _Progress

        progress = _Progress(stop)
    from orchestrator.realtime import realtime_from_args

    result, kpis, assertions = scenario.run(out_dir, stop_time=stop, overrides=overrides, progress=progress,
                                            isolate=getattr(args, "isolate", False),
                                            direct=getattr(args, "direct", False),
                                            realtime=realtime_from_args(args))
    from orchestrator.cli import _report

    code = _report(result)
    for name, value in kpis.items():
        print(f"  {name:<32} {value:10.4g}")
    failed = [a for a in assertions if not a["passed"]]
    for a in assertions:
        mark = "ok  " if a["passed"] else "FAIL"
        detail = a.get("reason") or ", ".join(f"{k}={v:.4g}" for k, v in a.get("values", {}).items())
        print(f"  [{mark}] {a['assert']}  ({detail})")
    if code == 0 and failed:
        print(f"cranesim: {len(failed)} assertion(s) failed", file=sys.stderr)
        return 1
    return code
