"""``cranesim render``: a run rendered to video by MuJoCo offscreen, encoded as H.264 MP4.

The crane's MJCF is rebuilt from the run's parameters (:func:`units.mechanics.mjcf.build_mjcf`,
the model the run simulated), plus what only the picture needs: a sea surface (a mocap
body at the recorded wave elevation: level, like the replay page draws kinds 0 and 1), a
light and a sky. Each frame sets ``qpos`` from the recorded signals (ship heave, pitch,
roll; slew, boom, jib; the payload's free joint) and draws the kinematics; nothing is
simulated again. Frames go to ``imageio-ffmpeg`` (its own ffmpeg binary from PyPI).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` once, when it is first imported, and a
broken GL driver can take the process down. So the rendering runs in a child process per
backend tried: ``egl`` first (Mesa's EGL renders without a display), then ``osmesa``
(pure software); a ``MUJOCO_GL`` already set by the user is the only one tried. A child
that cannot make a GL context exits with :data:`_NO_GL` and the next backend is tried.

Speed (``benchmarks/render_speed.py`` measures it): without a GPU, Mesa renders in software,
where 4x multisampling costs about 2.5 times a frame, so antialiasing is off unless asked for
(``antialias``); and the frames are split into contiguous parts rendered by ``jobs`` children
at once (each its own GL context and encoder), whose H.264 segments ffmpeg joins without
re-encoding. Every frame carries the replay page's clock and readout (time, payload height,
sway, tension) in its bottom-left corner, on the sea (MuJoCo's own overlay text).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from orchestrator.errors import InputError, SimulationError

BACKENDS = ("egl", "osmesa")
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")  # containers ffmpeg picks by suffix that take H.264
_NO_GL = 3  # worker exit code: this GL backend does not work here
_BAD_INPUT = 2
_SKY = ((0.62, 0.76, 0.88), (0.93, 0.95, 0.97))
_SEA_RGBA = (0.2, 0.52, 0.75, 0.8)  # translucent over black, not over a skybox: a little brighter


@dataclass(frozen=True)
class RenderReport:
    """What :func:`render_video` wrote."""

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    backend: str
    seconds: float


def default_jobs() -> int:
    """Children rendering at once: one per CPU this process may use, at most 4 (software GL
    spreads a frame over threads too, so more would only crowd the cores)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    return max(1, min(4, cpus))


def render_video(run_dir: Path, out: Path, fps: float = 25.0, size: tuple[int, int] = (640, 480),
                 backends: Sequence[str] | None = None, shadows: bool = False,
                 progress: bool = False, jobs: int | None = None, antialias: int = 0,
                 overlay: bool = True) -> RenderReport:
    """Render ``run_dir``'s results to ``out`` (MP4). :class:`InputError` for a folder without
    results, a bad size, or when no offscreen GL backend works.

    ``shadows`` turns on the sun's shadow map: about four times slower with software GL.
    ``progress`` shows the frame count on stderr while rendering. ``jobs`` children render
    parts of the video at once (default :func:`default_jobs`); ``antialias`` is the number of
    multisamples (0, 2, 4, 8); ``overlay`` draws the clock and readout.
    """
    from orchestrator.reports.replay import frame_times, load_run

    run_dir, out = Path(run_dir), Path(out)
    width, height = size
    if width % 2 or height % 2 or min(width, height) < 16:
        raise InputError(f"frame size {width}x{height}: width and height must be even, at least 16",
                         place="command line", expected="--size 640x480")
    if antialias not in (0, 2, 4, 8):
        raise InputError(f"--antialias {antialias}", place="command line", expected="0, 2, 4 or 8 samples")
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs {jobs}", place="command line", expected="a number of parallel renderers >= 1")
    run = load_run(run_dir)  # the folder's problems are reported here, before any child starts
    times, _ = frame_times(float(run.time[0]), float(run.time[-1]), fps)
    # each part at least 2 s of video: a child's start-up (MuJoCo, GL, the model) is worth it then
    parts = max(1, min(jobs or default_jobs(), len(times) // max(1, int(2 * fps))))
    out.parent.mkdir(parents=True, exist_ok=True)
    if backends is None:
        chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
        backends = (chosen,) if chosen else BACKENDS
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"cannot tell the video format from {out.name!r}", place="command line",
                         expected="a file ending in " + ", ".join(VIDEO_SUFFIXES))
    failures: list[str] = []
    common = [str(run_dir), "--fps", repr(float(fps)), "--width", str(width), "--height", str(height),
              "--antialias", str(antialias), *(["--shadows"] if shadows else []),
              *([] if overlay else ["--no-overlay"])]
    for backend in backends:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        started = time.perf_counter()
        code, stdout, stderr = _render_parts(common, out, len(times), parts, env, progress)
        if code == 0:
            reports = [json.loads(text.strip().splitlines()[-1]) for text in stdout]
            return RenderReport(path=out, frames=sum(int(r["frames"]) for r in reports), size=(width, height),
                                fps=float(reports[0]["fps"]), backend=backend,
                                seconds=time.perf_counter() - started)
        message = _last_line(stderr) or f"exit code {code}"
        if code == _NO_GL:
            failures.append(f"{backend}: {message}")
            continue
        if code == _BAD_INPUT:
            raise InputError(message, file=str(run_dir))
        # a render that fails after it started: exit 1 with the child's last words, no traceback here
        raise SimulationError(f"rendering with MUJOCO_GL={backend} failed: {_last_line(stderr) or code}",
                              detail=stderr.strip()[-2000:])
    raise InputError("no offscreen OpenGL backend works here (" + "; ".join(failures) + ")",
                     expected="Mesa's EGL or OSMesa (Debian: apt-get install libegl1 libegl-mesa0 libosmesa6), "
                              "or MUJOCO_GL set to a backend that works")


def _render_parts(common: list[str], out: Path, frames: int, parts: int, env: dict[str, str],
                  progress: bool) -> tuple[int, list[str], str]:
    """Render ``frames`` frames in ``parts`` children at once, each a contiguous range into its own
    segment, then join the segments into ``out``. Returns (exit code, each child's stdout, the
    stderr of the first child that failed, or all of it)."""
    import threading

    bounds = [round(k * frames / parts) for k in range(parts + 1)]
    segments = [out] if parts == 1 else [out.with_name(f".{out.stem}.part{k}{out.suffix}") for k in range(parts)]
    done = [0] * parts
    lock = threading.Lock()
    procs = [subprocess.Popen([sys.executable, "-m", "orchestrator.reports.render", *common, str(seg),
                               "--first", str(bounds[k]), "--count", str(bounds[k + 1] - bounds[k])],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k, seg in enumerate(segments)]
    kept: list[list[str]] = [[] for _ in procs]

    def drain(k: int) -> None:  # each child's stderr on its own thread: a full pipe would stall it
        for line in procs[k].stderr:  # type: ignore[union-attr]
            if line.startswith("progress "):
                with lock:
                    done[k] = int(line.split()[2].split("/")[0])
                    if progress:
                        sys.stderr.write(f"\rframe {sum(done)}/{frames} ({parts} renderers) ")
                        sys.stderr.flush()
            else:
                kept[k].append(line)

    threads = [threading.Thread(target=drain, args=(k,), daemon=True) for k in range(parts)]
    for t in threads:
        t.start()
    stdouts = [p.stdout.read() for p in procs]  # type: ignore[union-attr]
    codes = [p.wait() for p in procs]
    for t in threads:
        t.join()
    if progress:
        sys.stderr.write("\n")
    try:
        failed = next((k for k, c in enumerate(codes) if c != 0), None)
        if failed is not None:
            return codes[failed], stdouts, "".join(kept[failed])
        if parts > 1:
            _join_segments(segments, out)
        return 0, stdouts, "".join(line for lines in kept for line in lines)
    finally:
        if parts > 1:
            for seg in segments:
                seg.unlink(missing_ok=True)


def _join_segments(segments: list[Path], out: Path) -> None:
    """ffmpeg's concat demuxer: the segments share codec and size, so their streams are copied."""
    import imageio_ffmpeg

    listing = out.with_name(f".{out.stem}.parts.txt")
    listing.write_text("".join(f"file '{seg.resolve()}'\n" for seg in segments), encoding="utf-8")
    try:
        proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "concat",
                               "-safe", "0", "-i", str(listing), "-c", "copy", "-movflags", "+faststart", str(out)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise SimulationError(f"joining the video's parts failed: {_last_line(proc.stderr) or proc.returncode}",
                                  detail=proc.stderr.strip()[-2000:])
    finally:
        listing.unlink(missing_ok=True)


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


# ---------------------------------------------------------------------- the child process
def sky_image(width: int, height: int) -> Any:
    """The sky behind the scene: a vertical gradient, filled in where nothing was drawn. A
    skybox texture did the same at about half the frame rate in software GL (a full-screen
    textured cube per frame)."""
    import numpy as np

    top, horizon = np.array(_SKY[0]), np.array(_SKY[1])
    rows = np.linspace(0.0, 1.0, height)[:, None]
    colours = np.round(255.0 * (top + (horizon - top) * rows)).astype(np.uint8)
    return np.ascontiguousarray(np.broadcast_to(colours[:, None, :], (height, width, 3)))


def _scene_model(params: Any, width: int, height: int, shadows: bool = False) -> Any:
    """The run's MJCF with a sea and a light added; compiled (the sky is :func:`sky_image`)."""
    import mujoco

    from units.mechanics.mjcf import build_mjcf

    spec = mujoco.MjSpec.from_string(build_mjcf(params))
    sea = spec.worldbody.add_body(name="render_sea", mocap=True)
    half = 0.5 * max(3.0 * params.hull_length, 200.0)
    sea.add_geom(name="render_sea", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, 0.01], rgba=list(_SEA_RGBA),
                 contype=0, conaffinity=0)
    spec.worldbody.add_light(name="render_sun", pos=[-40.0, -60.0, 100.0], dir=[0.4, 0.6, -1.0],
                             castshadow=shadows, diffuse=[0.6, 0.6, 0.6])
    model = spec.compile()
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.5
    model.vis.map.zfar = 2000.0 / max(model.stat.extent, 1e-9)  # zfar is in units of the model's extent
    return model


def _camera(params: Any, distance_scale: float = 2.1) -> Any:
    """The replay page's default view (orchestrator.reports.replay.replay_data), as a MuJoCo free camera."""
    import math

    import mujoco
    import numpy as np

    g = params.geometry
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = np.asarray(g.base_position, dtype=float) + np.array([0.5 * g.boom_length, 0.0,
                                                                          0.3 * g.pedestal_height])
    cam.distance = distance_scale * (g.pedestal_height + g.boom_length + g.jib_length)
    # the page puts the eye at azimuth -1.05 rad, elevation 0.33 rad from the target; MuJoCo's
    # azimuth and elevation give the direction the camera looks, so both are turned around
    cam.azimuth = math.degrees(-1.05) + 180.0
    cam.elevation = -math.degrees(0.33)
    return cam


def _font_scale(height: int) -> Any:
    """The overlay's font for a frame height: the readout stays about a sixth of the picture."""
    import mujoco

    scales = mujoco.mjtFontScale
    return scales.mjFONTSCALE_50 if height < 360 else scales.mjFONTSCALE_100 if height < 720 else \
        scales.mjFONTSCALE_150


def readout(frames: Any, i: int) -> tuple[str, str]:
    """The overlay's two columns at frame ``i``: names and values, as the replay page's readout
    (MuJoCo's font has ASCII only: deg, not the degree sign)."""
    import math

    names = ["time", "payload z", "sway x / y"]
    values = [f"{frames.t[i]:.2f} s", f"{frames.load_pos[i, 2]:.2f} m",
              f"{math.degrees(frames.sway_x[i]):.1f} / {math.degrees(frames.sway_y[i]):.1f} deg"]
    if frames.tension is not None:
        names.append("tension")
        values.append(f"{frames.tension[i] / 1000.0:.1f} kN")
    return "\n".join(names), "\n".join(values)


def _worker(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m orchestrator.reports.render")
    parser.add_argument("run_dir")
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--shadows", action="store_true")
    parser.add_argument("--antialias", type=int, default=0)
    parser.add_argument("--no-overlay", action="store_true")
    parser.add_argument("out")
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--count", type=int, default=None)
    args = parser.parse_args(argv)
    from orchestrator.reports.replay import load_run, multibody_params, resample

    try:
        run = load_run(Path(args.run_dir))
        params = multibody_params(run)
        frames = resample(run, args.fps)
    except InputError as exc:
        print(exc, file=sys.stderr)
        return _BAD_INPUT
    try:
        import mujoco
    except Exception as exc:  # noqa: BLE001 - an unknown MUJOCO_GL fails the import itself
        print(f"MuJoCo cannot load this backend: {exc}", file=sys.stderr)
        return _NO_GL
    import imageio_ffmpeg
    import numpy as np

    model = _scene_model(params, args.width, args.height, args.shadows)
    model.vis.quality.offsamples = args.antialias
    data = mujoco.MjData(model)
    width, height = args.width, args.height
    try:
        # mujoco.Renderer's own calls, with the overlay between drawing and reading the pixels
        gl = mujoco.GLContext(width, height)
        gl.make_current()
        context = mujoco.MjrContext(model, int(_font_scale(height).value))
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
    except Exception as exc:  # noqa: BLE001 - whatever the GL layer raises means: no context here
        print(f"no OpenGL context: {type(exc).__name__}: {exc}", file=sys.stderr)
        return _NO_GL
    scene = mujoco.MjvScene(model, maxgeom=10000)
    option, perturb = mujoco.MjvOption(), mujoco.MjvPerturb()
    rect = mujoco.MjrRect(0, 0, width, height)
    pixels = np.empty((height, width, 3), dtype=np.uint8)
    depth = np.empty((height, width), dtype=np.float32)
    context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # nothing drawn there: depth 0
    sky = sky_image(width, height)[::-1]  # in OpenGL's bottom-up row order, as read
    sea = int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "render_sea")])
    cam = _camera(params)
    first = max(0, args.first)
    last = len(frames) if args.count is None else min(len(frames), first + args.count)
    writer = imageio_ffmpeg.write_frames(args.out, (width, height), fps=frames.fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=2, quality=7,
                                         output_params=["-movflags", "+faststart"])
    writer.send(None)
    try:
        for n, i in enumerate(range(first, last)):
            data.qpos[:] = frames.qpos(i)
            data.mocap_pos[sea] = (0.0, 0.0, float(frames.wave_elevation[i]))
            mujoco.mj_fwdPosition(model, data)  # kinematics and tendon paths (cylinders, wire)
            mujoco.mjv_updateScene(model, data, option, perturb, cam, mujoco.mjtCatBit.mjCAT_ALL, scene)
            mujoco.mjr_render(rect, scene, context)
            mujoco.mjr_readPixels(pixels, depth, rect, context)
            # nothing drawn: depth still cleared and the colour black (the translucent sea leaves the
            # depth as it was but not the colour)
            background = (pixels[..., 0] | pixels[..., 1] | pixels[..., 2]) == 0
            background &= depth == 0.0
            pixels[background] = sky[background]
            if not args.no_overlay:  # over the sky: the picture goes back, the text on it, and out again
                mujoco.mjr_drawPixels(pixels.reshape(-1), None, rect, context)
                names, values = readout(frames, i)
                mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, rect, names,
                                   values, context)
                mujoco.mjr_readPixels(pixels, None, rect, context)
            writer.send(np.ascontiguousarray(pixels[::-1]).tobytes())  # OpenGL's rows run bottom-up
            if n % 25 == 0 or i == last - 1:
                print(f"progress frame {n + 1}/{last - first}", file=sys.stderr, flush=True)
    finally:
        writer.close()
        context.free()  # before interpreter shutdown: OSMesa's finaliser fails once modules are gone
        gl.free()
    print(json.dumps({"frames": last - first, "fps": frames.fps}))
    return 0


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
