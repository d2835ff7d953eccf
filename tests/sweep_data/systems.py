"""Systems and files the sweep tests share (test FMUs only: the crane's own units are elsewhere)."""

from __future__ import annotations

import textwrap
from pathlib import Path

HERE = Path(__file__).resolve().parent
HEAVE_CONNECTORS = [("base.z", "output", "m"), ("load.z", "output", "m"), ("wire.tension", "output", "N")]
FAULTY_CONNECTORS = [("u", "input", None), ("y", "output", None)]
GAIN_CONNECTORS = [("u", "input", None), ("y", "output", None)]


def heave_fmu() -> Path:
    from orchestrator.crane.build import ensure_fmu_for_script

    return ensure_fmu_for_script(HERE / "cranesim_test_heave.py")


def heave_system(builder, stop_time: float = 30.0, step: float = 0.1) -> Path:
    """One TestHeave unit as instance 'ship' (so its sea state is ship.sea.Hs, ship.sea.seed, ...)."""
    builder.fmus = {**builder.fmus, "TestHeave": heave_fmu()}
    builder.add("ship", "TestHeave", step, {"sea.Hs": 2.0}, connectors=HEAVE_CONNECTORS)
    return builder.write(step, stop_time)


def faulty_system(builder, stop_time: float = 2.0) -> Path:
    """An oscillator feeding TestFaulty 'f' (f.mode, f.fail_time choose how and when it fails)."""
    builder.add("src", "TestOscillator", 0.01, {"x0": 1.0})
    builder.add("f", "TestFaulty", 0.01, {"mode": 0, "fail_time": 0.5}, connectors=FAULTY_CONNECTORS)
    builder.connect("src.x", "f.u")
    builder.components[0].connectors = [c for c in builder.components[0].connectors if c.name != "x_other"]
    return builder.write(0.01, stop_time)


def gain_system(builder) -> Path:
    builder.add("g", "TestGain", 0.01, {"gain": 2.0, "u": 0.0}, connectors=GAIN_CONNECTORS)
    return builder.write(0.01, 1.0)


def write(folder: Path, name: str, text: str) -> Path:
    path = Path(folder) / name
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return path
