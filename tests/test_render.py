"""``cranesim render``: MuJoCo offscreen frames of a real run, encoded to MP4; clear errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from orchestrator.errors import InputError
from orchestrator.reports.render import render_video

REPO = Path(__file__).resolve().parent.parent


def cranesim(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], cwd=REPO, capture_output=True,
                          text=True, env=env, timeout=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("render") / "run"
    proc = cranesim("run", "scenarios/systems/ideal/SystemStructure.ssd", "--stop-time", "6", "--out", str(out),
                    "--quiet", "--set", "ship.sea.kind=1", "--set", "crane.sway.y0=0.3")
    assert proc.returncode == 0, proc.stderr
    return out


def _frames(video: Path) -> tuple[dict, list[np.ndarray]]:
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    w, h = meta["size"]
    return meta, [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]


def _mask(frame: np.ndarray, kind: str) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    if kind == "crane":  # the links' yellow (MJCF rgba 0.95 0.8 0.1)
        return (r > 150) & (g > 110) & (b < 90) & (r - b > 100)
    return (r > 140) & (g < 100) & (b < 90)  # the payload's red (0.85 0.3 0.2)


def test_render_writes_the_expected_frames_and_shows_the_crane(run_dir: Path, tmp_path: Path) -> None:
    video = tmp_path / "video.mp4"
    proc = cranesim("render", str(run_dir), "--out", str(video), "--fps", "10", "--size", "320x240")
    assert proc.returncode == 0, proc.stderr
    assert "61 frames" in proc.stdout
    meta, frames = _frames(video)
    assert meta["size"] == (320, 240) and meta["fps"] == pytest.approx(10.0)
    assert len(frames) == 61  # 0 to 6 s at 10 fps, both ends
    first, later = frames[0], frames[30]
    pixels = first.shape[0] * first.shape[1]
    assert _mask(first, "crane").sum() > 0.005 * pixels  # the crane is in the picture, not a blank frame
    red0, red1 = _mask(first, "load"), _mask(later, "load")
    assert red0.sum() > 10 and red1.sum() > 10
    # the payload swung (0.3 rad to port, released): its picture moved between 0 s and 3 s
    c0 = np.argwhere(red0).mean(axis=0)
    c1 = np.argwhere(red1).mean(axis=0)
    assert np.linalg.norm(c1 - c0) > 3.0, (c0, c1)


def test_render_of_a_folder_without_results_is_exit_2(tmp_path: Path) -> None:
    proc = cranesim("render", str(tmp_path), "--out", str(tmp_path / "v.mp4"))
    assert proc.returncode == 2 and "no results.csv" in proc.stderr
    assert not (tmp_path / "v.mp4").exists()


def test_no_working_gl_backend_is_a_clear_input_error(run_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no offscreen OpenGL backend"):
        render_video(run_dir, tmp_path / "v.mp4", backends=("no-such-backend",))
    env = dict(os.environ, MUJOCO_GL="no-such-backend")  # what the user chose is the only one tried
    proc = cranesim("render", str(run_dir), "--out", str(tmp_path / "v.mp4"), env=env)
    assert proc.returncode == 2 and "no offscreen OpenGL backend" in proc.stderr


def test_frames_rendered_in_parallel_parts_join_into_the_same_video_as_one_renderer(run_dir: Path,
                                                                                   tmp_path: Path) -> None:
    one = render_video(run_dir, tmp_path / "one.mp4", fps=10, size=(320, 240), jobs=1)
    three = render_video(run_dir, tmp_path / "three.mp4", fps=10, size=(320, 240), jobs=3)
    assert one.frames == three.frames == 61
    _, a = _frames(one.path)
    _, b = _frames(three.path)
    assert len(a) == len(b) == 61  # the parts' frames, each once, none lost at a join
    # the same pictures (H.264 encodes a part's first frame afresh: a few levels apart at most)
    worst = max(float(np.abs(x.astype(int) - y.astype(int)).mean()) for x, y in zip(a, b, strict=True))
    assert worst < 2.0, worst


def test_every_frame_carries_the_clock_and_readout_bottom_left(run_dir: Path, tmp_path: Path) -> None:
    with_text = render_video(run_dir, tmp_path / "text.mp4", fps=10, size=(320, 240), jobs=1)
    without = render_video(run_dir, tmp_path / "plain.mp4", fps=10, size=(320, 240), jobs=1, overlay=False)
    _, a = _frames(with_text.path)
    _, b = _frames(without.path)
    corner = (slice(150, 240), slice(0, 190))  # where the readout box sits at 320x240
    rest = (slice(0, 100), slice(200, 320))
    diff = [np.abs(x.astype(int) - y.astype(int)) for x, y in zip(a, b, strict=True)]
    assert all(d[corner].mean() > 10 for d in diff)  # drawn on every frame
    assert all(d[rest].mean() < 1 for d in diff)  # and nowhere else
    # the clock moves: the text differs between 0 s and 3 s where the picture without it does not
    assert np.abs(a[0][corner].astype(int) - a[30][corner].astype(int)).mean() > \
        np.abs(b[0][corner].astype(int) - b[30][corner].astype(int)).mean()


def test_readout_gives_the_replay_pages_values_at_the_frame():
    from orchestrator.reports.render import readout
    from orchestrator.reports.replay import Frames

    class _F:  # the fields readout reads, as Frames has them
        t = np.array([0.0, 12.345])
        load_pos = np.array([[0.0, 0.0, 7.44], [1.0, 2.0, 7.5]])
        sway_x = np.radians([0.0, 1.25])
        sway_y = np.radians([0.0, -0.5])
        tension = np.array([98100.0, 99050.0])

    assert {"t", "load_pos", "sway_x", "sway_y", "tension"} <= set(Frames.__dataclass_fields__)
    names, values = readout(_F(), 1)
    assert names.splitlines() == ["time", "payload z", "sway x / y", "tension"]
    assert values.splitlines() == ["12.35 s", "7.50 m", "1.2 / -0.5 deg", "99.0 kN"]


def test_render_speed_benchmark_reports_the_configurations_side_by_side() -> None:
    import json

    proc = subprocess.run([sys.executable, "benchmarks/render_speed.py", "--stop-time", "2", "--repeat", "1",
                           "--size", "160x120"], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    for key in ("fps_antialias4", "fps_one_job", "fps_parallel", "speedup_antialias_off", "speedup_parallel"):
        assert report[key] > 0.0, key
    assert report["size"] == "160x120" and report["jobs"] >= 1


def test_a_renderer_that_fails_after_starting_is_a_run_error_with_its_last_line(run_dir: Path, tmp_path: Path,
                                                                              monkeypatch) -> None:
    import orchestrator.reports.render as render
    from orchestrator.errors import SimulationError

    child = "Traceback (most recent call last):\n  File x\nValueError: the encoder ran out of disk\n"
    monkeypatch.setattr(render, "_render_parts", lambda *args, **kwargs: (1, [], child))
    with pytest.raises(SimulationError) as err:
        render_video(run_dir, tmp_path / "v.mp4", backends=("egl",))
    # exit 1 (a run error, not bad input), one line naming the cause; the traceback kept as detail
    assert err.value.exit_code == 1
    assert str(err.value) == "rendering with MUJOCO_GL=egl failed: ValueError: the encoder ran out of disk"
    assert "Traceback" in err.value.detail
