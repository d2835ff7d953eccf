# cranesim operator mapping: device axes and buttons -> operator inputs of the system.
#
# The shipped default, for a gamepad in SDL2's usual layout (Xbox-style pads on Linux:
# axes 0 left stick x, 1 left stick y, 2 left trigger, 3 right stick x, 4 right stick y,
# 5 right trigger; buttons 0 A, 1 B, 2 X, 3 Y, 4 LB, 5 RB, 6 Back, 7 Start). It carries the
# signals of the paper's Fig. 5 joystick: the jib tip velocity in x, y and z, the winch
# speed, and buttons for the heave compensation mode and anti-sway. Another device: copy
# this file, change the indices (`python -m orchestrator.realtime.input --list` prints
# what a connected device reports as you move it) and pass it with --mapping FILE.
#
# axes: each entry maps one device axis (its value -1..1; SDL reports stick "up" as -1)
#   axis      device axis index
#   input     instance.variable of an input of the system
#   scale     input value at full deflection (sign included); e.g. m/s
#   deadzone  |value| below this is 0; above it the range is stretched back to 0..1 (default 0.1;
#             not applied to the keyboard devices, whose levers sit exactly where the keys put them)
#   Several entries on one input add up (and momentary buttons on it add their value).
# buttons: each entry maps one device button
#   button    device button index
#   input     instance.variable (not needed with action: stop)
#   mode      toggle: a press sets `value`, or `rest` if the input already has `value`
#             set: a press sets `value`
#             momentary: `value` while held, `rest` when released
#   value     value to set (numbers, or true/false for Boolean inputs)
#   rest      value when toggled off or released (default 0)
#   action    stop: a press ends the run (as Ctrl-C does, results kept)
# An input fed by axes is the operator's from the first poll on (0 at rest); an input fed
# only by toggle/set buttons keeps whatever the system or scenario gives it until the first press.
#
# keyboard: the keyboard devices emulate the same axes and buttons
#   axes      axis index: [key for -1, key for +1]   (pygame key names: up, down, left,
#             right, page up, page down, space, escape, a..z, 0..9, ...)
#   buttons   button index: key
#   In the pygame window a held key is a full deflection; in a terminal (no key releases)
#   each press moves the axis by `terminal_step` and stays there, `stop_key` zeroes all axes.
#
# poll_interval: seconds of simulated time between device polls (default 0.01, the
#   controller's sample time; in real time that is the wall-clock polling period times rtf).

poll_interval: 0.01

axes:
  - {axis: 1, input: control.cmd.vx, scale: -0.5, deadzone: 0.1}           # left stick forward: tip forward (+x)
  - {axis: 0, input: control.cmd.vy, scale: -0.5, deadzone: 0.1}           # left stick right: tip to starboard (-y)
  - {axis: 4, input: control.cmd.vz, scale: -0.3, deadzone: 0.1}           # right stick forward: tip up (+z)
  - {axis: 3, input: control.cmd.winch_speed, scale: 0.5, deadzone: 0.15}  # right stick right: pay out (lower)

buttons:
  - {button: 0, input: control.mode.ahc, mode: toggle, value: 2, rest: 0}   # A: heave compensation by winch
  - {button: 1, input: control.mode.ahc, mode: toggle, value: 1, rest: 0}   # B: heave compensation by crane
  - {button: 2, input: control.mode.antisway, mode: toggle, value: true, rest: false}  # X: anti-sway
  - {button: 6, action: stop}                                              # Back: end the run

keyboard:
  axes:
    1: [up, down]            # arrows: tip forward / back
    0: [left, right]         # arrows: tip to port / starboard
    4: [page up, page down]  # tip up / down
    3: [w, s]                # winch: w haul in, s pay out
  buttons:
    0: h                     # heave compensation by winch
    1: c                     # heave compensation by crane
    2: a                     # anti-sway
    6: escape                # end the run
  terminal_step: 0.25
  stop_key: space
