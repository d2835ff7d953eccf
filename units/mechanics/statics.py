"""Static efforts that hold the crane against gravity, by virtual work.

A joint torque ``tau_i = sum_k m_k g . dp_k/dtheta_i + W . dp_tip/dtheta_i`` (link centres of
mass p_k, hook load W hanging from the tip) balances gravity; a cylinder delivers it with
``F = tau / (dl/dtheta)``. Used as the preload of :class:`HoldingActuators` and by anyone
who needs the forces a crane attitude takes (hydraulic sizing, controller feed-forward).
"""

from __future__ import annotations

import numpy as np

from units.common.crane_geometry import arm_jacobian_rows, ship_rotation
from units.mechanics.params import MultibodyParams


def _point_jacobian(theta: tuple[float, float, float], a2: float, a3: float) -> np.ndarray:
    """d/dtheta of the point at a2 along the boom then a3 along the jib (frame 0): eq. (1)."""
    return np.array(arm_jacobian_rows(*theta, a2, a3))


def static_joint_torques(params: MultibodyParams, theta: tuple[float, float, float], hook_load: float,
                         roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Joint torques (N.m) that hold the crane still: slew, boom, jib.

    ``hook_load`` is the wire tension (N) pulling straight down at the tip; ``roll`` and
    ``pitch`` tilt gravity in the crane base frame.
    """
    g = params.geometry
    theta = tuple(float(t) for t in theta)
    down = ship_rotation(roll, pitch).T @ np.array([0.0, 0.0, -1.0])  # world down in frame 0
    L2, L3 = g.boom_length, g.jib_length
    weight = (params.gravity * params.boom_mass * _point_jacobian(theta, 0.5 * L2, 0.0)
              + params.gravity * params.jib_mass * _point_jacobian(theta, L2, 0.5 * L3)
              + hook_load * _point_jacobian(theta, L2, L3))
    return -(weight.T @ down)


def static_cylinder_forces(params: MultibodyParams, theta: tuple[float, float, float], hook_load: float,
                           roll: float = 0.0, pitch: float = 0.0) -> tuple[float, float, float]:
    """(slew torque N.m, boom cylinder force N, jib cylinder force N) holding the crane still."""
    tau = static_joint_torques(params, theta, hook_load, roll, pitch)
    g = params.geometry
    return (float(tau[0]), float(tau[1]) / g.boom_cylinder_dl_dtheta(float(theta[1])),
            float(tau[2]) / g.jib_cylinder_dl_dtheta(float(theta[2])))
