"""PythonFMU's own per-call floor: a trivial unit with given variable counts, called through
PythonFMU's C wrapper the way the master calls a unit (one batched fmi2SetReal, fmi2DoStep,
one batched fmi2GetReal, on preallocated buffers through ``orchestrator.slaves.fmi``).

A trivial unit's step does nothing, so what it costs per step is the price of the FMI layer
alone: the C wrapper building Python lists of value references and values, taking the GIL,
calling the slave's ``set_real``/``do_step``/``get_real`` and converting what comes back. Two
kinds, built from generated scripts into the FMU cache (the scripts are deterministic, so
they are built once per variable count):

* ``cranesim``: derives from :class:`units.common.fmu_base.CranesimSlave` (the project's
  ``get_real``/``set_real`` and ``do_step`` guard), the floor every project unit sits on;
* ``pythonfmu``: a bare ``pythonfmu.Fmi2Slave`` with PythonFMU's own getters and setters.

Used by ``benchmarks/unit_calls.py`` (beside each unit) and ``benchmarks/system.py`` (the
hydraulic units' "compute off the critical path" figure).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from orchestrator.model.system import LoadedSystem

REPO = Path(__file__).resolve().parent.parent
H = 0.001

_CRANESIM = '''"""Trivial unit: {n_in} Real inputs, {n_out} Real outputs, a step that does nothing."""
from units.common.fmu_base import CranesimSlave


class {cls}(CranesimSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range({n_in}):
            self.declare(f"u{{i}}", "input", 0.0)
        for i in range({n_out}):
            self.declare(f"y{{i}}", "output", 0.0)

    def step(self, current_time, step_size):
        return True
'''

_PYTHONFMU = '''"""Trivial bare PythonFMU unit: {n_in} Real inputs, {n_out} Real outputs, a step that does nothing."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class {cls}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range({n_in}):
            setattr(self, f"u{{i}}", 0.0)
            self.register_variable(Real(f"u{{i}}", causality=Fmi2Causality.input))
        for i in range({n_out}):
            setattr(self, f"y{{i}}", 0.0)
            self.register_variable(Real(f"y{{i}}", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''


def floor_fmu(n_in: int, n_out: int, kind: str = "cranesim") -> Path:
    """The trivial unit's FMU for these counts (built into the FMU cache on first use)."""
    from orchestrator.crane.build import ensure_fmu_for_script

    template = {"cranesim": _CRANESIM, "pythonfmu": _PYTHONFMU}[kind]
    # PythonFMU units loaded in one process share sys.modules: one module name per kind and count
    module = f"cranesim_floor_{kind}_{n_in}_{n_out}"
    cls = f"Floor{kind.capitalize()}{n_in}x{n_out}"
    with tempfile.TemporaryDirectory(prefix="cranesim_floor_") as tmp:
        script = Path(tmp) / f"{module}.py"
        script.write_text(template.format(n_in=n_in, n_out=n_out, cls=cls), encoding="utf-8")
        return ensure_fmu_for_script(script)


def fmu_call_costs(fmu: Path, inputs: list[str], outputs: list[str], steps: int,
                   warmup: int = 200) -> dict[str, float]:
    """Microseconds per call of one batched set of ``inputs``, doStep and one batched get of
    ``outputs`` (Real variables by name), each between two clock readings, as the master times
    a unit; the clock's own cost is subtracted. The inputs are sent their start values."""
    from fmpy import extract, read_model_description

    from orchestrator.slaves.fmi import Buffer, SlaveInstance

    md = read_model_description(str(fmu), validate=False)
    by_name = {v.name: v for v in md.modelVariables}
    folder = Path(extract(str(fmu)))
    slave = SlaveInstance(md, folder, "floor")
    try:
        slave.instantiate()
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        ins = Buffer("Real", [by_name[n].valueReference for n in inputs])
        for i, name in enumerate(inputs):
            ins.values[i] = float(by_name[name].start or 0.0)
        outs = Buffer("Real", [by_name[n].valueReference for n in outputs])
        put, step, fetch = slave.bind_set(ins), slave.bind_do_step(), slave.bind_get(outs)
        perf = time.perf_counter
        clock = min(_clock_pair(perf) for _ in range(5))
        spent = [0.0, 0.0, 0.0]
        for k in range(warmup + steps):
            t0 = perf()
            status = put()
            t1 = perf()
            status |= step(k * H, H)
            t2 = perf()
            status |= fetch()
            t3 = perf()
            if status > 1:
                raise RuntimeError(f"{fmu.name}: an FMI call failed: {slave.last_error_message()}")
            if k >= warmup:
                spent[0] += t1 - t0
                spent[1] += t2 - t1
                spent[2] += t3 - t2
        slave.terminate()
    finally:
        slave.free()
        shutil.rmtree(folder, ignore_errors=True)
    s, d, g = (1e6 * (x / steps - clock) for x in spent)
    return {"set_us": s, "do_step_us": d, "get_us": g, "total_us": s + d + g}


def floor_costs(n_in: int, n_out: int, steps: int = 5000, kind: str = "cranesim") -> dict[str, float]:
    """The trivial unit's per-call costs for these counts (see :func:`fmu_call_costs`)."""
    return fmu_call_costs(floor_fmu(n_in, n_out, kind), [f"u{i}" for i in range(n_in)],
                          [f"y{i}" for i in range(n_out)], steps)


def _clock_pair(perf) -> float:
    """Seconds two back-to-back clock readings add to a timed window."""
    n = 2000
    t0 = perf()
    for _ in range(n):
        perf()
    return (perf() - t0) / n


def connected_counts(system: LoadedSystem) -> dict[str, tuple[int, int]]:
    """Per unit: how many distinct Real inputs the system's connections feed and how many of its
    Real outputs they read (what the master moves per step in a run that records nothing)."""
    ins: dict[str, set[str]] = {name: set() for name in system.units}
    outs: dict[str, set[str]] = {name: set() for name in system.units}
    for c in system.connections:
        if system.units[c.target].variables[c.target_variable].type_name == "Real":
            ins[c.target].add(c.target_variable)
        if system.units[c.source].variables[c.source_variable].type_name == "Real":
            outs[c.source].add(c.source_variable)
    return {name: (len(ins[name]), len(outs[name])) for name in system.units}
