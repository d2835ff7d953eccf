"""A test session keeps the user's FMU cache out of its way (tests/conftest.py, pytest_configure):
builds and unpacked FMUs go to the session's temporary folder unless the caller named a
cache in CRANESIM_CACHE, which is then used as it is."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# a test that loads a system, so its (mock) FMU is unpacked into the cache
CHILD_TEST = ("tests/test_engine_mock_slaves.py::"
              "test_two_lags_in_a_loop_under_gauss_seidel_see_the_newest_output_of_the_unit_before")


def _child_session(tmp_path: Path, **env_changes: str) -> tuple[Path, Path]:
    """Run one test in a fresh pytest session with a home of its own; (home, session folder)."""
    home, basetemp = tmp_path / "home", tmp_path / "session"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("CRANESIM_CACHE", "XDG_CACHE_HOME")}
    env.update(HOME=str(home), **env_changes)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--basetemp={basetemp}",
                           CHILD_TEST], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "1 passed" in proc.stdout
    return home, basetemp


def _unpacked(cache_parent: Path) -> list[str]:
    folder = cache_parent / "unpacked"
    return sorted(p.name.rsplit("-", 1)[0] for p in folder.iterdir()) if folder.is_dir() else []


def test_a_test_session_leaves_the_users_cache_untouched_and_caches_in_its_own_folder(tmp_path):
    home, basetemp = _child_session(tmp_path)
    # the default cache would be ~/.cache/cranesim (orchestrator.build.cache_dir): nothing there
    assert list(home.iterdir()) == []
    assert _unpacked(basetemp / "cranesim-cache") == ["Lag"]


class _Config:
    """What pytest_configure reads of pytest's config: the session's temporary folder."""

    def __init__(self, basetemp: Path) -> None:
        self._tmp_path_factory = self
        self._basetemp = basetemp

    def getbasetemp(self) -> Path:
        return self._basetemp


def test_a_cache_the_caller_names_in_the_environment_is_the_one_a_session_uses(tmp_path, monkeypatch):
    from conftest import pytest_configure

    mine = tmp_path / "mine" / "fmu"
    monkeypatch.setenv("CRANESIM_CACHE", str(mine))
    pytest_configure(_Config(tmp_path / "session"))
    assert os.environ["CRANESIM_CACHE"] == str(mine) and not (tmp_path / "session").exists()
    monkeypatch.delenv("CRANESIM_CACHE")
    pytest_configure(_Config(tmp_path / "session"))
    assert os.environ["CRANESIM_CACHE"] == str(tmp_path / "session" / "cranesim-cache" / "fmu")
