"""FMU compliance checks, run as a user gets the FMU.

Each check that loads the FMU runs in a fresh interpreter: the process that built an
FMU still holds its slave module in ``sys.modules``, and a PythonFMU crash must not take
the checking process down.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from orchestrator.slaves.process import end_process

_REPO_ROOT = Path(__file__).resolve().parents[2]


def _run_child(mode: str, fmu: Path, stop_time: float, step_size: float,
               start_values: dict[str, Any], timeout: float) -> tuple[int, str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    args = [sys.executable, "-m", "orchestrator.verify.compliance", mode, str(fmu), repr(stop_time), repr(step_size),
            json.dumps(start_values)]
    try:
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "", f"timed out after {timeout} s"
    return proc.returncode, proc.stdout, proc.stderr


def check_fmu(fmu: str | Path, stop_time: float = 1.0, step_size: float = 0.01,
              start_values: dict[str, Any] | None = None, timeout: float = 300.0) -> list[str]:
    """Problems found with an FMU; an empty list means it is compliant.

    Checks: ``fmpy.validation.validate_fmu``; the model description against the FMI 2.0
    XSD; a run to ``stop_time`` with fmpy in a fresh process, every output finite; a run in
    libcosim (libcosimpy) in a fresh process; the FMI call sequence, wrong calls, two
    independent instances and the FMU-state round trip in a fresh process
    (:func:`_child_sequence`).
    """
    from fmpy.validation import validate_fmu

    fmu = Path(fmu)
    problems = [f"validate_fmu: {p}" for p in validate_fmu(str(fmu))]
    problems += [f"FMI 2.0 schema: {p}" for p in schema_problems(fmu)]
    runs = [(mode, dict(start_values or {})) for mode in ("fmpy", "libcosim", "sequence")]
    runs += [("wrong", {**(start_values or {}), "__wrong_call__": which}) for which in WRONG_CALLS]
    for mode, starts in runs:
        code, out, err = _run_child(mode, fmu, stop_time, step_size, starts, timeout)
        if code != 0:
            problems.append(f"{mode} run failed (exit {code}): {err.strip()[-2000:]}")
            continue
        report = json.loads(out.strip().splitlines()[-1])
        problems += [f"{mode}: {p}" for p in report["problems"]]
    return problems


def _child_fmpy(fmu: str, stop_time: float, step_size: float, start_values: dict[str, Any]) -> dict:
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(fmu)
    result = simulate_fmu(fmu, stop_time=stop_time, step_size=step_size, start_values=start_values,
                          output_interval=step_size)
    problems = []
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    for name in outputs:
        column = result[name]
        if not all(math.isfinite(float(x)) for x in column):
            problems.append(f"output {name} is not finite")
    if abs(float(result["time"][-1]) - stop_time) > 1e-9 * max(1.0, stop_time):
        problems.append(f"stopped at {result['time'][-1]}, not {stop_time}")
    return {"problems": problems, "rows": len(result)}


def _child_libcosim(fmu: str, stop_time: float, step_size: float, start_values: dict[str, Any]) -> dict:
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_step_size(step_size=int(round(step_size * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="unit"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    variables = {v.name.decode() if isinstance(v.name, bytes) else v.name: v
                 for v in execution.slave_variables(index)}
    for name, value in start_values.items():
        var = variables[name]
        if var.type == CosimVariableType.REAL.value:
            execution.real_initial_value(index, var.reference, float(value))
        elif var.type == CosimVariableType.INTEGER.value:
            execution.integer_initial_value(index, var.reference, int(value))
        elif var.type == CosimVariableType.BOOLEAN.value:
            execution.boolean_initial_value(index, var.reference, bool(value))
    problems = []
    if not execution.simulate_until(int(round(stop_time * 1e9))):
        problems.append("simulate_until returned False")
    real_outputs = [v.reference for v in variables.values()
                    if v.causality == CosimVariableCausality.OUTPUT.value and v.type == CosimVariableType.REAL.value]
    values = observer.last_real_values(index, real_outputs)
    if not all(math.isfinite(x) for x in values):
        problems.append("a real output is not finite after the libcosim run")
    return {"problems": problems}


def schema_problems(fmu: Path) -> list[str]:
    """The model description checked against fmpy's copy of the FMI 2.0 XSD."""
    import zipfile

    import fmpy
    from lxml import etree

    schema_file = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(schema_file), etree.XMLParser(no_network=True)))
    with zipfile.ZipFile(fmu) as zf:
        doc = etree.fromstring(zf.read("modelDescription.xml"), etree.XMLParser(resolve_entities=False,
                                                                               no_network=True))
    if schema.validate(doc):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


def _child_sequence(fmu: str, stop_time: float, step_size: float, start_values: dict[str, Any]) -> dict:
    """The FMI 2.0 co-simulation state machine, exercised as a strict host would."""
    import tempfile

    from fmpy import read_model_description

    from orchestrator.formats.ssp import safe_extract
    from orchestrator.slaves.fmi import Buffer, FmiCallError, SlaveInstance

    md = read_model_description(fmu)
    unzip = Path(tempfile.mkdtemp(prefix="cranesim_compliance_"))
    safe_extract(Path(fmu), unzip)
    problems: list[str] = []
    by_type: dict[str, list] = {}
    for v in md.modelVariables:
        by_type.setdefault(v.type, []).append(v)
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    out_buf = Buffer("Real", [v.valueReference for v in outputs])
    steps = max(2, int(round(stop_time / step_size)))

    def start(name: str) -> SlaveInstance:
        slave = SlaveInstance(md, unzip, name)
        slave.instantiate()
        for vname, value in start_values.items():
            var = next(v for v in md.modelVariables if v.name == vname)
            slave.set_values(var.type, [var.valueReference], [value])
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        return slave

    def run(slave: SlaveInstance, first: int, count: int) -> list[list[float]]:
        step, get = slave.bind_do_step(), slave.bind_get(out_buf)
        rows = []
        for k in range(first, first + count):
            status = step(k * step_size, step_size)
            if status != 0:
                raise FmiCallError("fmi2DoStep", status)
            get()
            rows.append(list(out_buf.values))
        return rows

    try:
        reference = start("reference")
        ref_rows = run(reference, 0, steps)
        # Every variable is readable.
        for type_name in ("Real", "Integer", "Boolean"):
            for v in by_type.get(type_name, []):
                try:
                    reference.get_values(type_name, [v.valueReference])
                except FmiCallError as exc:
                    problems.append(f"{v.name} cannot be read: {exc}")
        # Inputs are settable while stepping; parameters before initialization (set in start()).
        for type_name in ("Real", "Integer", "Boolean"):
            for v in by_type.get(type_name, []):
                if v.causality == "input":
                    try:
                        reference.set_values(type_name, [v.valueReference], [_start_of(v)])
                    except FmiCallError as exc:
                        problems.append(f"input {v.name} cannot be set: {exc}")
        # Reset returns the instance to its just-instantiated state: the same run again.
        reference.terminate()
        reference.reset()
        for vname, value in start_values.items():
            var = next(v for v in md.modelVariables if v.name == vname)
            reference.set_values(var.type, [var.valueReference], [value])
        reference.setup_experiment(0.0, None)
        reference.enter_initialization_mode()
        reference.exit_initialization_mode()
        if run(reference, 0, steps) != ref_rows:
            problems.append("after fmi2Reset the same run gives a different trajectory")
        reference.terminate()
        reference.free()
        fresh = SlaveInstance(md, unzip, "parameters")
        fresh.instantiate()
        for type_name in ("Real", "Integer", "Boolean"):
            for v in by_type.get(type_name, []):
                if v.causality == "parameter" and v.variability != "constant" and v.name not in start_values:
                    try:
                        fresh.set_values(type_name, [v.valueReference], [_start_of(v)])
                    except FmiCallError as exc:
                        problems.append(f"parameter {v.name} cannot be set: {exc}")
        # Wrong calls that leave the instance usable: an error or discard status, then it goes on.
        if fresh.bind_do_step()(0.0, step_size) == 0:
            problems.append("fmi2DoStep before initialization returned OK")
        fresh.setup_experiment(0.0, None)
        fresh.enter_initialization_mode()
        fresh.exit_initialization_mode()
        if fresh.bind_do_step()(0.0, -step_size) == 0:
            problems.append("fmi2DoStep with a negative step returned OK")
        if fresh.bind_do_step()(0.0, step_size) != 0:
            problems.append("the instance could not step after a refused negative step")
        fresh.terminate()
        fresh.free()
        # Two instances are independent: interleaved stepping gives the solo trajectory.
        a, b = start("a"), start("b")
        half = steps // 2
        rows_a = run(a, 0, half)
        run(b, 0, steps)
        rows_a += run(a, half, steps - half)
        if rows_a != ref_rows:
            problems.append("two instances are not independent: interleaved stepping changed the trajectory")
        b.terminate()
        b.free()
        # FMU state round trip reproduces the continued trajectory exactly.
        if md.coSimulation.canGetAndSetFMUstate:
            a2 = start("state")
            run(a2, 0, half)
            state = a2.get_state()
            first = run(a2, half, steps - half)
            a2.set_state(state)
            again = run(a2, half, steps - half)
            if first != again:
                problems.append("get/set FMU state does not reproduce the continued trajectory")
            a2.free_state(state)
            a2.terminate()
            a2.free()
        a.terminate()
        a.free()
    except FmiCallError as exc:
        problems.append(f"call sequence failed: {exc}")
    return {"problems": problems}


WRONG_CALLS = ("get_unknown_vr", "set_output")


def _child_wrong_call(fmu: str, stop_time: float, step_size: float, start_values: dict[str, Any]) -> dict:
    """One wrong call that PythonFMU answers with fmi2Fatal. After fatal the FMI standard allows
    no further call, so the child reports the status and leaves without touching the FMU again."""
    import tempfile

    from fmpy import read_model_description

    from orchestrator.formats.ssp import safe_extract
    from orchestrator.slaves.fmi import Buffer, SlaveInstance

    which = start_values.pop("__wrong_call__")
    md = read_model_description(fmu)
    unzip = Path(tempfile.mkdtemp(prefix="cranesim_compliance_"))
    safe_extract(Path(fmu), unzip)
    slave = SlaveInstance(md, unzip, "wrong")
    slave.instantiate()
    slave.setup_experiment(0.0, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    outputs = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    if which == "get_unknown_vr":
        status = slave.bind_get(Buffer("Real", [max(v.valueReference for v in md.modelVariables) + 1000]))()
    elif outputs:
        status = slave.bind_set(Buffer("Real", [outputs[0].valueReference]))()
    else:
        status = 3
    problems = [] if status >= 3 else [f"{which} returned status {status}, not an error"]
    print(json.dumps({"problems": problems}), flush=True)
    end_process(0)


def _start_of(v) -> Any:
    if v.start is None:
        return 0
    if v.type == "Real":
        return float(v.start)
    if v.type == "Boolean":
        return 1 if str(v.start).lower() in ("true", "1") else 0
    return int(v.start)


if __name__ == "__main__":
    _mode, _fmu, _stop, _step, _starts = sys.argv[1:6]
    _runner = {"fmpy": _child_fmpy, "libcosim": _child_libcosim, "sequence": _child_sequence,
               "wrong": _child_wrong_call}[_mode]
    print(json.dumps(_runner(_fmu, float(_stop), float(_step), json.loads(_starts))), flush=True)
    end_process(0)  # the report is out: PythonFMU's exit-time clean-up is not what this checks
