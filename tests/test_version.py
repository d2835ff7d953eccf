"""The version has one source, pyproject.toml, read through the package metadata by the package,
``cranesim --version``, ``summary.json`` and every FMU's model description (docs/architecture.md,
"Layers")."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import tomllib

from conftest import REPO
from fmpy import read_model_description

import cranesim
import orchestrator
from units.common.fmu_base import CranesimSlave


def _declared() -> str:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]


def test_the_installed_metadata_carries_the_version_pyproject_declares():
    # a stale install (pyproject changed, not reinstalled) fails here rather than in a release
    assert importlib.metadata.version("cranesim") == _declared()


def test_the_package_the_command_and_the_unit_base_class_report_the_metadata_version():
    version = importlib.metadata.version("cranesim")
    assert orchestrator.__version__ == cranesim.__version__ == CranesimSlave.version == version
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "--version"], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == f"cranesim {version}"


def test_a_built_fmu_declares_the_metadata_version(test_fmus):
    assert read_model_description(str(test_fmus["TestGain"])).version == importlib.metadata.version("cranesim")
