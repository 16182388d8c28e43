"""How it moves: the batched state, the engine's pieces, the backends and the trial runner.

* :mod:`~cohesive_hopper.engine.state`: :class:`State` ``[k, n, ...]``, :class:`TrialResult`,
  the initial state, removal of droplets that left;
* :mod:`~cohesive_hopper.engine.neighbors`: batched cell-list Verlet pairs and their O(N^2) twin;
* :mod:`~cohesive_hopper.engine.forces`: the laws' energies and the laws lifted over a pair list;
* :mod:`~cohesive_hopper.engine.velocity`: the overdamped velocity solvers, built by name;
* :mod:`~cohesive_hopper.engine.integrators`: stepping with the tableaux of
  :mod:`cohesive_hopper.model.tableaux` (fixed steps, embedded pairs with error control);
* :mod:`~cohesive_hopper.engine.protocol`: the trial protocol (open, clog, empty, timeout, result);
* :mod:`~cohesive_hopper.engine.linear_stability`, :mod:`~cohesive_hopper.engine.diagnostics`,
  :mod:`~cohesive_hopper.engine.stability`: linearised step matrices and theory limits, the
  numerical-health checks (:class:`NumericalInstabilityError`), measured stability limits;
* :mod:`~cohesive_hopper.engine.backends`: the backend registry and the numpy (reference), numba
  and pymunk engines behind one contract;
* :mod:`~cohesive_hopper.engine.runner`: ``run_trials`` / ``run_batch`` / ``trial_seed``, the
  protocol on any backend;
* :mod:`~cohesive_hopper.engine.packings`: settled packings made once per scene, drawn by seed.

May import: :mod:`cohesive_hopper.model` and :mod:`cohesive_hopper._version` (numba and pymunk
only in their backends, lazily); never analysis, campaigns, render, interactive or the command
line (``tests/test_architecture.py``).
"""
