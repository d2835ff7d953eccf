"""FMU build pipeline: PythonFMU builds into a content-addressed cache.

An FMU is rebuilt only when the code it bundles changes: the cache key is a hash over
the slave script, every file of the ``units`` subpackages it imports (followed
transitively) and the PythonFMU version. Builds run in a subprocess, because PythonFMU's
builder imports the slave module and leaves it in ``sys.modules`` of the building process.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from orchestrator.crane.catalog import UNITS_ROOT, project_units
from orchestrator.errors import BuildError, InputError
from orchestrator.formats.archive import cache_dir

BUILD_FORMAT = "2"  # bump when the way FMUs are assembled changes
_BUNDLED_SUFFIXES = {".py", ".csv", ".json", ".xml", ".yaml", ".c"}  # .c: the units' C logic (csrc/)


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

    from orchestrator import __version__

    digest = hashlib.sha256()
    # the version goes into every model description: a new one is a new FMU
    digest.update(f"format={BUILD_FORMAT};pythonfmu={pythonfmu.__version__};cranesim={__version__}".encode())
    digest.update(b"script\0" + script.read_bytes())
    # an FMU built without a compiler carries no C kernels: one built with it is another FMU
    from units.bondgraph.native import find_compiler

    digest.update(b"cc\0" + str(find_compiler() is not None).encode())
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


NATIVE_NOTE = "cranesim build: "
"""Prefix of the one-line notes the build subprocess prints for the user (a missing compiler)."""


def _slave_class(script: Path) -> type:
    spec = importlib.util.spec_from_file_location(f"_cranesim_build_{script.stem}", script)
    if spec is None or spec.loader is None:
        raise BuildError("cannot import the slave script", file=str(script))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, _model_identifier(script))


def build_native_kernels(script: Path, staging: Path) -> list[Path]:
    """Compile the C kernels a slave declares (``native_models()``) into the staged ``units`` folder.

    They land in ``units/bondgraph/_native``, so the FMU carries them in its resources and
    its slave finds them there (units.bondgraph.native). Without a compiler the FMU is built
    without them, its units run the Python kernel, and one line says so.
    """
    cls = _slave_class(script)
    native_models = getattr(cls, "native_models", None)
    if native_models is None:
        return []
    from units.bondgraph.native import CompilerMissing, compile_library, library_name, model_c_source

    built = []
    for model in native_models():
        dest = staging / "bondgraph" / "_native" / library_name(model)
        try:
            built.append(compile_library(model_c_source(model), dest))
        except CompilerMissing as exc:
            print(f"{NATIVE_NOTE}{cls.__name__}: {exc}: the FMU runs the Python kernel", flush=True)
            return []
    return built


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
        build_native_kernels(script, staging)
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
        [sys.executable, "-m", "orchestrator.crane.build", str(script), str(target)],
        capture_output=True, text=True, env=env, cwd=str(repo_root),
    )
    if proc.returncode != 0 or not target.is_file():
        raise BuildError(f"building {name}.fmu failed:\n{proc.stderr.strip()[-4000:]}", file=str(script))
    for line in proc.stdout.splitlines():
        if line.startswith(NATIVE_NOTE):
            print(line, file=sys.stderr)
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
