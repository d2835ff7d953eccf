"""Run a system in libcosim (libcosimpy), the reference this master is checked against.

Runs in a child process: libcosim loads the same PythonFMU FMUs into its own interpreter
state, and a crash there must not take the caller down.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

_REPO_ROOT = Path(__file__).resolve().parents[2]


def run_libcosim(ssp_path: str | Path, stop_time: float, variables: list[str] | None = None,
                 timeout: float = 600.0, scenario: str | Path | None = None,
                 every_step: bool = False) -> dict[str, np.ndarray]:
    """Time series of ``instance.variable`` (all Real outputs when None) from a libcosim run.

    Returns arrays by name, ``time`` included, and ``__wall_s`` (simulate_until's wall time).
    With ``every_step`` the run goes one base step at a time and each variable is read from a
    last-value observer after every step (the value of its unit's last completed step, the
    reading a results row must match), with ``<name>.__time`` the execution's time.
    """
    with tempfile.TemporaryDirectory(prefix="cranesim_libcosim_") as tmp:
        out = Path(tmp) / "series.npz"
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(_REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        args = [str(ssp_path), repr(stop_time), json.dumps(variables), str(out), str(scenario or ""),
                "1" if every_step else ""]
        proc = subprocess.run([sys.executable, "-m", "orchestrator.verify.libcosim_runner", *args], capture_output=True,
                              text=True, env=env, timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"libcosim run failed (exit {proc.returncode}): {proc.stderr[-3000:]}")
        with np.load(out) as data:
            return {k: data[k] for k in data.files}


def _child(ssp_path: str, stop_time: float, variables: list[str] | None, out: str, scenario: str = "",
           every_step: bool = False) -> None:
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    path = Path(ssp_path)
    if path.suffix == ".xml":
        execution = CosimExecution.from_osp_config_file(str(path))
    else:
        execution = CosimExecution.from_ssp_file(str(path.parent if path.suffix == ".ssd" else path))
    observer = CosimObserver.create_time_series(buffer_size=2_000_000)
    execution.add_observer(observer)
    if scenario:
        from libcosimpy.CosimManipulator import CosimManipulator

        manipulator = CosimManipulator.create_scenario_manager()
        execution.add_manipulator(manipulator)
        if not execution.load_scenario(manipulator, scenario):
            raise SystemExit(f"libcosim could not load the scenario {scenario}")
    wanted = set(variables) if variables is not None else None
    series: list[tuple[str, int, int]] = []
    for info in execution.slave_infos():
        name = info.name.decode()
        for v in execution.slave_variables(info.index):
            vname = v.name.decode()
            full = f"{name}.{vname}"
            if v.type != CosimVariableType.REAL.value:
                continue
            if (wanted is None and v.causality == CosimVariableCausality.OUTPUT.value) or (wanted is not None
                                                                                  and full in wanted):
                observer.start_time_series(info.index, v.reference, CosimVariableType.REAL)
                series.append((full, info.index, v.reference))
    if every_step:
        _every_step(execution, series, stop_time, out)
        return
    started = time.perf_counter()
    if not execution.simulate_until(int(round(stop_time * 1e9))):
        raise SystemExit("simulate_until returned False")
    wall = time.perf_counter() - started
    arrays: dict[str, np.ndarray] = {"__wall_s": np.array(wall)}
    for full, index, ref in series:
        times, _steps, values = observer.time_series_real_samples(index, ref, from_step=0, sample_count=2_000_000)
        arrays[full] = np.array(values)
        arrays[f"{full}.__time"] = np.array(times, dtype=float) * 1e-9
    np.savez(out, **arrays)


def _every_step(execution, series: list[tuple[str, int, int]], stop_time: float, out: str) -> None:
    from libcosimpy.CosimObserver import CosimObserver

    last = CosimObserver.create_last_value()
    execution.add_observer(last)
    stop_ns = int(round(stop_time * 1e9))
    times: list[int] = []
    rows: list[list[float]] = []
    by_slave: dict[int, list[int]] = {}
    for _full, index, ref in series:
        by_slave.setdefault(index, []).append(ref)
    started = time.perf_counter()
    while execution.status().current_time < stop_ns:
        if not execution.step():
            raise SystemExit(f"step failed at {execution.status().current_time} ns")
        values = {index: dict(zip(refs, last.last_real_values(index, refs), strict=True))
                  for index, refs in by_slave.items()}
        rows.append([values[index][ref] for _full, index, ref in series])
        times.append(execution.status().current_time)
    wall = time.perf_counter() - started
    data = np.array(rows, dtype=float).reshape(-1, len(series))
    arrays: dict[str, np.ndarray] = {"__wall_s": np.array(wall)}
    t = np.array(times, dtype=float) * 1e-9
    for i, (full, _index, _ref) in enumerate(series):
        arrays[full] = data[:, i]
        arrays[f"{full}.__time"] = t
    np.savez(out, **arrays)


def compare_with_libcosim(ours: dict[str, np.ndarray], theirs: dict[str, np.ndarray]) -> dict[str, float]:
    """Worst relative difference per variable, matched at common sample times.

    The difference is scaled by the variable's range (a signal that crosses zero has no
    meaningful pointwise relative error).
    """
    worst: dict[str, float] = {}
    for name, values in theirs.items():
        if name.startswith("__") or name.endswith(".__time") or name not in ours:
            continue
        t_theirs = theirs[f"{name}.__time"]
        t_ours = ours["time"]
        idx = np.searchsorted(t_ours, t_theirs - 1e-9)
        idx = np.clip(idx, 0, len(t_ours) - 1)
        matched = np.abs(t_ours[idx] - t_theirs) < 1e-9
        if not matched.any():
            continue
        a, b = ours[name][idx[matched]], values[matched]
        scale = max(float(np.max(np.abs(b))), 1e-300)
        worst[name] = float(np.max(np.abs(a - b)) / scale)
    return worst


if __name__ == "__main__":
    _scenario = sys.argv[5] if len(sys.argv) > 5 else ""
    _child(sys.argv[1], float(sys.argv[2]), json.loads(sys.argv[3]), sys.argv[4], _scenario,
           len(sys.argv) > 6 and sys.argv[6] == "1")
    from orchestrator.slaves.process import end_process

    end_process(0)  # the series is saved
