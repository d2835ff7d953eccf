"""``cranesim view`` and ``cranesim render``: a run's 3-D replay page and its video
(docs/architecture.md, "Layers")."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError
from orchestrator.reports.replay import DEFAULT_FPS, write_replay


def _headless() -> bool:
    if sys.platform.startswith(("linux", "freebsd", "openbsd")):
        return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return False


def cmd_view(args: argparse.Namespace) -> int:
    target = Path(args.folder)
    page = target if target.suffix.lower() in (".html", ".htm") else target / "replay.html"
    if not page.is_file() or args.rewrite:
        if page.name != "replay.html":
            raise InputError("no such page", file=str(page))
        page = write_replay(page.parent, fps=args.fps)
    print(page.resolve())
    if args.no_browser or _headless():
        return 0
    import webbrowser

    # text-mode browsers would take over the terminal: only a real one is worth opening
    try:
        opened = webbrowser.open(page.resolve().as_uri())
    except webbrowser.Error:
        opened = False
    if not opened:
        print("cranesim: no web browser found; open the file above in one", file=sys.stderr)
    return 0


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 640x480)") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192) or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be even, 16 to 8192 pixels")
    return w, h


def cmd_render(args: argparse.Namespace) -> int:
    from orchestrator.reports.render import render_video

    folder = Path(args.folder)
    out = Path(args.out) if args.out else folder / "replay.mp4"
    report = render_video(folder, out, fps=args.fps, size=args.size, shadows=args.shadows,
                          progress=sys.stderr.isatty(), jobs=args.jobs, antialias=args.antialias,
                          overlay=not args.no_overlay)
    print(f"{report.path}: {report.frames} frames, {report.size[0]}x{report.size[1]} at {report.fps:g} fps "
          f"({report.backend}, {report.seconds:.1f} s, {report.frames / max(report.seconds, 1e-9):.1f} frames/s)")
    return 0


def add_replay_parsers(subparsers: Any) -> None:
    """Register ``cranesim view`` and ``cranesim render`` on the CLI's subparsers."""
    view = subparsers.add_parser("view", help="open a run's 3-D replay (replay.html) in the browser")
    view.add_argument("folder", help="a results folder (or its replay.html)")
    view.add_argument("--no-browser", action="store_true", help="only print the page's path")
    view.add_argument("--rewrite", action="store_true", help="write replay.html again from the results")
    view.add_argument("--fps", type=float, default=DEFAULT_FPS, help="frame rate when (re)writing the page")
    view.set_defaults(func=cmd_view)

    render = subparsers.add_parser("render", help="render a run to a video (MuJoCo offscreen, H.264 MP4)")
    render.add_argument("folder", help="a results folder")
    render.add_argument("--out", help="video file (default FOLDER/replay.mp4)")
    render.add_argument("--fps", type=float, default=DEFAULT_FPS)
    render.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="frame size (default 640x480)")
    render.add_argument("--shadows", action="store_true", help="draw shadows (about 4x slower in software GL)")
    render.add_argument("--jobs", type=int, default=None, metavar="N",
                        help="renderers working on parts of the video at once (default: one per CPU, at most 4)")
    render.add_argument("--antialias", type=int, default=0, choices=(0, 2, 4, 8), metavar="SAMPLES",
                        help="multisample antialiasing: 0, 2, 4 or 8 samples (default 0; 4 costs about 2.5 times "
                             "a frame in software GL)")
    render.add_argument("--no-overlay", action="store_true",
                        help="leave out the clock and readout (time, payload z, sway, tension) drawn bottom left "
                             "(default: drawn)")
    render.set_defaults(func=cmd_render)
