"""Crane and winch actuators: CraneHydraulics and WinchHydraulics (bond graphs), IdealActuators.

Efforts out, flows in (docs/architecture.md#power-bonds): every actuator unit takes the demanded and the
measured velocities and gives forces and torques back, so a system file swaps the ideal
actuators for the hydraulic pair without touching anything else.
"""
