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

from orchestrator.errors import InputError

BACKENDS = ("egl", "osmesa")
VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov")  # containers ffmpeg picks by suffix that take H.264
_NO_GL = 3  # worker exit code: this GL backend does not work here
_BAD_INPUT = 2
_SKY = ((0.62, 0.76, 0.88), (0.93, 0.95, 0.97))
_SEA_RGBA = (0.16, 0.42, 0.6, 0.8)


@dataclass(frozen=True)
class RenderReport:
    """What :func:`render_video` wrote."""

    path: Path
    frames: int
    size: tuple[int, int]
    fps: float
    backend: str
    seconds: float


def render_video(run_dir: Path, out: Path, fps: float = 25.0, size: tuple[int, int] = (640, 480),
                 backends: Sequence[str] | None = None, shadows: bool = False,
                 progress: bool = False) -> RenderReport:
    """Render ``run_dir``'s results to ``out`` (MP4). :class:`InputError` for a folder without
    results, a bad size, or when no offscreen GL backend works.

    ``shadows`` turns on the sun's shadow map: about four times slower with software GL.
    ``progress`` shows the frame count on stderr while rendering.
    """
    from orchestrator.replay import frame_times, load_run

    run_dir, out = Path(run_dir), Path(out)
    width, height = size
    if width % 2 or height % 2 or min(width, height) < 16:
        raise InputError(f"frame size {width}x{height}: width and height must be even, at least 16",
                         place="command line", expected="--size 640x480")
    run = load_run(run_dir)  # the folder's problems are reported here, before any child starts
    frame_times(float(run.time[0]), float(run.time[-1]), fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    if backends is None:
        chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
        backends = (chosen,) if chosen else BACKENDS
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise InputError(f"cannot tell the video format from {out.name!r}", place="command line",
                         expected="a file ending in " + ", ".join(VIDEO_SUFFIXES))
    failures: list[str] = []
    for backend in backends:
        env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
        started = time.perf_counter()
        code, stdout, stderr = _run_worker(
            [str(run_dir), str(out), "--fps", repr(float(fps)), "--width", str(width), "--height", str(height),
             *(["--shadows"] if shadows else [])], env, progress)
        if code == 0:
            report = json.loads(stdout.strip().splitlines()[-1])
            return RenderReport(path=out, frames=int(report["frames"]), size=(width, height), fps=float(report["fps"]),
                                backend=backend, seconds=time.perf_counter() - started)
        message = _last_line(stderr) or f"exit code {code}"
        if code == _NO_GL:
            failures.append(f"{backend}: {message}")
            continue
        if code == _BAD_INPUT:
            raise InputError(message, file=str(run_dir))
        raise RuntimeError(f"rendering with MUJOCO_GL={backend} failed: {stderr.strip()[-2000:]}")
    raise InputError("no offscreen OpenGL backend works here (" + "; ".join(failures) + ")",
                     expected="Mesa's EGL or OSMesa (Debian: apt-get install libegl1 libegl-mesa0 libosmesa6), "
                              "or MUJOCO_GL set to a backend that works")


def _run_worker(args: list[str], env: dict[str, str], progress: bool) -> tuple[int, str, str]:
    """Run the child; its ``progress`` lines are shown on a terminal, the rest of stderr is kept."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.render", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    kept: list[str] = []
    assert proc.stderr is not None and proc.stdout is not None
    shown = False
    for line in proc.stderr:
        if line.startswith("progress "):
            if progress:
                sys.stderr.write("\r" + line[len("progress "):].rstrip("\n") + " ")
                sys.stderr.flush()
                shown = True
        else:
            kept.append(line)
    stdout = proc.stdout.read()
    code = proc.wait()
    if shown:
        sys.stderr.write("\n")
    return code, stdout, "".join(kept)


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


# ---------------------------------------------------------------------- the child process
def _scene_model(params: Any, width: int, height: int, shadows: bool = False) -> Any:
    """The run's MJCF with a sea, a light and a sky added; compiled."""
    import mujoco

    from units.mechanics.mjcf import build_mjcf

    spec = mujoco.MjSpec.from_string(build_mjcf(params))
    sea = spec.worldbody.add_body(name="render_sea", mocap=True)
    half = 0.5 * max(3.0 * params.hull_length, 200.0)
    sea.add_geom(name="render_sea", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, half, 0.01], rgba=list(_SEA_RGBA),
                 contype=0, conaffinity=0)
    spec.worldbody.add_light(name="render_sun", pos=[-40.0, -60.0, 100.0], dir=[0.4, 0.6, -1.0],
                             castshadow=shadows, diffuse=[0.6, 0.6, 0.6])
    spec.add_texture(name="render_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=list(_SKY[0]), rgb2=list(_SKY[1]),
                     width=256, height=256)
    model = spec.compile()
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    model.vis.headlight.ambient[:] = 0.35
    model.vis.headlight.diffuse[:] = 0.5
    model.vis.map.zfar = 2000.0 / max(model.stat.extent, 1e-9)  # zfar is in units of the model's extent
    return model


def _camera(params: Any, distance_scale: float = 2.1) -> Any:
    """The replay page's default view (orchestrator.replay.replay_data), as a MuJoCo free camera."""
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


def _worker(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m orchestrator.render")
    parser.add_argument("run_dir")
    parser.add_argument("out")
    parser.add_argument("--fps", type=float, default=25.0)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--shadows", action="store_true")
    args = parser.parse_args(argv)
    from orchestrator.replay import load_run, multibody_params, resample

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

    model = _scene_model(params, args.width, args.height, args.shadows)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, args.height, args.width)
    except Exception as exc:  # noqa: BLE001 - whatever the GL layer raises means: no context here
        print(f"no OpenGL context: {type(exc).__name__}: {exc}", file=sys.stderr)
        return _NO_GL
    sea = int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "render_sea")])
    cam = _camera(params)
    writer = imageio_ffmpeg.write_frames(args.out, (args.width, args.height), fps=frames.fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=2, quality=7,
                                         output_params=["-movflags", "+faststart"])
    writer.send(None)
    try:
        for i in range(len(frames)):
            data.qpos[:] = frames.qpos(i)
            data.mocap_pos[sea] = (0.0, 0.0, float(frames.wave_elevation[i]))
            mujoco.mj_fwdPosition(model, data)  # kinematics and tendon paths (cylinders, wire)
            renderer.update_scene(data, camera=cam)
            writer.send(renderer.render().tobytes())
            if i % 25 == 0 or i == len(frames) - 1:
                print(f"progress frame {i + 1}/{len(frames)}", file=sys.stderr, flush=True)
    finally:
        writer.close()
        renderer.close()  # before interpreter shutdown: OSMesa's finaliser fails once modules are gone
    print(json.dumps({"frames": len(frames), "fps": frames.fps}))
    return 0


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
