"""The engine's own mistakes and the user's, said clearly: unknown inputs with the closest
names, ECCO's yes/no and count parameters typed, and what fails while a run closes kept in
its summary instead of being swallowed (issue 24, item 7)."""

from __future__ import annotations

import pytest
from conftest import gain_chain

from orchestrator.engine.master import EccoParameters, Execution
from orchestrator.errors import InputError
from orchestrator.model.system import load_system
from orchestrator.scenario.scenario import Scenario
from orchestrator.scenario.simulation import Simulation
from orchestrator.slaves.direct import DirectSlave


@pytest.fixture
def gain_execution(system_builder):
    ex = Execution(load_system(gain_chain(system_builder, stop=1.0)))
    ex.initialize()
    yield ex
    ex.terminate()


def test_setting_an_input_the_unit_lacks_names_it_and_the_closest_inputs(gain_execution):
    with pytest.raises(InputError) as caught:
        gain_execution.set_input("g", "uu", 1.0)
    assert "g.uu is not an input of the system" in caught.value.message
    assert "closest: g.u" in caught.value.message
    # an output is no input either, and nothing is written
    with pytest.raises(InputError, match="g.y is not an input"):
        gain_execution.set_input("g", "y", 1.0)
    assert gain_execution.manipulations == 0


def test_setting_an_input_of_an_unknown_instance_names_the_closest_instances(gain_execution):
    with pytest.raises(InputError) as caught:
        gain_execution.set_input("gg", "u", 1.0)
    assert "gg.u: the system has no instance 'gg'" in caught.value.message and "closest: g" in caught.value.message
    with pytest.raises(InputError, match="no instance 'nobody'"):
        gain_execution.value("nobody", "y")
    with pytest.raises(InputError, match="g.z is no output or input"):
        gain_execution.value("g", "z")


def test_ecco_rollback_is_a_yes_or_no_and_max_retries_a_whole_number():
    limits = dict(initial_step=0.01, min_step=0.001, max_step=0.1)
    params = EccoParameters(**limits, rollback=1, max_retries=3.0)
    assert params.rollback is True and params.max_retries == 3 and isinstance(params.max_retries, int)
    assert EccoParameters(**limits).rollback is False and EccoParameters(**limits).max_retries == 8
    for wrong in (dict(rollback=0.5), dict(rollback="yes"), dict(max_retries=2.5), dict(max_retries=-1),
                  dict(max_retries=True)):
        with pytest.raises(TypeError):
            EccoParameters(**limits, **wrong)


@pytest.mark.parametrize(("entries", "expected"), [("rollback: 1", "true or false"),
                                                   ("max_retries: 2.5", "a whole number of retakes >= 0"),
                                                   ("rollback: false, max_retries: -2", "a whole number")])
def test_a_scenario_ecco_section_with_a_wrong_rollback_or_max_retries_names_its_line(system_builder, entries,
                                                                                     expected):
    gain_chain(system_builder, 10.0)
    path = system_builder.folder / "scenario.yaml"
    path.write_text(f"system: SystemStructure.ssd\nstop_time: 1\nalgorithm: ecco\necco: {{{entries}}}\n")
    with pytest.raises(InputError) as caught:
        Scenario.load(path)
    assert caught.value.file == str(path) and caught.value.line == 4
    assert expected in caught.value.expected


def test_a_scenario_ecco_section_reads_rollback_and_max_retries_typed(system_builder):
    gain_chain(system_builder, 10.0)
    path = system_builder.folder / "scenario.yaml"
    path.write_text("system: SystemStructure.ssd\nstop_time: 1\nalgorithm: ecco\n"
                    "ecco: {rollback: true, max_retries: 3, abs_tolerance: 0.01}\n")
    assert Scenario.load(path).ecco == {"rollback": True, "max_retries": 3, "abs_tolerance": 0.01}


class _FinishFails:
    every = 1

    def start(self, execution) -> None:
        pass

    def observe(self, execution, step_index, time) -> None:
        pass

    def finish(self, execution) -> None:
        raise OSError("the disk went away")


def test_what_fails_while_a_run_closes_is_in_its_summary_not_swallowed(system_builder, monkeypatch):
    def terminate(self) -> None:
        raise RuntimeError("terminate on purpose")

    monkeypatch.setattr(DirectSlave, "terminate", terminate)
    sim = Simulation.from_ssd(gain_chain(system_builder, stop=0.1), direct=True)
    result = sim.run(stop_time=0.1, observers=[_FinishFails()])
    # the run itself completed: closing comes after its results
    assert result.ok, result.summary["error"]
    assert "_FinishFails could not finish: OSError: the disk went away" in result.summary["warnings"]
    closing = [m for m in result.summary["unit_messages"] if "fmi2Terminate failed after the run" in m["message"]]
    assert sorted(m["instance"] for m in closing) == ["g", "h"]
    assert all("terminate on purpose" in m["message"] and m["status"] == "warning" for m in closing)
