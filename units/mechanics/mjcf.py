"""MJCF (MuJoCo XML) of the crane on its ship, generated from :class:`MultibodyParams`.

Kinematic tree: world -> ship (slides x ``ship_surge``, y ``ship_sway``, z ``ship_heave``,
hinges z ``ship_yaw``, y ``ship_pitch``, x ``ship_roll``, so the ship's rotation is
Rz(yaw) Ry(pitch) Rx(roll), exact, as in :func:`units.common.crane_geometry.ship_rotation`)
-> slewing column (hinge ``slew`` about the deck normal at the crane base) -> boom (hinge
``boom``) -> jib (hinge ``jib``). Body frames put x along each link and the luffing hinges
on -y, so MuJoCo's joint angles *are* the D-H angles theta1..theta3; sites ``dh0``..``dh3``
carry the D-H frames of Fig. 3.

The payload is a separate free body. The wire and both luffing cylinders are spatial
tendons between sites, so their lengths and velocities are MuJoCo's and a force on them
acts along the line between the pins (a joint torque ``F * dl/dtheta`` by construction).
Only the payload collides (with the hull and the crane links); crane links and hull never
collide with each other (the end stops are joint limits).
"""

from __future__ import annotations

import math

from units.mechanics.params import MultibodyParams

# contype/conaffinity: payload (1, 2) against ship and crane (2, 1); ship vs crane never
_PAYLOAD_COLLISION = 'contype="1" conaffinity="2"'
_STRUCTURE_COLLISION = 'contype="2" conaffinity="1"'
_RX90 = f"{math.cos(math.pi / 4):.17g} {math.sin(math.pi / 4):.17g} 0 0"  # D-H frame in a link frame


def _f(*values: float) -> str:
    return " ".join(f"{v:.17g}" for v in values)


def _box_inertia(mass: float, a: float, b: float, c: float) -> str:
    return _f(mass * (b * b + c * c) / 12.0, mass * (a * a + c * c) / 12.0, mass * (a * a + b * b) / 12.0)


def build_mjcf(p: MultibodyParams) -> str:
    """The MuJoCo model of the crane, ship and payload as an MJCF string."""
    g = p.geometry
    h, L2, L3 = g.pedestal_height, g.boom_length, g.jib_length
    bx, by, bz = g.base_position
    deck = p.deck_height
    (bw, bd), (jw, jd) = p.boom_section, p.jib_section
    lx, ly, lz = p.load_size
    r = p.column_radius
    boom_lo, boom_hi = g.boom_range
    jib_lo, jib_hi = g.jib_range
    blx, blz = g.boom_cylinder.lower_pin
    bux, buz = g.boom_cylinder.upper_pin
    jlx, jlz = g.jib_cylinder.lower_pin
    jux, juz = g.jib_cylinder.upper_pin
    arm = _f(p.prescribed_armature)
    crane_arm = f' armature="{arm}"' if p.locked else ""
    slew_range = "" if g.slew_range is None else f' range="{_f(*g.slew_range)}"'
    contact = f'solref="{_f(p.contact_timeconst, p.contact_dampratio)}" friction="{_f(p.deck_friction)} 0.005 0.0001"'
    col_izz = 0.5 * p.column_mass * r * r
    col_ixx = p.column_mass * (3.0 * r * r + h * h) / 12.0
    stop = _f(p.end_stop_timeconst, 1.0)
    integrator = {"euler": "Euler", "rk4": "RK4"}[p.integrator]
    return f"""<mujoco model="cranesim_crane_multibody">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(p.max_step)}" gravity="0 0 {_f(-p.gravity)}" integrator="{integrator}">
    <flag energy="enable"/>
  </option>
  <visual><map znear="0.1" zfar="500"/></visual>
  <default>
    <geom contype="0" conaffinity="0" {contact}/>
    <site size="0.15"/>
  </default>
  <worldbody>
    <body name="ship">
      <joint name="ship_surge" type="slide" axis="1 0 0" armature="{arm}"/>
      <joint name="ship_sway" type="slide" axis="0 1 0" armature="{arm}"/>
      <joint name="ship_heave" type="slide" axis="0 0 1" armature="{arm}"/>
      <joint name="ship_yaw" type="hinge" axis="0 0 1" armature="{arm}"/>
      <joint name="ship_pitch" type="hinge" axis="0 1 0" armature="{arm}"/>
      <joint name="ship_roll" type="hinge" axis="1 0 0" armature="{arm}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
      <geom name="hull" type="box" {_STRUCTURE_COLLISION} rgba="0.35 0.4 0.5 1"
            pos="0 0 {_f(deck - p.hull_depth / 2)}" size="{_f(p.hull_length / 2, p.hull_beam / 2, p.hull_depth / 2)}"/>
      <geom name="pedestal" type="cylinder" {_STRUCTURE_COLLISION} rgba="0.9 0.75 0.1 1"
            pos="{_f(bx, by, bz + 0.25 * h)}" size="{_f(0.9 * r, 0.25 * h)}"/>
      <site name="crane_base" pos="{_f(bx, by, bz)}"/>
      <site name="dh0" pos="{_f(bx, by, bz)}"/>
      <body name="column" pos="{_f(bx, by, bz)}">
        <joint name="slew" type="hinge" axis="0 0 1" damping="{_f(p.slew_damping)}"{slew_range}{crane_arm}/>
        <inertial pos="0 0 {_f(0.5 * h)}" mass="{_f(p.column_mass)}" diaginertia="{_f(col_ixx, col_ixx, col_izz)}"/>
        <geom name="column" type="cylinder" {_STRUCTURE_COLLISION} rgba="0.95 0.8 0.1 1"
              pos="0 0 {_f(0.75 * h)}" size="{_f(r, 0.25 * h)}"/>
        <site name="dh1" pos="0 0 {_f(h)}" quat="{_RX90}"/>
        <site name="boom_cyl_lower" pos="{_f(blx, 0, h + blz)}"/>
        <body name="boom" pos="0 0 {_f(h)}">
          <joint name="boom" type="hinge" axis="0 -1 0" range="{_f(boom_lo, boom_hi)}" solreflimit="{stop}"
                 damping="{_f(p.boom_damping)}"{crane_arm}/>
          <inertial pos="{_f(L2 / 2)} 0 0" mass="{_f(p.boom_mass)}"
                    diaginertia="{_box_inertia(p.boom_mass, L2, bw, bd)}"/>
          <geom name="boom" type="box" {_STRUCTURE_COLLISION} rgba="0.95 0.8 0.1 1"
                pos="{_f(L2 / 2)} 0 0" size="{_f(L2 / 2, bw / 2, bd / 2)}"/>
          <site name="boom_cyl_upper" pos="{_f(bux, 0, buz)}"/>
          <site name="jib_cyl_lower" pos="{_f(jlx, 0, jlz)}"/>
          <site name="dh2" pos="{_f(L2)} 0 0" quat="{_RX90}"/>
          <body name="jib" pos="{_f(L2)} 0 0">
            <joint name="jib" type="hinge" axis="0 -1 0" range="{_f(jib_lo, jib_hi)}" solreflimit="{stop}"
                   damping="{_f(p.jib_damping)}"{crane_arm}/>
            <inertial pos="{_f(L3 / 2)} 0 0" mass="{_f(p.jib_mass)}"
                      diaginertia="{_box_inertia(p.jib_mass, L3, jw, jd)}"/>
            <geom name="jib" type="box" {_STRUCTURE_COLLISION} rgba="0.95 0.8 0.1 1"
                  pos="{_f(L3 / 2)} 0 0" size="{_f(L3 / 2, jw / 2, jd / 2)}"/>
            <site name="jib_cyl_upper" pos="{_f(jux, 0, juz)}"/>
            <site name="tip" pos="{_f(L3)} 0 0"/>
            <site name="dh3" pos="{_f(L3)} 0 0" quat="{_RX90}"/>
          </body>
        </body>
      </body>
    </body>
    <body name="load" pos="0 0 0">
      <freejoint name="load"/>
      <inertial pos="0 0 0" mass="{_f(p.load_mass)}" diaginertia="{_box_inertia(p.load_mass, lx, ly, lz)}"/>
      <geom name="load" type="box" {_PAYLOAD_COLLISION} rgba="0.85 0.3 0.2 1" size="{_f(lx / 2, ly / 2, lz / 2)}"/>
      <site name="hook" pos="0 0 {_f(p.hook_height)}"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="boom_cyl" width="0.12" rgba="0.6 0.6 0.65 1">
      <site site="boom_cyl_lower"/><site site="boom_cyl_upper"/>
    </spatial>
    <spatial name="jib_cyl" width="0.1" rgba="0.6 0.6 0.65 1">
      <site site="jib_cyl_lower"/><site site="jib_cyl_upper"/>
    </spatial>
    <spatial name="wire" width="0.024" rgba="0.1 0.1 0.1 1"><site site="tip"/><site site="hook"/></spatial>
  </tendon>
  <actuator>
    <motor name="slew" joint="slew" gear="1"/>
    <motor name="boom_cyl" tendon="boom_cyl" gear="1"/>
    <motor name="jib_cyl" tendon="jib_cyl" gear="1"/>
    <general name="wire" tendon="wire" gainprm="0" biastype="affine" biasprm="0 0 0"
             forcelimited="true" forcerange="-1e15 0"/>
  </actuator>
  <sensor>
    <jointpos name="slew_angle" joint="slew"/><jointpos name="boom_angle" joint="boom"/>
    <jointpos name="jib_angle" joint="jib"/><jointvel name="slew_rate" joint="slew"/>
    <jointvel name="boom_rate" joint="boom"/><jointvel name="jib_rate" joint="jib"/>
    <tendonpos name="boom_cyl_length" tendon="boom_cyl"/><tendonvel name="boom_cyl_velocity" tendon="boom_cyl"/>
    <tendonpos name="jib_cyl_length" tendon="jib_cyl"/><tendonvel name="jib_cyl_velocity" tendon="jib_cyl"/>
    <tendonpos name="wire_length" tendon="wire"/><tendonvel name="wire_velocity" tendon="wire"/>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
    <framelinvel name="tip_vel" objtype="site" objname="tip"/>
    <framepos name="hook_pos" objtype="site" objname="hook"/>
    <framepos name="base_pos" objtype="site" objname="crane_base"/>
    <framepos name="load_pos" objtype="body" objname="load"/><framequat name="load_quat" objtype="body" objname="load"/>
    <framelinvel name="load_vel" objtype="body" objname="load"/>
  </sensor>
</mujoco>
"""
