"""The standalone native FMUs of ``cranesim export --native`` (orchestrator.crane.native_export), tested as
a user gets them: built by the export, validated, loaded in fresh processes (fmpy, libcosim, a C
host with no Python at all), compiled again from their ``sources/`` by fmpy, and swapped into the
hydraulic system in place of the PythonFMU units."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from units.bondgraph.native import find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler: a native FMU is compiled at export")
UNITS = ("CraneHydraulics", "WinchHydraulics")


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    from orchestrator.crane.native_export import export_native

    return export_native(tmp_path_factory.mktemp("native"))


def _inputs(unit: str, k: int) -> dict[str, float]:
    """Demands that move every actuator (the crane's cylinders and slew, the winch hoisting then paying out)."""
    t = k * 1e-3
    if unit == "CraneHydraulics":
        v = 0.05 * math.sin(3.0 * t)
        return {"boom_cyl.velocity_ref": v, "jib_cyl.velocity_ref": -v, "slew.rate_ref": 0.1 * math.sin(t),
                "boom_cyl.velocity": 0.8 * v, "boom_cyl.stroke": 1.2, "jib_cyl.stroke": 1.0}
    return {"wire.speed_ref": -1.0 if 0.05 < t < 0.4 else (0.8 if t > 0.6 else 0.0), "wire.tension": 98.1e3}


def _python_model_run(unit: str, steps: int) -> list[list[float]]:
    """The same steps on the PythonFMU unit's model in this process (its C program over ctypes)."""
    from units.hydraulics import crane_circuit, winch_circuit

    module = crane_circuit if unit == "CraneHydraulics" else winch_circuit
    model = (crane_circuit.CraneHydraulicsModel() if unit == "CraneHydraulics"
             else winch_circuit.WinchHydraulicsModel())
    fields = module.C_LAYOUT.inputs
    state = model.make_state()
    rows = []
    for k in range(steps):
        given = {n.replace(".", "_"): v for n, v in _inputs(unit, k).items()}
        o = model.step_values(state, *[given.get(f, 0.0) for f in fields], 1e-3)
        rows.append([float(getattr(o, n)) for n in module.OUTPUT_NAMES[:-1]])
    return rows


_FMPY_CHILD = r'''
import json, math, sys, tempfile, zipfile
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, unit, steps, inputs_src = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
exec(inputs_src)
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
unzip = tempfile.mkdtemp()
zipfile.ZipFile(fmu).extractall(unzip)
slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="fresh")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
rows = []
for k in range(steps):
    given = _inputs(unit, k)
    slave.setReal([vr[n] for n in given], list(given.values()))
    slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    rows.append(slave.getReal([vr[n] for n in outputs]))
slave.terminate()
slave.freeInstance()
print(json.dumps({"outputs": outputs, "rows": rows}), flush=True)
import os
os._exit(0)
'''


def _inputs_source() -> str:
    import inspect

    return "import math\n" + inspect.getsource(_inputs)


def _run_fmpy_child(python: str, fmu: Path, unit: str, steps: int, env: dict[str, str] | None = None,
                    cwd: Path | None = None) -> dict:
    proc = subprocess.run([python, "-c", _FMPY_CHILD, str(fmu), unit, str(steps), _inputs_source()],
                          capture_output=True, text=True, env=env, timeout=300, cwd=cwd)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------- the description
@pytest.mark.parametrize("unit", UNITS)
def test_a_native_fmu_declares_every_variable_exactly_as_the_pythonfmu_fmu_does(native, unit):
    from fmpy import read_model_description

    from orchestrator.crane.build import ensure_fmu

    ours = read_model_description(str(native["fmus"][unit]))
    theirs = read_model_description(str(ensure_fmu(unit)))
    keys = ("name", "valueReference", "type", "causality", "variability", "initial", "unit", "start", "min", "max",
            "description")
    assert [tuple(getattr(v, k) for k in keys) for v in ours.modelVariables] == \
           [tuple(getattr(v, k) for k in keys) for v in theirs.modelVariables]
    assert [(o.variable.name, o.dependencies) for o in ours.outputs] == \
           [(o.variable.name, o.dependencies) for o in theirs.outputs]
    assert {u.name for u in ours.unitDefinitions} == {u.name for u in theirs.unitDefinitions}
    assert ours.coSimulation.modelIdentifier == unit and not ours.coSimulation.needsExecutionTool
    assert ours.coSimulation.canGetAndSetFMUstate and ours.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(native["fmus"][unit]) as z:
        names = set(z.namelist())
    assert {f"binaries/linux64/{unit}.so", f"sources/{unit}_unit.c", f"sources/{unit}_fmi2.c",
            "sources/buildDescription.xml", "modelDescription.xml"} <= names
    assert not [n for n in names if n.endswith(".py")]  # no Python anywhere


# ----------------------------------------------------------------------------- compliance
@pytest.mark.parametrize("unit", UNITS)
def test_a_native_fmu_passes_validation_and_the_whole_compliance_suite(native, unit):
    """fmpy validation, the FMI 2.0 schema, fmpy and libcosim runs, the call sequence, wrong calls,
    two independent instances and the FMU-state round trip, each in a fresh process."""
    from orchestrator.verify.compliance import check_fmu

    assert check_fmu(native["fmus"][unit], stop_time=0.05, step_size=0.001) == []


def test_fmpy_compiling_the_shipped_sources_reproduces_the_shipped_binary_bit_for_bit(native, tmp_path):
    from fmpy.build import build_platform_binary
    from fmpy.util import create_zip_archive

    unit = "WinchHydraulics"
    if shutil.which("cmake") is None and not (Path(sys.executable).parent / "cmake").exists():
        pytest.skip("fmpy's build needs cmake")
    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(native["fmus"][unit]) as z:
        z.extractall(unzip)
    shutil.rmtree(unzip / "binaries")
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env_path])
    (tmp_path / "build").mkdir()
    try:
        build_platform_binary(unzip, build_dir=tmp_path / "build")
    finally:
        os.environ["PATH"] = env_path
    assert (unzip / "binaries" / "linux64" / f"{unit}.so").is_file()
    rebuilt = tmp_path / f"{unit}.fmu"
    create_zip_archive(rebuilt, unzip)
    shipped = _run_fmpy_child(sys.executable, native["fmus"][unit], unit, 1000)
    again = _run_fmpy_child(sys.executable, rebuilt, unit, 1000)
    assert again == shipped


@pytest.mark.parametrize("unit", UNITS)
def test_a_native_fmu_in_fmpy_gives_the_pythonfmu_unit_s_outputs_bit_for_bit(native, unit):
    """The same C program (kernel and logic) behind both: the FMI layer adds nothing to the numbers."""
    from units.hydraulics import crane_circuit, winch_circuit

    module = crane_circuit if unit == "CraneHydraulics" else winch_circuit
    got = _run_fmpy_child(sys.executable, native["fmus"][unit], unit, 800)
    expected = _python_model_run(unit, 800)
    names = [n.replace(".", "_") for n in got["outputs"]]
    assert names == list(module.OUTPUT_NAMES[:-1])
    assert got["rows"] == expected


# ----------------------------------------------------------------------------- no Python needed
def test_a_native_library_links_no_libpython(native, tmp_path):
    for unit in UNITS:
        with zipfile.ZipFile(native["fmus"][unit]) as z:
            so = Path(z.extract(f"binaries/linux64/{unit}.so", tmp_path / unit))
        dynamic = subprocess.run(["readelf", "-d", str(so)], capture_output=True, text=True, check=True).stdout
        needed = {line.split("[")[1].rstrip("]") for line in dynamic.splitlines() if "(NEEDED)" in line}
        assert needed <= {"libc.so.6", "libm.so.6"}, needed
        assert "python" not in subprocess.run(["ldd", str(so)], capture_output=True, text=True).stdout.lower()


def test_a_fresh_interpreter_with_fmpy_and_no_scipy_cranesim_or_pythonfmu_simulates_a_native_fmu(native, tmp_path):
    """A new virtual environment holding fmpy and only what ``import fmpy`` needs (attrs, lxml, and
    numpy: fmpy's own __init__ imports it), linked from this environment's site-packages, since the
    suite may run without a package index."""
    import importlib.util

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    deps = tmp_path / "deps"
    deps.mkdir()
    for pkg in ("fmpy", "attr", "attrs", "lxml", "numpy"):
        spec = importlib.util.find_spec(pkg)
        assert spec is not None and spec.origin
        source = Path(spec.origin).parent
        (deps / pkg).symlink_to(source, target_is_directory=True)
        libs = source.parent / f"{pkg}.libs"
        if libs.is_dir():
            (deps / libs.name).symlink_to(libs, target_is_directory=True)
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "deps.pth").write_text(str(deps) + "\n")
    python = str(venv / "bin" / "python")
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}  # no PYTHONPATH, no LD_PRELOAD
    probe = subprocess.run([python, "-c", "import importlib.util as u, json; print(json.dumps({m: u.find_spec(m) "
                            "is not None for m in ('scipy', 'cranesim', 'pythonfmu', 'units', 'mujoco', 'fmpy')}))"],
                           capture_output=True, text=True, env=env, check=True, cwd=tmp_path).stdout
    assert json.loads(probe) == {"scipy": False, "cranesim": False, "pythonfmu": False, "units": False,
                                 "mujoco": False, "fmpy": True}
    # (run outside the repository: a -c child has its working directory on sys.path)
    got = _run_fmpy_child(python, native["fmus"]["CraneHydraulics"], "CraneHydraulics", 500, env=env, cwd=tmp_path)
    assert got["rows"] == _python_model_run("CraneHydraulics", 500)


_C_HOST = r'''
/* A C host with no Python in its process: load a native FMU's library, run it, print outputs. */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"
static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...)
{ (void)e; (void)c; fprintf(stderr, "%s [%d] %s\n", n, s, m); }
#define GET(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 3
int main(int argc, char **argv)
{
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    GET(fmi2Instantiate); GET(fmi2SetupExperiment); GET(fmi2EnterInitializationMode);
    GET(fmi2ExitInitializationMode); GET(fmi2SetReal); GET(fmi2GetReal); GET(fmi2DoStep);
    GET(fmi2Terminate); GET(fmi2FreeInstance);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 4;
    fmi2ValueReference in_vr = (fmi2ValueReference)atoi(argv[3]), out_vr = (fmi2ValueReference)atoi(argv[4]);
    int steps = atoi(argv[5]);
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    fmi2ExitInitializationMode(c);
    for (int k = 0; k < steps; k++) {
        fmi2Real v = k * 1e-3 > 0.05 ? -1.0 : 0.0, y;
        fmi2SetReal(c, &in_vr, 1, &v);
        if (fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True) != fmi2OK) return 5;
        fmi2GetReal(c, &out_vr, 1, &y);
        printf("%.17g\n", y);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
'''


def test_a_c_host_with_no_python_in_its_process_runs_a_native_fmu(native, tmp_path):
    from fmpy import read_model_description

    from orchestrator.crane.native_export import fmi_headers
    from units.hydraulics.winch_circuit import WinchHydraulicsModel, WinchInputs

    fmu = native["fmus"]["WinchHydraulics"]
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with zipfile.ZipFile(fmu) as z:
        so = Path(z.extract("binaries/linux64/WinchHydraulics.so", tmp_path))
    (tmp_path / "host.c").write_text(_C_HOST)
    subprocess.run([find_compiler(), "-O2", "-Wall", "-Werror", "-I", str(fmi_headers()), "-o",
                    str(tmp_path / "host"), str(tmp_path / "host.c"), "-ldl"], check=True)
    proc = subprocess.run([str(tmp_path / "host"), str(so), md.guid, str(vr["wire.speed_ref"]),
                           str(vr["wire.length"]), "600"], capture_output=True, text=True, env={}, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lengths = [float(v) for v in proc.stdout.split()]
    model = WinchHydraulicsModel()
    st = model.make_state(WinchInputs())
    expected = [model.step_values(st, -1.0 if k * 1e-3 > 0.05 else 0.0, 0.0, 1e-3).wire_length for k in range(600)]
    assert lengths == expected
    assert lengths[-1] < lengths[0] - 0.1  # it hoisted: the run did something


# ----------------------------------------------------------------------------- the system
# Stop times that keep the suite lean and still reach each scenario's point: hydraulic_lift's
# boom start at 5 s and its slew from 42 s are cut to the boom extending (0-15 s); winch_lift
# winds its 55 t in from 12 s, the pump at its pressure limit (0-20 s); recovery's first 30 s
# hold the anti-sway swing and the heave compensation by winch from 12 s.
PARITY = {"hydraulic_lift": 15.0, "winch_lift": 20.0, "recovery": 30.0}


@pytest.mark.parametrize("scenario", sorted(PARITY))
def test_the_hydraulic_system_with_native_fmus_matches_the_all_pythonfmu_run(native, scenario, tmp_path):
    """Every recorded signal within 1e-6 of its largest magnitude (measured: 0, the same doubles)."""
    import cranesim

    systems = tmp_path / "systems" / "hydraulic"
    systems.mkdir(parents=True)
    shutil.copy2(REPO / "scenarios" / "systems" / "hydraulic" / "SystemStructure.ssd", systems)
    for unit in UNITS:  # an FMU beside the system file wins over the project's unit of that name
        shutil.copy2(native["fmus"][unit], systems)
    shutil.copy2(REPO / "scenarios" / f"{scenario}.yaml", tmp_path)
    stop = PARITY[scenario]
    ours = cranesim.Scenario.load(tmp_path / f"{scenario}.yaml").run(tmp_path / "native", stop_time=stop)
    theirs = cranesim.Scenario.load(REPO / "scenarios" / f"{scenario}.yaml").run(tmp_path / "python", stop_time=stop)
    assert ours.ok and theirs.ok
    a, b = ours.arrays, theirs.arrays
    assert set(a) == set(b) and len(a["time"]) == len(b["time"]) >= int(stop / 0.02)
    worst = {}
    for name, expected in b.items():
        expected = np.asarray(expected, dtype=float)
        scale = np.abs(expected).max()
        worst[name] = float(np.abs(np.asarray(a[name], dtype=float) - expected).max() / (scale if scale else 1.0))
    print(f"{scenario}: worst relative deviation {max(worst.values()):.2e} of {len(worst)} signals")
    assert max(worst.values()) <= 1e-6, sorted(worst.items(), key=lambda kv: -kv[1])[:5]


_LIBCOSIM_CHILD = r'''
import json, math, sys
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
log_output_level(CosimLogLevel.ERROR)
execution = CosimExecution.from_ssp_file(sys.argv[1])
last = CosimObserver.create_last_value()
execution.add_observer(last)
assert execution.simulate_until(int(float(sys.argv[2]) * 1e9)), "simulate_until failed"
out = {}
for info in execution.slave_infos():
    name = info.name.decode()
    if name in ("hydraulics", "winch", "crane"):
        refs = [(v.name.decode(), v.reference) for v in execution.slave_variables(info.index)
                if v.type == CosimVariableType.REAL.value]
        values = last.last_real_values(info.index, [r for _, r in refs])
        out.update({f"{name}.{n}": v for (n, _), v in zip(refs, values)})
print(json.dumps(out))
'''


def test_the_exported_hydraulic_ssp_with_native_fmus_runs_in_libcosimpy_without_ld_preload_or_pythonpath(native):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_PRELOAD")}
    proc = subprocess.run([sys.executable, "-c", _LIBCOSIM_CHILD, str(native["ssp"]), "1.0"], capture_output=True,
                          text=True, env=env, timeout=600, cwd="/")
    assert proc.returncode == 0, proc.stderr[-3000:]
    values = json.loads(proc.stdout.strip().splitlines()[-1])
    assert values and all(math.isfinite(v) for v in values.values())
    # and as cranesim's master runs the same package (libcosim's fixed-step semantics, 1e-9 apart on
    # every system the crosscheck tests hold; 1e-6 of each signal's magnitude here)
    import cranesim

    ours = cranesim.Simulation.from_ssd(native["ssp"]).run(stop_time=1.0).arrays
    compared = [name for name in values if name in ours and not name.startswith("crane.")]
    assert len(compared) >= 30
    for name in compared:
        assert values[name] == pytest.approx(float(ours[name][-1]), rel=1e-6, abs=1e-9), name


# ----------------------------------------------------------------------------- bad input
def test_a_unit_whose_law_has_no_c_form_is_refused_at_export_with_exit_2_naming_the_law(monkeypatch, tmp_path,
                                                                                        capsys):
    from orchestrator.cli import main as cli
    from units.bondgraph.laws import Law
    from units.hydraulics import crane_circuit

    def python_friction(*_args):  # the slew ring's friction as a bare callable: no template, no C form
        return Law(lambda w, *_: 1.0e3 * math.tanh(w), description="hand-written slew damper")

    monkeypatch.setattr(crane_circuit, "coulomb_viscous_friction", python_friction)
    monkeypatch.setattr(crane_circuit, "_COMPILED", {})
    code = cli.main(["export", "--native", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "hand-written slew damper" in err and "no C form" in err and "Traceback" not in err
    assert not (tmp_path / "CraneHydraulics.fmu").exists()
