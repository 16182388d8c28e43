"""Engine backends with the signatures of :class:`cohesive_hopper.engine.Simulator`.

Backends are found by name through :func:`cohesive_hopper.engine.make_simulator`; each optional
backend imports its dependency lazily and fails with an install hint when it is missing.
"""
