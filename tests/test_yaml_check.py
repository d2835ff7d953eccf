"""One validator for scenario, sweep and operator-mapping files (orchestrator/formats/yaml_check.py;
issue 24, item 6): each check refuses a wrong value with the file, the line and what was expected,
and the three readers give the same answer to the same mistake."""

from __future__ import annotations

import textwrap

import pytest

from orchestrator.errors import InputError
from orchestrator.formats.yaml_check import YamlCheck, is_number
from orchestrator.formats.yaml_lines import load_yaml
from orchestrator.realtime.input import load_mapping as load_operator_mapping
from orchestrator.scenario.scenario import Scenario
from orchestrator.sweeps.spec import load_sweep


def _doc(tmp_path, text: str):
    path = tmp_path / "f.yaml"
    path.write_text(textwrap.dedent(text))
    return load_yaml(path), str(path)


def test_numbers_are_finite_ints_and_floats_but_not_booleans():
    assert is_number(3) and is_number(-2.5) and not is_number(True) and not is_number(float("nan"))
    assert not is_number("3") and not is_number(None) and not is_number(float("inf"))


@pytest.mark.parametrize(("check", "text", "message", "line", "expected"), [
    (lambda v, d: v.positive(d, "stop_time"), "a: 1\nstop_time: -2\n", "stop_time is -2", 2,
     "a positive number of seconds"),
    (lambda v, d: v.mapping(d, "outputs", "outputs: {...}"), "outputs: [1]\n", "outputs must be a mapping", 1,
     "outputs: {...}"),
    (lambda v, d: v.text(d, "system", "a path"), "system: 3\n", "system must be text", 1, "a path"),
    (lambda v, d: v.choice(d, "algorithm", ("jacobi", "ecco")), "algorithm: rk4\n", "algorithm is 'rk4'", 1,
     "one of jacobi, ecco"),
    (lambda v, d: v.known_keys(d, ("a", "b"), "top"), "a: 1\nc: 2\n", "unknown field 'top.c'", 2, "one of a, b"),
    (lambda v, d: v.whole(d["n"], "n", d.lines["n"], 1, 10), "n: 11\n", "n is 11", 1, "a whole number from 1 to 10"),
    (lambda v, d: v.whole(d["n"], "n", d.lines["n"]), "n: true\n", "n is True", 1, "a whole number >= 0"),
    (lambda v, d: v.number(d["x"], "x", d.lines["x"]), "x: .nan\n", "x is nan", 1, "a finite number"),
    (lambda v, d: v.scalar(d["p"], "p", d.lines["p"]), "p: [1, 2]\n", "p must be a number, true/false or text", 1,
     "a scalar value"),
    (lambda v, d: v.dotted("crane. load", "parameters key", 4, "e.g. crane.load.mass"), "a: 1\n",
     "parameters key 'crane. load' is not instance.variable", 4, "e.g. crane.load.mass"),
])
def test_each_check_names_the_file_the_line_and_what_was_expected(tmp_path, check, text, message, line, expected):
    doc, file = _doc(tmp_path, text)
    with pytest.raises(InputError) as exc:
        check(YamlCheck(file), doc)
    assert (exc.value.file, exc.value.line, exc.value.expected) == (file, line, expected)
    assert message in str(exc.value)


def test_good_values_pass_and_come_back_as_read(tmp_path):
    doc, file = _doc(tmp_path, "t: 2\nn: 3\nk: ship.sea.Hs\nb: true\nm: {a: 1}\n")
    v = YamlCheck(file)
    assert v.positive(doc, "t") == 2.0 and v.whole(doc["n"], "n", 2, 1, 5) == 3
    assert v.dotted(doc["k"], "axes key", 3, "") == ("ship", "sea.Hs")
    assert v.number(doc["b"], "b", 4, booleans=True) == 1.0 and v.number(doc["n"], "n", 2) == 3
    assert v.mapping(doc, "m", "") == {"a": 1}
    v.known_keys(doc, ("t", "n", "k", "b", "m"))


def test_scenario_sweep_and_mapping_files_refuse_a_blank_in_an_instance_variable_name_alike(tmp_path):
    (tmp_path / "s.yaml").write_text("system: s.ssd\nstop_time: 1\nparameters: {crane. mass: 1}\n")
    (tmp_path / "s.ssd").write_text("")
    (tmp_path / "w.yaml").write_text("scenario: s.yaml\naxes: {crane. mass: [1, 2]}\n")
    (tmp_path / "m.yaml").write_text("axes:\n  - {axis: 0, input: crane. mass, scale: 1}\n")
    for load, name in ((Scenario.load, "s.yaml"), (load_sweep, "w.yaml"), (load_operator_mapping, "m.yaml")):
        with pytest.raises(InputError, match=r"'crane\. mass' is not instance\.variable") as exc:
            load(tmp_path / name)
        assert exc.value.file == str(tmp_path / name) and exc.value.line is not None
