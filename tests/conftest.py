"""Shared fixtures: test-only FMUs (PythonFMU and native C) and SSD systems built from them;
the session's FMU cache; the markers the fixtures imply (docs/architecture.md#testing)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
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


@pytest.hookimpl(trylast=True)
def pytest_configure(config):
    """Builds and unpacked FMUs go to this session's temporary folder, not the user's cache
    (``~/.cache/cranesim``), unless the caller chose a cache in ``CRANESIM_CACHE`` (CI and a
    developer's loop keep theirs, so each FMU is built once). Set here, before collection, so
    that nothing collected at import time sees another cache; the subprocesses the tests
    start inherit it."""
    if not os.environ.get("CRANESIM_CACHE"):
        # the FMU cache's parent also holds the unpacked FMUs (orchestrator.model.system._unpack_dir)
        factory = getattr(config, "_tmp_path_factory", None)  # pytest's tmp_path plugin (on by default)
        base = factory.getbasetemp() if factory is not None else Path(tempfile.mkdtemp(prefix="cranesim-tests-"))
        cache = base / "cranesim-cache" / "fmu"
        cache.mkdir(parents=True, exist_ok=True)
        os.environ["CRANESIM_CACHE"] = str(cache)


@pytest.fixture(scope="session", autouse=True)
def cranesim_cache() -> Path:
    """The FMU cache of this session: a folder of the session's temporary directory, or the
    one the caller gave in ``CRANESIM_CACHE``."""
    return Path(os.environ["CRANESIM_CACHE"])


# What marks a test (docs/architecture.md#testing; the fast loop is `pytest -m "not slow"`).
# By a fixture it uses: the fixture builds an FMU or runs a shipped crane system (slow),
# drives Chromium (browser) or runs a unit paced against the wall clock (realtime).
FIXTURE_MARKS: dict[str, tuple[str, ...]] = {
    "test_fmus": ("slow",),  # builds the test-only FMUs (and every system_builder with them)
    "fmu_path": ("slow",),  # test_wave_fmu: builds ShipMotion
    "run_dir": ("slow",),  # test_replay: a 12 s run of the ideal crane
    "joystick_run": ("slow",),  # test_realtime_operator: 30 s of the ideal crane
    "live_run": ("slow", "realtime"),  # test_realtime_live: the ideal crane paced at RTF 1
    "browser": ("slow", "browser"),  # test_replay: selenium with headless Chromium
}
# By module: every test of these builds the project's FMUs, runs its crane systems or
# scenarios, or starts cranesim processes that do. Single tests elsewhere carry decorators.
SLOW_MODULES = frozenset({
    "test_benchmarks_run", "test_cli_help", "test_control_closed_loop", "test_control_end_stops",
    "test_docstring_examples", "test_export", "test_fault_matrix", "test_fmu_compliance", "test_hydraulics_native",
    "test_kpi_windows", "test_libcosim_corpus", "test_libcosim_crosscheck", "test_load_checks",
    "test_loader_properties", "test_long_run", "test_mechanics_fmu", "test_native_fmu", "test_parity",
    "test_plots_units", "test_python_api", "test_readme", "test_render", "test_scenarios_shipped",
    "test_start_equilibrium", "test_sweep_newcomer", "test_system_fmu", "test_unit_messages",
})


def pytest_collection_modifyitems(config, items):
    for item in items:
        marks = set()
        for name in set(getattr(item, "fixturenames", ())) & FIXTURE_MARKS.keys():
            marks.update(FIXTURE_MARKS[name])
        if item.module is not None and item.module.__name__.rpartition(".")[2] in SLOW_MODULES:
            marks.add("slow")
        for mark in sorted(marks - {m.name for m in item.iter_markers()}):
            item.add_marker(getattr(pytest.mark, mark))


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
