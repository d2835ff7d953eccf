"""Every code block of the README runs as written (issue 23, items 7, 8 and 12).

The blocks run in order, as a user following the README would, in a scratch folder that looks
like the checkout (``scenarios/`` and ``pyproject.toml`` linked in), so what they write
(``results/``, ``export/``, ``out/``) stays out of the repository. ``pip install -e ...`` is the
one command not carried out: the package is installed already, and reinstalling it here
would cost a minute per run; a stand-in ``pip`` checks that the command is one pip accepts for
this checkout (``install -e .`` with extras the project defines) and fails otherwise.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest
from conftest import REPO

README = REPO / "README.md"
_BLOCK = re.compile(r"(?P<skip><!-- readme-test: skip[^>]*-->\n)?^```(?P<lang>[\w-]*)\n(?P<body>.*?)^```\s*$",
                    re.S | re.M)
_PIP_STANDIN = '''#!{python}
"""Stand-in for pip in the README test: accepts `pip install [-q] -e .[extras]` for this checkout."""
import sys, tomllib
args = [a for a in sys.argv[1:] if a != "-q"]
if len(args) != 3 or args[:2] != ["install", "-e"] or not args[2].startswith("."):
    sys.exit(f"pip stand-in: unexpected command {{sys.argv[1:]}}")
with open("pyproject.toml", "rb") as f:
    extras = tomllib.load(f)["project"]["optional-dependencies"]
wanted = args[2][1:].strip("[]")
unknown = [e for e in wanted.split(",") if e and e not in extras]
if unknown:
    sys.exit(f"pip stand-in: no extra {{unknown}} in pyproject.toml")
print("pip stand-in: already installed:", args[2])
'''


def _blocks() -> list[tuple[int, str, str, bool]]:
    text = README.read_text(encoding="utf-8")
    out = []
    for m in _BLOCK.finditer(text):
        line = text.count("\n", 0, m.start("lang")) + 1
        out.append((line, m.group("lang"), m.group("body"), m.group("skip") is not None))
    return out


BLOCKS = _blocks()
CODE = [b for b in BLOCKS if b[1] in ("sh", "python") and not b[3]]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("readme")
    for name in ("scenarios", "pyproject.toml"):
        (root / name).symlink_to(REPO / name)
    bin_dir = root / ".bin"
    bin_dir.mkdir()
    pip = bin_dir / "pip"
    pip.write_text(_PIP_STANDIN.format(python=sys.executable))
    pip.chmod(0o755)
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = str(REPO)
    return root, env


def test_every_block_is_code_in_a_known_language_or_marked_text():
    assert BLOCKS, "no code blocks found"
    for line, lang, _body, _skip in BLOCKS:
        assert lang in ("sh", "python", "text"), f"README.md:{line}: block language {lang!r}"


def test_the_skipped_test_command_block_is_the_ci_script_and_ends_with_the_command_the_readme_quotes():
    skipped = [b for b in BLOCKS if b[3]]
    assert [b[2].strip() for b in skipped] == ["bash .ci/run"]
    ci = [x for x in (REPO / ".ci" / "run").read_text().splitlines() if x.strip() and not x.startswith("#")]
    assert f"`{ci[-1]}`" in README.read_text(encoding="utf-8")


@pytest.mark.parametrize("line, lang, body", [(b[0], b[1], b[2]) for b in CODE],
                         ids=[f"README.md:{b[0]}-{b[1]}" for b in CODE])
def test_readme_block_runs_as_written(workspace, line, lang, body):
    root, env = workspace
    if lang == "sh" and re.search(r"^\s*cosim ", body, re.M) and shutil.which("cosim", path=env["PATH"]) is None:
        pytest.skip("libcosim's cosim command line is not installed here")
    if lang == "python":
        command = [sys.executable, "-c", textwrap.dedent(body)]
    else:
        command = ["bash", "-euo", "pipefail", "-c", body]
    proc = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"README.md:{line} ({lang}) exit {proc.returncode}\n{proc.stdout[-3000:]}\n" \
                                 f"{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr


def test_the_blocks_leave_what_they_promise(workspace):
    # runs after the blocks (pytest keeps the file's order): their products are where the README says
    root, _ = workspace
    assert (root / "export" / "ideal.ssp").is_file()
    assert len(list((root / "out" / "libcosim").glob("crane_*.csv"))) == 1  # CosimObserver.create_to_dir
    ship = (root / "ship.csv").read_text().splitlines()
    assert ship[0].startswith('"time"') and len(ship) > 600 - 5  # fmpy --output-file, 60 s at 0.1 s
    assert any((root / "results").glob("demo-*/summary.json"))
    assert (root / "out" / "api" / "results.csv").is_file() and (root / "out" / "ahc_winch" / "summary.json").is_file()


def test_the_pip_standin_refuses_an_extra_the_project_does_not_define(workspace):
    root, env = workspace
    proc = subprocess.run(["pip", "install", "-e", ".[nosuchextra]"], cwd=root, env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode != 0 and "nosuchextra" in proc.stderr
    with open(REPO / "pyproject.toml", "rb") as f:
        assert "pandas" in tomllib.load(f)["project"]["optional-dependencies"]
