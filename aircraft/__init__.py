"""The JSBSim airframes (``NAME/NAME.xml``, ``NAME/Engines/``) and the shared systems (``systems/``).

Not code: this file makes the directory the package ``flight_sim.aircraft`` of an installed
wheel (pyproject.toml maps it there), so that :mod:`importlib.resources` finds the models
(flight_sim.jsbsim_boundary.MODELS_ROOT).
"""
