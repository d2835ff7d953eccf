"""The hydraulic circuits on the compiled C kernel: parity with the Python reference on the
shipped full-hydraulics scenarios, KPIs within their assertion margins, the FMU carrying and
running its library, exact FMU-state round trips, the kernel chosen by a unit parameter, and
the build and run without a compiler."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from units.bondgraph import Stepper
from units.bondgraph.native import NativeStepper, find_compiler, library_name, make_stepper
from units.hydraulics.crane_circuit import CraneHydraulicsModel, CraneHydraulicsParams
from units.hydraulics.winch_circuit import WinchHydraulicsModel, WinchHydraulicsParams

needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _crane_inputs(k: int) -> tuple[float, ...]:
    """Demands and the multibody side's motions at step k: both cylinders and the slew moving."""
    t = k * 1e-3
    v = 0.06 * math.sin(2.0 * t)
    return (0.1 * math.sin(t), v, -v, 0.05 * math.sin(t), 1.2 + 0.02 * math.sin(2.0 * t), 0.9 * v, 1.0, -0.9 * v)


def _crane_run(model: CraneHydraulicsModel, st, k0: int, n: int) -> list[tuple[float, ...]]:
    out = []
    for k in range(k0, k0 + n):
        o = model.step_values(st, *_crane_inputs(k), 1e-3)
        out.append((o.boom_cyl_force, o.jib_cyl_force, o.slew_torque, o.pump_pressure, o.pressure_min))
    return out


def _winch_run(model: WinchHydraulicsModel, st, k0: int, n: int) -> list[tuple[float, ...]]:
    out = []
    for k in range(k0, k0 + n):
        t = k * 1e-3
        o = model.step_values(st, -1.5 if t > 0.05 else 0.0, 98.1e3 * (1.0 + 0.05 * math.sin(9.0 * t)), 1e-3)
        out.append((o.wire_length, o.wire_length_rate, o.motor_p_a, o.motor_p_b, o.pump_pressure))
    return out


@needs_cc
@pytest.mark.parametrize("make, run", [(CraneHydraulicsModel, _crane_run), (WinchHydraulicsModel, _winch_run)],
                         ids=["crane", "winch"])
def test_fmu_state_round_trip_restores_the_c_kernel_exactly_and_a_get_state_changes_nothing(make, run):
    model = make()
    untouched = model.make_state()
    assert isinstance(untouched.stepper, NativeStepper)
    reference = run(model, untouched, 0, 700)

    st = model.make_state()
    first = run(model, st, 0, 350)
    saved = json.loads(json.dumps(model.checkpoint(st)))  # what the FMU serialises
    continued = run(model, st, 350, 350)
    restored = model.restore(saved)
    again = run(model, restored, 350, 350)
    assert first + continued == reference  # bit for bit: the get-state changed nothing
    assert again == continued  # bit for bit: the restore is exact, step size included


@needs_cc
def test_a_library_that_does_not_load_is_compiled_afresh(tmp_path, monkeypatch):
    from units.bondgraph.native import load_kernel

    monkeypatch.setenv("CRANESIM_CACHE", str(tmp_path))
    model = WinchHydraulicsModel().compiled
    stale = tmp_path / "native" / library_name(model)
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"\x7fELF not a library for this machine")
    kernel = load_kernel(model)
    assert kernel.path == stale and stale.read_bytes()[:4] == b"\x7fELF" and stale.stat().st_size > 1000
    assert kernel.rhs(list(model.x0), [0.0] * len(model.input_names)) == model.rhs(0.0, list(model.x0),
                                                                               [0.0] * len(model.input_names))


def test_the_kernel_is_chosen_by_a_parameter_and_c_is_the_default():
    assert CraneHydraulicsParams().kernel == "c" and WinchHydraulicsParams().kernel == "c"
    assert isinstance(CraneHydraulicsModel(CraneHydraulicsParams(kernel="python")).make_state().stepper, Stepper)
    assert isinstance(WinchHydraulicsModel(WinchHydraulicsParams(kernel="python")).make_state().stepper, Stepper)
    with pytest.raises(ValueError, match="kernel must be one of"):
        CraneHydraulicsParams(kernel="fortran")


@needs_cc
def test_c_kernel_steps_the_crane_circuit_within_1e_4_of_each_outputs_range_of_the_reference():
    """Open loop, 1.5 s of moving cylinders, against the Python reference (VODE restarted at
    every input change, rtol 1e-9).

    Measured: the C kernel at its default rtol 1e-6 lies within 4.2e-5 of each output's range
    (and so does it at rtol 1e-9: that is the reference's own floor, set by the pressures'
    10 Pa absolute tolerance); the Python kernel at its default within 5.5e-4. 1e-4 holds the
    C kernel to its measured accuracy with a factor 2.4 to spare.
    """
    runs = {}
    for kernel, rtol, restart in (("c", 1e-6, False), ("python", 1e-6, False), ("python", 1e-9, True)):
        model = CraneHydraulicsModel(CraneHydraulicsParams(kernel=kernel, rtol=rtol, restart=restart))
        runs[(kernel, rtol)] = np.array(_crane_run(model, model.make_state(), 0, 1500))
    ref = runs[("python", 1e-9)]
    span = np.ptp(ref, axis=0)
    c_error = np.abs(runs[("c", 1e-6)] - ref).max(axis=0) / span
    python_error = np.abs(runs[("python", 1e-6)] - ref).max(axis=0) / span
    print(f"share of range off the reference: c {c_error.max():.2e}, python {python_error.max():.2e}")
    assert c_error.max() <= 1e-4, c_error


# ----------------------------------------------------------------------------- scenarios
# every shipped scenario on the full-hydraulics system
# The three the issue names: the reference costs about 2 minutes of the suite per scenario,
# and the heave-compensation pair's KPIs on the C kernel are asserted by the shipped runs.
HYDRAULIC_SCENARIOS = ("hydraulic_lift", "recovery", "winch_lift")
# The hanging payload's attitude: nothing restores its yaw about the wire, so a neutral mode
# integrates any difference between two runs. In recovery (after the C and mechanics changes
# of issue 20) its quaternion z component, range 0.019, ends 1.3e-4 apart: 0.66 % of that
# range, 0.015 degrees of yaw. Such a component is held to 5e-4 absolute (0.06 degrees)
# instead of 0.5 % of its range; every other signal keeps the 0.5 %.
_PAYLOAD_ATTITUDE = ("crane.load.qw", "crane.load.qx", "crane.load.qy", "crane.load.qz")
_ATTITUDE_TOLERANCE = 5e-4
_ASSERT = re.compile(r"^\s*(\w+)\s*(<=|>=|<|>)\s*([-+0-9.eE]+)\s*$")
_KERNEL = {"c": {}, "reference": {"solver.kernel": "python", "solver.rtol": 1e-10, "solver.restart": True,
                                   "solver.atol_scale": 1e-4}}


def _until_contact_parts(a: dict, b: dict) -> int:
    """Rows up to where the two runs' payload deck contact first differs (all rows if never).

    A payload grazing the heaving deck touches it or not by differences far below any
    tolerance, and the runs go separate ways from there: measured in recovery.yaml at
    52.3 s, where the C kernel at rtol 1e-6 and at 1e-10 part as well (3.4e-4 of a range
    apart until then). Pointwise parity is only defined up to that event.
    """
    key = "crane.load.contact"
    if key not in a:
        return len(a["time"])
    differ = np.nonzero(np.asarray(a[key]) != np.asarray(b[key]))[0]
    return int(differ[0]) if differ.size else len(a["time"])


def _kpi_window_end(name: str) -> float:
    """End of a scenario's main KPI window (its stop time when the window runs to the end)."""
    from orchestrator.scenario.scenario import Scenario

    sc = Scenario.load(REPO / "scenarios" / f"{name}.yaml")
    return float(sc.kpi_window[1] if sc.kpi_window[1] is not None else sc.stop_time)


def _run_scenario(name: str, kernel: str, out: Path):
    from orchestrator.observers.recording import read_csv
    from orchestrator.scenario.scenario import Scenario

    overrides = {f"{unit}.{k}": v for unit in ("hydraulics", "winch") for k, v in _KERNEL[kernel].items()}
    _, kpis, assertions = Scenario.load(REPO / "scenarios" / f"{name}.yaml").run(
        out, overrides=overrides or None, plots=False, direct=True)
    return read_csv(out / "results.csv"), kpis, assertions


@needs_cc
@pytest.mark.parametrize("name", HYDRAULIC_SCENARIOS)
def test_c_kernel_matches_the_python_reference_and_keeps_the_kpis_within_their_margins(tmp_path, name):
    """Every recorded signal within 0.5 % of its range; every asserted KPI moved by less than
    its margin to the assertion's threshold.

    The Python reference is the Python kernel restarted at every input change, at rtol 1e-10
    and 1e-4 of the declared absolute tolerances: it and the C kernel at those settings agree
    to 1.1e-5 of each signal's range over hydraulic_lift, so it is the solution to well
    below the bound. Measured against it, the C kernel at its defaults: ahc_*_hydraulic
    1.5e-3, recovery 3.4e-4, hydraulic_lift 1.1e-4, winch_lift 6.5e-5 of a range (the Python
    kernel at its defaults, VODE's history carried across the input jumps of every step, lies
    up to 16 % away in hydraulic_lift's transients). Signals whose range is below 1e-6 in their SI unit (the
    locked crane's payload velocity in winch_lift, 1e-7 m/s of round-off) carry no dynamics
    to compare and are held to 1e-5 absolute instead. The comparison ends where the runs'
    payloads part at a grazing deck contact (:func:`_until_contact_parts`), after the main KPI
    window. Slow (the reference: about 2 minutes per scenario on a 2-core machine).
    """
    ours, kpis, assertions = _run_scenario(name, "c", tmp_path / "c")
    ref, ref_kpis, _ = _run_scenario(name, "reference", tmp_path / "ref")
    assert ours.keys() == ref.keys()
    end = _until_contact_parts(ours, ref)
    # the compared part holds the main KPI window (what the per-KPI windows after it measure
    # is held to its assertion margin below, like every KPI)
    assert float(ref["time"][end - 1]) >= _kpi_window_end(name) - 0.02
    worst = []
    for column, values in ref.items():
        a, b = np.asarray(values, dtype=float)[:end], np.asarray(ours[column], dtype=float)[:end]
        assert a.shape == b.shape, column
        span = float(np.ptp(a))
        deviation = float(np.max(np.abs(a - b))) if a.size else 0.0
        if span < 1e-6:
            assert deviation <= 1e-5, (column, deviation)
        elif column in _PAYLOAD_ATTITUDE and deviation <= _ATTITUDE_TOLERANCE:
            continue
        else:
            worst.append((deviation / span, column))
    worst.sort(reverse=True)
    print(f"{name}: compared to t = {float(ref['time'][end - 1]):g} s; worst deviations (share of range) {worst[:3]}")
    assert worst[0][0] <= 0.005, worst[:5]

    assert assertions and all(a["passed"] for a in assertions), assertions
    for a in assertions:
        m = _ASSERT.match(a["assert"])
        assert m, a["assert"]
        kpi, threshold = m.group(1), float(m.group(3))
        margin = abs(ref_kpis[kpi] - threshold)
        assert abs(kpis[kpi] - ref_kpis[kpi]) < margin, (kpi, kpis[kpi], ref_kpis[kpi], threshold)


# ----------------------------------------------------------------------------- the FMU
_CHILD = r"""
import json, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, steps = sys.argv[1], int(sys.argv[2])
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="h")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
names = ["slew.rate_ref", "boom_cyl.velocity_ref", "jib_cyl.velocity_ref", "slew.rate", "boom_cyl.stroke",
         "boom_cyl.velocity", "jib_cyl.stroke", "jib_cyl.velocity"]
rows = []
exec(sys.argv[3], globals())  # defines inputs(k)
for k in range(steps):
    s.setReal([vr[n] for n in names], list(inputs(k)))
    s.doStep(k * 1e-3, 1e-3)
    rows.append(s.getReal([vr["boom_cyl.force"], vr["jib_cyl.force"], vr["slew.torque"], vr["pump.pressure"],
                           vr["pressure.min"]]))
s.terminate()
s.freeInstance()
print(json.dumps(rows))
from orchestrator.slaves.process import end_process
end_process(0)  # PythonFMU 0.7.0's exit-time clean-up aborts some processes (orchestrator.slaves.process)
"""

_INPUTS_SRC = '''
import math
def inputs(k):
    t = k * 1e-3
    v = 0.06 * math.sin(2.0 * t)
    return (0.1 * math.sin(t), v, -v, 0.05 * math.sin(t), 1.2 + 0.02 * math.sin(2.0 * t), 0.9 * v, 1.0, -0.9 * v)
'''


@needs_cc
def test_the_fmu_carries_its_c_kernel_and_a_fresh_process_without_a_compiler_runs_it(tmp_path):
    from orchestrator.crane.build import ensure_fmu

    fmu = ensure_fmu("CraneHydraulics")
    model = CraneHydraulicsModel()
    with zipfile.ZipFile(fmu) as z:
        assert f"resources/units/bondgraph/_native/{library_name(model.c_program())}" in z.namelist()
    # no compiler and an empty cache: the only C kernel the child can run is the FMU's own
    env = {"PATH": "/usr/bin:/bin", "CC": str(tmp_path / "no-cc"), "CRANESIM_CACHE": str(tmp_path / "cache"),
           "PYTHONPATH": str(REPO), "HOME": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(fmu), "400", _INPUTS_SRC], capture_output=True,
                          text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from_fmu = np.array(json.loads(proc.stdout.strip().splitlines()[-1]))
    assert not (tmp_path / "cache" / "native").exists()  # nothing was compiled or needed compiling
    c_rows = np.array(_crane_run(model, model.make_state(), 0, 400))
    python = CraneHydraulicsModel(CraneHydraulicsParams(kernel="python"))
    py_rows = np.array(_crane_run(python, python.make_state(), 0, 400))
    np.testing.assert_allclose(from_fmu, c_rows, rtol=1e-12, atol=0.0)  # the same machine code ran
    assert np.abs(from_fmu - py_rows).max() > 1e-9 * np.abs(py_rows).max()  # and it was not the Python kernel


def test_without_a_compiler_the_build_says_so_in_one_line_and_the_fmu_runs_the_python_kernel(
        tmp_path, monkeypatch, capsys):
    from orchestrator.crane.build import ensure_fmu
    from orchestrator.verify.compliance import check_fmu

    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))  # a missing compiler, as on a bare machine
    monkeypatch.setenv("CRANESIM_CACHE", str(tmp_path / "cache"))
    assert find_compiler() is None
    fmu = ensure_fmu("WinchHydraulics", cache=tmp_path / "fmus")
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert lines == ["cranesim build: WinchHydraulics: no C compiler (cc/gcc, or $CC) found: "
                     "the FMU runs the Python kernel"]
    with zipfile.ZipFile(fmu) as z:
        assert not [n for n in z.namelist() if n.endswith(".so") and "_native" in n]
    # validated and run in fresh processes (fmpy, libcosim, state round trip), all without a compiler
    assert check_fmu(fmu, stop_time=0.05, step_size=0.001) == []

    notes: list[str] = []
    model = WinchHydraulicsModel()
    stepper = make_stepper(model.compiled, "c", notes=notes)
    assert isinstance(stepper, Stepper)
    assert notes == ["WinchHydraulics: no C compiler (cc/gcc, or $CC) found: using the Python kernel"]
    st = model.make_state()
    assert isinstance(st.stepper, Stepper) and math.isfinite(_winch_run(model, st, 0, 50)[-1][0])


# ----------------------------------------------------------------------------- non-smooth laws
def _crane_case(kernel: str, case: str, rtol: float = 1e-6, restart: bool = False) -> np.ndarray:
    model = CraneHydraulicsModel(CraneHydraulicsParams(kernel=kernel, rtol=rtol, restart=restart))
    st = model.make_state()
    rows = []
    for k in range(1500):
        on = k * 1e-3 > 0.05
        if case == "stall":  # the boom at its end stop, full extending demand: the pump and A's relief valve
            args = (0.0, 0.3 if on else 0.0, 0.0, 0.0, 3.0, 0.0, 1.0, 0.0)
        else:  # the jib dragged out at 0.4 m/s against its closed valve: A's make-up valve, B's relief
            args = (0.0, 0.0, 0.0, 0.0, 2.4, 0.0, 1.0 + 0.4 * k * 1e-3, 0.4 if on else 0.0)
        o = model.step_values(st, *args, 1e-3)
        rows.append((o.boom_cyl_p_a, o.boom_cyl_p_b, o.jib_cyl_p_a, o.jib_cyl_p_b, o.pump_pressure))
    return np.array(rows)


def _winch_brake_cycle(kernel: str, rtol: float = 1e-6, restart: bool = False) -> np.ndarray:
    model = WinchHydraulicsModel(WinchHydraulicsParams(kernel=kernel, rtol=rtol, restart=restart))
    st = model.make_state()
    rows = []
    for k in range(2500):
        t = k * 1e-3
        ref = -1.5 if 0.1 < t < 0.7 else (1.0 if t > 1.8 else 0.0)  # hoist, stop and brake, pay out
        o = model.step_values(st, ref, 98.1e3, 1e-3)
        rows.append((o.wire_length, o.drum_speed, o.motor_p_a, o.motor_p_b, o.pump_pressure, o.brake_engaged))
    return np.array(rows)


@needs_cc
@pytest.mark.parametrize("case", ["stall", "pull", "brake"])
def test_c_kernel_integrates_through_relief_make_up_valves_and_the_brake_like_the_reference(case):
    """Each case drives the circuit onto its kinks (a relief valve cracking, a make-up valve
    feeding a chamber pulled below tank pressure, the brake's saturating torque) and stays
    there. Within 1e-3 of each signal's range of the Python reference (measured: 2.4e-4 at
    the relief, where the reference's own floor is 1.4e-4).
    """
    if case == "brake":
        ours, ref = _winch_brake_cycle("c"), _winch_brake_cycle("python", 1e-9, True)
        engaged = ours[:, 5]
        assert engaged[1400] > 0.9 and engaged[-1] < 0.1  # it held, and let go again
        held = ours[1500:1800, 0]
        assert np.ptp(held) < 1e-3  # the braked drum holds the 10 t payload to a millimetre
    else:
        ours, ref = _crane_case("c", case), _crane_case("python", case, 1e-9, True)
        if case == "stall":
            assert 349.0e5 < ours[-1, 0] < 352.0e5  # boom A at the 350 bar relief
        else:
            assert 0.0 < ours[-1, 2] < 1.0e5 and 350.0e5 < ours[-1, 3] < 360.0e5  # A fed by make-up, B relieved
    span = np.maximum(np.ptp(ref, axis=0), 1e-9)
    error = np.abs(ours - ref).max(axis=0) / span
    assert error.max() <= 1e-3, error


# ----------------------------------------------------------------------------- the unit logic in C
def _crane_logic_inputs(k: int) -> tuple[float, ...]:
    """Demands that reverse, saturate and stop (every branch of the drivers and the set point), and a
    stroke driven past both end stops (the clamp)."""
    t = k * 1e-3
    v = 0.35 * math.sin(3.0 * t) if t < 2.0 else 0.0
    return (0.25 * math.sin(2.0 * t) if t < 2.5 else 0.0, v, -0.8 * v, 0.05 * math.sin(t),
            1.5 + 1.8 * math.sin(1.5 * t), 0.9 * v, 1.2, -0.7 * v)


def _winch_logic_inputs(k: int) -> tuple[float, float]:
    """Hoist, stop on the brake, pay out into the length limit (wire.length_max lowered to reach it),
    a non-finite demand, a varying tension."""
    t = k * 1e-3
    ref = -1.5 if 0.05 < t < 0.8 else (2.5 if 1.4 < t < 2.6 else (math.nan if 2.6 <= t < 2.65 else 0.0))
    return ref, 98.1e3 * (1.0 + 0.05 * math.sin(9.0 * t))


@needs_cc
@pytest.mark.parametrize("unit", ["crane", "winch"])
def test_the_c_unit_logic_gives_the_python_logic_s_outputs_bit_for_bit_on_the_same_kernel(unit):
    """csrc/*.c is the second hand of the valve drivers, spool lags, pump set point, brake, limit
    switches, line-A charging and cavitation flag, and the Python model the reference: on the same
    C kernel every output of every step is the same double (the C keeps Python's operation order
    and its min/max tie rule), so nothing is left to a tolerance."""
    from units.hydraulics import crane_circuit, winch_circuit

    if unit == "crane":
        module, make, inputs = crane_circuit, (lambda logic: CraneHydraulicsModel(logic=logic)), _crane_logic_inputs
        start = crane_circuit.CraneInputs(*inputs(0))
    else:
        module, inputs = winch_circuit, _winch_logic_inputs
        params = WinchHydraulicsParams(wire_length_max=10.6, cavitation_pressure=25.0e5)

        def make(logic):
            return WinchHydraulicsModel(params, logic=logic)
        start = winch_circuit.WinchInputs(*inputs(0))
    rows = {}
    for logic in ("c", "python"):
        model = make(logic)
        st = model.make_state(start)
        assert (st.native is not None) == (logic == "c")
        out = [tuple(getattr(st.outputs, n) for n in module.OUTPUT_NAMES)]
        for k in range(3000):
            o = model.step_values(st, *inputs(k), 1e-3)
            out.append(tuple(getattr(o, n) for n in module.OUTPUT_NAMES))
        rows[logic] = out
    assert rows["c"] == rows["python"]
    seen = np.array(rows["python"], dtype=float)
    # the cases were reached: spools saturated both ways, the cavitation flag raised and cleared
    if unit == "crane":
        assert seen[:, module.OUTPUT_NAMES.index("boom_cyl_spool")].max() > 0.99
        assert seen[:, module.OUTPUT_NAMES.index("boom_cyl_spool")].min() < -0.99
    else:
        length = seen[:, module.OUTPUT_NAMES.index("wire_length")]
        assert length.max() >= 10.6 - 1e-3  # the limit switch stopped it there
        assert length.max() < 10.7  # and it stopped within 0.1 m (2 m/s through the 0.03 s spool lag)
    cav = seen[:, module.OUTPUT_NAMES.index("cavitation")]
    assert unit == "crane" or (cav.any() and not cav.all())


@needs_cc
def test_the_c_start_state_is_the_graph_s_for_any_start_efforts():
    """csrc/crane_unit.c computes the start pressures from the start efforts (what
    CraneHydraulicsParams.start_pressures does): the same doubles for efforts either side of zero."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        f = rng.uniform(-3e6, 3e6, size=3)
        params = CraneHydraulicsParams(boom_force0=f[0], jib_force0=f[1], slew_torque0=f[2] / 3.0,
                                       rod_pressure0=rng.uniform(5e5, 40e5))
        model = CraneHydraulicsModel(params)
        assert model._native_unit().start_state() == list(model.compiled.x0)
        assert model.c_program().c_text() == CraneHydraulicsModel().c_program().c_text()  # one library for all
    winch = WinchHydraulicsModel(WinchHydraulicsParams(wire_length0=33.0, line_pressure0=7e5))
    assert winch._native_unit().start_state() == list(winch.compiled.x0)


def test_compiled_circuits_are_kept_in_a_bounded_least_recently_used_cache(monkeypatch):
    """A sweep over many start lengths compiles a circuit per case; the process keeps the last few."""
    from units.bondgraph.cache import BoundedCache
    from units.hydraulics import winch_circuit

    monkeypatch.setattr(winch_circuit, "_COMPILED", BoundedCache(3))
    params = [WinchHydraulicsParams(wire_length0=10.0 + i) for i in range(5)]
    first = winch_circuit.compile_winch_hydraulics(params[0])
    for p in params[1:3]:
        winch_circuit.compile_winch_hydraulics(p)
    assert winch_circuit.compile_winch_hydraulics(params[0]) is first  # a hit, and now the most recent
    for p in params[3:]:
        winch_circuit.compile_winch_hydraulics(p)
    assert len(winch_circuit._COMPILED) == 3
    assert winch_circuit.compile_winch_hydraulics(params[0]) is first  # kept: it was used last but two
    assert (params[1], False) not in winch_circuit._COMPILED  # the least recently used went first
    with pytest.raises(ValueError, match="at least 1"):
        BoundedCache(0)


@needs_cc
def test_the_c_unit_counts_its_integrator_steps_where_the_stepper_reports_them():
    model = CraneHydraulicsModel()
    st = model.make_state()
    _crane_run(model, st, 0, 50)
    stats = st.stepper.stats()
    assert stats["steps"] >= 50 and stats["jacobians"] >= stats["steps"] and stats["rhs_evals"] >= 3 * stats["steps"]


def test_both_circuits_take_their_solver_settings_from_one_base_and_check_them_alike():
    from units.hydraulics.circuit_solver import CircuitSolver

    for cls in (CraneHydraulicsParams, WinchHydraulicsParams):
        assert issubclass(cls, CircuitSolver)
        for bad in ({"kernel": "fortran"}, {"rtol": 0.0}, {"atol_scale": math.nan}):
            with pytest.raises(ValueError, match="kernel must be one of|must be positive and finite"):
                cls(**bad)
