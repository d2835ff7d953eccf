"""Cost of one 1 ms CraneMultibody step (issue 5: at most 50 us per FMU step; issue 20: the
model's step at most 1.5x a bare ``mj_step`` of the same model).

Run: ``python benchmarks/mechanics_step.py [--steps 5000] [--repeats 5] [--no-fmu] [--bare-only]``

Three scenarios, each held by closed-valve actuators (their Python, like the master's
wiring, is outside the timed part):

* ``hanging``: 10 t on 20 m of wire over the side, 1 m / 10 s heave with 3 deg roll;
* ``on deck``: the payload resting on the deck (four box contacts), slack wire;
* ``submerged``: the payload 5 m under water (buoyancy, drag, added mass), same heave;
* ``hanging, 10 ms deck``: ``hanging`` with the deck inputs sampled every 10 steps, as the
  shipped systems' ShipMotion (10 ms) gives them: while a sample is held, the model skips the
  repeated position pass (``mj_step2`` after the previous step's ``mj_step1``).

First, per scenario, ``model.step`` against a bare ``mujoco.mj_step`` of a twin model, in
alternating blocks (:func:`model_vs_bare`); the last line is a JSON object with each
scenario's ratio. Then figures, microseconds per 1 ms step, best and median of the repeats, on the wall clock and
on this thread's CPU clock (best is the least disturbed by other work on a shared machine;
the CPU clock leaves out the time other processes took the core, not their cache damage):

* ``model.step``: the plain-Python model (MuJoCo step, prescribed deck, wire, water, outputs);
* ``slave.do_step``: the FMU slave's Python side (inputs in, model step, 34 outputs out);
* ``FMU``: the built FMU in this process through the master's raw FMI path
  (``orchestrator.slaves.fmi``): one batched fmi2SetReal of the 24 inputs, fmi2DoStep, one batched
  fmi2GetReal of the 36 real outputs; the figure the 50 us target is about.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from units.mechanics import verification as v
from units.mechanics.model import INPUT_NAMES, CraneMultibodyModel, MultibodyInputs
from units.mechanics.params import MultibodyParams

DT = 0.001
OMEGA = 2 * math.pi / 10.0
SCENARIOS = {  # name: (slew/boom/jib, wire length, heave amplitude, deck sample period in steps)
    "hanging": (v.OVER_SIDE, 20.0, 1.0, 1),
    "on deck": (v.OVER_DECK, 13.5, 0.0, 1),
    "submerged": (v.OVER_SIDE, 35.0, 1.0, 1),
    "hanging, 10 ms deck": (v.OVER_SIDE, 20.0, 1.0, 10),
}
# The FMU's names of the model's INPUT_NAMES, in that order (the timed loop copies by position)
FMU_INPUTS = ("heave", "heave_rate", "heave_acc", "roll", "roll_rate", "roll_acc", "pitch", "pitch_rate",
              "pitch_acc", "surge", "surge_rate", "surge_acc", "sway", "sway_rate", "sway_acc", "yaw", "yaw_rate",
              "yaw_acc", "slew.torque", "boom_cyl.force", "jib_cyl.force", "wire.length", "wire.length_rate",
              "wave_elevation")
assert tuple(n.replace(".", "_") for n in FMU_INPUTS) == INPUT_NAMES


class Clock:
    """Wall and thread-CPU time of the timed calls only."""

    def __init__(self) -> None:
        self.wall = self.cpu = 0.0
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(1000):
            time.perf_counter(), time.thread_time(), time.perf_counter(), time.thread_time()
        self._wall_cost = (time.perf_counter() - t0) / 1000 / 2  # half the pair loop
        self._cpu_cost = (time.thread_time() - c0) / 1000 / 2

    def start(self) -> None:
        self._t, self._c = time.perf_counter(), time.thread_time()

    def stop(self) -> None:
        self.wall += time.perf_counter() - self._t - self._wall_cost
        self.cpu += time.thread_time() - self._c - self._cpu_cost

    def per_step(self, steps: int) -> tuple[float, float]:
        return self.wall / steps * 1e6, self.cpu / steps * 1e6


def ship(t: float, amplitude: float, inp: object) -> None:
    inp.heave = amplitude * math.sin(OMEGA * t)
    inp.heave_rate = amplitude * OMEGA * math.cos(OMEGA * t)
    inp.heave_acc = -amplitude * OMEGA**2 * math.sin(OMEGA * t)
    roll = math.radians(3.0) * amplitude
    inp.roll = roll * math.sin(0.8 * OMEGA * t)
    inp.roll_rate = roll * 0.8 * OMEGA * math.cos(0.8 * OMEGA * t)
    inp.roll_acc = -roll * (0.8 * OMEGA) ** 2 * math.sin(0.8 * OMEGA * t)


def ship_sampled(i: int, every: int, amplitude: float, inp: object) -> None:
    """The deck inputs at step i, resampled every ``every`` steps and held in between."""
    if i % every == 0:
        ship(i * DT, amplitude, inp)


def prepared(name: str) -> tuple[CraneMultibodyModel, v.HoldingActuators]:
    angles, length, amplitude, every = SCENARIOS[name]
    model = CraneMultibodyModel(MultibodyParams())
    model.inputs.wire_length = length
    ship(0.0, amplitude, model.inputs)
    model.reset(*angles)
    hold = v.hold_at(model, stiffness=1.0e8, damping=1.0e7)
    for i in range(1000):  # past the first second: landed, settled
        ship_sampled(i, every, amplitude, model.inputs)
        hold.apply(model)
        model.step(DT)
    return model, hold


def time_model(name: str, steps: int) -> tuple[float, float]:
    model, hold = prepared(name)
    amplitude, every = SCENARIOS[name][2:]
    clock = Clock()
    for i in range(steps):
        ship_sampled(1000 + i, every, amplitude, model.inputs)
        hold.apply(model)
        clock.start()
        model.step(DT)
        clock.stop()
    return clock.per_step(steps)


def model_vs_bare(name: str, steps: int, block: int = 100) -> tuple[float, float, float]:
    """``model.step`` and a bare ``mujoco.mj_step`` of the same model, side by side.

    Two models prepared alike; blocks of ``block`` steps alternate between the model's step
    (deck, wire, water and outputs included) and ``mj_step`` on the twin's MjData (its inputs
    left as the preparation set them: the same MuJoCo work, none of the Python). Each call is
    timed between two clock readings (their cost subtracted). Returns the microseconds per step
    of each (the sums over all blocks) and the median over block pairs of their ratio, which a
    shared machine's load changes least: both sides of a pair ran within a millisecond or so."""
    import mujoco

    model, hold = prepared(name)
    twin, _ = prepared(name)
    m, d = twin.model, twin.data
    mj_step = mujoco.mj_step
    amplitude, every = SCENARIOS[name][2:]
    clock_model, clock_bare = Clock(), Clock()
    ratios = []
    i = 1000
    for _ in range(max(1, steps // block)):
        before = clock_model.wall
        for _ in range(block):
            ship_sampled(i, every, amplitude, model.inputs)
            hold.apply(model)
            clock_model.start()
            model.step(DT)
            clock_model.stop()
            i += 1
        spent_model = clock_model.wall - before
        before = clock_bare.wall
        for _ in range(block):
            clock_bare.start()
            mj_step(m, d)
            clock_bare.stop()
        ratios.append(spent_model / (clock_bare.wall - before))
    n = max(1, steps // block) * block
    return clock_model.per_step(n)[0], clock_bare.per_step(n)[0], statistics.median(ratios)


def time_slave(name: str, steps: int) -> tuple[float, float]:
    from units.mechanics.cranesim_crane_multibody import CraneMultibody

    angles, length, amplitude, every = SCENARIOS[name]
    slave = CraneMultibody(instance_name="crane")
    slave.slew_angle0, slave.boom_angle0, slave.jib_angle0 = angles
    slave.wire_length = length
    ship(0.0, amplitude, slave)
    slave.exit_initialization_mode()
    hold = v.hold_at(slave._model, stiffness=1.0e8, damping=1.0e7)
    clock = Clock()
    for i in range(1000 + steps):
        t = i * DT
        ship_sampled(i, every, amplitude, slave)
        slave.slew_torque, slave.boom_cyl_force, slave.jib_cyl_force = hold.efforts(slave)
        if i >= 1000:
            clock.start()
        ok = slave.do_step(t, DT)
        if i >= 1000:
            clock.stop()
        assert ok
    return clock.per_step(steps)


def time_fmu(name: str, steps: int) -> tuple[float, float]:
    from fmpy import extract, read_model_description

    from orchestrator.crane.build import ensure_fmu
    from orchestrator.slaves.fmi import Buffer, SlaveInstance

    angles, length, amplitude, every = SCENARIOS[name]
    path = ensure_fmu("CraneMultibody")
    md = read_model_description(str(path))
    vr = {var.name: var.valueReference for var in md.modelVariables}
    folder = Path(extract(str(path)))
    slave = SlaveInstance(md, folder, "crane")
    try:
        slave.instantiate()
        slave.set_values("Real", [vr["slew.angle0"], vr["boom.angle0"], vr["jib.angle0"], vr["wire.length"]],
                         [*angles, length])
        slave.setup_experiment(0.0, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        inputs = Buffer("Real", [vr[n] for n in FMU_INPUTS])
        real_outputs = [var.valueReference for var in md.modelVariables
                        if var.causality == "output" and var.type == "Real"]
        outputs = Buffer("Real", real_outputs)
        out_index = {var.name: real_outputs.index(var.valueReference) for var in md.modelVariables
                     if var.valueReference in real_outputs and var.type == "Real" and var.causality == "output"}
        set_inputs, get_outputs, do_step = slave.bind_set(inputs), slave.bind_get(outputs), slave.bind_do_step()
        get_outputs()
        hold = v.HoldingActuators(outputs.values[out_index["slew.angle"]],
                                  outputs.values[out_index["boom_cyl.stroke"]],
                                  outputs.values[out_index["jib_cyl.stroke"]], cylinder_stiffness=1.0e8,
                                  cylinder_damping=1.0e7)
        # the static preload, as the closed valves would hold it
        from units.mechanics.statics import static_cylinder_forces

        _, hold.boom_preload, hold.jib_preload = static_cylinder_forces(
            MultibodyParams(), angles, outputs.values[out_index["wire.tension"]])
        view = _OutputView(outputs.values, out_index)
        inp = MultibodyInputs()
        clock = Clock()
        total = 1000 + steps
        for i in range(total):
            t = i * DT
            ship_sampled(i, every, amplitude, inp)
            inp.wire_length = length
            inp.slew_torque, inp.boom_cyl_force, inp.jib_cyl_force = hold.efforts(view)
            for k, attr in enumerate(INPUT_NAMES):
                inputs.values[k] = getattr(inp, attr)
            if i >= 1000:
                clock.start()
            status = set_inputs() | do_step(t, DT) | get_outputs()
            if i >= 1000:
                clock.stop()
            if status > 1:
                raise RuntimeError(f"FMU call failed at t={t}: {slave.last_error_message()}")
        slave.terminate()
    finally:
        slave.free()
        shutil.rmtree(folder, ignore_errors=True)
    return clock.per_step(steps)


class _OutputView:
    """The holding actuators' output attributes over the FMU's output buffer."""

    _NAMES = {"slew_angle": "slew.angle", "slew_rate": "slew.rate", "boom_cyl_stroke": "boom_cyl.stroke",
              "boom_cyl_velocity": "boom_cyl.velocity", "jib_cyl_stroke": "jib_cyl.stroke",
              "jib_cyl_velocity": "jib_cyl.velocity"}

    def __init__(self, values, index: dict[str, int]) -> None:
        self._values = values
        self._index = {attr: index[name] for attr, name in self._NAMES.items()}

    def __getattr__(self, name: str) -> float:
        return self._values[self._index[name]]


def report(label: str, runs: list[tuple[float, float]]) -> None:
    wall, cpu = [r[0] for r in runs], [r[1] for r in runs]
    print(f"  {label:<16} wall best {min(wall):6.1f} median {statistics.median(wall):6.1f} us   "
          f"cpu best {min(cpu):6.1f} median {statistics.median(cpu):6.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-fmu", action="store_true")
    parser.add_argument("--bare-only", action="store_true", help="only the model against bare mj_step")
    args = parser.parse_args()
    ratios = {}
    for name in SCENARIOS:
        print(f"{name}: microseconds per {DT * 1e3:g} ms step")
        runs = [model_vs_bare(name, args.steps) for _ in range(args.repeats)]
        ratios[name] = statistics.median(r[2] for r in runs)
        print(f"  model.step vs bare mj_step: {statistics.median(r[0] for r in runs):6.2f} us vs "
              f"{statistics.median(r[1] for r in runs):6.2f} us, ratio {ratios[name]:.2f} "
              "(median over alternating blocks; target 1.5)")
        if args.bare_only:
            continue
        report("model.step", [time_model(name, args.steps) for _ in range(args.repeats)])
        report("slave.do_step", [time_slave(name, args.steps) for _ in range(args.repeats)])
        if not args.no_fmu:
            report("FMU set+step+get", [time_fmu(name, args.steps) for _ in range(args.repeats)])
    print(json.dumps({"model_step_over_bare_mj_step": ratios}))


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
