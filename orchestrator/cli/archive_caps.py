"""``--max-unpacked-mb`` and ``--max-compression-ratio``: the archive caps on the command line.

The caps themselves live in :mod:`orchestrator.formats.archive` and are read from the environment
(``CRANESIM_MAX_UNPACKED_MB``, ``CRANESIM_MAX_COMPRESSION_RATIO``); a flag sets that variable
for this process, so every process it starts (a sweep's case workers, isolated units) applies
the same cap, and a flag wins over a variable already set. See docs/architecture.md (files
from elsewhere).
"""

from __future__ import annotations

import argparse
import math
import os

from orchestrator.formats.archive import DEFAULT_MAX_COMPRESSION_RATIO, DEFAULT_MAX_UNPACKED_MB

# the commands that unpack .ssp or .fmu archives
COMMANDS = ("run", "validate", "inspect", "sweep", "export")
_FLAGS = {"max_unpacked_mb": "CRANESIM_MAX_UNPACKED_MB", "max_compression_ratio": "CRANESIM_MAX_COMPRESSION_RATIO"}


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive finite number")
    return value


def add_archive_arguments(subparsers: argparse._SubParsersAction) -> None:
    """Add both flags to each of :data:`COMMANDS` among ``subparsers``."""
    for name in COMMANDS:
        parser = subparsers.choices.get(name)
        if parser is None:
            continue
        parser.add_argument("--max-unpacked-mb", type=_positive, metavar="MB",
                            help="refuse an .ssp or .fmu archive that expands to more than MB mebibytes "
                                 f"(default: $CRANESIM_MAX_UNPACKED_MB, else {DEFAULT_MAX_UNPACKED_MB})")
        parser.add_argument("--max-compression-ratio", type=_positive, metavar="RATIO",
                            help="refuse an archive, or a member over 1 MiB, that expands more than RATIO "
                                 "times (default: $CRANESIM_MAX_COMPRESSION_RATIO, else "
                                 f"{DEFAULT_MAX_COMPRESSION_RATIO})")


def apply_archive_arguments(args: argparse.Namespace) -> None:
    """Make the flags given in ``args`` the caps of this process and its children."""
    for attribute, variable in _FLAGS.items():
        value = getattr(args, attribute, None)
        if value is not None:
            os.environ[variable] = repr(value)
