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
from orchestrator.render import render_video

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
