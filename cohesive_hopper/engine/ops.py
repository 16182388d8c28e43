"""The elementwise operations the engine's shared sources are written with.

The force laws (:mod:`cohesive_hopper.model.laws`), the step's events
(:mod:`~cohesive_hopper.engine.events`), the Runge-Kutta arithmetic
(:mod:`~cohesive_hopper.engine.integrators`), the velocity solvers' vector updates
(:mod:`~cohesive_hopper.engine.velocity`) and the cell geometry of the pair lists
(:mod:`~cohesive_hopper.engine.neighbors`) are plain functions of numbers built from arithmetic,
comparisons and the operations below: NumPy's ufuncs, which take whole arrays and single numbers
alike. The NumPy reference applies each function to whole arrays at once; the compiled backend
(:mod:`cohesive_hopper.engine.backends.numba_backend`) compiles the laws and the events for
numbers, with each name below bound to a scalar function of the same value (NaN propagates as in
NumPy), and runs the Runge-Kutta stages, the solves and the cell list as loops of its own, held
to the reference by ``tests/test_numba_backend.py``.
"""

from __future__ import annotations

import numpy as np

from ..model.laws import absolute, maximum, minimum, where

__all__ = ["absolute", "floor", "isfinite", "logical_not", "maximum", "minimum", "sqrt", "where"]

logical_not = np.logical_not
isfinite = np.isfinite
sqrt = np.sqrt
floor = np.floor
