"""The compiled backend: the reference engine's whole step loop in numba, parallel over trials.

:class:`NumbaSimulator` has the contract of every backend (same :class:`~cohesive_hopper.State`
in and out, same protocol); it runs the same model with the same code for the physics: the force
laws are the functions of :mod:`cohesive_hopper.model.laws` compiled as they are, the tableau's
padded coefficient arrays and step-control constants come from
:mod:`cohesive_hopper.model.tableaux`, and the choices (wall law, wall attraction, solver, sweeps)
are resolved once when the simulator is built into the kernel's :data:`~.records.Spec`. One call
integrates every trial of the batch, the trials in parallel (``numba.prange``); each trial has its
own Verlet list (cutoff = interaction range + skin, rebuilt when a droplet has moved more than
skin / 2; built by a cell list, so a 20,000-droplet silo costs O(N) per rebuild), and is
integrated exactly as if it were alone, so the results are bit for bit the same on any number of
threads and in any batch.

Agreement with the reference. Every sum is taken in the reference's order: pair forces accumulated
in the (i, j)-sorted pair order exactly as :func:`numpy.bincount` does (the cell list emits the
pairs of each droplet sorted; each droplet's i-side sum runs over one block of pairs and is kept in
registers), the viscous neighbour sums over the same pairs in the same order (each droplet's i-side
and j-side sums apart, then added), the three wall objects summed left to right, the
conjugate-gradient dot products sequentially. Pairs beyond the interaction range contribute an
exact zero, so a per-trial list that differs from the reference's batch list by such pairs gives
the same sums. Short trajectories therefore agree with the reference to rounding (tested to 1e-9
relative over 100 steps for every integrator and solver); over whole trials the flow is chaotic and
the two agree in distribution.

What the kernel writes itself, and why: the velocity solvers (Jacobi sweeps, conjugate gradients)
and the Runge-Kutta stage loop are the algorithms of :mod:`cohesive_hopper.engine.velocity` and
:mod:`cohesive_hopper.engine.integrators` as loops over one trial's arrays, since the reference's
versions are whole-batch array expressions; ``tests/test_numba_backend.py`` holds them to the
reference.

numba is an optional dependency (``pip install cohesive-hopper[fast]``), imported in
:mod:`.compiler` only. The files, by concept: :mod:`.compiler` (the shared sources compiled),
:mod:`.records` (the kernel's arguments), :mod:`.pairs`, :mod:`.forces`, :mod:`.solvers`,
:mod:`.stepping` (one trial's stages, step control and events; the loop over a batch),
:mod:`.observables`, :mod:`.simulator`.
"""

# the kernels' own names, for the tests that hold them to the reference
from .compiler import (  # noqa: F401
    _EVENTS,
    _LAWS,
    _SCALAR_OPS,
    TrialPairs,
    _fit_attempts,
    _maximum,
    _minimum,
    _segment_offset,
)
from .observables import _motion  # noqa: F401
from .pairs import _build_pairs  # noqa: F401
from .simulator import NumbaSimulator
from .stepping import _advance_batch, _advance_batch_serial  # noqa: F401

__all__ = ["NumbaSimulator", "TrialPairs"]
