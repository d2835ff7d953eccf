"""What a 3-D replay needs to draw the crane: shapes once, body poses per recorded step.

The replay reads a results file, not MuJoCo's memory, so :func:`body_poses` rebuilds every
body's world pose from recorded signals alone (ship heave/roll/pitch, the three joint
angles, the payload's position and orientation outputs), with the same geometry the MJCF
was generated from; :func:`shapes` lists the geoms to draw in their bodies' frames. The
wire is the segment from the jib tip (``tip.x/y/z``) to the hook (the payload pose
applied to ``(0, 0, hook_height)``).
"""

from __future__ import annotations

import math

import numpy as np

from units.common.crane_geometry import ship_rotation
from units.mechanics.model import CraneMultibodyModel, GeomShape
from units.mechanics.params import MultibodyParams

Pose = tuple[np.ndarray, np.ndarray]  # position (3,), rotation matrix (3, 3)


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _r_minus_y(a: float) -> np.ndarray:
    # rotation about -y: the luffing hinges, positive lifts the link's x axis towards +z
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def quat_to_matrix(q: tuple[float, float, float, float] | np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def body_poses(params: MultibodyParams, heave: float, roll: float, pitch: float,
               slew: float, boom: float, jib: float,
               load_pos: tuple[float, float, float], load_quat: tuple[float, float, float, float],
               surge: float = 0.0, sway: float = 0.0, yaw: float = 0.0) -> dict[str, Pose]:
    """World pose of each body (ship, column, boom, jib, load) from recorded signals."""
    g = params.geometry
    r_ship = ship_rotation(roll, pitch, yaw)
    p_ship = np.array([surge, sway, heave])
    r_col = r_ship @ _rz(slew)
    p_col = p_ship + r_ship @ np.asarray(g.base_position, dtype=float)
    r_boom = r_col @ _r_minus_y(boom)
    p_boom = p_col + r_col @ np.array([0.0, 0.0, g.pedestal_height])
    r_jib = r_boom @ _r_minus_y(jib)
    p_jib = p_boom + r_boom @ np.array([g.boom_length, 0.0, 0.0])
    return {"ship": (p_ship, r_ship), "column": (p_col, r_col), "boom": (p_boom, r_boom),
            "jib": (p_jib, r_jib), "load": (np.asarray(load_pos, dtype=float), quat_to_matrix(load_quat))}


def hook_position(params: MultibodyParams, load_pos: tuple[float, float, float],
                  load_quat: tuple[float, float, float, float]) -> np.ndarray:
    """World position of the wire's lower end."""
    return np.asarray(load_pos, dtype=float) + quat_to_matrix(load_quat) @ np.array([0.0, 0.0, params.hook_height])


def shapes(params: MultibodyParams) -> list[GeomShape]:
    """Every geom to draw, in its body's frame (MuJoCo half-sizes)."""
    return CraneMultibodyModel(params).shapes()
