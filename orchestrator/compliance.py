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

_REPO_ROOT = Path(__file__).resolve().parent.parent


def _run_child(mode: str, fmu: Path, stop_time: float, step_size: float,
               start_values: dict[str, Any], timeout: float) -> tuple[int, str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(_REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    args = [sys.executable, "-m", "orchestrator.compliance", mode, str(fmu), repr(stop_time), repr(step_size),
            json.dumps(start_values)]
    try:
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "", f"timed out after {timeout} s"
    return proc.returncode, proc.stdout, proc.stderr


def check_fmu(fmu: str | Path, stop_time: float = 1.0, step_size: float = 0.01,
              start_values: dict[str, Any] | None = None, timeout: float = 300.0) -> list[str]:
    """Problems found with an FMU; an empty list means it is compliant.

    Checks: ``fmpy.validation.validate_fmu``; a run to ``stop_time`` with fmpy in a fresh
    process, every output finite; a run in libcosim (libcosimpy) in a fresh process.
    """
    from fmpy.validation import validate_fmu

    fmu = Path(fmu)
    problems = [f"validate_fmu: {p}" for p in validate_fmu(str(fmu))]
    for mode in ("fmpy", "libcosim"):
        code, out, err = _run_child(mode, fmu, stop_time, step_size, start_values or {}, timeout)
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


if __name__ == "__main__":
    _mode, _fmu, _stop, _step, _starts = sys.argv[1:6]
    _runner = {"fmpy": _child_fmpy, "libcosim": _child_libcosim}[_mode]
    print(json.dumps(_runner(_fmu, float(_stop), float(_step), json.loads(_starts))))
