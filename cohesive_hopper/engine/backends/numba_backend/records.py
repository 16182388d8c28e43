"""The compiled kernel's arguments, grouped into a few records (named tuples).

The kernel (:func:`.stepping._advance_batch`) takes

* a :data:`Spec` and its :data:`Tables`, built once when the simulator is built: the numbers
  (interaction constants, step control, the choices made then: wall law, wall attraction, solver
  and its sweeps) and the arrays (the integrator's tableau, the walls);
* the state arrays of the batch (:data:`Trials`);
* the pair lists of the batch (:data:`Lists`), each trial's own;
* the per-trial outputs (:data:`Out`, indexed by the ``O_*`` constants);

and each trial of it works on its droplets (:data:`Drops`, the living ones packed when some are
gone) with scratch arrays of its own (:data:`Scratch`), allocated once per call.

What a record costs, measured. From Python: numba types a plain tuple of arrays and numbers on
its fast fingerprint path, but a named tuple on the slow generic one, about 3 us more per call
for these records, and building one from keywords another 2 us; so the simulator passes each
record as a plain tuple of its fields in order and the kernel's entry names them again. Inside
the step loop: passing a record to a function takes and drops a reference count of each of its
arrays, whether the function uses them or not; with records passed down to every part of the
step, a 40-droplet Euler step ran 0.87-0.92 as fast. So the records stop at the step loop
(:func:`.stepping._run` takes them apart once per call), and the step's parts take the arrays
they use. The ``Spec`` holds numbers only, so it goes everywhere for nothing.
"""

from __future__ import annotations

from collections import namedtuple

#: built once per simulator, numbers only.
#:
#: * the interactions: ``f0`` (repulsion scale), ``b`` (viscous coupling), ``c`` (drag per R^2),
#:   ``a`` (depletion range), ``pressure`` (the depletion pressure Pi), ``visc`` (viscous range
#:   in units of R_i + R_j), ``clamp`` (the Durian wall law's clamp);
#: * the integrator's step control: ``atol`` (rtol R), ``err_exp``, ``safety``, ``min_factor``,
#:   ``max_factor``, ``adaptive``;
#: * the solve: ``solver`` (a method code of :mod:`cohesive_hopper.engine.velocity`), ``sweeps``,
#:   ``cg_tol``, ``cg_max_iter``;
#: * the choices: ``contact`` (the contact law's code, of
#:   :data:`~cohesive_hopper.model.laws.CONTACT_LAW_CODES`), ``linear_wall``, ``wall_attraction``;
#: * the scene: ``channel_length`` L, the list's ``cutoff`` (range + skin) and ``skin``.
Spec = namedtuple(
    "Spec",
    "f0 b c a pressure visc clamp"
    " atol err_exp safety min_factor max_factor adaptive"
    " solver sweeps cg_tol cg_max_iter"
    " contact linear_wall wall_attraction"
    " channel_length cutoff skin",
)

#: built once per simulator, the arrays: the integrator's tableau ``ta`` [s, s], ``tb``, ``te``
#: [s] (padded coefficients, :mod:`cohesive_hopper.model.tableaux`); the wall segments ``wa``,
#: ``wb`` [5, 2] and their lines ``wn`` [5, 7] (unit normal, offset; unit direction, offset,
#: length)
Tables = namedtuple("Tables", "ta tb te wa wb wn")

#: the state of the batch: ``pos``, ``vel`` [k, n, 2]; ``rad``, ``alive``, ``exited``,
#: ``exit_time``, ``weight`` (g R^3), ``path`` (path lengths, accumulated) [k, n]; ``floor``,
#: ``run`` (not DONE), ``h`` (the step), ``time``, ``steps`` [k]
Trials = namedtuple(
    "Trials", "pos vel rad alive exited exit_time weight path floor run h time steps"
)

#: the batch's pair lists: ``i``, ``j`` [k, cap] (droplets of the trial, i < j, sorted by
#: (i, j)), ``count`` [k] (-1: build on the next step), ``ref`` [k, n, 2] (positions at the
#: last build)
Lists = namedtuple("Lists", "i j count ref")

#: the per-trial outputs: floats ``f`` [k, 4] (O_TIME, O_H_NEXT, O_LAST_SPEED, O_JUMP) and
#: integers ``i`` [k, 4] (O_STATUS, O_NPAIRS, O_STEPS, O_ITERS)
Out = namedtuple("Out", "f i")

#: one trial's droplets, the arrays the steps run on: ``x``, ``vel``, ``ref`` [n, 2] and ``rad``,
#: ``alive``, ``exited``, ``exit_time``, ``weight``, ``path`` [n] (views of the batch's arrays,
#: or packed copies of the living droplets)
Drops = namedtuple("Drops", "x vel rad alive exited exit_time weight ref path")

#: a trial's scratch: forces ``F`` [n, 2], the viscous diagonal ``diag``, the drag c R^2 ``drag``
#: and the wall reach ``reach_w`` [n], the pair sums ``acc`` [n, 6], the coupled pairs ``ci``,
#: ``cj``, ``w`` [cap], the wall-segment masks ``wmask`` [n], the solver's ``work`` [7, n, 2], the
#: stage velocities ``ks`` [s, n, 2], a stage point ``xs``, the new positions ``xn`` and the
#: velocities being solved ``v`` [n, 2]
Scratch = namedtuple("Scratch", "F diag drag reach_w acc ci cj w wmask work ks xs xn v")

# indices of the outputs
O_TIME, O_H_NEXT, O_LAST_SPEED, O_JUMP = range(4)
O_STATUS, O_NPAIRS, O_STEPS, O_ITERS = range(4)
N_OUT_F, N_OUT_I = 4, 4
#: the status of a trial's call: done, or its pair list outgrew its room (the call is redone)
_OK, _OVERFLOW = 0, 1
