"""Live view of a running simulation: a page on 127.0.0.1 fed over a websocket.

:class:`LiveServer` is an observer. In the master's thread it only copies a few values
out of the units' buffers about 20 times a wall-clock second and hands them to a
background thread (``loop.call_soon_threadsafe``: a non-blocking write to a pipe). That
thread runs an asyncio server (the ``websockets`` package) which serves the page at
``/``, the newest frame at ``/state.json`` and the stream at ``/ws``; it builds the
crane's body poses from the joint angles with the same geometry the replay uses
(:mod:`units.mechanics.drawing`) and sends each client the newest frame when that client
has taken the previous one, so a slow client skips frames instead of queueing them and
never slows the simulation.

Only the machine itself may look: every request (page, JSON, websocket) must name a loopback
``Host`` (127.0.0.1, localhost, ::1: a DNS-rebinding page names its own host) and, when it
has an ``Origin`` (a browser's websocket always does), a loopback origin (a page from
another site cannot open the stream); with a ``token`` (``--live-token``), the URL must also
carry ``?token=...``. Anything else gets 403.

What the page shows: simulated time, lag behind the wall clock and achieved real-time
factor (with a pacer), tip and payload height, ship heave, sway, wire tension and length,
the operator's commands and modes, every hydraulic pressure the system outputs, and a
3-D view of ship, crane, wire and payload (drag to orbit, wheel to zoom). A system
without a CraneMultibody unit gets its first Real outputs as numbers and no 3-D view.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from typing import TYPE_CHECKING, Any

from orchestrator.errors import InputError

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution

log = logging.getLogger(__name__)

_CRANE_MODEL = "CraneMultibody"
_SHIP_MODEL = "ShipMotion"
PRESSURE_SUFFIXES = (".p_a", ".p_b", ".pump.pressure")
_GENERIC_LIMIT = 24
_AHC_NAMES = {0: "off", 1: "crane", 2: "winch"}


@dataclass
class _Number:
    key: str
    label: str
    unit: str
    digits: int
    compute: Callable[[dict[str, float]], float | str | None]


def _get(name: str) -> Callable[[dict[str, float]], float | None]:
    return lambda v: v.get(name)


class LiveServer:
    """Observer serving the live page on ``host:port`` (port 0: any free port; see :attr:`url`).

    ``rate``: frames per wall-clock second. ``pacer``: a :class:`RealTimePacer` whose lag
    and achieved real-time factor the page shows. ``announce``: called once with the
    page's address when the server is up.
    """

    def __init__(self, port: int = 0, host: str = "127.0.0.1", rate: float = 20.0, pacer: Any = None,
                 announce: Callable[[str], None] | None = None, token: str | None = None) -> None:
        self.host = host
        self.token = token
        self.port = port
        self.period = 1.0 / rate
        self.pacer = pacer
        self.announce = announce
        self.ready = threading.Event()
        self.frames_published = 0
        self.frames_sent = 0
        self.clients_served = 0
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self._next = 0.0
        self._names: list[str] = []
        self._slots: list[tuple[Any, int]] = []
        self._numbers: list[_Number] = []
        self._scene: dict[str, Any] = {"type": "scene", "crane": None}
        self._scene_json = json.dumps(self._scene)
        self._raw: tuple[float, float, tuple[float, ...], dict[str, Any]] | None = None
        self._seq = 0
        self._encoded: tuple[int, str] = (-1, "")
        self._clients: set[asyncio.Event] = set()
        self._status = "starting"
        self._closing = False
        self._drawing: dict[str, Any] | None = None

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    # ------------------------------------------------------------------ observer
    def start(self, execution: Execution) -> None:
        self._select(execution)
        self._status = "running"
        self._closing = False
        self._thread = threading.Thread(target=self._serve, name="cranesim-live", daemon=True)
        self._thread.start()
        self.ready.wait(10.0)
        if self._error is not None:
            raise InputError(f"the live view cannot start on {self.host}:{self.port}: {self._error}",
                             place="--port", expected="a free port, or --port 0 for any") from None
        if self.announce:
            self.announce(f"live view: {self.url}")

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        now = _time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.period
        self._hand_over(time, now)

    def finish(self, execution: Execution) -> None:
        self._status = "ended"
        self._hand_over(execution.time, _time.perf_counter())
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None:
            # A moment for the last frame to leave, then close every connection.
            loop.call_soon_threadsafe(loop.call_later, 0.2, stop.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _hand_over(self, time: float, now: float) -> None:
        loop = self._loop
        if loop is None:
            return
        raw = tuple(buf[i] for buf, i in self._slots)
        extra = {}
        if self.pacer is not None:
            lag, rtf = self.pacer.live_figures(time, now)
            extra["lag_ms"] = 1e3 * lag if lag is not None else None
            extra["rtf"] = rtf
        self.frames_published += 1
        try:
            loop.call_soon_threadsafe(self._publish, (time, now, raw, extra))
        except RuntimeError:  # the loop has closed (server stopped): nothing to show anyone
            pass

    # ------------------------------------------------------------------ what to show
    def _select(self, execution: Execution) -> None:
        by_model: dict[str, str] = {}
        for rt in execution.runtimes:
            by_model.setdefault(rt.unit.model_name, rt.name)
        names: list[str] = []

        def want(instance: str | None, variable: str) -> str | None:
            if instance is None:
                return None
            rt = execution.by_name.get(instance)
            if rt is None or (variable not in rt.out_index and variable not in rt.in_index):
                return None
            name = f"{instance}.{variable}"
            if name not in names:
                names.append(name)
                execution.expose(instance, variable)
            return name

        crane = by_model.get(_CRANE_MODEL)
        ship = by_model.get(_SHIP_MODEL)
        control = next((rt.name for rt in execution.runtimes if "mode.ahc" in rt.in_index), None)
        numbers: list[_Number] = []

        def number(key: str, label: str, unit: str, digits: int, instance: str | None, variable: str,
                   scale: float = 1.0) -> None:
            name = want(instance, variable)
            if name is not None:
                numbers.append(_Number(key, label, unit, digits,
                                       (lambda v, n=name, s=scale: None if v.get(n) is None else v[n] * s)))

        number("tip_z", "Tip height", "m", 2, crane, "tip.z")
        number("load_z", "Payload height", "m", 2, crane, "load.z")
        number("heave", "Ship heave", "m", 2, ship, "heave")
        sx, sy = want(crane, "sway.x"), want(crane, "sway.y")
        if sx and sy:
            numbers.append(_Number("sway", "Sway", "deg", 2,
                                   lambda v: math.degrees(math.hypot(v[sx], v[sy]))))
        number("tension", "Wire tension", "kN", 1, crane, "wire.tension", 1e-3)
        number("wire_length", "Wire length", "m", 2, crane, "wire.length")
        for axis in ("x", "y", "z"):
            number(f"tip_v{axis}", f"Tip velocity {axis}", "m/s", 3, crane, f"tip.v{axis}")
        for key, label, var in (("cmd_vx", "Command vx", "cmd.vx"), ("cmd_vy", "Command vy", "cmd.vy"),
                                ("cmd_vz", "Command vz", "cmd.vz"), ("cmd_winch", "Command winch", "cmd.winch_speed")):
            number(key, label, "m/s", 2, control, var)
        ahc = want(control, "mode.ahc")
        if ahc:
            numbers.append(_Number("ahc", "Heave compensation", "", 0,
                                   lambda v: _AHC_NAMES.get(int(v[ahc]), str(v[ahc]))))
        sway_mode = want(control, "mode.antisway")
        if sway_mode:
            numbers.append(_Number("antisway", "Anti-sway", "", 0, lambda v: "on" if v[sway_mode] else "off"))
        for rt in execution.runtimes:
            for var in rt.out_index:
                if var.endswith(PRESSURE_SUFFIXES):
                    number(f"p:{rt.name}.{var}", f"{rt.name}.{var}", "bar", 1, rt.name, var, 1e-5)
        if crane is None:
            for rt in execution.runtimes:
                for var, (buf, _) in rt.out_index.items():
                    if buf.type_name == "Real" and len(numbers) < _GENERIC_LIMIT:
                        number(f"o:{rt.name}.{var}", f"{rt.name}.{var}", rt.unit.variables[var].unit or "", 4,
                               rt.name, var)
        self._numbers = numbers
        self._drawing = None
        scene: dict[str, Any] = {"type": "scene", "crane": crane, "system": execution.system.file,
                                 "stop_time": execution.stop_time, "rtf": getattr(self.pacer, "rtf", None),
                                 "numbers": [{"key": n.key, "label": n.label, "unit": n.unit, "digits": n.digits}
                                             for n in numbers]}
        if crane is not None:
            pose_vars = ["slew.angle", "boom.angle", "jib.angle", "tip.x", "tip.y", "tip.z", "load.x", "load.y",
                         "load.z", "load.qw", "load.qx", "load.qy", "load.qz"]
            pose_names = [want(crane, v) for v in pose_vars]
            ship_names = [want(ship, v) for v in ("heave", "roll", "pitch", "wave_elevation", "surge", "sway", "yaw")]
            if all(pose_names):
                self._drawing = {"pose": pose_names, "ship": ship_names, "params": _multibody_params(execution, crane)}
                scene["shapes"] = _shapes(self._drawing["params"])
        self._names = names
        self._slots = []
        for name in names:
            instance, _, variable = name.partition(".")
            rt = execution.by_name[instance]
            buf, index = rt.out_index[variable] if variable in rt.out_index else rt.in_index[variable]
            self._slots.append((buf.values, index))
        self._scene = scene
        self._scene_json = json.dumps(scene)

    # ------------------------------------------------------------------ server thread
    def _serve(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # noqa: BLE001 - reported to start() or logged; never kills the run
            if not self.ready.is_set():
                self._error = exc
                self.ready.set()
            else:
                log.warning("live view stopped: %s", exc)
        finally:
            self._loop = None

    async def _main(self) -> None:
        try:
            from websockets.asyncio.server import serve
        except ImportError:
            raise RuntimeError("the live view needs the websockets package: pip install 'cranesim[live]'") from None
        self._stop = asyncio.Event()
        # A client that does not answer the closing handshake holds the end of the run at
        # most close_timeout.
        async with serve(self._client, self.host, self.port, process_request=self._http, compression=None,
                         max_size=2 ** 16, close_timeout=2.0) as server:
            self.port = next(iter(server.sockets)).getsockname()[1]
            self._loop = asyncio.get_running_loop()
            self.ready.set()
            await self._stop.wait()
            # Closing the server waits for every handler: wake them to send the last frame and return.
            self._closing = True
            for fresh in self._clients:
                fresh.set()

    def _publish(self, raw: tuple[float, float, tuple[float, ...], dict[str, Any]]) -> None:
        self._raw = raw
        self._seq += 1
        for fresh in self._clients:
            fresh.set()

    def frame(self) -> str:
        """The newest frame as JSON (built at most once per new frame, whoever asks)."""
        seq, text = self._encoded
        if seq == self._seq:
            return text
        text = json.dumps(self._build_frame(), allow_nan=False, default=str)
        self._encoded = (self._seq, text)
        return text

    def _build_frame(self) -> dict[str, Any]:
        if self._raw is None:
            return {"type": "frame", "status": self._status, "t": None, "values": {}}
        time, _, raw, extra = self._raw
        values = dict(zip(self._names, raw, strict=True))
        out: dict[str, Any] = {}
        for n in self._numbers:
            try:
                value = n.compute(values)
            except (KeyError, TypeError, ValueError):
                value = None
            out[n.key] = value if not isinstance(value, float) or math.isfinite(value) else None
        frame: dict[str, Any] = {"type": "frame", "status": self._status, "seq": self._seq, "t": time,
                                 "values": out, "lag_ms": extra.get("lag_ms"), "rtf": extra.get("rtf")}
        if self._drawing is not None:
            try:
                frame["scene"] = _pose_frame(self._drawing, values)
            except (ValueError, ZeroDivisionError, TypeError):  # a NaN pose: numbers still go out
                pass
        return frame

    async def _client(self, websocket: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        fresh = asyncio.Event()
        fresh.set()
        self._clients.add(fresh)
        self.clients_served += 1
        try:
            await websocket.send(self._scene_json)
            while True:
                await fresh.wait()
                fresh.clear()
                # Awaiting the send is the only backpressure: while this client is slow its
                # `fresh` flag just stays set, and it gets the newest frame when it is ready.
                await websocket.send(self.frame())
                self.frames_sent += 1
                if self._closing:
                    return
        except ConnectionClosed:
            pass
        finally:
            self._clients.discard(fresh)

    def _http(self, connection: Any, request: Any) -> Any:
        refusal = refused_request(request.headers.get("Host"), request.headers.get("Origin"), request.path, self.token)
        if refusal is not None:
            return connection.respond(HTTPStatus.FORBIDDEN, refusal + "\n")
        path = request.path.split("?", 1)[0]
        if path == "/ws":
            return None
        if path in ("/", "/index.html"):
            from orchestrator.realtime.page import PAGE

            body, ctype = PAGE, "text/html; charset=utf-8"
        elif path == "/state.json":
            body, ctype = self.frame(), "application/json"
        elif path == "/scene.json":
            body, ctype = self._scene_json, "application/json"
        else:
            return connection.respond(HTTPStatus.NOT_FOUND, "not found\n")
        response = connection.respond(HTTPStatus.OK, body)
        del response.headers["Content-Type"]
        response.headers["Content-Type"] = ctype
        response.headers["Cache-Control"] = "no-store"
        return response

    def summary(self) -> dict[str, Any]:
        return {"url": self.url, "clients": self.clients_served, "frames_published": self.frames_published,
                "frames_sent": self.frames_sent}


_LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")


def _loopback(host: str) -> bool:
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:port
        host = host[1:].split("]", 1)[0]
    elif host.count(":") == 1:
        host = host.split(":", 1)[0]
    return host in _LOOPBACK_NAMES or host.startswith("127.")


def refused_request(host: str | None, origin: str | None, path: str, token: str | None) -> str | None:
    """Why a request to the live view is refused (None: served); see the module docstring."""
    import hmac
    from urllib.parse import parse_qs, urlsplit

    if not host or not _loopback(host):
        return "forbidden: the live view answers requests to a loopback host only"
    if origin is not None:
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or not parts.netloc or not _loopback(parts.netloc):
            return "forbidden: the live view answers pages from this machine only"
    if token:
        given = parse_qs(urlsplit(path).query).get("token", [""])[0]
        if not hmac.compare_digest(given.encode(), token.encode()):
            return "forbidden: a token is required (the URL printed at the start)"
    return None


# ---------------------------------------------------------------------- crane drawing
def _multibody_params(execution: Execution, crane: str) -> Any:
    """The crane's parameters as far as drawing needs them (payload size, hook height)."""
    from units.mechanics.params import MultibodyParams

    unit = execution.system.units[crane]
    defaults = MultibodyParams()

    def param(name: str, default: float) -> float:
        if name in unit.start_values:
            return float(unit.start_values[name])
        var = unit.variables.get(name)
        return float(var.start) if var is not None and var.start is not None else default

    try:
        return MultibodyParams(load_size=(param("load.size_x", defaults.load_size[0]),
                                          param("load.size_y", defaults.load_size[1]),
                                          param("load.size_z", defaults.load_size[2])),
                               hook_height=param("load.hook_height", defaults.hook_height))
    except (TypeError, ValueError):
        return defaults


def _shapes(params: Any) -> list[dict[str, Any]]:
    from units.mechanics.drawing import shapes

    return [{"name": s.name, "body": s.body, "kind": s.kind, "size": list(s.size), "rgba": list(s.rgba),
             "pos": list(s.pos), "quat": list(s.quat)} for s in shapes(params)]


def _round(values: Any) -> list[float]:
    return [round(float(x), 4) for x in values]


def _pose_frame(drawing: dict[str, Any], values: dict[str, float]) -> dict[str, Any]:
    import numpy as np

    from units.mechanics.drawing import body_poses, hook_position

    params = drawing["params"]
    (slew, boom, jib, tx, ty, tz, lx, ly, lz, qw, qx, qy, qz) = (values[n] for n in drawing["pose"])
    heave, roll, pitch, sea, surge, sway, yaw = (values[n] if n else 0.0 for n in drawing["ship"])
    quat = (qw, qx, qy, qz)
    poses = body_poses(params, heave, roll, pitch, slew, boom, jib, (lx, ly, lz), quat, surge, sway, yaw)
    hook = hook_position(params, (lx, ly, lz), quat)
    g = params.geometry
    p_boom, r_boom = poses["boom"]
    p_jib, r_jib = poses["jib"]
    r_col = poses["column"][1]

    def pin(origin: Any, rot: Any, xz: tuple[float, float]) -> list[float]:
        return _round(origin + rot @ np.array([xz[0], 0.0, xz[1]]))

    cylinders = [
        [pin(p_boom, r_col, g.boom_cylinder.lower_pin), pin(p_boom, r_boom, g.boom_cylinder.upper_pin)],
        [pin(p_boom, r_boom, g.jib_cylinder.lower_pin), pin(p_jib, r_jib, g.jib_cylinder.upper_pin)],
    ]
    return {"bodies": {name: _round(p) + _round(r.reshape(-1)) for name, (p, r) in poses.items()},
            "tip": _round((tx, ty, tz)), "hook": _round(hook), "cylinders": cylinders, "sea": round(float(sea), 4)}
