"""Drives a system FMU the way a user's host does, in a fresh process (tests/test_system_fmu.py).

    python tests/system_fmu_child.py MODE FMU SPEC.json OUT.npz

SPEC: ``stop_time``, ``step`` (outer step, s), ``parameters`` {name: value}, ``timelines``
{input name: [[t, v], ...]} (sampled at each outer step's start, as a scenario timeline),
``outputs`` [names]. MODE:
  run    one fmpy FMU2Slave instance; OUT holds time and every output per outer step;
  state  runs to ``save_at``, saves the FMU state, runs on, restores, runs on again;
         OUT holds both passes after ``save_at`` (``first.*``, ``second.*``);
  two    two instances stepped in turn, the second with ``parameters_b``; OUT holds ``a.*``, ``b.*``;
  probe  calls doStep with the ``probe_steps`` [[t, h], ...] and records each status (the FMU's log
         goes to stdout);
  libcosim  the FMU in libcosimpy with TestJoystick (``joystick`` FMU, ``joystick_parameters``)
         connected to its command inputs; OUT holds the FMU's outputs per outer step.
"""

from __future__ import annotations

import bisect
import json
import sys
from pathlib import Path

import numpy as np


def value_at(points: list[list[float]], t: float) -> float:
    times = [p[0] for p in points]
    values = [p[1] for p in points]
    i = bisect.bisect_right(times, t)
    if i == 0:
        return values[0]
    if i >= len(times):
        return values[-1]
    t0, t1, v0, v1 = times[i - 1], times[i], values[i - 1], values[i]
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0) if t1 > t0 else v1


class Driver:
    def __init__(self, fmu: str, name: str, log: list[str]) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(fmu)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(fmu),
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.slave.instantiate(loggingOn=True)
        self.log = log

    def set(self, name: str, value: float) -> None:
        var = self.vars[name]
        if var.type == "Real":
            self.slave.setReal([var.valueReference], [float(value)])
        elif var.type == "Integer":
            self.slave.setInteger([var.valueReference], [int(round(value))])
        else:
            self.slave.setBoolean([var.valueReference], [bool(value)])

    def get(self, name: str) -> float:
        var = self.vars[name]
        getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                  "Boolean": self.slave.getBoolean}[var.type]
        return float(getter([var.valueReference])[0])

    def start(self, parameters: dict[str, float], start_inputs: dict[str, float]) -> None:
        self.slave.setupExperiment(startTime=0.0)
        for name, value in parameters.items():
            self.set(name, value)
        for name, value in start_inputs.items():
            self.set(name, value)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()


def _run(driver: Driver, spec: dict, t0: float, t1: float, record: dict[str, list]) -> None:
    h = spec["step"]
    n0, n1 = round(t0 / h), round(t1 / h)
    # the host's clock reads as cranesim's and libcosim's, integer nanoseconds / 1e9: the
    # timelines are sampled at the same doubles as in the reference run (n * 0.01 is an ulp off
    # for some n, which the stiff hydraulics turn into 1e-6)
    h_ns = round(h * 1e9)
    for n in range(n0, n1):
        t = n * h_ns / 1e9
        for name, points in spec.get("timelines", {}).items():
            driver.set(name, value_at(points, t))
        driver.slave.doStep(currentCommunicationPoint=t, communicationStepSize=(n + 1) * h_ns / 1e9 - t)
        record.setdefault("time", []).append((n + 1) * h_ns / 1e9)
        for name in spec["outputs"]:
            record.setdefault(name, []).append(driver.get(name))


def _start_inputs(spec: dict) -> dict[str, float]:
    return {name: value_at(points, 0.0) for name, points in spec.get("timelines", {}).items()}


def main(mode: str, fmu: str, spec_path: str, out: str) -> None:
    spec = json.loads(Path(spec_path).read_text())
    arrays: dict[str, np.ndarray] = {}
    log: list[str] = []
    if mode == "run":
        driver = Driver(fmu, "crane", log)
        driver.start(spec.get("parameters", {}), _start_inputs(spec))
        record: dict[str, list] = {}
        _run(driver, spec, 0.0, spec["stop_time"], record)
        arrays = {k: np.array(v) for k, v in record.items()}
        driver.slave.terminate()
        driver.slave.freeInstance()
    elif mode == "state":
        driver = Driver(fmu, "crane", log)
        driver.start(spec.get("parameters", {}), _start_inputs(spec))
        _run(driver, spec, 0.0, spec["save_at"], {})
        state = driver.slave.getFMUstate()
        first: dict[str, list] = {}
        _run(driver, spec, spec["save_at"], spec["stop_time"], first)
        driver.slave.setFMUstate(state)
        second: dict[str, list] = {}
        _run(driver, spec, spec["save_at"], spec["stop_time"], second)
        driver.slave.freeFMUstate(state)
        arrays = {**{f"first.{k}": np.array(v) for k, v in first.items()},
                  **{f"second.{k}": np.array(v) for k, v in second.items()}}
    elif mode == "two":
        a, b = Driver(fmu, "crane_a", log), Driver(fmu, "crane_b", log)
        a.start(spec.get("parameters", {}), _start_inputs(spec))
        b.start(spec["parameters_b"], _start_inputs(spec))
        rec_a: dict[str, list] = {}
        rec_b: dict[str, list] = {}
        h = spec["step"]
        for n in range(round(spec["stop_time"] / h)):
            _run(a, spec, n * h, (n + 1) * h, rec_a)
            _run(b, spec, n * h, (n + 1) * h, rec_b)
        arrays = {**{f"a.{k}": np.array(v) for k, v in rec_a.items()},
                  **{f"b.{k}": np.array(v) for k, v in rec_b.items()}}
    elif mode == "probe":
        from fmpy.fmi1 import FMICallException

        # fmpy's default logger prints the FMU's messages to stdout, which the test reads
        driver = Driver(fmu, "probe", log)
        driver.start(spec.get("parameters", {}), {})
        statuses = []
        for t, h in spec["probe_steps"]:
            try:
                driver.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                statuses.append(0)
            except FMICallException as exc:
                statuses.append(exc.status)
        arrays = {"status": np.array(statuses)}
    elif mode == "libcosim":
        arrays = _libcosim(fmu, spec)
    np.savez(out, **arrays)


def _libcosim(fmu: str, spec: dict) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    step_ns = int(round(spec["step"] * 1e9))
    execution = CosimExecution.from_step_size(step_size=step_ns)
    stick = execution.add_local_slave(CosimLocalSlave(fmu_path=spec["joystick"], instance_name="joystick"))
    crane = execution.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="crane"))
    refs = {}
    for index in (stick, crane):
        for v in execution.slave_variables(index):
            refs[(index, v.name.decode())] = v.reference
    for name, value in spec["joystick_parameters"].items():
        execution.real_initial_value(stick, refs[(stick, name)], float(value))
    for name, value in spec.get("parameters", {}).items():
        execution.real_initial_value(crane, refs[(crane, name)], float(value))
    for stick_output, crane_input in spec["connections"]:
        execution.connect_real_variables(stick, refs[(stick, stick_output)], crane, refs[(crane, crane_input)])
    observer = CosimObserver.create_time_series(buffer_size=1_000_000)
    execution.add_observer(observer)
    for name in spec["outputs"]:
        observer.start_time_series(crane, refs[(crane, name)], CosimVariableType.REAL)
    if not execution.simulate_until(int(round(spec["stop_time"] * 1e9))):
        raise SystemExit("libcosim simulate_until returned False")
    arrays = {}
    for name in spec["outputs"]:
        times, _steps, values = observer.time_series_real_samples(crane, refs[(crane, name)], from_step=0,
                                                                  sample_count=1_000_000)
        arrays[name] = np.array(values)
        arrays["time"] = np.array(times, dtype=float) * 1e-9
    return arrays


if __name__ == "__main__":
    main(*sys.argv[1:5])
    # ``orchestrator`` in sys.modules may be the FMU's own copy, imported from its resources (which
    # the host has removed by now): load the helper from this checkout by its path instead.
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "cranesim_end_process", Path(__file__).resolve().parents[1] / "orchestrator" / "slaves" / "process.py")
    process = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(process)
    process.end_process(0)  # PythonFMU's exit-time clean-up may abort the process after the work is saved
