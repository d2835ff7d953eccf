"""A hostile corpus, generated at test time (no bomb is committed): each file or argument is
refused with exit 2 and one message naming the file, the place and what was expected, no
traceback, and nothing left on disk that should not be there."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
import zipfile

import pytest
from conftest import REPO, gain_chain, oscillator_pair


def cranesim(*args, cwd=REPO, env=None, timeout=120):
    full_env = dict(os.environ, **(env or {}))
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=full_env, timeout=timeout)


def assert_refused(proc, *messages):
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("error:") == 1, proc.stderr
    for message in messages:
        assert message in proc.stderr, proc.stderr


@pytest.fixture
def gain_system(system_builder):
    gain_chain(system_builder, 1.0)
    return system_builder.folder


def scenario(folder, body: str, name: str = "s.yaml"):
    path = folder / name
    path.write_text("system: SystemStructure.ssd\n" + textwrap.dedent(body))
    return path


# ---------------------------------------------------------------------------- YAML
def alias_bomb(levels: int = 9) -> str:
    """The "billion laughs" in YAML: 9 levels of 9 aliases, under 1 KB, 9**9 values expanded."""
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    prev = "a"
    for name in "bcdefghij"[:levels - 1]:
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name
    return "\n".join(lines) + "\n", prev


@pytest.mark.parametrize("where", ["description", "kpis.compute", "when"])
def test_a_yaml_alias_bomb_is_refused_quickly_wherever_it_sits(gain_system, where):
    bomb, last = alias_bomb()
    assert len(bomb) < 1024
    # the anchors sit under a key the scenario does not know; the refusal comes before that check
    use = {"description": f"description: *{last}\n", "kpis.compute": f"kpis: {{compute: *{last}}}\n",
           "when": f"events:\n  - {{when: *{last}, model: g, variable: u, action: override, value: 1}}\n"}[where]
    path = gain_system / "bomb.yaml"
    path.write_text("system: SystemStructure.ssd\nstop_time: 1\nx_anchors:\n" + textwrap.indent(bomb, "  ") + use)
    started = time.perf_counter()
    proc = cranesim("run", path, "--out", gain_system / "out")
    assert time.perf_counter() - started < 30  # the bomb expanded would take minutes and gigabytes
    assert_refused(proc, f"{path}:", "aliases expand the document beyond", "expected aliases adding at most")
    assert not (gain_system / "out").exists()


def test_a_sweep_file_is_guarded_against_alias_bombs_too(gain_system):
    bomb, last = alias_bomb()
    path = gain_system / "sweep.yaml"
    path.write_text("x_anchors:\n" + textwrap.indent(bomb, "  ") + f"scenario: *{last}\n")
    proc = cranesim("sweep", path, "--out", gain_system / "sw")
    assert_refused(proc, "aliases expand the document beyond")


def test_a_few_shared_anchors_are_still_fine(gain_system):
    path = scenario(gain_system, """
        stop_time: 1
        parameters: &p {g.gain: 3.0}
        initial: *p
        outputs: {variables: ["g.y"]}
    """)
    proc = cranesim("run", path, "--out", gain_system / "out", "--quiet")
    assert proc.returncode == 0, proc.stderr


HUGE = "1" + "0" * 400


@pytest.mark.parametrize("body, line", [
    (f"stop_time: {HUGE}\n", 2),
    (f"stop_time: 1\nparameters: {{g.gain: {HUGE}}}\n", 3),
    (f"stop_time: 1\noperator:\n  g.u: [[0, 0], [{HUGE}, 1]]\n", 4),
    (f"stop_time: 1\nevents:\n  - {{time: 0.5, model: g, variable: u, action: override, value: {HUGE}}}\n", 4),
    ("stop_time: 1\nparameters: {g.gain: " + "7" * 5000 + "}\n", 3),
], ids=["stop_time", "parameter", "timeline", "event", "5000-digits"])
def test_integers_beyond_64_bits_in_a_scenario_are_refused_with_their_line(gain_system, body, line):
    path = gain_system / "s.yaml"
    path.write_text("system: SystemStructure.ssd\n" + body)
    proc = cranesim("run", path, "--out", gain_system / "out")
    assert_refused(proc, f"{path}:{line}:", "digits", "expected an integer within 64 bits")


def test_deeply_nested_yaml_is_refused(gain_system):
    path = gain_system / "s.yaml"
    path.write_text("system: SystemStructure.ssd\nstop_time: 1\ndescription: " + "[" * 50_000 + "]" * 50_000 + "\n")
    assert_refused(cranesim("run", path), "nested too deeply")


# ---------------------------------------------------------------------------- expressions
@pytest.mark.parametrize("expression, message", [
    ("9**9**9 > 1", "exponent"),
    ("1" + " + 1" * 200_000 + " > 0", "characters long"),
    ("-" * 100_000 + "1 < 0", "characters long"),
    ("-" * 900 + "1 < 0", "nested too deeply"),
    ("(" * 300 + "1" + ")" * 300 + " > 0", "not a valid expression"),
], ids=["power-tower", "200k-terms", "100k-unary-minus", "900-unary-minus", "300-parentheses"])
@pytest.mark.parametrize("field", ["when", "assert"])
def test_hostile_expressions_are_refused_at_parse_time(gain_system, expression, message, field):
    if field == "when":
        event = f'{{when: "{expression}", model: g, variable: u, action: override, value: 1}}'
        body = f"stop_time: 1\nevents:\n  - {event}\n"
    else:
        body = f'stop_time: 1\nassert: ["{expression}"]\n'
    path = gain_system / "s.yaml"
    path.write_text("system: SystemStructure.ssd\n" + body)
    started = time.perf_counter()
    proc = cranesim("run", path, "--out", gain_system / "out")
    assert time.perf_counter() - started < 30
    assert_refused(proc, f"{path}:", message)


def test_a_huge_power_in_an_assertion_is_infinite_not_a_crash():
    from orchestrator.formats.expressions import compile_expression

    assert compile_expression("x ** 64 > 1e308")({"x": 1e10}) is True
    assert compile_expression("x ** 0.5 != x ** 0.5")({"x": -4.0}) is True  # NaN, not a complex number


# ---------------------------------------------------------------------------- integers and numbers
def test_an_integer_parameter_beyond_32_bits_is_refused_not_cut(system_builder):
    system_builder.add("f", "TestFaulty", 0.01, {"mode": 0}, connectors=[("u", "input", None), ("y", "output", None)])
    ssd = system_builder.write(0.01, 0.1)
    out = system_builder.folder / "out"
    proc = cranesim("run", ssd, "--out", out, "--set", "f.mode=4294967300")
    assert_refused(proc, "--set", "4294967300", "32-bit", "expected an integer from -2147483648 to 2147483647")
    assert not out.exists()


@pytest.mark.parametrize("value", [HUGE, "7" * 5000])
def test_a_huge_number_given_with_set_is_refused(system_builder, value):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    assert_refused(cranesim("run", ssd, "--set", f"a.x0={value}"), "--set", "does not fit Real variable 'x0'",
                   "expected a finite number")


@pytest.mark.parametrize("args, message", [
    (["--output-interval", "nan"], "argument --output-interval"),
    (["--output-interval", "inf"], "argument --output-interval"),
    (["--base-step", "nan"], "argument --base-step"),
    (["--stop-time", HUGE], "argument --stop-time"),
    (["--stop-time", "inf"], "argument --stop-time"),
    (["--base-step", "1e-300"], "base steps"),
], ids=["interval-nan", "interval-inf", "base-nan", "stop-10^400", "stop-inf", "base-1e-300"])
def test_numbers_a_run_cannot_use_are_refused_before_it_starts(system_builder, args, message):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    started = time.perf_counter()
    proc = cranesim("run", ssd, "--out", system_builder.folder / "out", *args)
    assert time.perf_counter() - started < 30
    assert_refused(proc, message)
    assert not (system_builder.folder / "out" / "results.csv").exists()


# ---------------------------------------------------------------------------- archives
def _package(builder, name="p.ssp"):
    """An .ssp of the oscillator pair (SystemStructure.ssd and the FMU at the top)."""
    ssd = oscillator_pair(builder, 0.01, 0.01, 0.01, 0.1)
    package = builder.folder / name
    with zipfile.ZipFile(package, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.write(ssd, "SystemStructure.ssd")
        zf.write(builder.folder / "TestOscillator.fmu", "TestOscillator.fmu")
    return package


def test_an_ssp_package_runs_and_leaves_no_temporary_folder(system_builder, tmp_path):
    package = _package(system_builder)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = cranesim("run", package, "--out", tmp_path / "out", "--quiet", env={"TMPDIR": str(tmp)})
    assert proc.returncode == 0, proc.stderr
    assert list(tmp.iterdir()) == []


def test_a_corrupt_ssp_is_refused_and_leaves_no_temporary_folder(system_builder, tmp_path):
    package = _package(system_builder)
    data = bytearray(package.read_bytes())
    with zipfile.ZipFile(package) as zf:
        info = zf.getinfo("TestOscillator.fmu")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for i in range(start + 100, start + 400):  # garble the deflate stream, keep the headers
        data[i] ^= 0x5A
    package.write_bytes(bytes(data))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = cranesim("run", package, "--out", tmp_path / "out", env={"TMPDIR": str(tmp)})
    assert_refused(proc, str(package), "corrupt")
    assert list(tmp.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".ssp", ".fmu"])
def test_an_archive_bomb_is_refused_by_its_ratio_and_leaves_nothing(tmp_path, suffix):
    bomb = tmp_path / f"bomb{suffix}"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd" if suffix == ".ssp" else "modelDescription.xml", b"<x/>")
        with zf.open("resources/zeros.bin", "w", force_zip64=True) as member:
            block = b"\0" * (1 << 20)
            for _ in range(300):  # 300 MB of zeros in about 300 KB
                member.write(block)
    assert bomb.stat().st_size < 1 << 20
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    command = ["run", bomb] if suffix == ".ssp" else ["inspect", bomb]
    proc = cranesim(*command, env={"TMPDIR": str(tmp), "CRANESIM_CACHE": str(tmp_path / "cache" / "fmu")})
    assert_refused(proc, str(bomb), "expands", "CRANESIM_MAX_COMPRESSION_RATIO")
    assert list(tmp.iterdir()) == []
    unpacked = tmp_path / "cache" / "unpacked"
    assert not unpacked.exists() or list(unpacked.iterdir()) == []


def test_the_archive_caps_are_configurable(system_builder, tmp_path):
    package = _package(system_builder)
    proc = cranesim("run", package, "--out", tmp_path / "out", env={"CRANESIM_MAX_UNPACKED_MB": "0.1"})
    assert_refused(proc, "archive expands to", "CRANESIM_MAX_UNPACKED_MB")
    proc = cranesim("run", package, "--out", tmp_path / "out", env={"CRANESIM_MAX_UNPACKED_MB": "lots"})
    assert_refused(proc, "CRANESIM_MAX_UNPACKED_MB='lots' is not a positive number")


def test_an_archive_whose_header_understates_a_member_is_stopped_while_inflating(tmp_path):
    from orchestrator.errors import InputError
    from orchestrator.formats.archive import safe_extract

    archive = tmp_path / "liar.fmu"
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("data.bin", os.urandom(4096))
    raw = bytearray(archive.read_bytes())
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo("data.bin")
    # the uncompressed size in the local header (offset 22) and the central directory (offset 24)
    central = raw.rindex(b"PK\x01\x02")
    for offset in (info.header_offset + 22, central + 24):
        raw[offset:offset + 4] = (100).to_bytes(4, "little")
    archive.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="inflates beyond the size its header declares|corrupt"):
        safe_extract(archive, tmp_path / "dest")
    assert not (tmp_path / "dest").exists()


@pytest.mark.parametrize("source", ["../TestOscillator.fmu", "/tmp/TestOscillator.fmu", "sub/../../x.fmu",
                                    "file:///etc/x.fmu"])
def test_a_component_source_outside_the_package_is_refused(system_builder, source):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    text = ssd.read_text().replace('source="TestOscillator.fmu"', f'source="{source}"', 1)
    ssd.write_text(text)
    package = system_builder.folder / "p.ssp"
    with zipfile.ZipFile(package, "w") as zf:
        zf.writestr("SystemStructure.ssd", text)
        zf.write(system_builder.folder / "TestOscillator.fmu", "TestOscillator.fmu")
    proc = cranesim("run", package)
    assert_refused(proc, f"source {source!r} points outside the package", "p.ssp!SystemStructure.ssd:")


def test_an_ssd_on_disk_may_name_an_fmu_in_another_folder_as_libcosims_own_systems_do(system_builder):
    # libcosim's demo SSD names ../../fmi2/CraneController.fmu: outside a package that is the
    # user's own file tree, not an escape, and libcosim loads it
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    elsewhere = system_builder.folder / "fmus"
    elsewhere.mkdir()
    (system_builder.folder / "TestOscillator.fmu").rename(elsewhere / "TestOscillator.fmu")
    system = system_builder.folder / "system"
    system.mkdir()
    moved = system / "SystemStructure.ssd"
    moved.write_text(ssd.read_text().replace('source="TestOscillator.fmu"', 'source="../fmus/TestOscillator.fmu"'))
    proc = cranesim("run", moved, "--out", str(system_builder.folder / "out"))
    assert proc.returncode == 0, proc.stderr


def test_validate_refuses_an_fmu_that_run_and_inspect_refuse(test_fmus, tmp_path):
    evil = tmp_path / "Evil.fmu"
    with zipfile.ZipFile(test_fmus["TestGain"]) as src, zipfile.ZipFile(evil, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("../../planted.txt", "x")
    for command in ("validate", "inspect"):
        proc = cranesim(command, evil, env={"CRANESIM_CACHE": str(tmp_path / "cache" / "fmu")})
        assert_refused(proc, str(evil), "points outside the archive")
    assert not (tmp_path / "planted.txt").exists()


def test_validate_checks_a_scenario_as_run_does(gain_system):
    path = scenario(gain_system, """
        stop_time: 1
        events:
          - {time: 0.5, model: g, variable: nothing, action: override, value: 1}
    """)
    assert_refused(cranesim("validate", path), str(path), "nothing")


# ---------------------------------------------------------------------------- the results folder
def test_out_that_is_a_file_or_lies_under_one_is_refused(system_builder):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    a_file = system_builder.folder / "taken"
    a_file.write_text("mine")
    assert_refused(cranesim("run", ssd, "--out", a_file), "the results folder is a file", "--out")
    assert_refused(cranesim("run", ssd, "--out", a_file / "sub" / "out"), f"lies under {a_file}", "--out")
    assert a_file.read_text() == "mine"


def test_out_on_a_read_only_file_system_is_refused(system_builder, tmp_path):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    mount = tmp_path / "ro"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs here: {made.stderr.decode().strip()}")
    try:
        assert_refused(cranesim("run", ssd, "--out", mount), "cannot write in the results folder",
                       "Read-only file system", "--out")
        assert_refused(cranesim("run", ssd, "--out", mount / "new"), "cannot make the results folder")
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_profile_naming_a_folder_is_refused_before_the_run(system_builder):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    out = system_builder.folder / "out"
    proc = cranesim("run", ssd, "--out", out, "--profile", system_builder.folder)
    assert_refused(proc, "--profile names a folder")
    assert not (out / "results.csv").exists()


def test_a_scenario_name_cannot_choose_where_results_go(gain_system, tmp_path):
    path = scenario(gain_system, """
        name: ../../../escaped/x
        stop_time: 0.1
        outputs: {variables: ["g.y"]}
    """)
    work = tmp_path / "work"
    work.mkdir()
    proc = cranesim("run", path.resolve(), "--quiet", cwd=work)
    assert proc.returncode == 0, proc.stderr
    (folder,) = (work / "results").iterdir()
    assert folder.name.startswith("escaped_x-")
    assert not (tmp_path / "escaped").exists() and not (work.parent.parent / "escaped").exists()


# ---------------------------------------------------------------------------- CSV header
def test_column_names_with_commas_quotes_and_formulas_stay_in_their_cells(system_builder):
    from orchestrator.observers.recording import read_csv

    system_builder.add('=a,"b', "TestGain", 0.01, {"gain": 2.0, "u": 1.0},
                       connectors=[("u", "input", None), ("y", "output", None)])
    system_builder.add("@c", "TestGain", 0.01, {"gain": 1.0}, connectors=[("u", "input", None), ("y", "output", None)])
    system_builder.add("two\nlines", "TestGain", 0.01, {"gain": 1.0},
                       connectors=[("u", "input", None), ("y", "output", None)])
    system_builder.connect('=a,"b.y', "@c.u")
    system_builder.connect("@c.y", "two\nlines.u")
    ssd = system_builder.write(0.01, 0.1)
    out = system_builder.folder / "out"
    proc = cranesim("run", ssd, "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    header = "\n".join((out / "results.csv").read_text().splitlines()[:2])
    assert header == 'time,"\'=a,""b.y",\'@c.y,"two\nlines.y"'
    arrays = read_csv(out / "results.csv")
    assert list(arrays) == ["time", "'=a,\"b.y", "'@c.y", "two\nlines.y"]
    assert arrays["two\nlines.y"][-1] == pytest.approx(2.0)
    assert arrays["'@c.y"][-1] == pytest.approx(2.0)
    proc = cranesim("plot", out)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


# ---------------------------------------------------------------------------- scale
def test_a_system_of_more_components_than_the_limit_is_refused_before_any_unit_loads(system_builder):
    for i in range(1001):
        system_builder.add(f"g{i}", "TestGain", 0.01, {"gain": 1.0, "u": 0.0},
                           connectors=[("u", "input", None), ("y", "output", None)])
    ssd = system_builder.write(0.01, 0.1)
    started = time.perf_counter()
    # the default bound is 100,000 (10,000 components load: tests/test_scale.py); a lower one given
    # by the environment is honoured the same way
    proc = cranesim("run", ssd, "--out", system_builder.folder / "out", env={"CRANESIM_MAX_COMPONENTS": "1000"})
    assert time.perf_counter() - started < 30
    assert_refused(proc, f"{ssd}:", "the system has 1001 components", "at most 1000 (CRANESIM_MAX_COMPONENTS)")
    proc = cranesim("inspect", ssd, env={"CRANESIM_MAX_COMPONENTS": "2000"})
    assert proc.returncode == 0, proc.stderr


def test_a_sweep_over_its_case_limit_is_refused_at_once(gain_system):
    # a million cases run (tests/test_scale.py); a lower bound given by the environment refuses them
    (gain_system / "scenario.yaml").write_text("system: SystemStructure.ssd\nstop_time: 0.1\n")
    path = gain_system / "sweep.yaml"
    path.write_text("scenario: scenario.yaml\naxes:\n  g.gain: {start: 0, stop: 1, num: 1000}\n"
                    "  g.u: {start: 0, stop: 1, num: 1000}\n")
    started = time.perf_counter()
    proc = cranesim("sweep", path, "--out", gain_system / "sw", env={"CRANESIM_MAX_SWEEP_CASES": "200000"})
    assert time.perf_counter() - started < 30
    assert_refused(proc, f"{path}:2:", "the axes make 1000000 cases", "at most 200000 cases")
    assert not (gain_system / "sw").exists()


def test_a_scenario_base_step_of_1e_300_is_refused_at_once(gain_system):
    path = scenario(gain_system, "stop_time: 1\nbase_step: 1e-300\n")
    started = time.perf_counter()
    proc = cranesim("run", path, "--out", gain_system / "out")
    assert time.perf_counter() - started < 30
    assert_refused(proc, "base steps", "at most 1e+09 base steps")


@pytest.mark.slow
@pytest.mark.parametrize("body, line", [
    ("events:\n  - {time: 1, model: control, variable: mode.ahc, action: override, value: 4294967298}\n", 4),
    ("operator:\n  control.mode.ahc: [[0, 1], [1, 4294967298]]\n", 4),
], ids=["event", "timeline"])
def test_an_integer_input_beyond_32_bits_in_a_scenario_is_refused(tmp_path, body, line):
    ideal = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
    path = tmp_path / "s.yaml"
    path.write_text(f"system: {ideal}\nstop_time: 2\n" + body)
    proc = cranesim("run", path, "--out", tmp_path / "out")
    assert_refused(proc, f"{path}:{line}:", "4294967298", "not a 32-bit integer")
    assert not (tmp_path / "out").exists()


def test_an_integer_beyond_32_bits_never_reaches_a_unit_cut_short():
    from orchestrator.engine.runtime import _as_c_value
    from orchestrator.errors import SimulationError

    assert _as_c_value("Integer", 2**31 - 1) == 2**31 - 1
    with pytest.raises(SimulationError, match="beyond the 32-bit range"):
        _as_c_value("Integer", 2**32 + 4)


@pytest.mark.slow
@pytest.mark.parametrize("description", [None, b'<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" '
                                               b'modelName="m" modelIdentifier="m" guid="g"><ModelVariables/>'
                                               b'</fmiModelDescription>'], ids=["no-description", "fmi1"])
def test_a_refused_fmu_leaves_nothing_in_the_unpack_cache_or_tmp(tmp_path, description):
    fmu = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(fmu, "w") as zf:
        zf.writestr("binaries/linux64/x.so", b"")
        if description is not None:
            zf.writestr("modelDescription.xml", description)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = cranesim("inspect", fmu, env={"TMPDIR": str(tmp), "CRANESIM_CACHE": str(tmp_path / "cache" / "fmu")})
    assert_refused(proc, str(fmu))
    assert list(tmp.iterdir()) == []
    assert list((tmp_path / "cache" / "unpacked").iterdir()) == []
