"""Why the deck is driven through kinematic joints, not a mocap body and a weld (issue 5).

Run: ``python benchmarks/mechanics_deck.py [--seconds 20]``

A 10 t payload hangs on 10 m of wire (EA 1.1e8 N, tension only) from a point 30 m above
a ship under a 1 m / 10 s heave, at a 1 ms step, both ways:

* ``mocap + weld``: a heavy free ship body (5000 t) welded to a mocap body with a stiff
  weld (solref 0.005), the mocap moved to the prescribed heave each step;
* ``joints``: the ship on slide/hinge joints with a 1e12 armature, positions and velocities
  overwritten each step and the prescribed acceleration applied as armature * a minus the
  reaction of the previous step (what ``units.mechanics.model`` does).

Prints the ship's largest deviation from the prescribed heave (after the step, before the
next overwrite), the largest deviation of the tension from m (g + a_heave), and the cost.
MuJoCo's weld is a soft constraint: its spring-damper lets the heavy ship lag and ring,
and the ringing reaches the payload through the wire. The joints' remaining 0.08 % is
physics, not error: the bounce that the heave's start-up jerk excites (j / w_bounce / g).
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco

A, T = 1.0, 10.0
W = 2 * math.pi / T
MASS, LENGTH, EA = 1.0e4, 10.0, 1.1e8
K = EA / LENGTH
G = 9.81


def heave(t: float) -> tuple[float, float, float]:
    return A * math.sin(W * t), A * W * math.cos(W * t), -A * W * W * math.sin(W * t)


_PAYLOAD = f"""
<body name="load" pos="0 0 {30 - LENGTH - MASS * G / K}"><freejoint/>
  <geom type="sphere" size="0.5" mass="{MASS}" contype="0" conaffinity="0"/><site name="hook"/></body>"""
_WIRE = f"""<tendon><spatial name="wire"><site site="tip"/><site site="hook"/></spatial></tendon>
<actuator><general name="wire" tendon="wire" biastype="affine" gainprm="0" biasprm="{K * LENGTH} {-K} 0"
  forcelimited="true" forcerange="-1e15 0"/></actuator>"""
MOCAP = f"""<mujoco><option timestep="0.001"/><worldbody><body name="mocap" mocap="true"/>
<body name="ship"><freejoint/><geom type="box" size="40 10 5" mass="5e6" contype="0" conaffinity="0"/>
<site name="tip" pos="0 0 30"/></body>{_PAYLOAD}</worldbody>
<equality><weld body1="mocap" body2="ship" solref="0.005 1"/></equality>{_WIRE}</mujoco>"""
JOINTS = f"""<mujoco><option timestep="0.001"/><worldbody>
<body name="ship"><joint type="slide" axis="0 0 1" armature="1e12"/><joint axis="0 1 0" armature="1e12"/>
<joint axis="1 0 0" armature="1e12"/><geom type="box" size="40 10 5" mass="1" contype="0" conaffinity="0"/>
<site name="tip" pos="0 0 30"/></body>{_PAYLOAD}</worldbody>{_WIRE}</mujoco>"""


def run(kind: str, seconds: float) -> tuple[float, float, float]:
    m = mujoco.MjModel.from_xml_string(MOCAP if kind == "mocap + weld" else JOINTS)
    d = mujoco.MjData(m)
    z, v, _ = heave(0.0)
    ship_z = 2 if kind == "mocap + weld" else 0  # qpos index of the ship's height
    load_vz = 8 if kind == "mocap + weld" else 5  # qvel index of the payload's vertical speed
    d.qvel[ship_z] = v
    d.qvel[load_vz] = v  # the payload starts moving with the ship: no start-up bounce
    mujoco.mj_forward(m, d)
    residual = 0.0
    worst_z = worst_t = 0.0
    steps = int(round(seconds / m.opt.timestep))
    t0 = time.perf_counter()
    for _ in range(steps):
        t = d.time
        z, v, a = heave(t)
        if kind == "mocap + weld":
            d.mocap_pos[0] = (0.0, 0.0, z)
        else:
            d.qpos[0], d.qvel[0] = z, v
            d.qfrc_applied[0] = 1e12 * a - residual
        mujoco.mj_step(m, d)
        if kind != "mocap + weld":
            residual = 1e12 * d.qacc[0] - d.qfrc_applied[0]
        worst_z = max(worst_z, abs(d.qpos[ship_z] - heave(d.time)[0]))
        worst_t = max(worst_t, abs(-d.actuator_force[0] - MASS * (G + a)) / (MASS * G))
    cost = (time.perf_counter() - t0) / steps * 1e6
    return worst_z, worst_t, cost


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    print(f"1 m / {T:g} s heave, 10 t on 10 m of wire, 1 ms steps, {args.seconds:g} s")
    for kind in ("mocap + weld", "joints"):
        dz, dt, cost = run(kind, args.seconds)
        print(f"  {kind:<13} deck error {dz:9.2e} m   tension - m(g+a) {100 * dt:8.3f} % of mg   "
              f"{cost:5.2f} us/step")


if __name__ == "__main__":
    main()
