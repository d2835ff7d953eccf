"""The markers the fast loop (`pytest -m "not slow"`) relies on are where conftest says they are
(docs/architecture.md#testing)."""

from __future__ import annotations

from pathlib import Path

from conftest import FIXTURE_MARKS, SLOW_MODULES

TESTS = Path(__file__).resolve().parent


def test_every_module_the_slow_table_names_is_a_test_module():
    assert sorted(m for m in SLOW_MODULES if not (TESTS / f"{m}.py").is_file()) == []


def test_every_test_of_this_session_carries_the_marks_its_fixtures_and_module_imply(request):
    items = request.session.items
    assert any(item.nodeid.endswith(request.node.name) for item in items)  # the session's own items
    wrong = []
    for item in items:
        implied = {m for name in set(item.fixturenames) & FIXTURE_MARKS.keys() for m in FIXTURE_MARKS[name]}
        if Path(str(item.fspath)).stem in SLOW_MODULES:
            implied.add("slow")
        missing = implied - {m.name for m in item.iter_markers()}
        if missing:
            wrong.append((item.nodeid, sorted(missing)))
    assert wrong == []



def test_the_ci_command_deselects_nothing():
    # .ci/run ends with `python -m pytest -q`: a marker filter in addopts would drop the slow
    # tests from CI without a word
    import shlex
    import tomllib

    options = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    addopts = shlex.split(options["addopts"])
    assert "--strict-markers" in addopts
    assert not any(a == "-m" or a.startswith("-m") or a.startswith("--deselect") or a == "-k" for a in addopts)
    assert {m.split(":")[0] for m in options["markers"]} == {"slow", "browser", "realtime"}
    assert (TESTS.parent / ".ci" / "run").read_text().rstrip().endswith("python -m pytest -q")
