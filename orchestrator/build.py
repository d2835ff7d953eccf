"""FMU build pipeline: PythonFMU builds into a content-addressed cache.

An FMU is rebuilt only when the code it bundles changes: the cache key is a hash over
the slave script, every file of the ``units`` subpackages it imports (followed
transitively) and the PythonFMU version. Builds run in a subprocess, because PythonFMU's
builder imports the slave module and leaves it in ``sys.modules`` of the building process.
"""

from __future__ import annotations

import ast
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from orchestrator.catalog import UNITS_ROOT, project_units
from orchestrator.errors import BuildError, InputError

BUILD_FORMAT = "1"  # bump when the way FMUs are assembled changes
_BUNDLED_SUFFIXES = {".py", ".csv", ".json", ".xml", ".yaml"}


def cache_dir() -> Path:
    """Folder of built FMUs: ``$CRANESIM_CACHE`` or ``$XDG_CACHE_HOME/cranesim/fmu``."""
    env = os.environ.get("CRANESIM_CACHE")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "cranesim" / "fmu"


_UNIT_IMPORT = re.compile(r"^\s*(?:from\s+units\.(\w+)|import\s+units\.(\w+))", re.MULTILINE)
_IMPORT_CACHE: dict[tuple[str, int, int], set[str]] = {}


def _imported_unit_packages(source: Path) -> set[str]:
    """Names of ``units.<pkg>`` subpackages a Python file imports (absolute imports).

    A line scan, not a parse: it runs for every bundled file whenever a system is loaded.
    """
    stat = source.stat()
    key = (str(source), stat.st_mtime_ns, stat.st_size)
    if key not in _IMPORT_CACHE:
        text = source.read_text(encoding="utf-8")
        _IMPORT_CACHE[key] = {a or b for a, b in _UNIT_IMPORT.findall(text)}
    return _IMPORT_CACHE[key]


def bundled_packages(script: Path) -> list[str]:
    """The ``units`` subpackages a slave script needs, followed through their imports."""
    todo = set(_imported_unit_packages(script))
    done: set[str] = set()
    while todo:
        pkg = todo.pop()
        if pkg in done:
            continue
        pkg_dir = UNITS_ROOT / pkg
        if not pkg_dir.is_dir():
            raise BuildError(f"imports units.{pkg}, which does not exist", file=str(script))
        done.add(pkg)
        for file in pkg_dir.rglob("*.py"):
            todo |= _imported_unit_packages(file) - done
    return sorted(done)


def _package_files(pkg: str) -> list[Path]:
    root = UNITS_ROOT / pkg
    return sorted(
        f for f in root.rglob("*")
        if f.is_file() and f.suffix in _BUNDLED_SUFFIXES and "__pycache__" not in f.parts
    )


def source_hash(script: Path) -> str:
    """Content hash of everything an FMU built from ``script`` would contain."""
    import pythonfmu

    digest = hashlib.sha256()
    digest.update(f"format={BUILD_FORMAT};pythonfmu={pythonfmu.__version__}".encode())
    digest.update(b"script\0" + script.read_bytes())
    for pkg in bundled_packages(script):
        for file in _package_files(pkg):
            digest.update(str(file.relative_to(UNITS_ROOT)).encode() + b"\0" + file.read_bytes())
    return digest.hexdigest()[:16]


def _model_identifier(script: Path) -> str:
    """The slave class name (PythonFMU's model identifier), read without importing."""
    tree = ast.parse(script.read_text(encoding="utf-8"))
    # The slave is the one class the script defines with a base class (CranesimSlave or a
    # unit's own base such as CircuitSlave); PythonFMU names the FMU after it.
    classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef) and n.bases]
    if len(classes) != 1:
        raise BuildError(f"expected exactly one slave class (deriving from CranesimSlave), found {classes}",
                         file=str(script))
    return classes[0]


def build_in_this_process(script: Path, dest: Path) -> Path:
    """Build one FMU into ``dest`` (a file path). Used by the build subprocess."""
    from pythonfmu.builder import FmuBuilder

    script = script.resolve()
    with tempfile.TemporaryDirectory(prefix="cranesim_build_") as tmp:
        staging = Path(tmp) / "units"
        staging.mkdir()
        for pkg in bundled_packages(script):
            for file in _package_files(pkg):
                target = staging / file.relative_to(UNITS_ROOT)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(file, target)
        built = FmuBuilder.build_FMU(script, dest=Path(tmp) / "out", project_files=[staging],
                                     canGetAndSetFMUstate="true", canSerializeFMUstate="true")
        dest.parent.mkdir(parents=True, exist_ok=True)
        partial = dest.with_suffix(f".{os.getpid()}.partial")
        shutil.copy2(built, partial)
        os.replace(partial, dest)  # atomic: concurrent builders never see half an FMU
    return dest


def ensure_fmu_for_script(script: Path, cache: Path | None = None) -> Path:
    """Path of the FMU built from ``script``, building it when the cache lacks this version."""
    script = Path(script).resolve()
    if not script.is_file():
        raise InputError("slave script not found", file=str(script))
    name = _model_identifier(script)
    folder = cache or cache_dir()
    target = folder / f"{name}-{source_hash(script)}" / f"{name}.fmu"
    if target.is_file():
        return target
    repo_root = UNITS_ROOT.parent
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(repo_root), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.build", str(script), str(target)],
        capture_output=True, text=True, env=env, cwd=str(repo_root),
    )
    if proc.returncode != 0 or not target.is_file():
        raise BuildError(f"building {name}.fmu failed:\n{proc.stderr.strip()[-4000:]}", file=str(script))
    return target


def ensure_fmu(unit_name: str, cache: Path | None = None) -> Path:
    """Path of a project unit's FMU (``ShipMotion``, ``CraneMultibody``, ...), built on demand."""
    units = project_units()
    if unit_name not in units:
        raise InputError(f"no project unit named {unit_name!r}",
                         expected="one of " + ", ".join(sorted(units)))
    return ensure_fmu_for_script(units[unit_name].script, cache)


def build_all(cache: Path | None = None) -> dict[str, Path]:
    """Build (or find in the cache) every project unit's FMU."""
    return {name: ensure_fmu(name, cache) for name in project_units()}


if __name__ == "__main__":
    build_in_this_process(Path(sys.argv[1]), Path(sys.argv[2]))
