"""libcosim's scenario files (JSON) read into cranesim's time events, so that
``cranesim run SYSTEM --scenario file.json`` runs what ``cranesim export`` writes and what
libcosim's scenario manager reads (see docs/architecture.md)::

    {"defaults": {"model": "slave", "variable": "realIn", "action": "override"},
     "events": [{"time": 0.5, "variable": "realIn", "action": "bias", "value": 1.0},
                {"time": 0.8, "action": "reset"}],
     "end": 1.0}

An event's missing fields come from ``defaults``. Actions: ``override`` (hold the value),
``bias`` (add it to what the connection gives), ``reset`` (undo both). libcosim also
overrides outputs; cranesim acts on inputs only and refuses an output, naming its line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.formats.yaml_check import check_keys
from orchestrator.formats.yaml_lines import LineDict, LineList, load_yaml
from orchestrator.manipulators.events import ACTIONS, Action, TimeEvent
from orchestrator.model.system import LoadedSystem, _close_names, _coerce

_TOP = ("description", "defaults", "events", "end")
_EVENT = ("time", "model", "variable", "action", "value")


def load_libcosim_scenario(path: str | Path, system: LoadedSystem) -> tuple[list[TimeEvent], float | None]:
    """The time events of a libcosim scenario file, checked against ``system``, and its end time."""
    path = Path(path)
    file = str(path)
    try:
        json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("scenario file not found", file=file) from None
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", file=file) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"is not valid JSON: {exc.msg}", file=file, line=exc.lineno,
                         expected="a libcosim scenario: {\"events\": [...], \"end\": ...}") from None
    doc = load_yaml(path)  # JSON is YAML: this reading keeps each value's line
    if not isinstance(doc, LineDict):
        raise InputError("a libcosim scenario is a JSON object", file=file, line=getattr(doc, "line", 1),
                         expected="{\"events\": [...]}")
    check_keys(doc, _TOP, file)
    defaults = doc.get("defaults", LineDict())
    if not isinstance(defaults, LineDict):
        raise InputError("defaults must be an object", file=file, line=doc.lines["defaults"],
                         expected="{\"model\": ..., \"variable\": ..., \"action\": ...}")
    check_keys(defaults, ("model", "variable", "action"), file, "defaults")
    events = doc.get("events")
    if not isinstance(events, LineList):
        raise InputError("no events list", file=file, line=doc.lines.get("events", doc.line),
                         expected="\"events\": [{\"time\": ..., \"model\": ..., ...}]")
    end = None
    if "end" in doc:
        end = _number(doc["end"], file, doc.lines["end"], "end")
    out = []
    for item, line in zip(events, events.lines, strict=True):
        if not isinstance(item, LineDict):
            raise InputError("an event must be an object", file=file, line=line, expected="{\"time\": ..., ...}")
        check_keys(item, _EVENT, file, "events")
        out.append(_event(item, defaults, system, file, line))
    return out, end


def _number(value: Any, file: str, line: int, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise InputError(f"{what} is {value!r}", file=file, line=line, expected="a number of seconds >= 0")
    return float(value)


def _event(item: LineDict, defaults: LineDict, system: LoadedSystem, file: str, line: int) -> TimeEvent:
    def field(key: str) -> Any:
        if key in item:
            return item[key]
        if key in defaults:
            return defaults[key]
        raise InputError(f"event has no {key!r} and defaults give none", file=file, line=line,
                         expected=f"\"{key}\" in the event or in \"defaults\"")

    if "time" not in item:
        raise InputError("event has no time", file=file, line=line, expected="\"time\": seconds")
    time = _number(item["time"], file, item.lines["time"], "time")
    model, variable, action = str(field("model")), str(field("variable")), str(field("action"))
    if model not in system.units:
        raise InputError(f"model {model!r} is not a simulator of {system.file}", file=file, line=line,
                         expected="one of " + ", ".join(system.units))
    unit = system.units[model]
    var = unit.variables.get(variable)
    if var is None:
        raise InputError(f"{model} has no variable {variable!r}", file=file, line=line,
                         expected=_close_names(variable, unit.variables))
    if action not in ACTIONS:
        raise InputError(f"action {action!r}", file=file, line=line, expected="one of " + ", ".join(ACTIONS))
    if var.causality != "input":
        article = "an" if var.causality[:1] in "aeiou" else "a"
        raise InputError(f"{model}.{variable} is {article} {var.causality}: libcosim can {action} outputs, cranesim "
                         "acts on inputs only", file=file, line=line, expected="an input of the simulator")
    value = None
    if action != "reset":
        if "value" not in item:
            raise InputError(f"{action} event has no value", file=file, line=line, expected="\"value\": ...")
        if action == "bias" and var.type_name != "Real":
            raise InputError(f"bias on {var.type_name} input {model}.{variable}", file=file, line=line,
                             expected="bias on a Real input")
        value = _coerce(item["value"], var, f"{model}.{variable}", file, item.lines["value"])
    return TimeEvent(time, Action(model, variable, action, value, line))


def libcosim_scenario(scenario_path: Path) -> dict:
    """A libcosim scenario (JSON form) from a scenario YAML's time events."""
    from orchestrator.scenario.scenario import Scenario

    sc = Scenario.load(scenario_path)
    events = []
    for ev in sorted(sc.time_events, key=lambda e: e.time):
        item = {"time": ev.time, "model": ev.action.instance, "variable": ev.action.variable,
                "action": ev.action.action}
        if ev.action.action != "reset":
            item["value"] = ev.action.value
        events.append(item)
    return {"description": f"time events of {scenario_path.name} (operator timelines and condition events "
                           "have no libcosim equivalent and are left out)", "events": events, "end": sc.stop_time}


def export_scenarios(out: Path, scenarios_dir: Path) -> list[Path]:
    """``OUT/<system>/scenarios/<name>.json`` for every scenario YAML in ``scenarios_dir`` (``cranesim export``)."""
    from orchestrator.scenario.scenario import Scenario

    written = []
    for yaml_path in sorted(Path(scenarios_dir).glob("*.yaml")):
        sc = Scenario.load(yaml_path)
        folder = Path(out) / sc.system.parent.name / "scenarios"
        folder.mkdir(parents=True, exist_ok=True)
        target = folder / f"{yaml_path.stem}.json"
        target.write_text(json.dumps(libcosim_scenario(yaml_path), indent=2))
        written.append(target)
    return written
