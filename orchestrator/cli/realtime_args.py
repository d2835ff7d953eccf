"""The real-time options of ``cranesim run`` (``--realtime --rtf --device --live`` ...) and the
plug-ins they ask for (:func:`orchestrator.realtime.realtime.realtime_plugins`; docs/architecture.md)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from orchestrator.realtime.realtime import DEFAULT_PORT, RealtimePlugins, announce_on_stderr, realtime_plugins


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def _device_spec(text: str) -> str:
    kind, _, rest = text.partition(":")
    if kind in ("keyboard", "terminal") and not rest:
        return text
    if kind == "joystick" and (not rest or rest.isdigit()):
        return text
    if kind == "script" and rest:
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not a device; use keyboard, terminal, joystick[:N] or script:FILE")


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (0-65535, 0: any free port)")
    return value


def add_realtime_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--realtime --rtf --max-lag --device --mapping --record-operator --live --port`` to a
    (sub)parser."""
    group = parser.add_argument_group("real time")
    group.add_argument("--realtime", action="store_true",
                       help="pace the run to the wall clock (implied by --rtf and --device; default: as fast as "
                            "it goes)")
    group.add_argument("--rtf", type=_positive_float, default=None, metavar="FACTOR",
                       help="real-time factor: simulated seconds per wall-clock second (default 1)")
    group.add_argument("--max-lag", type=_positive_float, default=1.0, metavar="SECONDS",
                       help="lag behind the wall clock past which the run gives the lag up instead of "
                            "catching up (default 1 s)")
    group.add_argument("--device", type=_device_spec, default=None,
                       metavar="{keyboard,terminal,joystick[:N],script:FILE}",
                       help="operator input (implies --realtime; default: none, the scenario's timelines only): "
                            "keyboard (a pygame window, or the terminal without a display), terminal, "
                            "joystick[:N] (gamepad or joystick N through pygame, default 0), or script:FILE "
                            "(a scripted device timeline, YAML)")
    group.add_argument("--mapping", type=Path, default=None, metavar="FILE",
                       help="operator mapping file, YAML (default: orchestrator/crane/operator_mapping.yaml)")
    group.add_argument("--record-operator", type=Path, default=None, metavar="FILE",
                       help="write the operator device's session to FILE, YAML (replay: --device script:FILE; "
                            "default: not written)")
    group.add_argument("--live", action="store_true",
                       help="serve a live view (numbers and 3-D crane) on http://127.0.0.1:PORT/ (default: off)")
    group.add_argument("--port", type=_port, default=DEFAULT_PORT,
                       help=f"port of the live view (default {DEFAULT_PORT}; 0: any free port)")
    group.add_argument("--live-token", nargs="?", const="auto", default=None, metavar="TOKEN",
                       help="the live view also needs ?token=TOKEN in its URL (no TOKEN: a random one, "
                            "printed with the URL; default: no token, loopback pages only)")


def realtime_requested(args: argparse.Namespace) -> bool:
    """Whether any real-time option was given."""
    return bool(getattr(args, "realtime", False) or getattr(args, "rtf", None) is not None
                or getattr(args, "device", None) or getattr(args, "live", False))


def realtime_from_args(args: argparse.Namespace, announce: Callable[[str], None] = announce_on_stderr
                       ) -> RealtimePlugins | None:
    """:func:`realtime_plugins` from the options :func:`add_realtime_arguments` added; None
    when none was given. An operator device implies pacing; ``--live`` alone does not (a
    fast run can be watched too)."""
    if not realtime_requested(args):
        return None
    paced = args.realtime or args.rtf is not None or args.device is not None
    rtf = (args.rtf if args.rtf is not None else 1.0) if paced else None
    token = getattr(args, "live_token", None)
    if token == "auto":
        import secrets

        token = secrets.token_urlsafe(16)
    return realtime_plugins(rtf, args.device, args.mapping, args.live, args.port, max_lag=args.max_lag,
                            record=args.record_operator, announce=announce, live_token=token)
