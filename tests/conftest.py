"""Shared fixtures: test-only FMUs (PythonFMU and native C) and SSD systems built from them."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from orchestrator.crane.build import ensure_fmu_for_script
from orchestrator.formats.ssp import (
    Component,
    Connection,
    Connector,
    Parameter,
    ParameterBinding,
    ParameterSet,
    SystemStructure,
    write_ssd,
)

REPO = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent

_EXIT_STATUS: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _EXIT_STATUS.append(int(exitstatus))


def pytest_unconfigure(config):
    """Leave without interpreter finalization once pytest has reported everything.

    PythonFMU 0.7.0's exit-time clean-up aborts some processes that loaded its FMUs
    ("corrupted double-linked list", PythonFMU issue 228) after all work is done; the
    suite's verdict is pytest's exit status, not that crash.
    """
    from orchestrator.slaves.process import end_process

    if _EXIT_STATUS:
        end_process(_EXIT_STATUS[-1])


def build_native_oscillator(dest: Path, defines: tuple[str, ...] = ()) -> Path:
    """Compile tests/native/native_oscillator.c into an FMI 2.0 co-simulation FMU (``defines``:
    ``-D`` options, e.g. ``CRANESIM_TEST_HANG_AT_STEP=29`` for a unit that never returns)."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    work = dest.parent / f"native_build_{dest.stem}"
    (work / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    so = work / "binaries" / "linux64" / "NativeOscillator.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O2", f"-I{headers}", *[f"-D{d}" for d in defines],
                    str(TESTS / "native" / "native_oscillator.c"), "-o", str(so), "-lm"], check=True)
    with zipfile.ZipFile(dest, "w") as zf:
        zf.write(TESTS / "native" / "modelDescription.xml", "modelDescription.xml")
        zf.write(so, "binaries/linux64/NativeOscillator.so")
    return dest


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    out = {}
    for script in sorted((TESTS / "fmus").glob("cranesim_test_*.py")):
        fmu = ensure_fmu_for_script(script)
        out[fmu.stem] = fmu
    out["NativeOscillator"] = build_native_oscillator(tmp_path_factory.mktemp("native") / "NativeOscillator.fmu")
    return out


OSC_CONNECTORS = [("x_other", "input", "m"), ("x", "output", "m"), ("v", "output", "m/s")]


@dataclass
class SystemBuilder:
    """Writes an SSD with the FMUs it uses copied beside it."""

    folder: Path
    fmus: dict[str, Path]
    components: list[Component] = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)
    bonds: list = field(default_factory=list)

    def add(self, name: str, model: str, step: float | None = None, params: dict | None = None,
            connectors=OSC_CONNECTORS, ssv: str | None = None) -> Component:
        shutil.copy2(self.fmus[model], self.folder / f"{model}.fmu")
        comp = Component(name, f"{model}.fmu", step_size=step)
        comp.connectors = [Connector(n, k, "Real", u) for n, k, u in connectors]
        if params:
            plist = [Parameter(k, "Integer" if isinstance(v, int) and not isinstance(v, bool) else "Real", v)
                     for k, v in params.items()]
            comp.bindings.append(ParameterBinding(ParameterSet(f"{name}_params", plist)))
        if ssv:
            from orchestrator.formats.ssp import read_ssv

            comp.bindings.append(ParameterBinding(read_ssv(self.folder / ssv), source=ssv))
        self.components.append(comp)
        return comp

    def connect(self, a: str, b: str, factor: float = 1.0, offset: float = 0.0) -> None:
        (sa, ca), (sb, cb) = a.split(".", 1), b.split(".", 1)
        self.connections.append(Connection(sa, ca, sb, cb, factor, offset))

    def write(self, base_step: float, stop_time: float = 1.0, name: str = "SystemStructure.ssd") -> Path:
        system = SystemStructure("test", "test", self.components, self.connections, 0.0, stop_time, base_step,
                                 power_bonds=list(self.bonds))
        path = self.folder / name
        write_ssd(system, path)
        return path


@pytest.fixture
def system_builder(tmp_path, test_fmus) -> SystemBuilder:
    return SystemBuilder(tmp_path, test_fmus)


def oscillator_pair(builder: SystemBuilder, step_a: float, step_b: float, base: float, stop: float,
                    model_b: str = "TestOscillator", kc: float = 0.5) -> Path:
    builder.add("a", "TestOscillator", step_a, {"x0": 1.0, "coupling_stiffness": kc, "stiffness": 1.0, "mass": 1.0})
    builder.add("b", model_b, step_b, {"x0": 0.0, "coupling_stiffness": kc, "stiffness": 2.0, "mass": 0.5})
    builder.connect("a.x", "b.x_other")
    builder.connect("b.x", "a.x_other")
    return builder.write(base, stop)


GAIN_CONNECTORS = [("u", "input", None), ("y", "output", None)]


def gain_chain(builder: SystemBuilder, stop: float, step_h: float = 0.01) -> Path:
    """g (gain 2, input u unconnected) feeding h (gain 1) at a base step of 0.01 s."""
    builder.add("g", "TestGain", 0.01, {"gain": 2.0, "u": 0.0}, connectors=GAIN_CONNECTORS)
    builder.add("h", "TestGain", step_h, {"gain": 1.0}, connectors=GAIN_CONNECTORS)
    builder.connect("g.y", "h.u")
    return builder.write(0.01, stop)


def analytic_pair(t, kc: float = 0.5):
    """Exact positions of the coupled pair built by oscillator_pair."""
    import numpy as np
    from scipy.linalg import expm

    m = np.diag([1.0, 0.5])
    k = np.array([[1.0 + kc, -kc], [-kc, 2.0 + kc]])
    a = np.zeros((4, 4))
    a[:2, 2:] = np.eye(2)
    a[2:, :2] = -np.linalg.solve(m, k)
    x0 = np.array([1.0, 0.0, 0.0, 0.0])
    return np.array([expm(a * ti) @ x0 for ti in np.atleast_1d(t)])[:, :2]
