"""CraneMultibody: the knuckle-boom crane, wire and payload on the moving deck (MuJoCo).

* :mod:`units.mechanics.params`: static parameters (MuJoCo's MjModel side);
* :mod:`units.mechanics.mjcf`: the MJCF generated from them and the shared crane geometry;
* :mod:`units.mechanics.model`: the plain-Python model (state, step, outputs, FMU state);
* :mod:`units.mechanics.statics`: static cylinder forces by virtual work;
* :mod:`units.mechanics.holding`: closed-valve actuators that hold the crane still;
* :mod:`units.mechanics.drawing`: shapes and body poses for a 3-D replay;
* :mod:`units.mechanics.verification`: the experiments the physics tests check;
* ``cranesim_crane_multibody.py``: the FMU slave (class ``CraneMultibody``).
"""
