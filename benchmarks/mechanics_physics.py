"""Every physics figure of the CraneMultibody checks, measured against its analytic value.

Run: ``python benchmarks/mechanics_physics.py`` (about 10 s)

The experiments are ``units.mechanics.verification``'s, the ones the tests assert on
(``tests/test_mechanics_dynamics.py``); this prints the measured numbers and errors.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from units.mechanics import verification as v
from units.mechanics.model import CraneMultibodyModel
from units.mechanics.params import MultibodyParams

P = MultibodyParams()


def line(label: str, measured: float, expected: float, unit: str) -> None:
    error = 100 * (measured / expected - 1)
    print(f"  {label:<44} {measured:14.6g} {unit:<5} analytic {expected:14.6g}  error {error:+.4f} %")


def main() -> None:
    print("pendulum, 20 m wire, 0.02 rad, rigid crane (2 pi sqrt(L/g), L tip to centre of mass):")
    for sway, plane in (((0.02, 0.0), "x-z"), ((0.0, 0.02), "y-z")):
        r = v.pendulum(P, 20.0, sway)
        line(f"period, {plane} plane", r["period"], 2 * math.pi * math.sqrt(r["length"] / r["gravity"]), "s")

    print("vertical bounce, 20 m wire (sqrt(k/m) / 2 pi):")
    r = v.bounce(replace(P, wire_damping_ratio=0.0), 20.0)
    line("frequency, undamped", r["frequency"], math.sqrt(P.wire_stiffness(r["length"]) / P.load_mass) / (2 * math.pi),
         "Hz")
    xi = P.wire_damping_ratio
    r = v.bounce(P, 20.0)
    line(f"decay per cycle, xi = {xi:g}", r["decay_per_cycle"], math.exp(-2 * math.pi * xi / math.sqrt(1 - xi * xi)),
         "")

    print("submerged payload, 35 m wire (added mass Ca rho V, buoyancy rho g V):")
    r = v.bounce(P, 35.0, duration=12.0)
    added = P.added_mass_coefficient * P.water_density * P.load_volume
    xi_w = xi * math.sqrt(P.load_mass / (P.load_mass + added))
    line("bounce frequency", r["frequency"],
         math.sqrt(P.wire_stiffness(r["length"]) / (P.load_mass + added) * (1 - xi_w**2)) / (2 * math.pi), "Hz")
    line("mean tension over 12 s", r["mean_tension"], (P.load_mass - P.water_density * P.load_volume) * P.gravity,
         "N")

    print("fixed base, no damping, 60 s (free slew, oil-spring cylinders, 3-D swing and bounce):")
    r = v.energy(P, 60.0)
    print(f"  largest |E - E0|  {r['max_drift']:.4g} J = {r['max_drift'] / abs(r['initial']):.3g} of E0 "
          f"({r['initial']:.4g} J, gravity zero at the waterline) = {r['max_drift'] / r['max_kinetic']:.3g} of the "
          f"largest kinetic energy ({r['max_kinetic']:.4g} J); slew travel {r['slew_travel']:.3f} rad")

    print("1 m / 10 s heave, uncompensated payload on 20 m of wire:")
    r = v.heave_transfer(P, locked=True)
    print(f"  deck amplitude {r['base_amplitude']:.9f} m")
    line("payload amplitude, rigid crane (vs 1 m)", r["load_amplitude"], 1.0, "m")
    line("payload amplitude (vs 1 / (1 - (w/w_b)^2))", r["load_amplitude"],
         1.0 / (1.0 - (r["omega"] / r["bounce_omega"]) ** 2), "m")
    r = v.heave_transfer(P, locked=False)
    line("payload amplitude, crane on 1e8 N/m oil springs", r["load_amplitude"], 1.0, "m")

    print("static cylinder forces, 20 m wire, crane held by stiff closed valves, no preload:")
    model = CraneMultibodyModel(P)
    model.inputs.wire_length = 20.0
    model.reset(*v.OVER_SIDE)
    hold = v.hold_at(model, preload=False)
    forces: list[tuple[float, float]] = []

    def record(m: CraneMultibodyModel) -> float:
        forces.append(hold.efforts(m.outputs)[1:])
        return 0.0

    rec = v.simulate(model, 20.0, hold=hold, record=("boom_angle", "jib_angle"), extra=record)
    last = rec["time"] > 19.0
    fb, fj = np.mean(np.array(forces)[last], axis=0)
    t2, t3 = float(np.mean(rec["boom_angle"][last])), float(np.mean(rec["jib_angle"][last]))
    g, L2, L3 = P.gravity, P.geometry.boom_length, P.geometry.jib_length
    c2, c23 = math.cos(t2), math.cos(t2 + t3)
    tau2 = g * (P.boom_mass * L2 / 2 * c2 + P.jib_mass * (L2 * c2 + L3 / 2 * c23) + P.load_mass * (L2 * c2 + L3 * c23))
    tau3 = g * (P.jib_mass * L3 / 2 * c23 + P.load_mass * L3 * c23)
    line("boom cylinder force (virtual work)", fb, tau2 / P.geometry.boom_cylinder_dl_dtheta(t2), "N")
    line("jib cylinder force (virtual work)", fj, tau3 / P.geometry.jib_cylinder_dl_dtheta(t3), "N")

    print("landing on the deck at 0.5 m/s, 1 m more paid out, 5 s to settle:")
    r = v.landing(P)
    print(f"  contact {r['contact']} ({r['contacts']} points), tension {r['tension']:g} N, slack {r['slack']:.3f} m, "
          f"speed {r['speed']:.2e} m/s, penetration {1000 * r['penetration']:.4f} mm")


if __name__ == "__main__":
    main()
