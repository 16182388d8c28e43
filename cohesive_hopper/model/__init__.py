"""What the world is: parameters, force laws, hopper geometry, calibrations and the paper's data.

* :mod:`~cohesive_hopper.model.checks`: one validation helper per kind of value (one message
  format);
* :mod:`~cohesive_hopper.model.params`: frozen, validated parameter dataclasses with units;
  derived values are properties; the names of the registries (integrators, solvers, wall laws);
* :mod:`~cohesive_hopper.model.presets`: named parameter sets (paper, fast, rl);
* :mod:`~cohesive_hopper.model.laws`: the force laws, each written once (contact, depletion,
  walls, closest point on a segment);
* :mod:`~cohesive_hopper.model.cohesion`: the cohesion strength F_c and the cohesive length delta;
* :mod:`~cohesive_hopper.model.geometry`: the hopper's walls as segments, closest points of wall
  objects, placement of the droplets;
* :mod:`~cohesive_hopper.model.calibrations`: the named depletion calibrations (a, kT, reading);
* :mod:`~cohesive_hopper.model.tableaux`: the explicit Runge-Kutta methods as Butcher tableaux
  (data; the engine steps with them);
* :mod:`~cohesive_hopper.model.data`: the paper's supplemental tables (CSV).

May import: NumPy, SciPy and :mod:`cohesive_hopper._version`; no other layer of the package (the
order is held by ``tests/test_architecture.py``). Names that the engine implements are listed
here as data and the engine's registries are tested against them.
"""
