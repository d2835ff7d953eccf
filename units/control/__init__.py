"""CraneController: tip-velocity control, heave compensation by crane or winch, anti-sway.

``kinematics`` inverts the shared crane geometry (the paper's eqs. 1-4), ``model`` is the
sampled controller of the paper's section 3.1 (plain Python), and
``cranesim_crane_controller`` is its FMU slave.
"""
