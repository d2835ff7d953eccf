"""Cost of one 1 ms step of CraneHydraulics and WinchHydraulics (issue 6: CraneHydraulics at
most 200 us per 1 ms step).

Run: ``python benchmarks/hydraulics_step.py [--seconds 3] [--repeats 3] [--no-fmu] [--kernels c,python]``

Every figure is printed for both circuit kernels side by side (issue 20): ``python`` (the
generated Python under scipy VODE, the reference) and ``c`` (the generated C with its
Rodas3 integrator, one call per step), with the speed-up python / c. The repeats alternate
the kernels, so a change in the machine's load hits both alike.

Each scenario closes the loop with simple loads, co-simulated as the master does (the
efforts of the last step held over the next): per actuator the equivalent mass the
multibody unit presents at the default attitude (boom cylinder 1.5e6 kg, jib cylinder
1.6e5 kg, slew 2.4e6 kg.m2: ``units.hydraulics.ideal``) and the static load of the
default crane with its 10 t payload. Demands ramp at the controller's rates (0.5 s to
full), as ``CraneController`` would give them. The loads' Python is outside the timed part.

* ``hold``: no demand, the crane holding its payload (valves closed);
* ``lift``: boom and jib extending 0.1 m/s, slew 0.1 rad/s (1290 L/min demanded from the
  900 L/min pump: the pump saturates and the boom, the highest load, slows);
* ``lower``: the same retracting (overrunning boom and jib: meter-out control);
* ``stall``: boom at its end stop with full demand (pressure at the 350 bar relief);
* ``winch``: WinchHydraulics hoisting 10 t at 2 m/s, then paying out 1 m/s, then holding.

Figures, microseconds per 1 ms step, best and median of the repeats on the wall clock and
this thread's CPU clock (best is the least disturbed on a shared machine):

* ``model.step``: the plain-Python model (valve driver, integrator, outputs);
* ``kernel``: the integrator's part of it alone (``stepper.advance_list``: for ``c`` the one
  ctypes call that advances the circuit by 1 ms);
* ``FMU``: the built FMU in this process through the master's raw FMI path
  (``orchestrator.slaves.fmi``): one batched fmi2SetReal of the inputs, fmi2DoStep, one batched
  fmi2GetReal of the real outputs; the figure the 200 us target is about.

Also printed: integrator right-hand-side evaluations and Jacobians per step, which do not
depend on the machine's load (the C kernel's Jacobians are analytic, VODE's finite differences).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from units.hydraulics.crane_circuit import (
    DEFAULT_BOOM_FORCE0,
    DEFAULT_JIB_FORCE0,
    CraneHydraulicsModel,
    CraneHydraulicsParams,
    CraneInputs,
)
from units.hydraulics.winch_circuit import (
    WinchHydraulicsModel,
    WinchHydraulicsParams,
    WinchInputs,
)

DT = 0.001
MASSES = (1.5e6, 1.6e5, 2.4e6)
LOADS = (DEFAULT_BOOM_FORCE0, DEFAULT_JIB_FORCE0, 0.0)
STROKES = (2.396, 1.473)  # the default attitude (boom 45 deg, jib -60 deg)
BOOM_STROKE = 3.0


class Clock:
    def __init__(self) -> None:
        self.wall = self.cpu = 0.0

    def start(self) -> None:
        self._w, self._c = time.perf_counter(), time.thread_time()

    def stop(self) -> None:
        self.wall += time.perf_counter() - self._w
        self.cpu += time.thread_time() - self._c


def ramp(t: float, value: float, t0: float = 0.2, rise: float = 0.5) -> float:
    return value * min(max((t - t0) / rise, 0.0), 1.0)


SCENARIOS: dict[str, tuple[Callable[[float], tuple[float, float, float]], tuple[float, float], bool]] = {
    "hold": (lambda t: (0.0, 0.0, 0.0), STROKES, False),
    "lift": (lambda t: (ramp(t, 0.1), ramp(t, 0.1), ramp(t, 0.1)), STROKES, False),
    "lower": (lambda t: (ramp(t, -0.1), ramp(t, -0.1), ramp(t, -0.1)), STROKES, False),
    "stall": (lambda t: (ramp(t, 0.3), 0.0, 0.0), (BOOM_STROKE, STROKES[1]), True),
}


class Plant:
    """The three loads: velocity from the held efforts (the boom pinned when stalled)."""

    def __init__(self, strokes: tuple[float, float], stalled: bool) -> None:
        self.x = [strokes[0], strokes[1], 0.0]
        self.v = [0.0, 0.0, 0.0]
        self.stalled = stalled

    def step(self, efforts: tuple[float, float, float]) -> None:
        for i in range(3):
            if i == 0 and self.stalled:
                self.v[0] = 0.0
                continue
            self.v[i] += (efforts[i] - LOADS[i]) / MASSES[i] * DT
            self.x[i] += self.v[i] * DT


class TimedStepper:
    """Wraps a model's stepper to time its ``advance_list`` (the kernel's share of a step)."""

    def __init__(self, inner: object, clock: Clock) -> None:
        self.inner = inner
        self.clock = clock

    def advance_list(self, h: float, u: list[float]) -> list[float]:
        self.clock.start()
        y = self.inner.advance_list(h, u)  # type: ignore[attr-defined]
        self.clock.stop()
        return y

    def __getattr__(self, name: str) -> object:
        return getattr(self.inner, name)


def crane_model(name: str, seconds: float, kernel: str) -> tuple[float, float, float, float, float]:
    refs, strokes, stalled = SCENARIOS[name]
    model = CraneHydraulicsModel(CraneHydraulicsParams(kernel=kernel))
    plant = Plant(strokes, stalled)
    st = model.make_state(CraneInputs(boom_cyl_stroke=strokes[0], jib_cyl_stroke=strokes[1]))
    inner = Clock()
    st.stepper = TimedStepper(st.stepper, inner)  # type: ignore[assignment]
    clock = Clock()
    steps = int(round(seconds / DT))
    for k in range(steps):
        b, j, s = refs(k * DT)
        inp = CraneInputs(s, b, j, plant.v[2], plant.x[0], plant.v[0], plant.x[1], plant.v[1])
        clock.start()
        o = model.step(st, inp, DT)
        clock.stop()
        plant.step((o.boom_cyl_force, o.jib_cyl_force, o.slew_torque))
    stats = st.stepper.stats()
    return (clock.wall / steps * 1e6, clock.cpu / steps * 1e6, stats["rhs_evals"] / steps,
            stats["jacobians"] / steps, inner.wall / steps * 1e6)


def crane_fmu(name: str, seconds: float, kernel: str) -> tuple[float, float]:
    from fmpy import extract, read_model_description

    from orchestrator.crane.build import ensure_fmu
    from orchestrator.slaves.fmi import Buffer, SlaveInstance

    refs, strokes, stalled = SCENARIOS[name]
    path = ensure_fmu("CraneHydraulics")
    md = read_model_description(str(path))
    vr = {var.name: var.valueReference for var in md.modelVariables}
    slave = SlaveInstance(md, Path(extract(str(path))), "hydraulics")
    names = ("slew.rate_ref", "boom_cyl.velocity_ref", "jib_cyl.velocity_ref", "slew.rate", "boom_cyl.stroke",
             "boom_cyl.velocity", "jib_cyl.stroke", "jib_cyl.velocity")
    try:
        slave.instantiate()
        slave.set_values("Real", [vr["boom_cyl.stroke"], vr["jib_cyl.stroke"]], list(strokes))
        slave.set_string([vr["solver.kernel"]], [kernel])
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        inputs = Buffer("Real", [vr[n] for n in names])
        real_outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        outputs = Buffer("Real", real_outputs)
        idx = {n: real_outputs.index(vr[n]) for n in ("boom_cyl.force", "jib_cyl.force", "slew.torque")}
        set_inputs, get_outputs, do_step = slave.bind_set(inputs), slave.bind_get(outputs), slave.bind_do_step()
        get_outputs()
        plant = Plant(strokes, stalled)
        clock = Clock()
        steps = int(round(seconds / DT))
        for k in range(steps):
            b, j, s = refs(k * DT)
            values = (s, b, j, plant.v[2], plant.x[0], plant.v[0], plant.x[1], plant.v[1])
            for i, value in enumerate(values):
                inputs.values[i] = value
            efforts = (outputs.values[idx["boom_cyl.force"]], outputs.values[idx["jib_cyl.force"]],
                       outputs.values[idx["slew.torque"]])
            clock.start()
            set_inputs()
            status = do_step(k * DT, DT)
            get_outputs()
            clock.stop()
            assert status == 0, f"fmi2DoStep returned {status}"
            plant.step(efforts)
        return clock.wall / steps * 1e6, clock.cpu / steps * 1e6
    finally:
        slave.terminate()
        slave.free()


def winch_model(seconds: float, kernel: str) -> tuple[float, float, float, float, float]:
    model = WinchHydraulicsModel(WinchHydraulicsParams(kernel=kernel))
    st = model.make_state(WinchInputs(0.0, 98.1e3))
    inner = Clock()
    st.stepper = TimedStepper(st.stepper, inner)  # type: ignore[assignment]
    clock = Clock()
    steps = int(round(seconds / DT))
    for k in range(steps):
        t = k * DT
        ref = ramp(t, -2.0, 0.2, 2.0) if t < 0.45 * seconds else (ramp(t, 1.0, 0.5 * seconds, 1.0)
                                                                if t < 0.85 * seconds else 0.0)
        clock.start()
        model.step(st, WinchInputs(ref, 98.1e3), DT)
        clock.stop()
    stats = st.stepper.stats()
    return (clock.wall / steps * 1e6, clock.cpu / steps * 1e6, stats["rhs_evals"] / steps,
            stats["jacobians"] / steps, inner.wall / steps * 1e6)


def _alternate(fn: Callable[[str], tuple[float, ...]], kernels: list[str], repeats: int) -> dict[str, list]:
    runs: dict[str, list] = {k: [] for k in kernels}
    for _ in range(repeats):
        for k in kernels:
            runs[k].append(fn(k))
    return runs


def _fig(values: list[float]) -> str:
    return f"{min(values):6.1f} / {statistics.median(values):6.1f}"


def _row(label: str, runs: dict[str, list], kernels: list[str], col: int = 0) -> str:
    parts = [f"{label:10s}"]
    for k in kernels:
        parts.append(f"{k:6s} {_fig([r[col] for r in runs[k]])}")
    if {"c", "python"} <= set(kernels):
        best = {k: min(r[col] for r in runs[k]) for k in ("c", "python")}
        parts.append(f"python/c {best['python'] / best['c']:5.1f}x")
    return "  ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per scenario")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-fmu", action="store_true", help="time the plain-Python models only")
    ap.add_argument("--kernels", default="python,c", help="comma-separated circuit kernels to compare")
    args = ap.parse_args()
    kernels = [k.strip() for k in args.kernels.split(",") if k.strip()]
    print(f"us per 1 ms step, {args.seconds:g} s per scenario, {args.repeats} repeats alternating the kernels: "
          "best / median wall clock; integrator rhs evaluations and Jacobians per step")
    summary: dict[str, dict[str, float]] = {}
    for name in SCENARIOS:
        runs = _alternate(lambda k, n=name: crane_model(n, args.seconds, k), kernels, args.repeats)
        print(f"CraneHydraulics {name}")
        print("  " + _row("model.step", runs, kernels, 0))
        print("  " + _row("kernel", runs, kernels, 4))
        print("  " + "  ".join(f"{k}: rhs {runs[k][0][2]:5.1f} jac {runs[k][0][3]:4.2f}" for k in kernels))
        entry = {f"model_{k}_us": min(r[0] for r in runs[k]) for k in kernels}
        entry |= {f"kernel_{k}_us": min(r[4] for r in runs[k]) for k in kernels}
        if not args.no_fmu:
            fruns = _alternate(lambda k, n=name: crane_fmu(n, args.seconds, k), kernels, args.repeats)
            print("  " + _row("FMU", fruns, kernels, 0))
            entry |= {f"fmu_{k}_us": min(r[0] for r in fruns[k]) for k in kernels}
        summary[f"crane_{name}"] = entry
    runs = _alternate(lambda k: winch_model(args.seconds, k), kernels, args.repeats)
    print("WinchHydraulics hoist/pay-out/hold")
    print("  " + _row("model.step", runs, kernels, 0))
    print("  " + _row("kernel", runs, kernels, 4))
    print("  " + "  ".join(f"{k}: rhs {runs[k][0][2]:5.1f} jac {runs[k][0][3]:4.2f}" for k in kernels))
    summary["winch"] = {f"model_{k}_us": min(r[0] for r in runs[k]) for k in kernels}
    summary["winch"] |= {f"kernel_{k}_us": min(r[4] for r in runs[k]) for k in kernels}
    if math.isfinite(args.seconds):
        print("target (issue 6): CraneHydraulics at most 200 us per 1 ms step")
    print(json.dumps(summary))


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
