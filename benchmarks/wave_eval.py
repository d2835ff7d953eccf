"""Cost of one ShipMotion evaluation (issue 4: at most 20 us with 200 wave components).

Run: ``python benchmarks/wave_eval.py [--components 200] [--evals 20000] [--no-fmu]``

Prints microseconds per call, best and median of several repeats (best is the figure to
compare: it is the least disturbed by other work on a shared machine):

* ``motion``: the model's evaluation at t (cos/sin of every component, one matrix-vector
  product, ramp), the figure the 20 us target is about;
* ``advance``: one model step with the ideal MRU (motion + MRU outputs), and with the
  double-integration MRU;
* ``slave.do_step``: the FMU slave's Python side (step + publishing 31 outputs);
* ``FMU doStep``: the built FMU through fmpy's ctypes wrapper, in this process.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from units.wave.model import MOTION_ROWS, SEA_JONSWAP, SeaParameters, ShipMotionModel, ShipMotionParameters
from units.wave.mru import MruParameters


def per_call_us(make_loop: Callable[[int], Callable[[], None]], evals: int,
                repeats: int = 7) -> tuple[float, float]:
    """(best, median) microseconds per call of a loop of ``evals`` calls."""
    times = []
    for _ in range(repeats):
        loop = make_loop(evals)
        start = time.perf_counter()
        loop()
        times.append((time.perf_counter() - start) / evals * 1e6)
    return min(times), statistics.median(times)


def _params(n: int, mru_kind: int = 0) -> ShipMotionParameters:
    return ShipMotionParameters(sea=SeaParameters(kind=SEA_JONSWAP, n_components=n),
                                mru=MruParameters(kind=mru_kind))


def bench_motion(n: int, evals: int) -> tuple[float, float]:
    model = ShipMotionModel(_params(n))
    import numpy as np

    out = np.empty(len(MOTION_ROWS))

    def make(count: int) -> Callable[[], None]:
        def loop() -> None:
            for i in range(count):
                model.motion(100.0 + i * 0.01, out)
        return loop
    return per_call_us(make, evals)


def bench_advance(n: int, evals: int, mru_kind: int) -> tuple[float, float]:
    model = ShipMotionModel(_params(n, mru_kind))

    def make(count: int) -> Callable[[], None]:
        data = model.make_data(0.0)

        def loop() -> None:
            for i in range(1, count + 1):
                model.advance(data, i * 0.01)
        return loop
    return per_call_us(make, evals)


def bench_slave(n: int, evals: int) -> tuple[float, float]:
    from units.wave.cranesim_ship_motion import ShipMotion

    def make(count: int) -> Callable[[], None]:
        slave = ShipMotion(instance_name="bench")
        slave.sea_kind, slave.sea_n_components = SEA_JONSWAP, n
        slave.exit_initialization_mode()

        def loop() -> None:
            for i in range(count):
                slave.do_step(i * 0.01, 0.01)
        return loop
    return per_call_us(make, evals)


def bench_fmu(n: int, evals: int) -> tuple[float, float]:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from orchestrator.crane.build import ensure_fmu

    path = str(ensure_fmu("ShipMotion"))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(path)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    slave.setInteger([vr["sea.kind"], vr["sea.n_components"]], [SEA_JONSWAP, n])
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    clock = [0.0]

    def make(count: int) -> Callable[[], None]:
        def loop() -> None:
            t = clock[0]
            for _ in range(count):
                slave.doStep(t, 0.01)
                t += 0.01
            clock[0] = t
        return loop
    try:
        return per_call_us(make, evals)
    finally:
        slave.terminate()
        slave.freeInstance()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--components", type=int, default=200)
    parser.add_argument("--evals", type=int, default=20000)
    parser.add_argument("--no-fmu", action="store_true", help="skip building and timing the FMU")
    args = parser.parse_args()
    n, evals = args.components, args.evals
    print(f"ShipMotion evaluation cost, {n} wave components, {evals} calls x 7 repeats, "
          f"Python {sys.version.split()[0]}, pid {os.getpid()}")
    rows = [("motion (model, at t)", bench_motion(n, evals)),
            ("advance, ideal MRU", bench_advance(n, evals, 0)),
            ("advance, double-integration MRU", bench_advance(n, evals, 1)),
            ("slave.do_step (in-process)", bench_slave(n, evals))]
    if not args.no_fmu:
        rows.append(("FMU doStep via fmpy", bench_fmu(n, evals)))
    for label, (best, median) in rows:
        print(f"  {label:34s} best {best:7.2f} us   median {median:7.2f} us")
    best_motion = rows[0][1][0]
    print(f"target 20 us per evaluation: {'met' if best_motion <= 20.0 else 'NOT met'} "
          f"(motion best {best_motion:.2f} us)")


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
