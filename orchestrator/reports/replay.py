"""3-D replay of a run: a self-contained ``replay.html`` and the ``view``/``render`` commands.

:func:`write_replay` turns a run folder (``results.csv`` + ``summary.json``) into one HTML
file that works offline from ``file://``: the data, the page's own script and the 3-D
library are all inlined, nothing is fetched.

What the page shows comes from recorded signals only. Body poses (ship, slewing column,
boom, jib, payload) are rebuilt per frame by :func:`units.mechanics.drawing.body_poses`
from heave/roll/pitch, the three joint angles and the payload pose, with the shared crane
geometry, and the shapes are the MuJoCo model's own geoms (:func:`units.mechanics.drawing.shapes`)
so the page draws what the simulator simulated. Cylinders are drawn between their pins
(the MJCF's tendon sites), the wire from the jib tip to the hook.

The sea: for a regular or JSONSWAP sea (``sea.kind`` 2, 3) the page evaluates the same
long-crested wave components the ShipMotion unit used (``ShipMotionModel.wave_components``),
travelling towards ``sea.heading``; that field is checked against the recorded
``wave_elevation`` at the reference point before it is used, and a level surface at the
recorded elevation is drawn instead when it does not match (or for kinds 0 and 1, where
the model takes the ship to ride a long wave whose elevation is the prescribed heave).

3-D library. three.js comes from the npm registry (``package.json`` at the repository
root): ``npm ci`` installs it and bundles the classes the page uses into
``node_modules/.cranesim/three.min.js`` (``orchestrator/reports/replay_assets/three-entry.js``),
which is inlined into every page (about 540 kB). Without that file (``npm ci`` not run, or
cranesim installed without its checkout) the page falls back to a small built-in canvas
renderer (flat-shaded polygons, painter's algorithm) that shows the same scene and has the
same controls; the page says which renderer it uses and how to get three.js. The same
fallback is taken in a browser without WebGL. ``CRANESIM_THREE_JS`` may point at another
bundle that defines a global ``THREE``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.errors import InputError

log = logging.getLogger(__name__)

ASSETS = Path(__file__).resolve().parent / "replay_assets"
REPO_ROOT = Path(__file__).resolve().parents[2]
THREE_BUNDLE = REPO_ROOT / "node_modules" / ".cranesim" / "three.min.js"
DEFAULT_FPS = 25.0
MAX_FRAMES = 9000
"""Longest replay (frames) before the frame rate is lowered: 6 min at 25 fps keeps the page
under about 10 MB; a longer run is replayed at a lower frame rate."""
RENDERERS = ("auto", "three", "canvas")

_CRANE_MODEL = "CraneMultibody"
_SHIP_MODEL = "ShipMotion"
_POSE_SIGNALS = ("slew.angle", "boom.angle", "jib.angle", "load.x", "load.y", "load.z",
                 "load.qw", "load.qx", "load.qy", "load.qz")
_CRANE_SIGNALS = (*_POSE_SIGNALS, "tip.x", "tip.y", "tip.z", "sway.x", "sway.y", "wire.tension", "wire.distance")
_SHIP_SIGNALS = ("heave", "roll", "pitch", "wave_elevation")

# ---------------------------------------------------------------------- reading a run


@dataclass


class RunData:
    """What a replay needs from a run folder."""

    run_dir: Path
    summary: dict[str, Any]
    columns: dict[str, np.ndarray]
    crane: str
    """Instance name of the CraneMultibody unit (the prefix of its columns)."""
    ship: str | None
    """Instance name of the ShipMotion unit, None when the run has none (a fixed deck)."""
    parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def time(self) -> np.ndarray:
        return self.columns["time"]

    def signal(self, instance: str | None, name: str, default: float | None = None) -> np.ndarray:
        """A recorded column, or a constant ``default`` when it was not recorded."""
        key = f"{instance}.{name}" if instance else name
        if key in self.columns:
            return self.columns[key]
        if default is None:
            raise InputError(f"results.csv has no column {key!r}", file=str(self.run_dir / "results.csv"),
                             expected="a run that records the crane's outputs (the default records all)")
        return np.full_like(self.time, float(default))

    def has(self, instance: str | None, name: str) -> bool:
        return instance is not None and f"{instance}.{name}" in self.columns

    def param(self, instance: str | None, name: str, default: Any) -> Any:
        return self.parameters.get(f"{instance}.{name}", default) if instance else default


def _instance_of(summary: dict[str, Any], columns: dict[str, Any], model: str, probe: str) -> str | None:
    for name, unit in (summary.get("units") or {}).items():
        if isinstance(unit, dict) and unit.get("model") == model and f"{name}.{probe}" in columns:
            return str(name)
    # a summary from another tool or an older run: recognise the unit by its columns
    for key in columns:
        if key.endswith("." + probe):
            return key[: -len(probe) - 1]
    return None


def load_run(run_dir: Path) -> RunData:
    """Read a run folder; :class:`InputError` when it holds no usable crane results."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError("no such results folder", file=str(run_dir), expected="a run's results folder")
    csv = run_dir / "results.csv"
    if not csv.is_file():
        raise InputError("no results.csv in this folder", file=str(run_dir),
                         expected="a run's results folder (cranesim run ... --out DIR)")
    summary: dict[str, Any] = {}
    summary_file = run_dir / "summary.json"
    if summary_file.is_file():
        try:
            summary = json.loads(summary_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"summary.json cannot be read: {exc}", file=str(summary_file)) from None
        if not isinstance(summary, dict):
            raise InputError("summary.json is not a JSON object", file=str(summary_file))
    from orchestrator.observers.recording import read_header

    try:
        header, header_lines = read_header(csv)  # quoted names may hold commas and newlines
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"results.csv cannot be read: {exc}", file=str(csv)) from None
    if not header or header[0] != "time":
        raise InputError("results.csv has no time column", file=str(csv), expected="time,instance.variable,...")
    names = dict.fromkeys(header)
    crane = _instance_of(summary, names, _CRANE_MODEL, "boom.angle")
    if crane is None:
        raise InputError("results.csv records no crane (no <crane>.boom.angle column)", file=str(csv),
                         expected="a run of a system with a CraneMultibody unit")
    ship = _instance_of(summary, names, _SHIP_MODEL, "heave")
    # only the columns drawn are parsed: a long run's file is large and has many other signals
    wanted = ["time", *(f"{crane}.{n}" for n in _CRANE_SIGNALS), *(f"{ship}.{n}" for n in _SHIP_SIGNALS if ship)]
    used = [i for i, name in enumerate(header) if name in set(wanted)]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # numpy warns about a header-only file
            table = np.loadtxt(csv, delimiter=",", skiprows=header_lines, ndmin=2, usecols=used)
    except (OSError, ValueError) as exc:
        raise InputError(f"results.csv cannot be read: {exc}", file=str(csv)) from None
    if table.size == 0:
        raise InputError("results.csv holds no results", file=str(csv), expected="at least one recorded step")
    columns = {header[i]: table[:, k] for k, i in enumerate(used)}
    # a failed run may end in NaN: draw the rows whose pose is known
    keep = np.isfinite(columns["time"])
    for name in _POSE_SIGNALS:
        if f"{crane}.{name}" in columns:
            keep &= np.isfinite(columns[f"{crane}.{name}"])
    if keep.sum() < 1:
        raise InputError("results.csv holds no results", file=str(csv), expected="at least one recorded step")
    columns = {k: v[keep] for k, v in columns.items()}
    params = summary.get("parameters") if isinstance(summary.get("parameters"), dict) else {}
    return RunData(run_dir=run_dir, summary=summary, columns=columns, crane=crane, ship=ship, parameters=params)


def multibody_params(run: RunData) -> Any:
    """The crane's :class:`MultibodyParams` as far as drawing needs them (payload size, hook)."""
    from units.mechanics.params import MultibodyParams

    d = MultibodyParams()
    c = run.crane
    try:
        return MultibodyParams(
            load_mass=float(run.param(c, "load.mass", d.load_mass)),
            load_size=(float(run.param(c, "load.size_x", d.load_size[0])),
                       float(run.param(c, "load.size_y", d.load_size[1])),
                       float(run.param(c, "load.size_z", d.load_size[2]))),
            hook_height=float(run.param(c, "load.hook_height", d.hook_height)),
        )
    except (TypeError, ValueError) as exc:
        raise InputError(f"the run's crane parameters cannot be drawn: {exc}",
                         file=str(run.run_dir / "summary.json")) from None

# ---------------------------------------------------------------------- frames


def frame_times(t0: float, t1: float, fps: float, max_frames: int = MAX_FRAMES) -> tuple[np.ndarray, float]:
    """Frame times from t0 to t1 (both included when t1 - t0 is a whole number of frames)
    and the frame rate actually used (lowered so that there are at most ``max_frames``)."""
    if not (fps > 0.0 and math.isfinite(fps)):
        raise InputError(f"frame rate must be positive, got {fps!r}", place="command line", expected="--fps 25")
    span = max(t1 - t0, 0.0)
    n = int(math.floor(span * fps + 1e-9)) + 1
    if n > max_frames:
        fps = (max_frames - 1) / span
        n = max_frames
    return t0 + np.arange(n) / fps, fps


def _normalise_quats(q: np.ndarray) -> np.ndarray:
    # interpolated unit quaternions are shorter than 1; a zero one (unrecorded) is identity
    n = np.linalg.norm(q, axis=1, keepdims=True)
    out = np.where(n > 1e-12, q / np.where(n > 1e-12, n, 1.0), np.array([1.0, 0.0, 0.0, 0.0]))
    return out


@dataclass


class Frames:
    """Signals resampled at the frame times (SI units, world frame)."""

    t: np.ndarray
    fps: float
    heave: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    slew: np.ndarray
    boom: np.ndarray
    jib: np.ndarray
    load_pos: np.ndarray  # (n, 3)
    load_quat: np.ndarray  # (n, 4) w x y z
    wave_elevation: np.ndarray
    sway_x: np.ndarray
    sway_y: np.ndarray
    tension: np.ndarray | None
    surge: np.ndarray | None = None  # None: a run without horizontal ship motion recorded
    sway: np.ndarray | None = None
    yaw: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t.size)

    def qpos(self, i: int) -> np.ndarray:
        """MuJoCo qpos of the generated MJCF at frame i (ship surge, sway, heave, yaw, pitch, roll; slew,
        boom, jib; load)."""
        def at(signal: np.ndarray | None) -> float:
            return 0.0 if signal is None else float(signal[i])

        return np.concatenate([[at(self.surge), at(self.sway), self.heave[i], at(self.yaw), self.pitch[i],
                                self.roll[i], self.slew[i], self.boom[i], self.jib[i]],
                               self.load_pos[i], self.load_quat[i]])


def resample(run: RunData, fps: float = DEFAULT_FPS, max_frames: int = MAX_FRAMES) -> Frames:
    """The run's drawing signals at ``fps`` (linear interpolation between recorded rows)."""
    t_rec = run.time
    times, fps = frame_times(float(t_rec[0]), float(t_rec[-1]), fps, max_frames)
    c, s = run.crane, run.ship

    def at(instance: str | None, name: str, default: float | None = None) -> np.ndarray:
        values = run.signal(instance, name, default)
        if t_rec.size == 1:
            return np.full_like(times, float(values[0]))
        return np.interp(times, t_rec, values)

    load_pos = np.column_stack([at(c, "load.x"), at(c, "load.y"), at(c, "load.z")])
    quat = np.column_stack([at(c, "load.qw", 1.0), at(c, "load.qx", 0.0), at(c, "load.qy", 0.0),
                            at(c, "load.qz", 0.0)])
    return Frames(
        t=times, fps=fps,
        heave=at(s, "heave", 0.0), roll=at(s, "roll", 0.0), pitch=at(s, "pitch", 0.0),
        surge=at(s, "surge", 0.0), sway=at(s, "sway", 0.0), yaw=at(s, "yaw", 0.0),
        slew=at(c, "slew.angle"), boom=at(c, "boom.angle"), jib=at(c, "jib.angle"),
        load_pos=load_pos, load_quat=_normalise_quats(quat),
        wave_elevation=at(s, "wave_elevation", 0.0),
        sway_x=at(c, "sway.x", 0.0), sway_y=at(c, "sway.y", 0.0),
        tension=at(c, "wire.tension") if run.has(c, "wire.tension") else None,
    )


def _mat_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, no branch loss)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q if q[0] >= 0.0 else -q


@dataclass


class Scene:
    """Everything drawn, per frame, in the world frame (what the page and the checks use)."""

    shapes: list[Any]
    bodies: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> positions (n, 3), quaternions (n, 4)
    cylinders: dict[str, dict[str, Any]]  # name -> lower (n, 3), upper (n, 3), sizes
    tip: np.ndarray  # (n, 3)
    hook: np.ndarray  # (n, 3)


def build_scene(params: Any, frames: Frames) -> Scene:
    """Body poses, cylinder pins and wire ends for every frame, through the shared geometry."""
    from units.mechanics.drawing import body_poses, hook_position
    from units.mechanics.model import CraneMultibodyModel

    model = CraneMultibodyModel(params)
    shapes = model.shapes()
    g = params.geometry
    m = model.model
    # pins and the tip are the MJCF's sites, read from the compiled model (the simulated ones)
    import mujoco

    def site(name: str) -> tuple[str, np.ndarray]:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[sid])), m.site_pos[sid].copy()

    pins = {"boom_cyl": (site("boom_cyl_lower"), site("boom_cyl_upper"), g.boom_cylinder),
            "jib_cyl": (site("jib_cyl_lower"), site("jib_cyl_upper"), g.jib_cylinder)}
    tip_site = site("tip")
    n = len(frames)
    names = ("ship", "column", "boom", "jib", "load")
    pos = {b: np.empty((n, 3)) for b in names}
    quat = {b: np.empty((n, 4)) for b in names}
    ends = {c: (np.empty((n, 3)), np.empty((n, 3))) for c in pins}
    tip = np.empty((n, 3))
    hook = np.empty((n, 3))
    for i in range(n):
        poses = body_poses(params, float(frames.heave[i]), float(frames.roll[i]), float(frames.pitch[i]),
                           float(frames.slew[i]), float(frames.boom[i]), float(frames.jib[i]),
                           tuple(frames.load_pos[i]), tuple(frames.load_quat[i]),
                           *(0.0 if x is None else float(x[i]) for x in (frames.surge, frames.sway, frames.yaw)))
        for b in names:
            p, r = poses[b]
            pos[b][i] = p
            quat[b][i] = _mat_to_quat(r)
        for cname, ((lb, lp), (ub, up), _cyl) in pins.items():
            ends[cname][0][i] = poses[lb][0] + poses[lb][1] @ lp
            ends[cname][1][i] = poses[ub][0] + poses[ub][1] @ up
        tb, tp = tip_site
        tip[i] = poses[tb][0] + poses[tb][1] @ tp
        hook[i] = hook_position(params, tuple(frames.load_pos[i]), tuple(frames.load_quat[i]))
    cylinders = {c: {"lower": ends[c][0], "upper": ends[c][1], "bore": cyl.bore, "rod": cyl.rod,
                     "min_length": cyl.min_length, "stroke": cyl.stroke}
                 for c, (_l, _u, cyl) in pins.items()}
    return Scene(shapes=shapes, bodies={b: (pos[b], quat[b]) for b in names}, cylinders=cylinders, tip=tip,
                 hook=hook)

# ---------------------------------------------------------------------- the sea


def _ramp(t: np.ndarray, ramp_time: float) -> np.ndarray:
    # the ShipMotion unit's quintic smoothstep (units.wave.model.smooth_ramp), vectorised
    if ramp_time <= 0.0:
        return np.ones_like(t)
    s = np.clip(t / ramp_time, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def sea_description(run: RunData, frames: Frames) -> dict[str, Any]:
    """How the page draws the sea surface: a wave field, or a level surface at the recorded elevation."""
    flat = {"kind": "flat", "note": ""}
    s = run.ship
    if s is None:
        flat["note"] = "no ShipMotion unit in the run: the sea is drawn level at z = 0"
        return flat
    kind = int(run.param(s, "sea.kind", 1))
    if kind not in (2, 3):
        flat["note"] = ("calm sea" if kind == 0 else
                        "prescribed ship motion (sea.kind 1): the ship rides a long wave, drawn as a level "
                        "surface at the recorded wave elevation")
        return flat
    try:
        from units.wave.model import SeaParameters, ShipMotionModel, ShipMotionParameters
        from units.wave.rao import wave_number

        d = SeaParameters()
        sea = SeaParameters(kind=kind, hs=float(run.param(s, "sea.Hs", d.hs)), tp=float(run.param(s, "sea.Tp", d.tp)),
                            gamma=float(run.param(s, "sea.gamma", d.gamma)), seed=int(run.param(s, "sea.seed", d.seed)),
                            heading=float(run.param(s, "sea.heading", d.heading)),
                            phase=float(run.param(s, "sea.phase", d.phase)),
                            n_components=int(run.param(s, "sea.n_components", d.n_components)),
                            cutoff_low=float(run.param(s, "sea.cutoff_low", d.cutoff_low)),
                            cutoff_high=float(run.param(s, "sea.cutoff_high", d.cutoff_high)),
                            jitter=float(run.param(s, "sea.jitter", d.jitter)))
        ramp_time = float(run.param(s, "ramp_time", ShipMotionParameters().ramp_time))
        comps = ShipMotionModel.wave_components(ShipMotionParameters(sea=sea, ramp_time=ramp_time))
    except (ImportError, TypeError, ValueError) as exc:
        flat["note"] = f"the wave components could not be rebuilt ({exc}): level surface at the recorded elevation"
        return flat
    if comps is None or comps.size == 0:
        return flat
    # the field must reproduce what the run recorded at the reference point, or it is not the run's sea
    theta = np.outer(frames.t, comps.omega) + comps.phase
    eta0 = _ramp(frames.t, ramp_time) * (np.cos(theta) @ comps.amplitude)
    scale = float(np.max(np.abs(frames.wave_elevation))) if len(frames) else 0.0
    if run.has(s, "wave_elevation") and np.max(np.abs(eta0 - frames.wave_elevation)) > 1e-3 * (1.0 + scale):
        flat["note"] = ("the wave components rebuilt from the parameters do not match the recorded elevation: "
                        "level surface at the recorded elevation")
        return flat
    return {"kind": "waves", "omega": comps.omega.tolist(), "amplitude": comps.amplitude.tolist(),
            "phase": comps.phase.tolist(), "k": wave_number(comps.omega).tolist(), "heading": sea.heading,
            "ramp_time": ramp_time,
            "note": f"{'regular wave' if kind == 2 else 'JONSWAP sea'}: {comps.size} long-crested components, "
                    "deep water"}

# ---------------------------------------------------------------------- the page


def _rounded(a: np.ndarray, digits: int = 4) -> list[float | None]:
    values = np.round(np.asarray(a, dtype=float).ravel(), digits)
    if np.all(np.isfinite(values)):
        return values.tolist()
    return [v if math.isfinite(v) else None for v in values.tolist()]  # JSON has no NaN


def replay_data(run: RunData, fps: float = DEFAULT_FPS) -> dict[str, Any]:
    """The JSON the page reads: shapes once, poses per frame, plot series, sea, metadata."""
    params = multibody_params(run)
    frames = resample(run, fps)
    scene = build_scene(params, frames)
    g = params.geometry
    base = np.asarray(g.base_position, dtype=float)
    reach = g.pedestal_height + g.boom_length + g.jib_length
    summary = run.summary
    return {
        "format": 1,
        "meta": {
            # a scenario's name; a plain system run has only its folder's
            "title": summary.get("scenario_name") or run.run_dir.resolve().name, "system": summary.get("system"),
            "status": summary.get("status"),
            "error": (summary.get("error") or {}).get("message") if isinstance(summary.get("error"), dict) else None,
            "crane": run.crane, "ship": run.ship, "load_mass": params.load_mass,
            "start": float(frames.t[0]), "end": float(frames.t[-1]), "fps": frames.fps, "frames": len(frames),
            "recorded_end": float(run.time[-1]),
        },
        "t": _rounded(frames.t, 6),
        "bodies": {b: {"p": _rounded(p), "q": _rounded(q, 5)} for b, (p, q) in scene.bodies.items()},
        "shapes": [{"name": s.name, "body": s.body, "kind": s.kind, "size": list(s.size), "rgba": list(s.rgba),
                    "pos": list(s.pos), "quat": list(s.quat)} for s in scene.shapes],
        "cylinders": {c: {"a": _rounded(v["lower"]), "b": _rounded(v["upper"]), "bore": v["bore"], "rod": v["rod"],
                          "min_length": v["min_length"]} for c, v in scene.cylinders.items()},
        "wire": {"a": _rounded(scene.tip), "b": _rounded(scene.hook)},
        "sea": {**sea_description(run, frames), "eta": _rounded(frames.wave_elevation)},
        "plot": {"load_z": _rounded(frames.load_pos[:, 2], 3), "sway_x": _rounded(np.degrees(frames.sway_x), 3),
                 "sway_y": _rounded(np.degrees(frames.sway_y), 3),
                 "tension": None if frames.tension is None else _rounded(frames.tension / 1000.0, 2)},
        "view": {"target": _rounded(base + np.array([0.5 * g.boom_length, 0.0, 0.3 * g.pedestal_height]), 3),
                 "distance": round(2.1 * reach, 3), "azimuth": -1.05, "elevation": 0.33},
        "hull": {"length": params.hull_length, "beam": params.hull_beam},
    }


def three_bundle() -> Path | None:
    """The three.js bundle to inline (``CRANESIM_THREE_JS`` or what ``npm ci`` built), if present."""
    override = os.environ.get("CRANESIM_THREE_JS")
    path = Path(override) if override else THREE_BUNDLE
    return path if path.is_file() else None


def _script_safe(text: str) -> str:
    # inside <script> only "</script" (any case) and "<!--" change how HTML parses it; inside JS
    # strings, regular expressions and comments "<\/" and "<\!" mean the same as "</" and "<!"
    return re.sub(r"</(script)", r"<\\/\1", text, flags=re.IGNORECASE).replace("<!--", "<\\!--")


def _json_safe(text: str) -> str:
    # "<" only occurs inside JSON strings, where \u003c is the same character
    return text.replace("<", "\\u003c")


def render_page(data: dict[str, Any], renderer: str = "auto") -> str:
    """The replay page for ``data`` (see :func:`replay_data`) as one HTML string."""
    if renderer not in RENDERERS:
        raise InputError(f"unknown renderer {renderer!r}", expected=" or ".join(RENDERERS))
    bundle = three_bundle() if renderer != "canvas" else None
    if renderer == "three" and bundle is None:
        raise InputError("three.js is not installed for the replay page",
                         file=os.environ.get("CRANESIM_THREE_JS") or str(THREE_BUNDLE),
                         expected="run `npm ci` in the cranesim checkout (it installs and bundles three.js), "
                                  "or set CRANESIM_THREE_JS to a bundle defining THREE")
    try:
        template = (ASSETS / "replay.html").read_text(encoding="utf-8")
        script = (ASSETS / "replay.js").read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"the replay page template is missing: {exc}", file=str(ASSETS)) from None
    if bundle is not None:
        three = bundle.read_text(encoding="utf-8")
        library = "three"
    else:
        three = "/* three.js not bundled: the built-in canvas renderer draws this page (run `npm ci`) */"
        library = "canvas"
    values = {"TITLE": _html_escape(f"cranesim replay: {data['meta']['title']}"), "LIBRARY": library,
              "DATA_JSON": _json_safe(json.dumps(data, separators=(",", ":"), allow_nan=False)),
              "THREE_JS": _script_safe(three), "REPLAY_JS": _script_safe(script)}
    # one pass over the template: text put in is never searched for placeholders again
    return re.sub(r"\{\{([A-Z_]+)\}\}", lambda m: values[m.group(1)], template)


def _html_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def write_replay(run_dir: Path, fps: float = DEFAULT_FPS, renderer: str = "auto") -> Path:
    """Write ``run_dir/replay.html`` (self-contained, offline) and return its path.

    ``renderer``: ``"auto"`` inlines three.js when ``npm ci`` has built it and falls back to
    the built-in canvas renderer otherwise (logged as a warning); ``"three"`` raises
    :class:`InputError` instead of falling back; ``"canvas"`` always uses the built-in one.
    Raises :class:`InputError` when the folder holds no usable crane results.
    """
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    data = replay_data(run, fps)
    if renderer == "auto" and three_bundle() is None:
        log.warning("replay.html uses the built-in canvas renderer: three.js is not installed (run `npm ci` in "
                    "%s)", REPO_ROOT)
    page = render_page(data, renderer)
    out = run_dir / "replay.html"
    tmp = out.with_suffix(".html.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)  # a browser reloading the page never sees half a file
    return out
