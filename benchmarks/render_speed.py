"""``cranesim render`` speed: frames per second at 640x480, configurations side by side.

Run: ``python benchmarks/render_speed.py [--stop-time 8] [--repeat 2] [--size 640x480]``

Makes one run of the ideal system (a swinging payload in the 1 m / 10 s heave), then renders
it to video in each configuration, the configurations taking turns ``--repeat`` times (a
crowded machine slows them alike), and prints frames per second, best of the repeats:

* ``antialias4``: one renderer with 4x multisampling and no overlay (the sampling the renderer
  used before; its skybox, which cost about as much again in software GL, is gone from the
  code, so this is not the old renderer's figure, which was 7.2 frames/s on the machine of
  issue 23);
* ``one_job``: one child, no multisampling, the clock and readout drawn;
* ``parallel``: the default: as ``one_job`` with the frames split over ``--jobs`` children.

The last line is a JSON object with ``fps_antialias4``, ``fps_one_job``, ``fps_parallel``, the
ratios ``speedup_antialias_off`` (one_job / antialias4) and ``speedup_parallel`` (parallel /
one_job), ``jobs``, ``backend``, ``cpus`` and the machine's load average at the start (on a
machine busy with other work the parallel parts have no idle core to go to).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from orchestrator.reports.render import default_jobs, render_video  # noqa: E402


def _size(text: str) -> tuple[int, int]:
    w, _, h = text.partition("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=8.0, help="simulated seconds rendered (default 8)")
    parser.add_argument("--repeat", type=int, default=2, help="turns per configuration (default 2)")
    parser.add_argument("--size", type=_size, default=(640, 480), help="frame size WxH (default 640x480)")
    parser.add_argument("--fps", type=float, default=25.0, help="video frame rate (default 25)")
    parser.add_argument("--jobs", type=int, default=None, help="children of the parallel configuration "
                                                               "(default: one per CPU, at most 4)")
    args = parser.parse_args(argv)
    jobs = args.jobs or default_jobs()
    configs = {"antialias4": {"antialias": 4, "jobs": 1, "overlay": False},
               "one_job": {"antialias": 0, "jobs": 1, "overlay": True},
               "parallel": {"antialias": 0, "jobs": jobs, "overlay": True}}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    best: dict[str, float] = {}
    backend = None
    with tempfile.TemporaryDirectory(prefix="cranesim_render_bench_") as tmp:
        run = Path(tmp) / "run"
        subprocess.run([sys.executable, "-m", "orchestrator.cli", "run",
                        str(REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"), "--stop-time",
                        repr(args.stop_time), "--out", str(run), "--quiet", "--set", "crane.sway.y0=0.2"],
                       check=True, capture_output=True, cwd=REPO)
        for turn in range(args.repeat):
            for name, options in configs.items():
                report = render_video(run, Path(tmp) / f"{name}-{turn}.mp4", fps=args.fps, size=args.size, **options)
                backend = report.backend
                rate = report.frames / report.seconds
                best[name] = max(best.get(name, 0.0), rate)
                print(f"turn {turn + 1}: {name:<10} {report.frames} frames in {report.seconds:6.2f} s = "
                      f"{rate:6.1f} frames/s", flush=True)
    result = {"fps_antialias4": best["antialias4"], "fps_one_job": best["one_job"], "fps_parallel": best["parallel"],
              "speedup_antialias_off": best["one_job"] / best["antialias4"],
              "speedup_parallel": best["parallel"] / best["one_job"], "jobs": jobs, "backend": backend,
              "size": f"{args.size[0]}x{args.size[1]}", "cpus": default_jobs(), "load_average": load}
    print(f"{args.size[0]}x{args.size[1]} at {args.fps:g} fps: 4x antialiased {best['antialias4']:.1f}, one job "
          f"{best['one_job']:.1f}, {jobs} jobs {best['parallel']:.1f} frames/s")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
