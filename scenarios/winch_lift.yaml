name: winch_lift
description: >
  The paper's Fig. 11(b) on the winch hydraulics: a test lift at 110 % of the 50 t SWL (the
  overload test offshore cranes are certified with) on a locked crane. The winch winds in
  from 12 s; the motor pressure rises until the winch pump reaches its 350 bar maximum and
  the line speed is what the pump's pressure limit leaves; from 64 s the winch winds out
  and the load goes down to the deck.
system: systems/hydraulic/SystemStructure.ssd
stop_time: 90
parameters:
  crane.crane.locked: true   # the crane structure holds still: this scenario is about the winch
  crane.load.mass: 55000
  winch.wire.length0: 12.0
operator:
  control.cmd.winch_speed: [[0, 0], [12, 0], [13, -1.0], [30, -1.0], [31, 0], [64, 0], [65, 1.0], [80, 1.0], [81, 0]]
outputs:
  interval: 0.02
kpis:
  window: [0, 90]
assert:
  - peak_pressure_bar > 340            # the pump reaches its maximum while winding in
  - peak_pressure_bar < 357            # and no pressure exceeds 350 bar + 2 %
