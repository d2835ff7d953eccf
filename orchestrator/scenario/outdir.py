"""Claiming a results folder before a run writes to it.

A results folder (``--out``) is checked (a folder, writable, not under a file), locked for
one run at a time (``flock`` on ``.cranesim.lock``: the kernel releases it when the holder
dies, even by SIGKILL) and marked as running (``summary.json`` with status ``running``), so
that a run killed before its end never leaves an older run's "completed" summary beside its
own partial results. See docs/architecture.md (results folder).
"""

from __future__ import annotations

import datetime as _dt
import fcntl
import os
import sys
from pathlib import Path

from orchestrator.errors import InputError

LOCK_NAME = ".cranesim.lock"

# resolved folder -> [lock file descriptor, claims]: claims nest within one process (a
# scenario claims its folder, then the run inside it claims it again)
_HELD: dict[Path, list[int]] = {}


def check_out_dir(path: str | Path, make: bool = True) -> Path:
    """Refuse a results folder that is a file, lies under a file, or (``make``) cannot be made."""
    path = Path(path)
    for parent in [path, *path.parents]:
        if parent.exists() and not parent.is_dir():
            where = "is a file" if parent == path else f"lies under {parent}, which is a file"
            raise InputError(f"the results folder {where}", file=str(path), place="--out",
                             expected="a folder path (new or existing)")
    if not make:
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot make the results folder: {exc.strerror}", file=str(path), place="--out",
                         expected="a folder you can write in") from None
    return path


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 4096).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text or "another process"


def claim(path: str | Path) -> Path:
    """Check and lock ``path`` for this process; exit-2 error naming the holder if another has it."""
    path = check_out_dir(path)
    key = path.resolve()
    held = _HELD.get(key)
    if held is not None:
        held[1] += 1
        return path
    lock = path / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise InputError(f"cannot write in the results folder: {exc.strerror}", file=str(path), place="--out",
                         expected="a folder you can write in") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _holder(fd)
        os.close(fd)
        raise InputError(f"the results folder is in use by {holder}", file=str(path), place="--out",
                         expected="another --out folder, or the end of that run") from None
    # The lock file is never removed: a process that opened it just before a removal would
    # lock a file nobody else sees, and two runs would hold the folder at once.
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} ({' '.join(sys.argv)[:300]})\n".encode())
    except OSError as exc:
        os.close(fd)
        raise InputError(f"cannot write in the results folder: {exc.strerror}", file=str(path), place="--out",
                         expected="a folder you can write in") from None
    _HELD[key] = [fd, 1]
    return path


def release(path: str | Path) -> None:
    """Undo one :func:`claim`; the lock goes with the last one."""
    key = Path(path).resolve()
    held = _HELD.get(key)
    if held is None:
        return
    held[1] -= 1
    if held[1] <= 0:
        del _HELD[key]
        os.close(held[0])


def holds(path: str | Path) -> bool:
    return Path(path).resolve() in _HELD


def mark_running(path: str | Path) -> None:
    """Replace whatever summary the folder holds by one saying a run is under way."""
    import json

    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    summary = {"status": "running", "error": None, "pid": os.getpid(), "started": started,
               "note": "a run is writing this folder; if no process has this pid, the run was killed",
               # room for the short summary that a full disk leaves space for (written over this one)
               "reserved": " " * 1024}
    target = Path(path) / "summary.json"
    partial = target.with_suffix(".json.partial")
    try:
        partial.write_text(json.dumps(summary, indent=2), encoding="utf-8")
        partial.replace(target)  # whole or not at all, as every summary
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise InputError(f"cannot write in the results folder: {exc.strerror}", file=str(path), place="--out",
                         expected="a folder you can write in") from None


def safe_name(text: str, fallback: str = "run") -> str:
    """A name fit to be one folder name under ``results/``: letters, digits, ``._-`` only, no
    leading dot (a scenario's ``name: ../../etc`` must not choose where results go)."""
    import re

    parts = [p for p in re.split(r"[/\\]+", text) if p not in ("", ".", "..")]
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", "_".join(parts)).lstrip(".")[:100]
    return cleaned or fallback
