"""Ladder plant emulator: beam modes, hydraulic drive, sensors and scripted lever (no CAN).
See docs/plant.md for the model and the provenance of its parameters.

Modules: ``beam`` (modal parameters of the stepped beam), ``plant`` (``Plant``: raising
axis, bending modes), ``disturbances`` (tip force, load step, telescoping), ``zoh``
(the exact discretization of the linear part), ``sensors`` (``sample``), ``lever`` (operator
profiles), ``params`` (``load_params``, ``scaled_params``), ``config`` (TOML with a
schema, ``ConfigError``). The package imports none of them itself, so that a program
pays only for the modules it uses (``ladder VERB --help`` imports no numpy).
"""
