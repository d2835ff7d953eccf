"""Unpacking ``.ssp`` and ``.fmu`` archives from elsewhere, and the temporary folders that takes.

Every member is checked before anything is written (no absolute paths, no ``..``, no links,
at most ``MAX_ARCHIVE_MEMBERS`` files), the declared sizes against caps on the total and on
the compression ratio, and the bytes actually inflated are counted again while writing, so
an archive that lies in its headers is stopped at the cap too. A corrupt archive is an input
error. The caps are configurable, by the commands' ``--max-unpacked-mb`` and
``--max-compression-ratio`` (:mod:`orchestrator.cli.archive_caps`) or the environment:

- ``CRANESIM_MAX_UNPACKED_MB`` (default 512): the most an archive may expand to;
- ``CRANESIM_MAX_COMPRESSION_RATIO`` (default 100): the largest ratio of uncompressed to
  compressed size, of the whole archive and of any member over 1 MiB.

Temporary extractions (an ``.ssp`` package's folder, an FMU on its way into the unpack
cache) are registered and removed when the process ends, whatever ends it: normal exit,
failure, or the signal paths of :mod:`orchestrator.engine.interrupts` and the CLI. See
docs/architecture.md (files from elsewhere).
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import zipfile
import zlib
from pathlib import Path

from orchestrator.errors import InputError

MAX_ARCHIVE_MEMBERS = 10_000
DEFAULT_MAX_UNPACKED_MB = 512
DEFAULT_MAX_COMPRESSION_RATIO = 100
_RATIO_MEMBER_FLOOR = 1 << 20  # small members compress far (text, zeros) without being a threat
_CHUNK = 1 << 20

_TEMPORARY: list[Path] = []
# where a refusal tells the user to raise the cap (orchestrator.cli.archive_caps sets the variables)
_SIZE_SOURCE = "--max-unpacked-mb or CRANESIM_MAX_UNPACKED_MB"
_RATIO_SOURCE = "--max-compression-ratio or CRANESIM_MAX_COMPRESSION_RATIO"


def _env_number(name: str, default: float) -> float:
    raw = os.environ.get(name)
    if raw is None or not raw.strip():
        return default
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not (value > 0 and value < float("inf")):
        raise InputError(f"{name}={raw!r} is not a positive number", place="environment",
                         expected=f"a positive number (default {default:g})")
    return value


def limits() -> tuple[int, float]:
    """(most bytes an archive may expand to, largest compression ratio), from the environment."""
    total = int(_env_number("CRANESIM_MAX_UNPACKED_MB", DEFAULT_MAX_UNPACKED_MB) * 1024 * 1024)
    return total, _env_number("CRANESIM_MAX_COMPRESSION_RATIO", DEFAULT_MAX_COMPRESSION_RATIO)


def check_members(zf: zipfile.ZipFile, archive: Path) -> list[zipfile.ZipInfo]:
    """Every check that can be made before writing; returns the members."""
    max_total, max_ratio = limits()
    members = zf.infolist()
    if len(members) > MAX_ARCHIVE_MEMBERS:
        raise InputError(f"archive holds {len(members)} files", file=str(archive),
                         expected=f"at most {MAX_ARCHIVE_MEMBERS}")
    total = packed = 0
    for m in members:
        name = m.filename
        parts = Path(name).parts
        if name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":") or ".." in parts \
                or "\\.." in name or "..\\" in name:
            raise InputError(f"archive member {name!r} points outside the archive", file=str(archive),
                             expected="relative member paths")
        if (m.external_attr >> 16) & 0o170000 == 0o120000:
            raise InputError(f"archive member {name!r} is a symbolic link", file=str(archive),
                             expected="regular files only")
        total += m.file_size
        packed += m.compress_size
        if m.file_size > _RATIO_MEMBER_FLOOR and m.file_size > max_ratio * max(m.compress_size, 1):
            raise InputError(f"archive member {name!r} expands {m.file_size / max(m.compress_size, 1):.0f}x",
                             file=str(archive), expected=f"a compression ratio of at most {max_ratio:g} "
                             f"({_RATIO_SOURCE})")
    if total > max_total:
        raise InputError(f"archive expands to {total} bytes", file=str(archive),
                         expected=f"at most {max_total} bytes ({max_total / 1048576:.3g} MB; {_SIZE_SOURCE})")
    if total > _RATIO_MEMBER_FLOOR and total > max_ratio * max(packed, 1):
        raise InputError(f"archive expands {total / max(packed, 1):.0f}x ({packed} to {total} bytes)",
                         file=str(archive), expected=f"a compression ratio of at most {max_ratio:g} "
                         f"({_RATIO_SOURCE})")
    return members


def _open(archive: Path) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
        raise InputError(f"not a zip archive ({exc})" if str(exc) else "not a zip archive", file=str(archive),
                         expected="an SSP package (.ssp) or an FMU (.fmu), both zip archives") from None
    except OSError as exc:
        raise InputError(f"cannot read the archive: {exc.strerror or exc}", file=str(archive)) from None


def check_archive(archive: str | Path) -> None:
    """Apply the checks of :func:`safe_extract` without extracting (``cranesim validate``)."""
    archive = Path(archive)
    with _open(archive) as zf:
        check_members(zf, archive)


def safe_extract(archive: str | Path, dest: str | Path) -> None:
    """Extract an .ssp/.fmu zip into ``dest``, refusing traversal, absolute paths, links, bombs
    and corrupt data; on a refusal nothing of it stays in ``dest``."""
    archive, dest = Path(archive), Path(dest)
    existed = dest.exists()
    with _open(archive) as zf:
        members = check_members(zf, archive)
        max_total, _ = limits()
        written = 0
        made: list[Path] = []
        try:
            for m in members:
                target = dest / m.filename
                if m.is_dir():
                    target.mkdir(parents=True, exist_ok=True)
                    continue
                target.parent.mkdir(parents=True, exist_ok=True)
                made.append(target)
                left = m.file_size
                with zf.open(m) as src, open(target, "wb") as out:
                    while True:
                        chunk = src.read(min(_CHUNK, left + 1))
                        if not chunk:
                            break
                        left -= len(chunk)
                        written += len(chunk)
                        if left < 0 or written > max_total:
                            raise InputError(f"archive member {m.filename!r} inflates beyond the size its "
                                             "header declares", file=str(archive),
                                             expected="an archive whose headers tell the truth")
                        out.write(chunk)
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as exc:
            _undo(dest, existed, made)
            raise InputError(f"archive is corrupt: {exc}", file=str(archive),
                             expected="an intact zip archive") from None
        except OSError as exc:
            _undo(dest, existed, made)
            raise InputError(f"cannot extract the archive into {dest}: {exc.strerror or exc}",
                             file=str(archive)) from None
        except BaseException:
            _undo(dest, existed, made)
            raise


def _undo(dest: Path, existed: bool, made: list[Path]) -> None:
    if not existed:
        shutil.rmtree(dest, ignore_errors=True)
        return
    for path in made:
        path.unlink(missing_ok=True)


def temporary_dir(prefix: str, parent: Path | None = None) -> Path:
    """A new folder removed when the process ends (see the module docstring)."""
    path = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    _TEMPORARY.append(path)
    return path


def forget_temporary(path: Path) -> None:
    """``path`` was moved to where it stays (the unpack cache): not to be removed at exit."""
    if path in _TEMPORARY:
        _TEMPORARY.remove(path)


def remove_temporary() -> None:
    """Remove every temporary folder this process made (safe to call more than once)."""
    while _TEMPORARY:
        shutil.rmtree(_TEMPORARY.pop(), ignore_errors=True)


atexit.register(remove_temporary)


def cache_dir() -> Path:
    """Folder of built FMUs: ``$CRANESIM_CACHE`` or ``$XDG_CACHE_HOME/cranesim/fmu`` (FMUs are
    unpacked beside it, in ``../unpacked``)."""
    env = os.environ.get("CRANESIM_CACHE")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "cranesim" / "fmu"
