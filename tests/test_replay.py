"""3-D replay page of a real run: poses from the shared geometry, a self-contained page, and
headless Chromium (Debian's chromium + chromium-driver, installed by .ci/run) loading it
without console errors, with the payload in another place on screen at t = 10 s than at 0 s.

Nothing here is skipped: without Chromium or without three.js (``npm ci``) the browser
tests fail and say what to install.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from orchestrator.errors import InputError
from orchestrator.reports.replay import (
    THREE_BUNDLE,
    build_scene,
    load_run,
    multibody_params,
    resample,
    write_replay,
)

REPO = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
WINDOW = (1100, 750)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 12 s run of the ideal system: 1 m heave, the payload released swinging 0.3 rad to port."""
    out = tmp_path_factory.mktemp("replay") / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", "run", "scenarios/systems/ideal/SystemStructure.ssd",
         "--stop-time", "12", "--out", str(out), "--quiet", "--set", "ship.sea.kind=1",
         "--set", "ship.heave.amplitude=1.0", "--set", "crane.sway.y0=0.3"],
        cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return out


def test_poses_come_from_the_recorded_signals_through_the_shared_geometry(run_dir: Path) -> None:
    run = load_run(run_dir)
    assert run.crane == "crane" and run.ship == "ship"
    frames = resample(run, 25.0)
    assert len(frames) == 12 * 25 + 1 and frames.fps == 25.0
    scene = build_scene(multibody_params(run), frames)
    recorded_tip = np.column_stack([np.interp(frames.t, run.time, run.columns[f"crane.tip.{k}"]) for k in "xyz"])
    # the drawn jib ends where the simulated one did, and the drawn wire is as long as the simulated one
    assert np.max(np.abs(scene.tip - recorded_tip)) < 1e-6
    wire = np.linalg.norm(scene.tip - scene.hook, axis=1)
    assert np.max(np.abs(wire - np.interp(frames.t, run.time, run.columns["crane.wire.distance"]))) < 1e-6
    load = scene.bodies["load"][0]
    assert np.ptp(load[:, 1]) > 3.0  # the payload swings sideways by metres: there is something to see


def test_page_is_self_contained_small_and_carries_the_run(run_dir: Path) -> None:
    page = write_replay(run_dir, renderer="three")
    assert page == run_dir / "replay.html"
    html = page.read_text(encoding="utf-8")
    size = page.stat().st_size
    assert size < 1_500_000, f"replay.html is {size} bytes"
    # offline from file://: nothing is loaded from anywhere
    assert not re.search(r"<(script|link|img|iframe|source)\b[^>]*\b(src|href)\s*=", html, re.I)
    assert "@import" not in html and "{{" not in html.split("<script", 1)[0]
    assert 'data-library="three"' in html
    data = json.loads(re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', html,
                                re.S).group(1))
    assert data["meta"]["frames"] == 301 and len(data["t"]) == 301
    assert {s["name"] for s in data["shapes"]} >= {"hull", "pedestal", "column", "boom", "jib", "load"}
    assert set(data["cylinders"]) == {"boom_cyl", "jib_cyl"}
    assert len(data["wire"]["a"]) == 3 * 301 and len(data["plot"]["sway_y"]) == 301


def test_folder_without_results_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no results.csv"):
        write_replay(tmp_path)
    (tmp_path / "results.csv").write_text("time,other.x\n0.0,1.0\n")
    with pytest.raises(InputError, match="records no crane"):
        write_replay(tmp_path)


def test_without_three_js_the_page_falls_back_or_the_writer_says_npm_ci(run_dir: Path, tmp_path: Path,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("results.csv", "summary.json"):
        shutil.copy(run_dir / name, folder / name)
    monkeypatch.setenv("CRANESIM_THREE_JS", str(tmp_path / "missing.js"))
    with pytest.raises(InputError, match="npm ci"):
        write_replay(folder, renderer="three")
    html = write_replay(folder).read_text(encoding="utf-8")  # "auto": the built-in renderer
    assert 'data-library="canvas"' in html


def test_view_prints_the_page_without_a_browser(run_dir: Path, tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "view", str(run_dir)], cwd=REPO,
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == (run_dir / "replay.html").resolve()
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "view", str(tmp_path / "nothing")], cwd=REPO,
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2 and "no such results folder" in proc.stderr


# ---------------------------------------------------------------------- in the browser
@pytest.fixture(scope="module")
def browser():  # a selenium WebDriver
    if not (Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists()):
        pytest.fail("Chromium and ChromeDriver are needed: apt-get install chromium chromium-driver (.ci/run does)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="cranesim-chromium-")
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}",
                 "--force-device-scale-factor=1",
                 # WebGL without a GPU: SwiftShader, which Chromium no longer falls back to by itself
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _open(driver, page: Path, query: str) -> dict:
    driver.get_log("browser")  # drop what earlier pages logged
    driver.get(page.resolve().as_uri() + query)
    deadline = time.monotonic() + 30.0
    while not driver.execute_script("return !!(window.cranesimReplay && window.cranesimReplay.ready)"):
        if time.monotonic() > deadline:
            pytest.fail(f"replay page never became ready; browser log: {driver.get_log('browser')}")
        time.sleep(0.05)
    state = driver.execute_script(
        "const r = window.cranesimReplay;"
        "return {renderer: r.renderer, time: r.time, errors: r.errors, payload: r.payloadScreen()};")
    from PIL import Image

    state["image"] = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"), dtype=float)
    state["log"] = driver.get_log("browser")
    return state


def _severe(state: dict) -> list:
    return [e for e in state["log"] if e.get("level") == "SEVERE"] + list(state["errors"])


def _patch(image: np.ndarray, centre: list[float], half: int = 10) -> np.ndarray:
    x, y = (int(round(v)) for v in centre)
    return image[max(y - half, 0):y + half + 1, max(x - half, 0):x + half + 1]


def _check_payload_moved(first: dict, later: dict) -> None:
    p0, p1 = np.array(first["payload"]), np.array(later["payload"])
    assert np.linalg.norm(p1 - p0) > 15.0, (p0, p1)  # the payload is elsewhere on screen
    h, w = first["image"].shape[:2]
    assert 0 < p0[0] < w and 0 < p0[1] < h and 0 < p1[0] < w and 0 < p1[1] < h
    for centre in (p0, p1):  # where it was and where it went, the picture changed
        diff = np.abs(_patch(first["image"], centre) - _patch(later["image"], centre)).mean()
        assert diff > 20.0, (centre, diff)
    assert first["image"].std() > 20.0  # a scene, not a blank page


def test_chromium_shows_the_run_with_three_js(run_dir: Path, browser) -> None:
    if not THREE_BUNDLE.is_file():
        pytest.fail(f"three.js bundle missing ({THREE_BUNDLE}): run `npm ci` at the repository root (.ci/run does)")
    page = write_replay(run_dir, renderer="three")
    first = _open(browser, page, "?t=0")
    later = _open(browser, page, "?t=10")
    assert first["renderer"] == "three" and later["renderer"] == "three"
    assert _severe(first) == [] and _severe(later) == []
    assert first["time"] == 0.0 and later["time"] == 10.0
    _check_payload_moved(first, later)


def test_chromium_shows_the_run_with_the_built_in_renderer(run_dir: Path, browser, tmp_path: Path) -> None:
    folder = tmp_path / "canvas"
    folder.mkdir()
    for name in ("results.csv", "summary.json"):
        shutil.copy(run_dir / name, folder / name)
    page = write_replay(folder, renderer="canvas")
    first = _open(browser, page, "?t=0")
    later = _open(browser, page, "?t=10")
    assert first["renderer"] == "canvas"
    assert _severe(first) == [] and _severe(later) == []
    _check_payload_moved(first, later)


def test_play_speed_slider_and_orbit(run_dir: Path, browser) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    page = run_dir / "replay.html"
    if not page.is_file():
        write_replay(run_dir)
    _open(browser, page, "?t=1")
    assert browser.find_element(By.ID, "play").text == "Play"  # a time in the URL opens paused
    # slow motion: however long the clicks take on a loaded machine, playback never wraps round
    Select(browser.find_element(By.ID, "speed")).select_by_value("0.25")
    browser.find_element(By.ID, "play").click()
    time.sleep(0.5)
    browser.find_element(By.ID, "play").click()
    played = browser.execute_script("return window.cranesimReplay.time")
    assert 1.05 < played < 11.0, played
    time.sleep(0.2)
    assert browser.execute_script("return window.cranesimReplay.time") == played  # paused again
    browser.execute_script(
        "const s = document.getElementById('slider'); s.value = '7.5';"
        "s.dispatchEvent(new Event('input', {bubbles: true}));")
    time.sleep(0.2)
    assert abs(browser.execute_script("return window.cranesimReplay.time") - 7.5) < 1e-9
    assert browser.find_element(By.ID, "clock").text.startswith("t = 7.50 s")
    # the mouse orbits the camera about its target
    from selenium.webdriver.common.action_chains import ActionChains

    azimuth = browser.execute_script("return window.cranesimReplay.view.azimuth")
    ActionChains(browser).drag_and_drop_by_offset(browser.find_element(By.ID, "view"), 120, 0).perform()
    assert browser.execute_script("return window.cranesimReplay.view.azimuth") < azimuth - 0.5
    assert [e for e in browser.get_log("browser") if e.get("level") == "SEVERE"] == []
