"""Operator input for real-time runs: devices, the mapping file, and the manipulator.

An :class:`InputDevice` reports a :class:`DeviceState` (axes -1..1, buttons, the buttons
pressed since the last poll); an :class:`OperatorMapping` (``operator_mapping.yaml``, which
documents the format) says which axis and button drives which input of the system; the
:class:`OperatorManipulator` polls the device every ``poll_interval`` of simulated time
and turns its state into ``execution.override_input`` calls.

Devices: :class:`ScriptedDevice` (a timeline of states, for tests and demos),
:class:`PygameJoystick` (any gamepad or joystick SDL2 sees), :class:`PygameKeyboard` (a
small pygame window taking key presses and releases) and :class:`TerminalKeyboard` (keys
read from the terminal, for a machine without a display). pygame is optional
(``pip install cranesim[joystick]``); only the pygame devices import it.

    python -m orchestrator.realtime.input --list     # what a connected joystick reports
"""

from __future__ import annotations

import atexit
import bisect
import collections
import logging
import math
import os
import select
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from orchestrator.errors import InputError, SimulationError
from orchestrator.formats.yaml_check import YamlCheck
from orchestrator.formats.yaml_lines import LineDict, LineList, load_yaml

if TYPE_CHECKING:
    from orchestrator.engine.master import Execution

log = logging.getLogger(__name__)

DEFAULT_MAPPING = Path(__file__).resolve().parents[1] / "crane" / "operator_mapping.yaml"
BUTTON_MODES = ("toggle", "set", "momentary")


# ---------------------------------------------------------------------- device interface
@dataclass(frozen=True)
class DeviceState:
    """One poll of a device. ``pressed``: buttons that went down since the previous poll,
    so a press shorter than the polling period is not lost."""

    axes: tuple[float, ...] = ()
    buttons: tuple[bool, ...] = ()
    pressed: frozenset[int] = frozenset()
    stop: bool = False
    """The device asks to end the run (its window was closed)."""

    def axis(self, index: int) -> float:
        return self.axes[index] if index < len(self.axes) else 0.0

    def button(self, index: int) -> bool:
        return self.buttons[index] if index < len(self.buttons) else False


class InputDevice(Protocol):
    """What the operator manipulator polls. ``time`` is the simulation time of the poll:
    scripted devices play their timeline on it (so a test gives the same run at any pace);
    live devices ignore it. A device may set ``analog = False`` (the keyboards): its axes
    are then taken as they are, without the mapping's deadzones."""

    name: str

    def poll(self, time: float) -> DeviceState: ...
    def close(self) -> None: ...


# ---------------------------------------------------------------------- mapping
@dataclass(frozen=True)
class AxisBinding:
    axis: int
    input: str
    scale: float
    deadzone: float = 0.1
    line: int | None = None

    def value(self, raw: float, deadzone: bool = True) -> float:
        raw = max(-1.0, min(1.0, raw))
        if not deadzone:  # a keyboard's lever sits exactly where the keys put it
            return raw * self.scale
        magnitude = abs(raw)
        if magnitude <= self.deadzone:
            return 0.0
        # Stretch the rest back to 0..1 so the smallest deflection past the deadzone is a
        # small command, not a jump to deadzone * scale.
        return math.copysign((magnitude - self.deadzone) / (1.0 - self.deadzone), raw) * self.scale


@dataclass(frozen=True)
class ButtonBinding:
    button: int
    input: str | None
    mode: str = "toggle"
    value: float = 1.0
    rest: float = 0.0
    action: str | None = None
    line: int | None = None


@dataclass
class OperatorMapping:
    axes: list[AxisBinding] = field(default_factory=list)
    buttons: list[ButtonBinding] = field(default_factory=list)
    keyboard_axes: dict[int, tuple[str, str]] = field(default_factory=dict)
    keyboard_buttons: dict[int, str] = field(default_factory=dict)
    terminal_step: float = 0.25
    stop_key: str | None = "space"
    poll_interval: float = 0.01
    file: str | None = None

    @property
    def analog_inputs(self) -> list[str]:
        """Inputs fed by axes (the operator's at every poll), in mapping order."""
        return list(dict.fromkeys(b.input for b in self.axes))

    @property
    def latched_inputs(self) -> list[str]:
        analog = set(self.analog_inputs)
        return list(dict.fromkeys(b.input for b in self.buttons if b.input and b.input not in analog))

    def inputs(self) -> list[str]:
        return self.analog_inputs + self.latched_inputs

    def key_help(self) -> str:
        names = {}
        for b in self.axes:
            keys = self.keyboard_axes.get(b.axis)
            if keys:
                names.setdefault(b.input, []).append(f"{keys[0]}/{keys[1]}")
        for b in self.buttons:
            key = self.keyboard_buttons.get(b.button)
            if key:
                what = "stop" if b.action == "stop" else f"{b.input}={_fmt(b.value)} ({b.mode})"
                names.setdefault(what, []).append(key)
        return ", ".join(f"{'+'.join(keys)}: {what}" for what, keys in names.items())


def _fmt(value: float) -> str:
    return f"{value:g}"


def _number(raw: Any, what: str, file: str, line: int | None) -> float:
    return float(YamlCheck(file).number(raw, what, line, "a finite number (or true/false)", booleans=True))


def _index(raw: Any, what: str, file: str, line: int | None) -> int:
    return YamlCheck(file).whole(raw, what, line, expected="a device index 0, 1, 2, ...")


def _input_name(raw: Any, file: str, line: int | None) -> str:
    YamlCheck(file).dotted(raw, "input", line, "e.g. control.cmd.vx")
    return raw


def _check_keys(entry: LineDict, allowed: set[str], file: str) -> None:
    YamlCheck(file).known_keys(entry, allowed, word="key", sort=True)


def parse_mapping(data: Any, file: str = "<mapping>") -> OperatorMapping:
    """An :class:`OperatorMapping` from parsed YAML; every mistake names the file and line."""
    if not isinstance(data, dict):
        raise InputError("a mapping file is a YAML mapping", file=file, expected="axes:, buttons:, keyboard:")
    top_line = getattr(data, "lines", {})
    if isinstance(data, LineDict):
        _check_keys(data, {"axes", "buttons", "keyboard", "poll_interval"}, file)
    mapping = OperatorMapping(file=file)
    if "poll_interval" in data:
        mapping.poll_interval = _number(data["poll_interval"], "poll_interval", file, top_line.get("poll_interval"))
        if mapping.poll_interval <= 0:
            raise InputError("poll_interval must be positive", file=file, line=top_line.get("poll_interval"),
                             expected="seconds of simulated time, e.g. 0.01")
    axes = data.get("axes") or []
    if not isinstance(axes, list):
        raise InputError("axes is not a list", file=file, line=top_line.get("axes"), expected="- {axis: 0, ...}")
    for i, entry in enumerate(axes):
        line = axes.lines[i] if isinstance(axes, LineList) else None
        if not isinstance(entry, dict):
            raise InputError("an axes entry is not a mapping", file=file, line=line,
                             expected="{axis: 1, input: control.cmd.vx, scale: -0.5}")
        if isinstance(entry, LineDict):
            _check_keys(entry, {"axis", "input", "scale", "deadzone"}, file)
        for key in ("axis", "input", "scale"):
            if key not in entry:
                raise InputError(f"axes entry has no {key!r}", file=file, line=line,
                                 expected="axis, input and scale")
        deadzone = _number(entry.get("deadzone", 0.1), "deadzone", file, line)
        if not 0.0 <= deadzone < 1.0:
            raise InputError(f"deadzone {deadzone} is not in [0, 1)", file=file, line=line, expected="e.g. 0.1")
        mapping.axes.append(AxisBinding(_index(entry["axis"], "axis", file, line),
                                        _input_name(entry["input"], file, line),
                                        _number(entry["scale"], "scale", file, line), deadzone, line))
    buttons = data.get("buttons") or []
    if not isinstance(buttons, list):
        raise InputError("buttons is not a list", file=file, line=top_line.get("buttons"),
                         expected="- {button: 0, ...}")
    analog = {b.input for b in mapping.axes}
    for i, entry in enumerate(buttons):
        line = buttons.lines[i] if isinstance(buttons, LineList) else None
        if not isinstance(entry, dict):
            raise InputError("a buttons entry is not a mapping", file=file, line=line,
                             expected="{button: 0, input: control.mode.ahc, mode: toggle, value: 2}")
        if isinstance(entry, LineDict):
            _check_keys(entry, {"button", "input", "mode", "value", "rest", "action"}, file)
        if "button" not in entry:
            raise InputError("buttons entry has no 'button'", file=file, line=line, expected="button: INDEX")
        button = _index(entry["button"], "button", file, line)
        action = entry.get("action")
        if action is not None:
            if action != "stop":
                raise InputError(f"unknown action {action!r}", file=file, line=line, expected="action: stop")
            mapping.buttons.append(ButtonBinding(button, None, "set", action="stop", line=line))
            continue
        if "input" not in entry:
            raise InputError("buttons entry has neither input nor action", file=file, line=line,
                             expected="input: instance.variable, or action: stop")
        name = _input_name(entry["input"], file, line)
        mode = entry.get("mode", "toggle")
        if mode not in BUTTON_MODES:
            raise InputError(f"unknown button mode {mode!r}", file=file, line=line,
                             expected="one of " + ", ".join(BUTTON_MODES))
        if name in analog and mode != "momentary":
            raise InputError(f"{name} is driven by an axis: a {mode} button cannot latch it", file=file, line=line,
                             expected="mode: momentary (adds its value while held) or another input")
        mapping.buttons.append(ButtonBinding(button, name, mode, _number(entry.get("value", 1), "value", file, line),
                                             _number(entry.get("rest", 0), "rest", file, line), None, line))
    keyboard = data.get("keyboard") or {}
    if not isinstance(keyboard, dict):
        raise InputError("keyboard is not a mapping", file=file, line=top_line.get("keyboard"),
                         expected="axes:, buttons:")
    klines = getattr(keyboard, "lines", {})
    if isinstance(keyboard, LineDict):
        _check_keys(keyboard, {"axes", "buttons", "terminal_step", "stop_key"}, file)
    kaxes = keyboard.get("axes") or {}
    for axis, keys in dict(kaxes).items():
        line = getattr(kaxes, "lines", {}).get(axis, klines.get("axes"))
        if not (isinstance(keys, list) and len(keys) == 2 and all(isinstance(k, str) and k for k in keys)):
            raise InputError(f"keyboard axis {axis!r} is {keys!r}", file=file, line=line,
                             expected="[key for -1, key for +1], e.g. [up, down]")
        mapping.keyboard_axes[_index(axis, "keyboard axis", file, line)] = (keys[0].lower(), keys[1].lower())
    kbuttons = keyboard.get("buttons") or {}
    for button, key in dict(kbuttons).items():
        line = getattr(kbuttons, "lines", {}).get(button, klines.get("buttons"))
        if not (isinstance(key, str) and key):
            raise InputError(f"keyboard button {button!r} is {key!r}", file=file, line=line, expected="a key name")
        mapping.keyboard_buttons[_index(button, "keyboard button", file, line)] = key.lower()
    if "terminal_step" in keyboard:
        mapping.terminal_step = _number(keyboard["terminal_step"], "terminal_step", file, klines.get("terminal_step"))
        if not 0 < mapping.terminal_step <= 1:
            raise InputError("terminal_step must be in (0, 1]", file=file, line=klines.get("terminal_step"),
                             expected="a fraction of full deflection, e.g. 0.25")
    if "stop_key" in keyboard:
        key = keyboard["stop_key"]
        mapping.stop_key = key.lower() if isinstance(key, str) and key else None
    if not mapping.axes and not mapping.buttons:
        raise InputError("the mapping maps nothing", file=file, expected="axes: and/or buttons: entries")
    return mapping


def load_mapping(path: str | Path | None = None) -> OperatorMapping:
    """The mapping in ``path``, or the shipped default (``operator_mapping.yaml``)."""
    path = Path(path) if path is not None else DEFAULT_MAPPING
    return parse_mapping(load_yaml(path), str(path))


# ---------------------------------------------------------------------- scripted device
@dataclass
class Keyframe:
    """From ``time`` on: these axes (others keep their values) and buttons. With ``ramp`` the
    axes move linearly to these values from the previous keyframe's."""

    time: float
    axes: dict[int, float] = field(default_factory=dict)
    buttons: dict[int, bool] = field(default_factory=dict)
    ramp: bool = False


class ScriptedDevice:
    """A device playing a timeline of keyframes on simulation time (tests, demos, replays of
    an operator's session).

    ``keyframes``: :class:`Keyframe` objects or dicts ``{time, axes: {index: value},
    buttons: {index: bool}, ramp: bool, press: index or [indices]}``; ``press`` is a tap:
    down at ``time``, up ``tap`` seconds later.
    """

    name = "script"

    def __init__(self, keyframes: list[Keyframe | dict[str, Any]], tap: float = 0.1, file: str | None = None) -> None:
        frames = [_keyframe(k, file) for k in keyframes]
        taps = []
        for k, raw in zip(frames, keyframes, strict=True):
            press = raw.get("press") if isinstance(raw, dict) else None
            if press is not None:
                indices = press if isinstance(press, list) else [press]
                for b in indices:
                    b = _index(b, "press", file or "<script>", getattr(raw, "line", None))
                    k.buttons[b] = True
                    taps.append(Keyframe(k.time + tap, buttons={b: False}))
        frames = sorted(frames + taps, key=lambda k: k.time)  # stable: equal times keep their order
        if not frames:
            raise InputError("a scripted device needs at least one keyframe", file=file,
                             expected="- {time: 0, axes: {1: -1}}")
        self.times = [k.time for k in frames]
        self.ramps = [k.ramp for k in frames]
        n_axes = 1 + max((a for k in frames for a in k.axes), default=-1)
        n_buttons = 1 + max((b for k in frames for b in k.buttons), default=-1)
        axes, buttons = [0.0] * n_axes, [False] * n_buttons
        self.axes_at: list[tuple[float, ...]] = []
        self.buttons_at: list[tuple[bool, ...]] = []
        self.press_times: list[float] = []
        self.press_buttons: list[int] = []
        for k in frames:
            for a, v in k.axes.items():
                axes[a] = v
            for b, v in k.buttons.items():
                if v and not buttons[b]:
                    self.press_times.append(k.time)
                    self.press_buttons.append(b)
                buttons[b] = v
            self.axes_at.append(tuple(axes))
            self.buttons_at.append(tuple(buttons))
        self._n_axes, self._n_buttons = n_axes, n_buttons
        self._last = -math.inf
        self.file = file

    @classmethod
    def from_file(cls, path: str | Path) -> ScriptedDevice:
        data = load_yaml(Path(path))
        if not isinstance(data, list):
            raise InputError("a scripted device file is a YAML list of keyframes", file=str(path),
                             expected="- {time: 0, axes: {1: -1.0}}\n- {time: 5, press: 0}")
        return cls(data, file=str(path))

    def poll(self, time: float) -> DeviceState:
        i = bisect.bisect_right(self.times, time) - 1
        if i < 0:
            axes, buttons = (0.0,) * self._n_axes, (False,) * self._n_buttons
        else:
            axes, buttons = self.axes_at[i], self.buttons_at[i]
            if i + 1 < len(self.times) and self.ramps[i + 1]:
                t0, t1 = self.times[i], self.times[i + 1]
                f = (time - t0) / (t1 - t0) if t1 > t0 else 1.0
                nxt = self.axes_at[i + 1]
                axes = tuple(a + (b - a) * f for a, b in zip(axes, nxt, strict=True))
        lo = bisect.bisect_right(self.press_times, self._last)
        hi = bisect.bisect_right(self.press_times, time)
        pressed = frozenset(self.press_buttons[lo:hi])
        self._last = time
        return DeviceState(axes, buttons, pressed)

    def close(self) -> None:
        pass


def _keyframe(raw: Keyframe | dict[str, Any], file: str | None) -> Keyframe:
    if isinstance(raw, Keyframe):
        return Keyframe(raw.time, dict(raw.axes), dict(raw.buttons), raw.ramp)
    where = file or "<script>"
    line = getattr(raw, "line", None)
    if not isinstance(raw, dict) or "time" not in raw:
        raise InputError("a keyframe is a mapping with a time", file=where, line=line,
                         expected="{time: 2.0, axes: {1: -1.0}, buttons: {0: true}, press: 0, ramp: false}")
    if isinstance(raw, LineDict):
        _check_keys(raw, {"time", "axes", "buttons", "ramp", "press"}, where)
    time = _number(raw["time"], "time", where, line)
    axes = {}
    for a, v in dict(raw.get("axes") or {}).items():
        value = _number(v, f"axis {a}", where, line)
        if not -1.0 <= value <= 1.0:
            raise InputError(f"axis {a} value {value} is outside -1..1", file=where, line=line,
                             expected="a deflection from -1 to 1")
        axes[_index(a, "axis", where, line)] = value
    buttons = {_index(b, "button", where, line): bool(v) for b, v in dict(raw.get("buttons") or {}).items()}
    return Keyframe(time, axes, buttons, bool(raw.get("ramp", False)))


# ---------------------------------------------------------------------- pygame devices
def _import_pygame(what: str) -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    # Without a focused window SDL drops joystick events unless told otherwise; the
    # operator's window is the browser or the terminal, not ours.
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
    try:
        import pygame
    except ImportError:
        raise InputError(f"{what} needs pygame", place="--device",
                         expected="pip install 'cranesim[joystick]' (pygame >= 2.5)") from None
    return pygame


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("SDL_VIDEODRIVER"))


def _init_pygame_events(pygame: Any) -> None:
    # pygame's event queue needs its video system, even for a joystick; with no display
    # at all SDL's dummy driver gives the queue without a window.
    if not pygame.display.get_init():
        if not _has_display():
            os.environ["SDL_VIDEODRIVER"] = "dummy"
        pygame.display.init()


class PygameJoystick:
    """A gamepad or joystick through pygame (SDL2). A disconnected device reads as all axes
    at rest and no buttons (the crane stops) until it is plugged in again."""

    def __init__(self, index: int = 0, joystick: Any = None) -> None:
        pygame = self._pg = _import_pygame("a joystick")
        _init_pygame_events(pygame)
        pygame.joystick.init()
        self.index = index
        if joystick is None:
            count = pygame.joystick.get_count()
            if index >= count:
                raise InputError(f"no joystick {index}: pygame sees {count} joystick(s) or gamepad(s)",
                                 place="--device", expected="a connected device, or --device keyboard")
            joystick = pygame.joystick.Joystick(index)
            joystick.init()
        self.joystick: Any = joystick
        self.instance_id = joystick.get_instance_id()
        self.name = f"joystick {index}: {joystick.get_name()}"
        self.connected = True
        self.help = (f"operator: {self.name} ({joystick.get_numaxes()} axes, {joystick.get_numbuttons()} buttons)")

    def poll(self, time: float) -> DeviceState:
        pg = self._pg
        pressed = set()
        stop = False
        for event in pg.event.get():
            if event.type == pg.JOYBUTTONDOWN and getattr(event, "instance_id", None) == self.instance_id:
                pressed.add(event.button)
            elif event.type == pg.JOYDEVICEREMOVED and getattr(event, "instance_id", None) == self.instance_id:
                self.connected = False
                log.warning("%s disconnected: its axes read as at rest", self.name)
            elif event.type == pg.JOYDEVICEADDED and not self.connected and event.device_index == self.index:
                self.joystick = pg.joystick.Joystick(self.index)
                self.joystick.init()
                self.instance_id = self.joystick.get_instance_id()
                self.connected = True
                log.warning("%s connected again", self.name)
            elif event.type == pg.QUIT:
                stop = True
        if not self.connected:
            return DeviceState(stop=stop)
        joy = self.joystick
        axes = tuple(float(joy.get_axis(i)) for i in range(joy.get_numaxes()))
        buttons = tuple(bool(joy.get_button(i)) for i in range(joy.get_numbuttons()))
        return DeviceState(axes, buttons, frozenset(pressed), stop)

    def close(self) -> None:
        try:
            self.joystick.quit()
        except Exception:  # noqa: BLE001 - already gone with the device
            pass


class PygameKeyboard:
    """The keyboard through a small pygame window (it needs the focus): a held key is a full
    deflection of its axis, as a stick pushed to its stop; the window shows the keys."""

    name = "keyboard (pygame window)"
    analog = False

    def __init__(self, mapping: OperatorMapping, size: tuple[int, int] = (560, 200)) -> None:
        pygame = self._pg = _import_pygame("the keyboard window")
        self.mapping = mapping
        try:
            _init_pygame_events(pygame)
            self.screen = pygame.display.set_mode(size)
        except pygame.error as exc:  # a DISPLAY that is set but not there
            raise InputError(f"the keyboard window cannot open: {exc}", place="--device",
                             expected="a display, or --device terminal") from None
        self._axis_keys = {a: (self._code(k[0]), self._code(k[1])) for a, k in mapping.keyboard_axes.items()}
        self._button_keys = {b: self._code(k) for b, k in mapping.keyboard_buttons.items()}
        self._held: set[int] = set()
        pygame.display.set_caption("cranesim operator")
        self.help = f"operator: keyboard in the 'cranesim operator' window ({mapping.key_help()})"
        self._n_axes = 1 + max(self._axis_keys, default=-1)
        self._n_buttons = 1 + max(self._button_keys, default=-1)
        self._draw()

    def _code(self, name: str) -> int:
        try:
            return self._pg.key.key_code(name)
        except ValueError:
            raise InputError(f"unknown key name {name!r}", file=self.mapping.file, place="keyboard",
                             expected="a pygame key name: up, down, left, right, page up, space, a, ...") from None

    def _draw(self) -> None:
        pg = self._pg
        self.screen.fill((24, 32, 40))
        try:
            pg.font.init()
            font = pg.font.Font(None, 22)
        except Exception:  # noqa: BLE001 - no font module in a minimal SDL build: a blank window still works
            pg.display.flip()
            return
        lines = ["cranesim operator: keep this window focused"] + self.mapping.key_help().split(", ")
        for i, text in enumerate(lines):
            self.screen.blit(font.render(text, True, (220, 230, 240)), (12, 10 + 20 * i))
        pg.display.flip()

    def poll(self, time: float) -> DeviceState:
        pg = self._pg
        pressed = set()
        stop = False
        for event in pg.event.get():
            if event.type == pg.KEYDOWN:
                self._held.add(event.key)
                for b, code in self._button_keys.items():
                    if code == event.key:
                        pressed.add(b)
            elif event.type == pg.KEYUP:
                self._held.discard(event.key)
            elif event.type == pg.WINDOWFOCUSLOST:
                self._held.clear()  # keys released elsewhere never send their KEYUP here
            elif event.type == pg.QUIT:
                stop = True
        axes = [0.0] * self._n_axes
        for a, (minus, plus) in self._axis_keys.items():
            axes[a] = (1.0 if plus in self._held else 0.0) - (1.0 if minus in self._held else 0.0)
        buttons = [False] * self._n_buttons
        for b, code in self._button_keys.items():
            buttons[b] = code in self._held
        return DeviceState(tuple(axes), tuple(buttons), frozenset(pressed), stop)

    def close(self) -> None:
        try:
            self._pg.display.quit()
        except Exception:  # noqa: BLE001
            pass


# ---------------------------------------------------------------------- terminal keyboard
_ESCAPES = {b"\x1b[A": "up", b"\x1b[B": "down", b"\x1b[C": "right", b"\x1b[D": "left",
            b"\x1bOA": "up", b"\x1bOB": "down", b"\x1bOC": "right", b"\x1bOD": "left",
            b"\x1b[5~": "page up", b"\x1b[6~": "page down", b"\x1b[H": "home", b"\x1b[F": "end"}
_NAMED = {b" ": "space", b"\r": "return", b"\n": "return", b"\t": "tab", b"\x7f": "backspace", b"\x1b": "escape"}


def parse_keys(data: bytes) -> list[str]:
    """Key names (pygame's vocabulary) in bytes read from a terminal."""
    keys = []
    i = 0
    while i < len(data):
        if data[i:i + 1] == b"\x1b":
            for seq, name in _ESCAPES.items():
                if data.startswith(seq, i):
                    keys.append(name)
                    i += len(seq)
                    break
            else:
                # An unknown sequence: skip it whole, not as an escape and stray letters.
                if data[i + 1:i + 2] in (b"[", b"O"):
                    j = i + 2
                    while j < len(data) and not (0x40 <= data[j] <= 0x7E):
                        j += 1
                    i = j + 1
                else:
                    keys.append("escape")
                    i += 1
            continue
        ch = data[i:i + 1]
        keys.append(_NAMED.get(ch) or ch.decode("latin-1").lower())
        i += 1
    return keys


class TerminalKeyboard:
    """Keys from a terminal (no display needed). A terminal reports presses only, never
    releases, so an axis is a notched lever: each press moves it one ``terminal_step`` and
    it stays there; the stop key (space) puts every axis back to rest. A button key is a
    press held for one poll."""

    name = "keyboard (terminal)"
    analog = False

    def __init__(self, mapping: OperatorMapping, fd: int | None = None) -> None:
        self.mapping = mapping
        self.fd = sys.stdin.fileno() if fd is None else fd
        if not os.isatty(self.fd):
            raise InputError("the terminal keyboard needs a terminal on standard input", place="--device",
                             expected="run from a terminal, or --device joystick / script:FILE")
        self._keys: collections.deque[str] = collections.deque()
        self._axes = [0.0] * (1 + max(mapping.keyboard_axes, default=-1))
        self._n_buttons = 1 + max(mapping.keyboard_buttons, default=-1)
        self._axis_of = {}
        for a, (minus, plus) in mapping.keyboard_axes.items():
            self._axis_of[minus] = (a, -1.0)
            self._axis_of[plus] = (a, 1.0)
        self._button_of = {k: b for b, k in mapping.keyboard_buttons.items()}
        self._saved = None
        try:
            import termios
            import tty

            self._saved = termios.tcgetattr(self.fd)
            tty.setcbreak(self.fd)  # keys one by one, no echo; Ctrl-C still interrupts
        except Exception:  # noqa: BLE001 - a pty without termios support: read it as it is
            self._saved = None
        if self._saved is not None:
            atexit.register(self.close)  # never leave the user's terminal without echo
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="cranesim-terminal-keys", daemon=True)
        self._thread.start()
        self.help = (f"operator: terminal keys, each press moves a lever by {mapping.terminal_step:g}, "
                     f"{mapping.stop_key}: all levers to rest ({mapping.key_help()})")

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.fd], [], [], 0.1)
                if not ready:
                    continue
                data = os.read(self.fd, 64)
            except OSError:
                return
            if not data:
                return
            self._keys.extend(parse_keys(data))

    def poll(self, time: float) -> DeviceState:
        pressed = set()
        step = self.mapping.terminal_step
        while self._keys:
            key = self._keys.popleft()
            if key == self.mapping.stop_key:
                self._axes = [0.0] * len(self._axes)
            if key in self._axis_of:
                a, sign = self._axis_of[key]
                # Round so that repeated steps land exactly on rest and full deflection.
                self._axes[a] = round(max(-1.0, min(1.0, self._axes[a] + sign * step)), 9)
            if key in self._button_of:
                pressed.add(self._button_of[key])
        buttons = tuple(b in pressed for b in range(self._n_buttons))
        return DeviceState(tuple(self._axes), buttons, frozenset(pressed))

    def close(self) -> None:
        self._stop.set()
        if self._saved is not None:
            import termios

            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
            except Exception:  # noqa: BLE001 - the terminal went away
                pass
            self._saved = None
        self._thread.join(timeout=1.0)


def open_device(spec: str, mapping: OperatorMapping) -> InputDevice:
    """A device from its command-line name: ``keyboard``, ``terminal``, ``joystick[:N]``, ``script:FILE``."""
    kind, _, rest = spec.partition(":")
    if kind == "script":
        return ScriptedDevice.from_file(rest)
    if kind == "joystick":
        return PygameJoystick(int(rest) if rest else 0)
    if kind == "terminal":
        return TerminalKeyboard(mapping)
    if kind == "keyboard":
        if _has_display():
            try:
                return PygameKeyboard(mapping)
            except InputError:
                if not sys.stdin.isatty():
                    raise
        return TerminalKeyboard(mapping)
    raise InputError(f"unknown device {spec!r}", place="--device",
                     expected="keyboard, terminal, joystick[:N] or script:FILE")


def _yaml_float(value: float) -> str:
    """A float as YAML reads it back exactly (PyYAML takes ``1e-05`` for a string: it wants a dot)."""
    text = repr(float(value))
    if "e" in text and "." not in text:
        mantissa, exponent = text.split("e")
        text = f"{mantissa}.0e{exponent}"
    return text


# ---------------------------------------------------------------------- manipulator
class OperatorManipulator:
    """Polls a device every ``poll_interval`` of simulated time (default the mapping's) and
    overrides the mapped inputs; between polls the overrides stay as they were.

    Axes (plus held momentary buttons) give the value of their input at every poll; toggle,
    set and momentary buttons latch theirs on presses and releases. A poll that raises
    puts every axis-fed input to rest before the error goes on: a broken device must not
    leave the crane moving.
    """

    def __init__(self, device: InputDevice, mapping: OperatorMapping | None = None,
                 poll_interval: float | None = None, record: str | Path | None = None) -> None:
        self.device = device
        # Deadzones are for sticks resting near, not at, zero; keys give exact deflections.
        self._deadzone = getattr(device, "analog", True)
        self.record = Path(record) if record is not None else None
        self._keyframes: list[str] = []
        self._recorded: tuple[tuple[float, ...], tuple[bool, ...]] = ((), ())
        self.mapping = mapping or load_mapping()
        self.poll_interval = poll_interval if poll_interval is not None else self.mapping.poll_interval
        self._next_poll: float | None = None
        self._bound = False
        self._current: dict[str, float] = {}
        self._owned: dict[str, tuple[Any, int, Any]] = {}
        self._latched: dict[str, float] = {}
        self._held: set[int] = set()
        self.polls = 0
        self.presses = 0
        self.changes: list[dict[str, Any]] = []
        self.max_abs: dict[str, float] = {}

    def _bind(self, execution: Execution) -> None:
        missing = []
        for name in self.mapping.inputs():
            instance, _, variable = name.partition(".")
            rt = execution.by_name.get(instance)
            if rt is None or variable not in rt.in_index:
                missing.append(name)
        if missing:
            lines = {b.input: b.line for b in [*self.mapping.axes, *self.mapping.buttons] if b.input}
            first = missing[0]
            raise InputError(f"the mapping names {', '.join(missing)}, not an input of this system",
                             file=self.mapping.file, line=lines.get(first),
                             expected="instance.variable of an input (cranesim inspect SSD lists them)")
        self._analog = {name: ([b for b in self.mapping.axes if b.input == name],
                               [b for b in self.mapping.buttons if b.input == name and b.mode == "momentary"])
                        for name in self.mapping.analog_inputs}
        self._latching = [b for b in self.mapping.buttons if b.input not in self._analog or b.action]
        self._bound = True

    def before_step(self, execution: Execution, step_index: int, time: float) -> None:
        if self._next_poll is not None and time < self._next_poll - 1e-9:
            # Between polls, a manipulator before this one (a scenario's timeline on the same
            # input) may have overridden an input the operator holds: the operator wins.
            for name, (values, index, value) in self._owned.items():
                if values[index] != value:
                    instance, _, variable = name.partition(".")
                    execution.override_input(instance, variable, value)
            return
        if not self._bound:
            self._bind(execution)
        # Fixed poll instants (not "last poll + interval"), so polling does not drift.
        self._next_poll = (self._next_poll if self._next_poll is not None else time) + self.poll_interval
        if self._next_poll <= time:
            self._next_poll = time + self.poll_interval
        try:
            state = self.device.poll(time)
        except Exception as exc:
            for name in self._analog:
                self._set(execution, name, 0.0, time)
            # A SimulationError ends the run as "failed" with its results and summary kept.
            raise SimulationError(f"the operator device failed at t={time:g} s: {exc}", time=time,
                                  detail=f"{type(exc).__name__}: {exc}") from exc
        self.polls += 1
        if self.record is not None:
            self._record(state, time)
        self._apply(execution, state, time)

    def _record(self, state: DeviceState, time: float) -> None:
        """Keep the device's states as ScriptedDevice keyframes: replayed with
        ``--device script:FILE`` they give the same run (polls fall on the same instants)."""
        axes_before, buttons_before = self._recorded
        axes = {i: v for i, v in enumerate(state.axes)
                if v != (axes_before[i] if i < len(axes_before) else 0.0)}
        held = {i: on for i, on in enumerate(state.buttons)
                if on != (buttons_before[i] if i < len(buttons_before) else False)}
        # A press that came and went between two polls: down, then up at the same instant;
        # a held button released and pressed again between them: up, then down.
        taps = sorted(b for b in state.pressed if not state.button(b))
        again = sorted(b for b in state.pressed if state.button(b) and b < len(buttons_before) and buttons_before[b])
        if again:
            ups = ", ".join(f"{b}: false" for b in again)
            self._keyframes.append(f"- {{time: {_yaml_float(time)}, buttons: {{{ups}}}}}")
            held.update({b: True for b in again})
        if axes or held or taps:
            parts = [f"time: {_yaml_float(time)}"]
            if axes:
                parts.append("axes: {" + ", ".join(f"{i}: {_yaml_float(v)}" for i, v in axes.items()) + "}")
            downs = {**held, **{b: True for b in taps}}
            if downs:
                parts.append("buttons: {" + ", ".join(f"{i}: {'true' if v else 'false'}" for i, v in downs.items())
                             + "}")
            self._keyframes.append("- {" + ", ".join(parts) + "}")
            if taps:
                ups = ", ".join(f"{b}: false" for b in taps)
                self._keyframes.append(f"- {{time: {_yaml_float(time)}, buttons: {{{ups}}}}}")
        n_axes = max(len(axes_before), len(state.axes))
        n_buttons = max(len(buttons_before), len(state.buttons))
        self._recorded = (tuple(state.axis(i) for i in range(n_axes)),
                          tuple(state.button(i) for i in range(n_buttons)))

    def write_record(self) -> Path | None:
        """Write the recorded session (a scripted-device file); returns its path."""
        if self.record is None:
            return None
        self.record.parent.mkdir(parents=True, exist_ok=True)
        header = (f"# cranesim operator session: {getattr(self.device, 'name', 'device')} through "
                  f"{self.mapping.file}\n# replay: --device script:{self.record.name} (same mapping)\n")
        body = "\n".join(self._keyframes) if self._keyframes else "- {time: 0.0}"
        self.record.write_text(header + body + "\n", encoding="utf-8")
        return self.record

    def _apply(self, execution: Execution, state: DeviceState, time: float) -> None:
        deadzone = self._deadzone
        for name, (axes, momentary) in self._analog.items():
            value = sum(b.value(state.axis(b.axis), deadzone) for b in axes)
            value += sum(b.value for b in momentary if state.button(b.button))
            self._set(execution, name, value, time)
        self.presses += len(state.pressed)
        for b in self._latching:
            down = b.button in state.pressed
            if b.action == "stop":
                if down:
                    execution.request_stop(f"the operator (button {b.button})")
                continue
            if b.mode == "momentary":
                held = state.button(b.button) or down
                if held and b.button not in self._held:
                    self._latch(execution, b.input, b.value, time)
                elif not held and b.button in self._held:
                    self._latch(execution, b.input, b.rest, time)
                continue
            if not down:
                continue
            if b.mode == "set":
                self._latch(execution, b.input, b.value, time)
            else:
                current = self._latched.get(b.input)
                if current is None:
                    instance, _, variable = b.input.partition(".")
                    current = float(execution.value(instance, variable))
                self._latch(execution, b.input, b.rest if current == b.value else b.value, time)
        self._held = {i for i, on in enumerate(state.buttons) if on} | set(state.pressed)
        if state.stop:
            execution.request_stop("the operator (device closed)")

    def _latch(self, execution: Execution, name: str, value: float, time: float) -> None:
        self._latched[name] = value
        self._set(execution, name, value, time, log_change=True)

    def _set(self, execution: Execution, name: str, value: float, time: float, log_change: bool = False) -> None:
        owned = self._owned.get(name)
        if self._current.get(name) == value and owned is not None and owned[0][owned[1]] == owned[2]:
            return
        self._current[name] = value
        instance, _, variable = name.partition(".")
        execution.override_input(instance, variable, value)
        buf, index = execution.by_name[instance].in_index[variable]
        self._owned[name] = (buf.values, index, buf.values[index])  # as the buffer holds it (int for Integer)
        if abs(value) > self.max_abs.get(name, 0.0):
            self.max_abs[name] = abs(value)
        if log_change and len(self.changes) < 1000:
            self.changes.append({"time": time, "input": name, "value": value})

    # Also an observer: to check the mapping against the system before the first step, and
    # to close the device (a terminal back to its settings, the pygame window) and write
    # the recorded session when the run ends, however it ends.
    def start(self, execution: Execution) -> None:
        if not self._bound:
            self._bind(execution)  # a mapping that names no input of the system fails before the first step

    def observe(self, execution: Execution, step_index: int, time: float) -> None:
        pass

    def finish(self, execution: Execution) -> None:
        try:
            self.write_record()
        finally:
            self.close()

    def summary(self) -> dict[str, Any]:
        return {"device": getattr(self.device, "name", type(self.device).__name__), "mapping": self.mapping.file,
                "poll_interval_s": self.poll_interval, "polls": self.polls, "button_presses": self.presses,
                "mode_changes": list(self.changes), "largest_command": dict(self.max_abs),
                "recorded_session": str(self.record) if self.record is not None else None}

    def close(self) -> None:
        self.device.close()


# ---------------------------------------------------------------------- device listing
def _list_devices(seconds: float) -> int:
    import time

    pygame = _import_pygame("listing joysticks")
    _init_pygame_events(pygame)
    pygame.joystick.init()
    count = pygame.joystick.get_count()
    print(f"{count} joystick(s)/gamepad(s)")
    joys = [pygame.joystick.Joystick(i) for i in range(count)]
    for i, j in enumerate(joys):
        j.init()
        print(f"  {i}: {j.get_name()}: {j.get_numaxes()} axes, {j.get_numbuttons()} buttons, {j.get_numhats()} hats")
    if not joys:
        return 1
    print(f"move the sticks and press buttons ({seconds:g} s; Ctrl-C ends)")
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            for event in pygame.event.get():
                if event.type == pygame.JOYAXISMOTION and abs(event.value) > 0.5:
                    print(f"  joystick {event.instance_id} axis {event.axis} = {event.value:+.2f}")
                elif event.type == pygame.JOYBUTTONDOWN:
                    print(f"  joystick {event.instance_id} button {event.button}")
            time.sleep(0.02)
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python -m orchestrator.realtime.input")
    parser.add_argument("--list", action="store_true", help="list joysticks and print their axis and button events")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--check", type=Path, metavar="MAPPING", help="check a mapping file and print its keys")
    ns = parser.parse_args()
    if ns.check:
        m = load_mapping(ns.check)
        print(f"{ns.check}: {len(m.axes)} axes, {len(m.buttons)} buttons; keyboard: {m.key_help()}")
        sys.exit(0)
    sys.exit(_list_devices(ns.seconds))
