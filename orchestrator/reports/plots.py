"""PNG plots of a run, the figures a crane engineer looks at (the paper's Figs. 10-12)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

G = 9.81


def _series(arrays: dict[str, np.ndarray], suffix: str) -> list[str]:
    return sorted(k for k in arrays if k.endswith("." + suffix))


# What a signal is, in the words of the plots' legends; the instance follows in brackets when a
# system has more than one unit giving it (e.g. two pumps).
_FRIENDLY = {
    "boom_cyl.force": "boom cylinder", "jib_cyl.force": "jib cylinder", "slew.torque": "slew drive",
    "motor.torque": "winch motor", "sway.x": "sway in the ship's x-z plane", "sway.y": "sway in the ship's y-z plane",
    "wire.tension": "wire tension", "boom_cyl.p_a": "boom cylinder, piston side",
    "boom_cyl.p_b": "boom cylinder, rod side", "jib_cyl.p_a": "jib cylinder, piston side",
    "jib_cyl.p_b": "jib cylinder, rod side", "slew.p_a": "slew motor, line A",
    "slew.p_b": "slew motor, line B", "motor.p_a": "winch motor, line A", "motor.p_b": "winch motor, line B",
    "pump.pressure": "pump",
}


def friendly(key: str, keys: list[str]) -> str:
    """``hydraulics.boom_cyl.force`` -> ``boom cylinder`` (``boom cylinder (hydraulics)`` when the
    same signal comes from several instances in ``keys``)."""
    instance, _, variable = key.partition(".")
    name = _FRIENDLY.get(variable, variable)
    if sum(1 for k in keys if k.partition(".")[2] == variable) > 1:
        name += f" ({instance})"
    return name


def make_plots(arrays: dict[str, np.ndarray], out_dir: Path, title: str = "") -> list[Path]:
    """Write every plot the recorded signals allow; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = arrays.get("time")
    if t is None or len(t) < 2:
        return []
    out_dir = Path(out_dir)
    written: list[Path] = []

    def save(fig, name: str, heading: str) -> None:
        fig.suptitle(f"{title}: {heading}" if title else heading)
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    positions = [(s, lbl) for s, lbl in (("tip.z", "crane tip z"), ("load.z", "payload z"), ("base.z", "crane base z"))
                 if _series(arrays, s)]
    if positions:
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for suffix, label in positions:
            for key in _series(arrays, suffix):
                axes[0].plot(t, arrays[key], label=label)
        for suffix, label in (("tip.y", "crane tip y"), ("load.y", "payload y")):
            for key in _series(arrays, suffix):
                axes[1].plot(t, arrays[key], label=label)
        axes[0].set_ylabel("height [m]")
        axes[1].set_ylabel("transverse y [m]")
        axes[1].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize=8)
        save(fig, "positions.png", "Crane tip and payload position (cf. paper Fig. 10)")

    sway = _series(arrays, "sway.x") + _series(arrays, "sway.y")
    if sway:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for key in sway:
            ax.plot(t, np.degrees(arrays[key]), label=friendly(key, sway))
        # the band the sway settle time (KPI sway_settle_time_s) waits for the sway to stay within
        ax.axhline(1.0, color="grey", lw=0.8, ls="--", label="\u00b11\u00b0: settled (sway_settle_time_s)")
        ax.axhline(-1.0, color="grey", lw=0.8, ls="--")
        ax.set_ylabel("sway [deg]")
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "sway.png", "Payload sway")

    tension = _series(arrays, "wire.tension")
    if tension:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        for key in tension:
            ax.plot(t, arrays[key] / 1000, label=friendly(key, tension))
        ax.set_ylabel("wire tension [kN]")  # kN as on the replay and live pages
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "tension.png", "Wire tension")

    pressures = sorted(k for k in arrays if k.endswith((".p_a", ".p_b", ".pump.pressure")))
    if pressures:
        # A motor's torque follows its pressure difference, which the paper's Fig. 11(b) plots
        # for the winch: one panel of those below the absolute line pressures.
        motors = [k[:-len(".p_a")] for k in pressures
                  if k.endswith(".motor.p_a") or k.endswith(".slew.p_a") if f"{k[:-len('.p_a')]}.p_b" in arrays]
        fig, axes = plt.subplots(2 if motors else 1, 1, figsize=(9, 6.5 if motors else 4), sharex=True,
                                 squeeze=False)
        ax = axes[0][0]
        for key in pressures:
            ax.plot(t, arrays[key] / 1e5, label=friendly(key, pressures))
        ax.axhline(350, color="red", lw=0.8, ls="--", label="350 bar limit")
        ax.set_ylabel("pressure [bar]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        if motors:
            below = axes[1][0]
            for motor in motors:
                name = friendly(f"{motor}.p_a", pressures).replace(", line A", "")
                below.plot(t, (arrays[f"{motor}.p_a"] - arrays[f"{motor}.p_b"]) / 1e5, label=f"{name}: p_a - p_b")
            below.set_ylabel("pressure difference [bar]")
            below.grid(True, alpha=0.3)
            below.legend(fontsize=7)
        axes[-1][0].set_xlabel("time [s]")
        save(fig, "pressures.png", "Hydraulic pressures (cf. paper Fig. 11)")

    forces = _series(arrays, "boom_cyl.force") + _series(arrays, "jib_cyl.force")
    torques = _series(arrays, "slew.torque") + _series(arrays, "motor.torque")
    if forces or torques:
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for key in forces:
            axes[0].plot(t, arrays[key] / 1000, label=friendly(key, forces))
        for key in torques:
            axes[1].plot(t, arrays[key] / 1000, label=friendly(key, torques))
        axes[0].set_ylabel("cylinder force [kN]")
        axes[1].set_ylabel("torque [kN m]")
        axes[1].set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        save(fig, "forces.png", "Cylinder forces and motor torque (cf. paper Fig. 12)")
    return written
