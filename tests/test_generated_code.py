"""The engine's generated code as a reader meets it: named bindings, named return codes,
tracebacks that show the generated line, ``--dump-generated`` and the ``--no-codegen`` path
(docs/architecture.md#a-generated-phase)."""

from __future__ import annotations

import gc
import json
import linecache
import subprocess
import sys
import traceback

import pytest
from conftest import REPO, gain_chain

from orchestrator.crane.shipped import SYSTEMS_DIR
from orchestrator.engine.codegen import GeneratedCode, comment, identifier
from orchestrator.engine.master import Execution
from orchestrator.model.system import load_system
from orchestrator.scenario.simulation import Simulation


def cranesim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=REPO)


def test_bindings_are_named_after_what_they_hold_and_kept_apart_when_names_meet():
    code = GeneratedCode("phase")
    first, second, again = object(), object(), None
    assert code.bind(first, "crane-1_do_step") == "crane_1_do_step"
    assert code.bind(second, "crane-1_do_step") == "crane_1_do_step_2"
    again = code.bind(first, "another hint")
    assert again == "crane_1_do_step"  # one object, one name
    assert identifier("3dof") == "_3dof" and identifier("class") == "_class" and identifier("load.x") == "load_x"
    # a name the generated code reads as a constant is never taken by a binding
    assert code.bind(object(), "SET_FAILED") == "SET_FAILED_2"


def test_a_generated_function_is_in_linecache_under_its_own_name_until_it_is_collected():
    code = GeneratedCode("phase")
    function = code.function("phase", ["t"], ["    return t + 1.0"])
    other = GeneratedCode("phase").function("phase", ["t"], ["    return t"])
    name = function.filename
    assert name.startswith("<cranesim-generated phase ") and name != other.filename
    assert linecache.getline(name, 2).strip() == "return t + 1.0"
    del function
    gc.collect()
    assert name not in linecache.cache  # a long sweep worker does not keep every source it made
    assert other.filename in linecache.cache


def test_a_unit_raising_inside_a_generated_phase_shows_the_generated_line_in_the_traceback(system_builder):
    # With --direct the phase calls the slave object's do_step itself: an exception a unit
    # lets out (a plain PythonFMU slave, not a CranesimSlave) goes through the generated code.
    ex = Execution(load_system(gain_chain(system_builder, stop=1.0)), direct=True)
    try:
        ex.initialize()

        def do_step(current_time, step_size):
            raise RuntimeError("a unit's own bug")

        ex.by_name["h"].slave.slave.do_step = do_step  # bound when the phases are generated
        with pytest.raises(RuntimeError) as caught:
            ex.step()
    finally:
        ex.terminate()
    frames = [f for f in traceback.extract_tb(caught.value.__traceback__)
              if f.filename.startswith("<cranesim-generated phase ")]
    assert len(frames) == 1
    assert frames[0].name == "phase"
    # the line of the phase that called the unit, with the unit's name in it
    assert frames[0].line.startswith("ok = h_do_step(t, ")
    shown = "".join(traceback.format_exception(caught.value))
    assert "ok = h_do_step(t, " in shown


def test_dump_generated_writes_each_generated_function_as_a_python_file(system_builder, tmp_path):
    # 21 base steps of a cycle of 2: ten cycles in a batch, the last step through a phase function
    ssd = gain_chain(system_builder, stop=0.21, step_h=0.02)
    dump, out = tmp_path / "generated", tmp_path / "out"
    proc = cranesim("run", str(ssd), "--stop-time", "0.21", "--out", str(out), "--dump-generated", str(dump))
    assert proc.returncode == 0, proc.stderr
    files = sorted(dump.glob("*.py"))
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["generated_code"]["dumped"]) == [f.name for f in files]
    kinds = {f.stem.rsplit("-", 1)[0] for f in files}
    # the recorder needs no code; no power bonds in this system: no energy monitor
    assert kinds == {"phase", "transfer", "batch"}
    for f in files:
        text = f.read_text()
        compile(text, str(f), "exec")  # a .py file a reader (or a linter) can open
        assert text.startswith(f"# <cranesim-generated {f.stem.replace('-', ' ')}>")
    batch = next(f.read_text() for f in files if f.stem.startswith("batch"))
    assert "#   g_do_step = " in batch and "def batch(k, end, execution=execution" in batch
    assert "g_stats.steps, g_stats.seconds, g_stats.max_step_seconds = g_steps, g_seconds, g_longest" in batch


def test_a_dump_folder_that_is_a_file_is_refused_with_exit_code_2(system_builder, tmp_path):
    ssd = gain_chain(system_builder, stop=0.1)
    taken = tmp_path / "taken"
    taken.write_text("a file\n")
    proc = cranesim("run", str(ssd), "--out", str(tmp_path / "out"), "--dump-generated", str(taken / "sub"))
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert "cannot make the folder for the generated code" in proc.stderr and str(taken / "sub") in proc.stderr
    assert not (tmp_path / "out").exists()


def test_no_codegen_runs_a_shipped_scenario_to_a_byte_identical_results_csv(tmp_path):
    # the demo's first 1.5 s: timelines, the recorder, the energy monitor; the generated run
    # goes in batches between the scenario's actions, the plain one step by step
    runs = {}
    for flag in ("", "--no-codegen"):
        out = tmp_path / (flag or "generated")
        proc = cranesim("run", str(REPO / "scenarios" / "demo.yaml"), "--stop-time", "1.5", "--quiet", "--out",
                        str(out), *([flag] if flag else []))
        assert proc.returncode == 0, proc.stderr
        runs[flag] = ((out / "results.csv").read_bytes(), json.loads((out / "summary.json").read_text()))
    (generated, gen_summary), (plain, plain_summary) = runs[""], runs["--no-codegen"]
    assert gen_summary["generated_code"]["batches"] > 0
    assert plain_summary["generated_code"] == {"enabled": False, "batches": 0, "dumped": None}
    assert plain == generated
    assert plain_summary["power_bonds"] == gen_summary["power_bonds"]


def test_the_plain_path_is_an_argument_of_the_python_api():
    sim = Simulation.from_ssd(SYSTEMS_DIR / "ideal" / "SystemStructure.ssd", codegen=False)
    result = sim.run(stop_time=0.01)
    assert result.ok and result.summary["generated_code"]["enabled"] is False


def test_a_name_with_a_newline_stays_inside_the_comment_that_shows_it():
    # a model description may name a variable "y\nimport os": as a comment it must stay one line
    name = "g.y\nraise SystemExit(3)\u2028x"
    assert "\n" not in comment(name) and "\u2028" not in comment(name)
    function = GeneratedCode("phase").function("phase", [], [f"    # {comment(name)}", "    return 1"])
    assert function() == 1
