"""Files from elsewhere cannot trick the tool: archives are checked before extraction,
XML entities are never expanded, YAML never constructs objects, bad FMUs are named."""

from __future__ import annotations

import stat
import subprocess
import sys
import zipfile

import pytest
from conftest import REPO, oscillator_pair

from orchestrator.errors import InputError
from orchestrator.formats.ssp import parse_xml_bytes, safe_extract


def _zip(path, members: dict[str, bytes], symlink: str | None = None):
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        if symlink:
            info = zipfile.ZipInfo(symlink)
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
            zf.writestr(info, "/etc/passwd")
    return path


@pytest.mark.parametrize("suffix", [".ssp", ".fmu"])
@pytest.mark.parametrize("member, message", [
    ("../escape.txt", "points outside the archive"),
    ("/abs/path.txt", "points outside the archive"),
    ("a/../../escape.txt", "points outside the archive"),
])
def test_archive_members_outside_the_archive_are_refused_before_extraction(tmp_path, suffix, member, message):
    archive = _zip(tmp_path / f"evil{suffix}", {"ok.txt": b"x", member: b"x"})
    dest = tmp_path / "dest"
    with pytest.raises(InputError, match=message):
        safe_extract(archive, dest)
    assert not dest.exists() or not any(dest.rglob("*"))
    assert not (tmp_path / "escape.txt").exists()


@pytest.mark.parametrize("suffix", [".ssp", ".fmu"])
def test_archive_with_a_symlink_is_refused(tmp_path, suffix):
    archive = _zip(tmp_path / f"link{suffix}", {"ok.txt": b"x"}, symlink="resources/link")
    with pytest.raises(InputError, match="symbolic link"):
        safe_extract(archive, tmp_path / "dest")


@pytest.mark.parametrize("suffix", [".ssp", ".fmu"])
def test_decompression_bomb_is_refused_before_extraction(tmp_path, suffix):
    archive = _zip(tmp_path / f"bomb{suffix}", {"zeros.bin": b"\0" * (50 * 1024 * 1024)})
    assert archive.stat().st_size < 1024 * 1024
    with pytest.raises(InputError, match="expands"):
        safe_extract(archive, tmp_path / "dest")
    assert not (tmp_path / "dest" / "zeros.bin").exists()


def test_fmu_with_traversal_used_in_a_system_is_refused(system_builder):
    ssd = oscillator_pair(system_builder, 0.01, 0.01, 0.01, 0.1)
    evil = system_builder.folder / "TestOscillator.fmu"
    with zipfile.ZipFile(evil, "a") as zf:
        zf.writestr("../../planted.txt", "x")
    from orchestrator.scenario.simulation import Simulation

    # The FMU changed on disk (size and time), so it is unpacked and checked again.
    with pytest.raises(InputError, match="points outside the archive"):
        Simulation.from_ssd(ssd)


@pytest.mark.parametrize("xml", [
    b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><r>&x;</r>',
    b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">'
    b'<!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]><r>&c;&c;&c;</r>',
    b'<?xml version="1.0"?><!DOCTYPE r SYSTEM "http://example.invalid/x.dtd"><r/>',
])
def test_xml_entities_and_external_dtds_are_refused(xml):
    with pytest.raises(InputError, match="DOCTYPE|not well-formed"):
        parse_xml_bytes(xml, "hostile.ssd")


def test_yaml_object_tags_are_refused(tmp_path):
    from orchestrator.formats.yaml_lines import load_yaml

    path = tmp_path / "s.yaml"
    marker = tmp_path / "pwned"
    path.write_text(f"x: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(InputError, match="tags that construct objects"):
        load_yaml(path)
    assert not marker.exists()


@pytest.mark.parametrize("kind, message", [
    ("not_zip", "not a zip archive"),
    ("no_description", "cannot read its modelDescription.xml"),
    ("model_exchange_only", "expected an FMI 2.0 or FMI 1.0 co-simulation FMU"),
    ("fmi1", "is FMI 1.0 model exchange only; expected an FMI 2.0 or FMI 1.0 co-simulation FMU"),
])
def test_broken_fmus_are_named_with_exit_2(tmp_path, kind, message):
    fmu = tmp_path / "Broken.fmu"
    md2 = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">'
           '<ModelExchange modelIdentifier="m"/><ModelVariables/><ModelStructure/></fmiModelDescription>')
    md1 = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" modelName="m" modelIdentifier="m" guid="g">'
           '<ModelVariables/></fmiModelDescription>')
    if kind == "not_zip":
        fmu.write_bytes(b"this is not an FMU")
    elif kind == "no_description":
        _zip(fmu, {"binaries/linux64/x.so": b""})
    elif kind == "model_exchange_only":
        _zip(fmu, {"modelDescription.xml": md2.encode()})
    else:
        _zip(fmu, {"modelDescription.xml": md1.encode()})
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "inspect", str(fmu)], capture_output=True,
                          text=True, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and message in proc.stderr and str(fmu) in proc.stderr
