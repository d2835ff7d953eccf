"""Operator input (issue 14): a scripted device drives the shipped ideal system as a joystick
would, a button switches heave compensation on; the mapping file, the device classes
(scripted, terminal, pygame keyboard and joystick) and the manipulator's latching rules.

The system run is not paced: a scripted device plays on simulated time, so the run is the
same at any speed.
"""

from __future__ import annotations

import os
import time
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import REPO

from orchestrator.errors import InputError, SimulationError
from orchestrator.formats.yaml_lines import load_yaml
from orchestrator.realtime.input import (
    DEFAULT_MAPPING,
    DeviceState,
    OperatorManipulator,
    ScriptedDevice,
    TerminalKeyboard,
    load_mapping,
    parse_keys,
    parse_mapping,
)
from orchestrator.scenario.simulation import Simulation

IDEAL = REPO / "scenarios" / "systems" / "ideal" / "SystemStructure.ssd"
# Default mapping (gamepad): axis 1 left stick y -> cmd.vx (-0.5), axis 4 right stick y -> cmd.vz (-0.3),
# button 0 toggles mode.ahc 2 (winch), button 2 toggles anti-sway.
SCRIPT = [
    {"time": 3.0, "axes": {1: -1.0}},   # left stick fully forward: tip forward at 0.5 m/s
    {"time": 6.0, "axes": {1: 0.0}},
    {"time": 7.0, "axes": {4: -1.0}},   # right stick fully forward: tip up at 0.3 m/s
    {"time": 9.0, "axes": {4: 0.0}},
    {"time": 18.0, "press": 0},         # A: heave compensation by winch
    {"time": 26.0, "press": 2},         # X: anti-sway
]


@pytest.fixture(scope="module")
def joystick_run():
    device = ScriptedDevice(SCRIPT)
    operator = OperatorManipulator(device, load_mapping())
    sim = Simulation.from_ssd(IDEAL, parameters={"ship.sea.kind": 1, "ship.heave.amplitude": 1.0,
                                                 "ship.heave.period": 4.0, "ship.ramp_time": 2.0})
    result = sim.run(stop_time=30.0, manipulators=[operator], observers=[operator], output_interval=0.01,
                     outputs=["crane.tip.*", "crane.load.z", "ship.heave_rate", "control.cmd.*", "control.mode.*"])
    assert result.ok, result.summary["error"]
    return result.arrays, operator


def window(arrays, name, t0, t1):
    """Samples in (t0, t1]: a row at time t holds the inputs of the step that ended at t, so
    what the operator did at t0 shows from the next row on."""
    t = arrays["time"]
    return arrays[name][(t > t0 + 1e-9) & (t <= t1 + 1e-9)]


def test_stick_forward_moves_the_tip_forward_at_the_mapped_speed(joystick_run):
    a, _ = joystick_run
    assert np.max(np.abs(window(a, "crane.tip.vx", 0.5, 3.0))) < 0.01  # stick at rest: tip still
    assert window(a, "control.cmd.vx", 3.0, 6.0) == pytest.approx(0.5)
    # After the controller's 1 m/s2 command ramp, the tip moves at the commanded 0.5 m/s.
    assert window(a, "crane.tip.vx", 4.0, 6.0) == pytest.approx(0.5, abs=0.02)
    assert np.max(np.abs(window(a, "crane.tip.vx", 7.0, 9.0))) < 0.02  # released: it stops
    assert np.max(np.abs(window(a, "crane.tip.vy", 0.0, 30.0))) < 0.02  # no sideways command, none given


def test_right_stick_forward_lifts_the_tip_relative_to_the_ship(joystick_run):
    a, _ = joystick_run
    relative = window(a, "crane.tip.vz", 7.6, 9.0) - window(a, "ship.heave_rate", 7.6, 9.0)
    assert window(a, "control.cmd.vz", 7.0, 9.0) == pytest.approx(0.3)
    assert np.mean(relative) == pytest.approx(0.3, abs=0.05)
    assert np.all(window(a, "control.cmd.vz", 9.0, 30.0) == 0.0)


def test_the_heave_compensation_button_switches_ahc_to_winch_and_the_payload_heave_drops(joystick_run):
    a, operator = joystick_run
    assert np.all(window(a, "control.mode.ahc", 0.0, 18.0) == 0)
    assert np.all(window(a, "control.mode.ahc", 18.0, 30.0) == 2)
    before = np.ptp(window(a, "crane.load.z", 10.0, 18.0))  # two heave periods, compensation off
    after = np.ptp(window(a, "crane.load.z", 22.0, 30.0))   # two periods once it has blended in
    assert before > 1.5  # the 1 m heave moves the payload by about 2 m peak to peak
    assert after < 0.2 * before, (before, after)
    assert np.all(window(a, "control.mode.antisway", 0.0, 26.0) == 0)
    assert np.all(window(a, "control.mode.antisway", 26.0, 30.0) == 1)
    changes = [(c["time"], c["input"], c["value"]) for c in operator.summary()["mode_changes"]]
    assert changes == [(18.0, "control.mode.ahc", 2.0), (26.0, "control.mode.antisway", 1.0)]


# ---------------------------------------------------------------------- manipulator rules
class FakeExecution:
    """The part of Execution a manipulator uses: input buffers, overrides, a stop request."""

    def __init__(self, inputs: dict[str, float]) -> None:
        self.overrides: list[tuple[str, float]] = []
        self.stop_reason = None
        self.by_name: dict[str, SimpleNamespace] = {}
        self.slots: dict[str, tuple[list, int]] = {}
        for name, value in inputs.items():
            instance, _, variable = name.partition(".")
            rt = self.by_name.setdefault(instance, SimpleNamespace(in_index={}, buf=SimpleNamespace(values=[])))
            rt.buf.values.append(value)
            rt.in_index[variable] = (rt.buf, len(rt.buf.values) - 1)
            self.slots[name] = (rt.buf.values, len(rt.buf.values) - 1)

    @property
    def inputs(self) -> dict[str, float]:
        return {name: values[i] for name, (values, i) in self.slots.items()}

    def override_input(self, instance: str, variable: str, value: float) -> None:
        values, i = self.slots[f"{instance}.{variable}"]
        values[i] = value
        self.overrides.append((f"{instance}.{variable}", value))

    def value(self, instance: str, variable: str) -> float:
        values, i = self.slots[f"{instance}.{variable}"]
        return values[i]

    def request_stop(self, reason: str) -> None:
        self.stop_reason = reason


class StateDevice:
    name = "states"

    def __init__(self) -> None:
        self.state = DeviceState()
        self.polls: list[float] = []

    def poll(self, time: float) -> DeviceState:
        self.polls.append(time)
        state, self.state = self.state, DeviceState(self.state.axes, self.state.buttons)  # edges once
        return state

    def close(self) -> None:
        pass


MAPPING_TEXT = """
poll_interval: 0.01
axes:
  - {axis: 0, input: c.vx, scale: 2.0, deadzone: 0.2}
  - {axis: 1, input: c.vx, scale: 1.0, deadzone: 0.0}
buttons:
  - {button: 0, input: c.ahc, mode: toggle, value: 2, rest: 0}
  - {button: 1, input: c.ahc, mode: toggle, value: 1}
  - {button: 2, input: c.hold, mode: momentary, value: 5, rest: -1}
  - {button: 3, input: c.vx, mode: momentary, value: 0.25}
  - {button: 4, input: c.ahc, mode: set, value: 0}
  - {button: 5, action: stop}
"""


@pytest.fixture
def rig(tmp_path):
    path = tmp_path / "mapping.yaml"
    path.write_text(MAPPING_TEXT)
    device = StateDevice()
    execution = FakeExecution({"c.vx": 0.0, "c.ahc": 0, "c.hold": 3.0})
    operator = OperatorManipulator(device, load_mapping(path))
    clock = iter(np.arange(0.0, 10.0, 0.01))

    def poll(axes=(), buttons=(), pressed=()):
        device.state = DeviceState(tuple(axes), tuple(buttons), frozenset(pressed))
        operator.before_step(execution, 0, float(next(clock)))
        return execution.inputs

    return poll, execution, device, operator


def test_axes_have_a_deadzone_scale_and_add_up_on_one_input(rig):
    poll, *_ = rig
    assert poll(axes=(0.1, 0.0))["c.vx"] == 0.0  # inside the deadzone
    assert poll(axes=(0.6, 0.0))["c.vx"] == pytest.approx(2.0 * (0.6 - 0.2) / 0.8)  # stretched past it
    assert poll(axes=(-1.0, 0.0))["c.vx"] == pytest.approx(-2.0)
    assert poll(axes=(1.0, 0.5))["c.vx"] == pytest.approx(2.5)
    assert poll(axes=(0.0, 0.5), buttons=(False, False, False, True))["c.vx"] == pytest.approx(0.75)
    assert poll(axes=(0.0, 0.0))["c.vx"] == 0.0  # released: back to rest


def test_keyboard_levers_bypass_the_deadzone(tmp_path):
    path = tmp_path / "mapping.yaml"
    path.write_text(MAPPING_TEXT)
    device = StateDevice()
    device.analog = False  # as the keyboard devices declare
    execution = FakeExecution({"c.vx": 0.0, "c.ahc": 0, "c.hold": 3.0})
    operator = OperatorManipulator(device, load_mapping(path))
    device.state = DeviceState((0.25, 0.0))
    operator.before_step(execution, 0, 0.0)
    assert execution.inputs["c.vx"] == pytest.approx(0.5)  # 0.25 of full scale 2.0, inside the 0.2 deadzone


def test_toggle_buttons_latch_a_mode_and_switch_it_back_or_over(rig):
    poll, execution, _, _ = rig
    assert poll()["c.ahc"] == 0 and ("c.ahc", 2) not in execution.overrides  # untouched until pressed
    assert poll(pressed=[0])["c.ahc"] == 2
    assert poll()["c.ahc"] == 2  # latched
    assert poll(pressed=[1])["c.ahc"] == 1  # the other mode's button switches over
    assert poll(pressed=[1])["c.ahc"] == 0  # pressed again: back to rest
    assert poll(pressed=[0])["c.ahc"] == 2
    assert poll(pressed=[4])["c.ahc"] == 0  # a set button


def test_a_momentary_button_holds_its_value_only_while_down(rig):
    poll, *_ = rig
    assert poll()["c.hold"] == 3.0  # the system's value until first pressed
    assert poll(buttons=(False, False, True), pressed=[2])["c.hold"] == 5
    assert poll(buttons=(False, False, True))["c.hold"] == 5
    assert poll()["c.hold"] == -1


def test_a_stop_button_ends_the_run_and_polling_follows_the_poll_interval(rig):
    poll, execution, device, operator = rig
    poll(pressed=[5])
    assert execution.stop_reason and "operator" in execution.stop_reason
    device.polls.clear()
    for k in range(100):  # 0.1 s of 1 ms steps after the first poll at t = 0.01
        operator.before_step(execution, k, 0.02 + k * 0.001)
    assert device.polls == pytest.approx([0.02 + 0.01 * i for i in range(10)])


def test_between_polls_the_operator_keeps_its_inputs_against_an_earlier_manipulator(rig):
    poll, execution, device, operator = rig
    poll(axes=(1.0, 0.0))
    values, i = execution.slots["c.vx"]
    values[i] = 7.0  # what a scenario timeline before the operator would write at the next step
    operator.before_step(execution, 1, 0.005)  # not a poll instant
    assert execution.inputs["c.vx"] == 2.0
    values[i] = 7.0
    poll(axes=(1.0, 0.0))  # a poll with the stick where it was
    assert execution.inputs["c.vx"] == 2.0
    assert execution.inputs["c.ahc"] == 0  # inputs the operator has not touched stay the scenario's


def test_a_device_that_fails_puts_the_axes_to_rest_before_the_error_goes_on(rig):
    poll, execution, device, operator = rig
    poll(axes=(1.0, 0.0))
    assert execution.inputs["c.vx"] == 2.0

    def broken(time):
        raise OSError("device unplugged")

    device.poll = broken
    with pytest.raises(SimulationError, match="device unplugged"):  # the run ends "failed", results kept
        operator.before_step(execution, 0, 5.0)
    assert execution.inputs["c.vx"] == 0.0


def test_a_recorded_session_replays_as_a_scripted_device_to_the_same_inputs(tmp_path):
    mapping_path = tmp_path / "mapping.yaml"
    mapping_path.write_text(MAPPING_TEXT)
    mapping = load_mapping(mapping_path)
    rng = np.random.default_rng(14)
    states = []
    for k in range(300):  # a jittery stick, a held button, and taps shorter than a poll
        axes = (float(np.round(rng.uniform(-1, 1), 3)) if k % 7 else 0.0, 1e-05 * k)
        held = (k // 50) % 2 == 1
        toggle_held = 100 <= k < 150  # a toggle held down, pressed again between polls now and then
        pressed = frozenset({0} if k % 40 == 3 else ()) | frozenset({2} if held else ()) \
            | frozenset({1} if toggle_held and k % 10 == 0 else ())
        states.append(DeviceState(axes, (False, toggle_held, held), pressed))

    class Replay:
        name = "recorded pad"

        def poll(self, time):
            return states[round(time / 0.01)]

        def close(self):
            pass

    def drive(device, record=None):
        execution = FakeExecution({"c.vx": 0.0, "c.ahc": 0, "c.hold": 3.0})
        operator = OperatorManipulator(device, mapping, record=record)
        for k in range(3000):
            operator.before_step(execution, k, k * 0.001)
        operator.finish(execution)
        return execution.overrides

    record = tmp_path / "session.yaml"
    original = drive(Replay(), record)
    assert record.read_text().startswith("# cranesim operator session: recorded pad")
    replayed = drive(ScriptedDevice.from_file(record))
    assert len(original) > 300 and replayed == original


def test_a_mapping_naming_no_input_of_the_system_is_an_input_error_with_its_line(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text("axes:\n  - {axis: 0, input: control.cmd.vx, scale: 1}\n  - {axis: 1, input: nope.x, scale: 1}\n")
    operator = OperatorManipulator(StateDevice(), load_mapping(path))
    with pytest.raises(InputError, match="nope.x") as exc:
        operator.before_step(FakeExecution({"control.cmd.vx": 0.0}), 0, 0.0)
    assert exc.value.line == 3


@pytest.mark.parametrize("text, message", [
    ("axes:\n  - {axis: 0, input: c.x}\n", "no 'scale'"),
    ("axes:\n  - {axis: -1, input: c.x, scale: 1}\n", "axis is -1"),
    ("axes:\n  - {axis: 0, input: cx, scale: 1}\n", "not instance.variable"),
    ("axes:\n  - {axis: 0, input: c.x, scale: 1, deadzone: 1.5}\n", "deadzone"),
    ("axes:\n  - {axis: 0, input: c.x, scale: 1, dead: 0.1}\n", "unknown key 'dead'"),
    ("buttons:\n  - {button: 0, input: c.x, mode: sticky}\n", "unknown button mode"),
    ("axes:\n  - {axis: 0, input: c.x, scale: 1}\nbuttons:\n  - {button: 0, input: c.x, mode: toggle}\n",
     "driven by an axis"),
    ("buttons:\n  - {button: 0, action: explode}\n", "unknown action"),
    ("keyboard:\n  axes:\n    0: [up]\n", "keyboard axis 0"),
    ("poll_interval: 0\naxes: []\n", "poll_interval"),
    ("axes: []\n", "maps nothing"),
])
def test_mapping_file_mistakes_name_the_file_and_what_was_expected(tmp_path, text, message):
    path = tmp_path / "m.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as exc:
        load_mapping(path)
    assert str(path) in str(exc.value)


def test_the_shipped_mapping_carries_the_fig_5_joystick_signals_and_keyboard_keys():
    mapping = load_mapping()
    assert mapping.file == str(DEFAULT_MAPPING)
    assert mapping.analog_inputs == ["control.cmd.vx", "control.cmd.vy", "control.cmd.vz", "control.cmd.winch_speed"]
    assert mapping.latched_inputs == ["control.mode.ahc", "control.mode.antisway"]
    modes = {(b.input, b.value) for b in mapping.buttons if b.input}
    assert modes == {("control.mode.ahc", 2.0), ("control.mode.ahc", 1.0), ("control.mode.antisway", 1.0)}
    assert any(b.action == "stop" for b in mapping.buttons)
    mapped_axes = {b.axis for b in mapping.axes}
    assert set(mapping.keyboard_axes) == mapped_axes  # every stick axis has keys
    assert {b.button for b in mapping.buttons} <= set(mapping.keyboard_buttons)
    # SDL reports a stick pushed forward as -1: forward means +x, and up means +z.
    by_input = {b.input: b for b in mapping.axes}
    assert by_input["control.cmd.vx"].value(-1.0) == pytest.approx(0.5)
    assert by_input["control.cmd.vz"].value(-1.0) == pytest.approx(0.3)
    assert by_input["control.cmd.winch_speed"].value(1.0) > 0  # positive pays out


# ---------------------------------------------------------------------- devices
def test_a_scripted_device_ramps_and_never_loses_a_press_between_polls(tmp_path):
    path = tmp_path / "script.yaml"
    path.write_text("- {time: 0, axes: {0: 0.0}}\n- {time: 2, axes: {0: 1.0}, ramp: true}\n"
                    "- {time: 3.001, press: 1}\n- {time: 4, buttons: {0: true}}\n")
    device = ScriptedDevice.from_file(path)
    assert device.poll(1.0).axes[0] == pytest.approx(0.5)
    assert device.poll(2.5).axes[0] == 1.0
    state = device.poll(3.5)  # pressed at 3.001 and released at 3.101, both since the last poll
    assert state.pressed == {1} and not state.button(1)
    assert device.poll(3.6).pressed == frozenset()
    state = device.poll(4.0)
    assert state.button(0) and state.pressed == {0}
    bad = tmp_path / "bad.yaml"
    bad.write_text("- {time: 0, axes: {0: 2.0}}\n")
    with pytest.raises(InputError, match="outside -1..1"):
        ScriptedDevice.from_file(bad)


def test_terminal_keys_move_notched_levers_and_press_buttons():
    mapping = load_mapping()
    assert parse_keys(b"\x1b[A\x1b[6~h \x1b") == ["up", "page down", "h", "space", "escape"]
    master, slave = os.openpty()
    device = TerminalKeyboard(mapping, fd=slave)
    try:
        os.write(master, b"\x1b[A\x1b[A\x1b[5~h")
        state = _poll_until(device, lambda s: s.pressed)
        assert state.axis(1) == pytest.approx(-2 * mapping.terminal_step)  # two presses of "up"
        assert state.axis(4) == pytest.approx(-mapping.terminal_step)      # page up
        assert state.pressed == {0} and state.button(0)
        assert not device.poll(0.0).button(0)  # a key press is a button held for one poll
        os.write(master, b" ")
        state = _poll_until(device, lambda s: s.axis(1) == 0.0)
        assert state.axes == (0.0,) * len(state.axes)  # space: every lever to rest
    finally:
        device.close()
        os.close(master)
        os.close(slave)


def _poll_until(device, condition, timeout: float = 5.0) -> DeviceState:
    deadline = time.monotonic() + timeout
    while True:
        state = device.poll(0.0)
        if condition(state) or time.monotonic() > deadline:
            return state
        time.sleep(0.01)


@pytest.fixture
def pygame_dummy(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame  # a dev dependency (pyproject's dev extra): the pygame devices are tested, not skipped

    yield pygame
    pygame.display.quit()
    pygame.joystick.quit()


def test_the_pygame_keyboard_window_gives_held_keys_as_full_deflection(pygame_dummy):
    from orchestrator.realtime.input import PygameKeyboard

    pg = pygame_dummy
    device = PygameKeyboard(load_mapping())
    try:
        device.poll(0.0)
        pg.event.post(pg.event.Event(pg.KEYDOWN, key=pg.K_UP, mod=0, unicode="", scancode=0))
        pg.event.post(pg.event.Event(pg.KEYDOWN, key=pg.K_h, mod=0, unicode="h", scancode=0))
        state = device.poll(0.0)
        assert state.axis(1) == -1.0 and state.pressed == {0} and state.button(0)
        pg.event.post(pg.event.Event(pg.KEYUP, key=pg.K_UP, mod=0, unicode="", scancode=0))
        pg.event.post(pg.event.Event(pg.KEYUP, key=pg.K_h, mod=0, unicode="h", scancode=0))
        state = device.poll(0.0)
        assert state.axis(1) == 0.0 and not state.pressed and not state.button(0)
        pg.event.post(pg.event.Event(pg.QUIT))
        assert device.poll(0.0).stop
    finally:
        device.close()


class FakeJoystick:
    def __init__(self) -> None:
        self.axes = [0.0] * 6
        self.buttons = [False] * 8

    def get_instance_id(self) -> int:
        return 7

    def get_name(self) -> str:
        return "fake pad"

    def get_numaxes(self) -> int:
        return len(self.axes)

    def get_numbuttons(self) -> int:
        return len(self.buttons)

    def get_axis(self, i: int) -> float:
        return self.axes[i]

    def get_button(self, i: int) -> bool:
        return self.buttons[i]

    def quit(self) -> None:
        pass


def test_a_pygame_joystick_reports_axes_presses_and_reads_at_rest_when_unplugged(pygame_dummy):
    from orchestrator.realtime.input import PygameJoystick

    pg = pygame_dummy
    pad = FakeJoystick()
    device = PygameJoystick(0, joystick=pad)
    assert "fake pad" in device.name
    device.poll(0.0)
    pad.axes[1] = -0.8
    pg.event.post(pg.event.Event(pg.JOYBUTTONDOWN, instance_id=7, button=2, joy=0))
    pg.event.post(pg.event.Event(pg.JOYBUTTONDOWN, instance_id=3, button=1, joy=1))  # another device
    state = device.poll(0.0)
    assert state.axis(1) == pytest.approx(-0.8) and state.pressed == {2}
    pg.event.post(pg.event.Event(pg.JOYDEVICEREMOVED, instance_id=7))
    state = device.poll(0.0)
    assert state.axes == () and state.buttons == ()  # unplugged: every input at rest


def test_example_script_file_parses(tmp_path):
    # The format in ScriptedDevice's docstring, as a user would write it.
    path = tmp_path / "lift.yaml"
    path.write_text("# a lift\n- {time: 0, axes: {3: 0.0}}\n- {time: 2, axes: {3: -1.0}}\n- {time: 6, press: [0, 2]}\n")
    assert isinstance(load_yaml(path), list)
    device = ScriptedDevice.from_file(path)
    assert device.poll(6.05).pressed == {0, 2}
    assert parse_mapping({"axes": [{"axis": 0, "input": "a.b", "scale": 1}]}).axes[0].input == "a.b"
