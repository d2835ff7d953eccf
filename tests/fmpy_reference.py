"""A plain fmpy loop over FMI 2.0 co-simulation FMUs: the reference a system run is checked
against where libcosim cannot be (libcosim itself gives NaN), and a second opinion where it can.

libcosim's fixed-step rules, written out without any of the master's machinery: start values
set before and again in initialization mode; each unit steps every ``decimation`` base steps; an
output passes to an input when both units have completed a step (the lcm of their decimations);
a row at base step k holds each unit's values from its last step completed at or before k.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


@dataclass
class RefUnit:
    name: str
    fmu: Path
    decimation: int = 1
    start: dict[str, float | int | bool | str] = field(default_factory=dict)


def plain_loop(units: list[RefUnit], connections: list[tuple[str, str, str, str]], base_step: float,
               stop_time: float, start_time: float = 0.0, nanosecond_clock: bool = True) -> dict[str, np.ndarray]:
    """Every Real output of every unit at every base step (``time`` included).

    ``nanosecond_clock`` computes communication points as libcosim does, from integer
    nanoseconds (k * 1e-4 and k * 100000 / 1e9 differ in the last bit, and a chaotic model
    such as the 20-sim crane makes that visible after a second)."""
    tmp = Path(tempfile.mkdtemp(prefix="cranesim_ref_"))
    try:
        slaves, md_of, vr_of = {}, {}, {}
        for u in units:
            md = read_model_description(str(u.fmu))
            folder = extract(str(u.fmu), unzipdir=str(tmp / u.name))
            s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=u.name)
            s.instantiate()
            slaves[u.name], md_of[u.name] = s, md
            vr_of[u.name] = {v.name: v for v in md.modelVariables}

        def set_start(u: RefUnit) -> None:
            for name, value in u.start.items():
                v = vr_of[u.name][name]
                setter = {"Real": slaves[u.name].setReal, "Integer": slaves[u.name].setInteger,
                          "Boolean": slaves[u.name].setBoolean, "String": slaves[u.name].setString}[v.type]
                setter([v.valueReference], [value])

        for u in units:
            set_start(u)
        base_ns = round(base_step * 1e9)
        start_ns = round(start_time * 1e9)

        def clock(k: int) -> float:
            return (start_ns + k * base_ns) / 1e9 if nanosecond_clock else start_time + k * base_step

        for u in units:
            slaves[u.name].setupExperiment(startTime=clock(0))
            slaves[u.name].enterInitializationMode()
            set_start(u)
        outputs = {u.name: [v for v in md_of[u.name].modelVariables if v.causality == "output" and v.type == "Real"]
                   for u in units}
        by_name = {u.name: u for u in units}
        links = [(a, vr_of[a][av].valueReference, b, vr_of[b][bv].valueReference,
                  math.lcm(by_name[a].decimation, by_name[b].decimation)) for a, av, b, bv in connections]

        def transfer(k: int) -> None:
            for a, avr, b, bvr, period in links:
                if k % period == 0:
                    slaves[b].setReal([bvr], slaves[a].getReal([avr]))

        transfer(0)
        for u in units:
            slaves[u.name].exitInitializationMode()
        transfer(0)
        n = int(round((stop_time - start_time) / base_step))
        names = [f"{u.name}.{v.name}" for u in units for v in outputs[u.name]]
        rows = np.empty((n + 1, len(names)))
        latest = {u.name: slaves[u.name].getReal([v.valueReference for v in outputs[u.name]]) for u in units}

        def row(k: int) -> None:
            rows[k] = [x for u in units for x in latest[u.name]]

        row(0)
        for k in range(n):
            for u in units:
                if k % u.decimation == 0:
                    # libcosim's step is the difference of the two clock readings
                    h = clock(k + u.decimation) - clock(k) if nanosecond_clock else u.decimation * base_step
                    slaves[u.name].doStep(currentCommunicationPoint=clock(k), communicationStepSize=h)
            for u in units:
                if (k + 1) % u.decimation == 0:
                    latest[u.name] = slaves[u.name].getReal([v.valueReference for v in outputs[u.name]])
            transfer(k + 1)
            row(k + 1)
        for s in slaves.values():
            s.terminate()
            s.freeInstance()
        out = {name: rows[:, i] for i, name in enumerate(names)}
        out["time"] = np.array([clock(k) for k in range(n + 1)])
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
