"""CraneController figures: tip-velocity tracking, heave compensation, anti-sway, per-step cost.

Runs the closed loop the tests use (ShipMotion, CraneMultibody, IdealActuators and
CraneController in one SSD, cranesim's master, 1 ms base step, controller at 10 ms) and
prints every figure the tests assert on, with variants the tests do not run (anti-sway
by the payload's position as in eq. 7, without or with the paper's wire-length rule), and
the controller's cost per sample.

    python benchmarks/control_closed_loop.py [--only tracking heave antisway cost]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.crane.resolver import PROJECT_UNITS  # noqa: E402
from orchestrator.model.wiring import InstanceSpec, compose, write_system  # noqa: E402
from orchestrator.scenario.simulation import Simulation  # noqa: E402
from units.common.crane_geometry import DEFAULT_ATTITUDE  # noqa: E402
from units.control.model import ControllerInputs, CraneControllerModel  # noqa: E402
from units.mechanics.params import MultibodyParams  # noqa: E402
from units.mechanics.statics import static_cylinder_forces  # noqa: E402

ANGLES = DEFAULT_ATTITUDE
OPERATOR = {"cmd.vx": 0.0, "cmd.vy": 0.0, "cmd.vz": 0.0, "cmd.winch_speed": 0.0, "mode.ahc": 0,
            "mode.antisway": False}


def build(folder: Path) -> Path:
    params = MultibodyParams()
    torque0, boom0, jib0 = static_cylinder_forces(params, ANGLES, params.load_mass * params.gravity)
    instances = [
        InstanceSpec("ship", "ShipMotion", 0.001, {"sea.kind": 1, "heave.amplitude": 0.0, "ramp_time": 5.0}),
        InstanceSpec("crane", "CraneMultibody", 0.001, {"slew.angle0": ANGLES[0], "boom.angle0": ANGLES[1],
                                                         "jib.angle0": ANGLES[2]}),
        InstanceSpec("actuators", "IdealActuators", 0.001, {"wire.length0": 10.0, "slew.torque0": torque0,
                                                             "boom_cyl.force0": boom0, "jib_cyl.force0": jib0}),
        InstanceSpec("control", "CraneController", 0.01, dict(OPERATOR)),
    ]
    structure = compose("control_closed_loop", instances, base_step=0.001, stop_time=20.0,
                        unconnected_ok=tuple(f"control.{n}" for n in OPERATOR), resolver=PROJECT_UNITS)
    return write_system(structure, folder)


def run(system: Path, stop: float, parameters: dict, outputs: list[str]) -> tuple[dict, dict]:
    result = Simulation.from_ssd(system, parameters=parameters).run(stop_time=stop, outputs=outputs)
    if not result.ok:
        raise RuntimeError(result.summary.get("error"))
    return result.arrays, result.summary


def pendulum_period(params: MultibodyParams, wire: float) -> float:
    m, g, r = params.load_mass, params.gravity, params.hook_height
    sx, _, sz = params.load_size
    inertia = m * (sx**2 + sz**2) / 12.0
    mass = np.array([[m * wire**2, m * wire * r], [m * wire * r, m * r * r + inertia]])
    w2 = np.linalg.eigvals(np.linalg.solve(mass, np.diag([m * g * wire, m * g * r]))).real
    return 2.0 * math.pi / math.sqrt(float(np.min(w2)))


def settle(t: np.ndarray, sway: np.ndarray) -> float:
    above = np.nonzero(np.abs(sway) > math.radians(1.0))[0]
    return float(t[min(above[-1] + 1, len(t) - 1)]) if len(above) else 0.0


def tracking(system: Path) -> None:
    for command in ((0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, 0.0, 0.3), (0.2, 0.15, 0.1)):
        a, _ = run(system, 6.0, {f"control.cmd.v{c}": v for c, v in zip("xyz", command, strict=True)},
                   ["crane.tip.v*"])
        w = a["time"] > 3.0
        measured = np.array([a[f"crane.tip.v{c}"][w].mean() for c in "xyz"])
        err = np.linalg.norm(measured - command) / np.linalg.norm(command)
        print(f"tracking: command {command} m/s -> mean tip velocity 3..6 s {np.round(measured, 5)}, "
              f"error {100 * err:.3f} %")


def heave(system: Path) -> None:
    for label, extra in (("off", {"control.mode.ahc": 0}), ("crane", {"control.mode.ahc": 1}),
                         ("winch", {"control.mode.ahc": 2}),
                         ("winch, MRU delay 0.5 s", {"control.mode.ahc": 2, "ship.mru.delay": 0.5}),
                         ("crane, MRU delay 0.5 s", {"control.mode.ahc": 1, "ship.mru.delay": 0.5})):
        a, _ = run(system, 30.0, {"ship.heave.amplitude": 1.0, **extra}, ["crane.load.z", "crane.base.z"])
        for lo, hi in ((10.0, 20.0), (10.0, 30.0)):
            w = (a["time"] >= lo) & (a["time"] <= hi)
            eff = 1.0 - np.std(a["crane.load.z"][w]) / np.std(a["crane.base.z"][w])
            print(f"heave compensation {label}: efficiency {100 * eff:.2f} % over {lo:g}..{hi:g} s, "
                  f"residual payload heave std {1000 * np.std(a['crane.load.z'][w]):.2f} mm")


def antisway(system: Path) -> None:
    on = {"control.mode.antisway": True}
    variants = (
        (10.0, "x, defaults", {"crane.sway.x0": math.radians(45), **on}),
        (10.0, "y, defaults", {"crane.sway.y0": math.radians(45), **on}),
        (10.0, "x, no wire modulation", {"crane.sway.x0": math.radians(45), **on, "control.antisway.wire_gain": 0.0}),
        (10.0, "x, the paper's wire rule (gain 1)", {"crane.sway.x0": math.radians(45), **on,
                                                    "control.antisway.wire_law": 0, "control.antisway.wire_gain": 1.0}),
        (10.0, "x, eq. 7 on the payload position", {"crane.sway.x0": math.radians(45), **on,
                                                   "control.antisway.measure": 1}),
        (10.0, "x, vmax 1.0 m/s", {"crane.sway.x0": math.radians(45), **on, "control.antisway.vmax": 1.0}),
        (5.0, "x, defaults", {"crane.sway.x0": math.radians(45), **on}),
        (5.0, "x, no wire modulation", {"crane.sway.x0": math.radians(45), **on, "control.antisway.wire_gain": 0.0}),
        (5.0, "x, eq. 7 on the payload position", {"crane.sway.x0": math.radians(45), **on,
                                                  "control.antisway.measure": 1}),
    )
    for wire, label, extra in variants:
        period = pendulum_period(MultibodyParams(), wire)
        a, _ = run(system, 2.5 * period, {"actuators.wire.length0": wire, **extra},
                   ["crane.sway.*", "crane.tip.v*", "actuators.wire.length"])
        sway = np.hypot(a["crane.sway.x"], a["crane.sway.y"])
        s = settle(a["time"], sway)
        never = " (never within the 2.5 periods run)" if s >= a["time"][-1] - 1e-9 else ""
        tip = np.max(np.hypot(a["crane.tip.vx"], a["crane.tip.vy"]))
        wl = a["actuators.wire.length"]
        print(f"anti-sway {wire:g} m wire (period {period:.3f} s), 45 deg in {label}: below 1 deg from {s:.2f} s "
              f"= {s / period:.2f} periods{never}; peak tip speed {tip:.2f} m/s; "
              f"wire {wl.min():.2f}..{wl.max():.2f} m, {wl[-1]:.2f} m at the end")
    wire = 10.0
    period = pendulum_period(MultibodyParams(), wire)
    a, _ = run(system, 2.5 * period, {"actuators.wire.length0": wire, "crane.sway.x0": math.radians(45)},
               ["crane.sway.x"])
    t, sway = a["time"], a["crane.sway.x"]
    crossings = np.nonzero(np.diff(np.sign(sway)) != 0)[0]
    times, peaks = [], []
    for i, j in zip(crossings[:-1], crossings[1:], strict=True):
        k = i + int(np.argmax(np.abs(sway[i:j + 1])))
        times.append(t[k])
        peaks.append(abs(sway[k]))
    rate = -np.polyfit(times, np.log(peaks), 1)[0]
    free_settle = f"{math.log(45.0) / rate:.0f} s" if rate > 0 else "never (no decay)"
    print(f"free swing {wire:g} m: measured period {2 * np.mean(np.diff(times)):.3f} s, half-period peaks "
          f"{np.round(np.degrees(peaks), 2)} deg, fitted decay rate {rate:.5f} 1/s -> 45 to 1 deg: {free_settle}")


def cost(system: Path) -> None:
    model = CraneControllerModel()
    state = model.make_state()
    inp = ControllerInputs(boom_angle=ANGLES[1], jib_angle=ANGLES[2], boom_cyl_stroke=1.5, jib_cyl_stroke=1.2,
                           cmd_vx=0.2, mode_ahc=1, mode_antisway=True, sway_x=0.1, load_vx=0.3, mru_heave_rate=0.4)
    for _ in range(200):
        model.sample(state, inp, 0.01)
    n = 20000
    start = time.perf_counter()
    for _ in range(n):
        model.sample(state, inp, 0.01)
    per_sample = (time.perf_counter() - start) / n
    print(f"cost: CraneControllerModel.sample {1e6 * per_sample:.1f} us (all three functions on)")
    _, summary = run(system, 20.0, {"ship.heave.amplitude": 1.0, "control.mode.ahc": 1,
                                    "control.mode.antisway": True}, ["crane.load.z"])
    for name, unit in summary["units"].items():
        print(f"cost: {name} ({unit['model']}) mean {unit['mean_step_us']:.1f} us per {unit['step_size'] * 1000:g} ms "
              f"step, max {unit['max_step_us']:.0f} us")
    print(f"cost: whole system real-time factor {summary['real_time_factor']:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=["tracking", "heave", "antisway", "cost"])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        system = build(Path(tmp))
        for name in args.only:
            {"tracking": tracking, "heave": heave, "antisway": antisway, "cost": cost}[name](system)


if __name__ == "__main__":
    from orchestrator.slaves.process import end_process

    main()
    end_process(0)  # results printed: skip PythonFMU's exit-time clean-up
