"""Live view (issue 14): the shipped ideal system runs paced at RTF 1 in a background thread
with a LiveServer on a free port; a websocket client in Python and headless Chromium
(Debian's chromium, as the replay tests use) connect and see the numbers change.

Chromium is needed: without it the browser test fails and says what to install.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from orchestrator.realtime.live import LiveServer
from orchestrator.realtime.realtime import RealTimePacer
from orchestrator.scenario.simulation import Simulation

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--window-size=1100,750", "--force-device-scale-factor=1"]


class Stopper:
    """Observer that ends the run when the tests are done with it (or after stop_time)."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.execution = None

    def start(self, execution) -> None:
        self.execution = execution

    def observe(self, execution, step_index, time) -> None:
        if self.stop.is_set():
            execution.request_stop("the test")

    def finish(self, execution) -> None:
        pass


@pytest.fixture(scope="module")
def live_run():
    sim = Simulation.from_ssd(IDEAL, parameters={"ship.sea.kind": 1, "ship.heave.amplitude": 1.0,
                                                 "ship.heave.period": 6.0, "ship.ramp_time": 0.0})
    pacer = RealTimePacer(1.0)
    server = LiveServer(port=0, pacer=pacer)
    stopper = Stopper()
    out: dict = {}

    def run() -> None:
        try:
            # Long enough that the stopper, not the stop time, ends it: the Chromium tests retry
            # a slow browser and can take more than a minute on a loaded machine.
            out["result"] = sim.run(stop_time=900.0, observers=[server, stopper, pacer], keep_in_memory=False)
        except BaseException as exc:  # noqa: BLE001 - shown by the test that needs the run
            out["error"] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert server.ready.wait(60.0), out
    deadline = time.monotonic() + 30.0
    while server.frames_published < 3 and time.monotonic() < deadline and "error" not in out:
        time.sleep(0.05)
    assert "error" not in out, out["error"]
    yield server, pacer, stopper
    stopper.stop.set()
    thread.join(timeout=30.0)
    assert out["result"].status == "interrupted"  # by the stopper, not by a failure


def _ws_url(server: LiveServer) -> str:
    return f"ws://127.0.0.1:{server.port}/ws"


def test_a_websocket_client_gets_the_scene_then_frames_at_about_20_hz_with_advancing_time(live_run):
    from websockets.sync.client import connect

    server, _, _ = live_run
    with connect(_ws_url(server), open_timeout=10) as ws:
        scene = json.loads(ws.recv(timeout=10))
        assert scene["type"] == "scene" and scene["crane"] == "crane"
        keys = [n["key"] for n in scene["numbers"]]
        assert {"tip_z", "load_z", "sway", "tension", "heave", "ahc", "antisway", "cmd_vx"} <= set(keys)
        assert {s["body"] for s in scene["shapes"]} == {"ship", "column", "boom", "jib", "load"}
        frames = [json.loads(ws.recv(timeout=10)) for _ in range(12)]
    times = [f["t"] for f in frames]
    assert all(b > a for a, b in zip(times, times[1:], strict=False)), times
    # 12 frames at ~20 Hz of a run paced at RTF 1 span about 0.55 s of simulated time.
    assert 0.3 < times[-1] - times[0] < 1.5, times
    last = frames[-1]
    assert last["status"] == "running" and last["rtf"] == pytest.approx(1.0, abs=0.1)
    assert 5.0 < last["values"]["tip_z"] < 40.0 and last["values"]["tension"] > 50.0  # kN: a 10 t payload
    body = last["scene"]["bodies"]
    assert set(body) == {"ship", "column", "boom", "jib", "load"} and len(body["boom"]) == 12
    assert np.linalg.norm(np.array(last["scene"]["tip"]) - np.array(last["scene"]["hook"])) > 5.0


def test_the_page_and_the_newest_frame_are_served_over_plain_http(live_run):
    server, _, _ = live_run
    page = urllib.request.urlopen(server.url, timeout=10)
    assert page.headers["Content-Type"].startswith("text/html")
    html = page.read().decode()
    assert "cranesim live" in html and "/ws" in html
    assert not re.search(r"<(script|link)\b[^>]*\b(src|href)\s*=", html)  # self-contained: no network needed
    state = json.loads(urllib.request.urlopen(server.url + "state.json", timeout=10).read())
    assert state["type"] == "frame" and state["t"] > 0
    with pytest.raises(urllib.error.HTTPError) as exc:
        urllib.request.urlopen(server.url + "nothing", timeout=10)
    assert exc.value.code == 404


def test_a_stalled_server_thread_never_stalls_the_simulation(live_run):
    server, _, _ = live_run
    loop = server._loop
    before = server.frames_published
    state0 = json.loads(urllib.request.urlopen(server.url + "state.json", timeout=10).read())
    # Block the server's event loop for a second: the master keeps stepping and handing frames over.
    blocked = threading.Event()
    loop.call_soon_threadsafe(lambda: (blocked.set(), time.sleep(1.0)))
    assert blocked.wait(10)
    time.sleep(1.0)
    state1 = json.loads(urllib.request.urlopen(server.url + "state.json", timeout=10).read())
    # About 20 frames a second went on being published, and the paced run went on: a stalled
    # simulation would advance by almost nothing over the blocked second. The bounds leave room
    # for a loaded machine, where the paced run falls a little behind the wall clock.
    assert server.frames_published - before >= 10
    assert state1["t"] - state0["t"] > 0.5


def _chromium(args: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
    if not Path(CHROMIUM).exists():
        pytest.fail("Chromium is needed for the live view test: apt-get install chromium (.ci/run does)")
    profile = tempfile.mkdtemp(prefix="cranesim-live-chromium-")
    try:
        return subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def _dom(server: LiveServer) -> dict:
    # The virtual-time budget keeps the page open after load while frames arrive; a
    # browser slow to connect on a loaded machine gets two more tries.
    for _ in range(3):
        proc = _chromium(["--virtual-time-budget=3000", "--dump-dom", server.url])
        html = proc.stdout
        if re.search(r'id="frames">[1-9]', html):
            break
    state = re.search(r'<body data-state="([a-z]+)"', html)
    numbers = dict(re.findall(r'id="v-([a-z_]+)">([^<]*)<', html))
    errors = re.search(r'<pre id="errors"[^>]*>([^<]*)</pre>', html)
    sim_time = re.search(r'id="sim-time">([^<]*)<', html)
    frames = re.search(r'id="frames">(\d+)<', html)
    assert state and sim_time and frames, (html[-2000:], proc.stderr[-2000:])
    return {"state": state.group(1), "numbers": numbers, "errors": errors.group(1) if errors else "",
            "t": sim_time.group(1), "frames": int(frames.group(1))}


def test_headless_chromium_shows_live_numbers_that_change(live_run, tmp_path):
    server, _, _ = live_run
    first = _dom(server)
    time.sleep(1.0)
    second = _dom(server)
    for dom in (first, second):
        assert dom["state"] == "live" and dom["errors"] == "" and dom["frames"] >= 1, dom
        assert {"tip_z", "load_z", "sway", "tension", "heave"} <= set(dom["numbers"])
        assert all(re.fullmatch(r"-?\d+\.\d+", dom["numbers"][k]) for k in ("tip_z", "load_z", "heave")), dom
    assert float(second["t"]) > float(first["t"]) + 0.5, (first["t"], second["t"])
    # The ship heaves between the two looks (heave, tip height and tip velocity together
    # cannot all come back to the same values: the velocity changes sign around a crest).
    assert second["numbers"] != first["numbers"]
    # And the 3-D view is drawn: the crane's yellow is on the canvas.
    from PIL import Image

    shot = tmp_path / "live.png"
    for _ in range(3):
        _chromium(["--virtual-time-budget=3000", f"--screenshot={shot}", server.url])
        image = np.asarray(Image.open(shot).convert("RGB"), dtype=int)
        view = image[40:570, :750]
        crane_yellow = (view[..., 0] > 150) & (view[..., 1] > 120) & (view[..., 2] < 80)
        if crane_yellow.sum() > 500:
            break
    assert crane_yellow.sum() > 500, crane_yellow.sum()


# ---------------------------------------------------------------------------- who may look
def _status(url: str, headers: dict[str, str]) -> int:
    request = urllib.request.Request(url, headers=headers)
    try:
        return urllib.request.urlopen(request, timeout=10).status
    except urllib.error.HTTPError as exc:
        return exc.code


@pytest.mark.parametrize("headers, status", [
    ({}, 200),
    ({"Host": "localhost"}, 200),
    ({"Origin": "http://127.0.0.1:8000"}, 200),
    ({"Host": "evil.example:8765"}, 403),  # DNS rebinding: the attacker's name resolves to 127.0.0.1
    ({"Origin": "http://evil.example"}, 403),  # another site's page
    ({"Origin": "null"}, 403),
], ids=["plain", "localhost", "loopback-origin", "rebound-host", "foreign-origin", "null-origin"])
def test_the_live_view_answers_loopback_hosts_and_origins_only(live_run, headers, status):
    server, _, _ = live_run
    assert _status(server.url + "state.json", headers) == status


def test_a_cross_site_websocket_is_refused(live_run):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    server, _, _ = live_run
    with pytest.raises(InvalidStatus) as exc:
        with connect(_ws_url(server), open_timeout=10, origin="http://evil.example"):
            pass
    assert exc.value.response.status_code == 403
    with connect(_ws_url(server), open_timeout=10, origin=f"http://127.0.0.1:{server.port}") as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "scene"


def test_with_a_token_every_request_must_carry_it():
    from orchestrator.realtime.live import refused_request

    assert refused_request("127.0.0.1:1", None, "/state.json?token=s3cret", "s3cret") is None
    assert "token" in refused_request("127.0.0.1:1", None, "/state.json", "s3cret")
    assert "token" in refused_request("127.0.0.1:1", None, "/ws?token=guess", "s3cret")
    assert refused_request("[::1]:8765", "http://localhost:8765", "/ws", None) is None
    assert refused_request(None, None, "/", None) is not None  # HTTP/1.0 without Host: not a browser of ours
    server = LiveServer(port=8765, token="s3cret")
    assert server.url == "http://127.0.0.1:8765/?token=s3cret"
