"""Cross-check backend: hard-contact droplets in the Chipmunk2D engine (through pymunk).

A second, independent physics engine for the cohesive hopper. Droplets are pymunk circles, the
hopper walls static segments, and the exit is closed by a removable floor segment while the
droplets settle. The protocol (settle, open, discharge until empty, clogged or timed out), the
parameters (:class:`cohesive_hopper.Params`), the radii and the initial placement
(:func:`cohesive_hopper.model.geometry.draw_radii`,
:func:`~cohesive_hopper.model.geometry.place_droplets` from each trial's seed) and the outputs
(:class:`cohesive_hopper.State`, :class:`cohesive_hopper.TrialResult`) are those of the NumPy
reference (:class:`cohesive_hopper.NumpySimulator`); the protocol decisions are the shared functions
of :mod:`cohesive_hopper.engine.protocol`. What differs is the mechanics of contact.

Overdamped motion in an inertial engine
---------------------------------------
Chipmunk integrates m dv/dt = f. With ``space.damping = 0`` its velocity update is
v <- 0 * v + (f / m) dt, so setting each body's force to m F / (gamma dt) before the contact
solve makes the free velocity v = F / gamma with no memory of the previous step. Here the body
mass *is* the droplet's friction coefficient, m_i = D_i, and the force is f_i = F_i / dt. The
contact solver then adds impulses J that make touching droplets stop approaching; each changes a
velocity by J / D_i, which is what a contact force J / dt does to an overdamped droplet of friction
D_i. The result is overdamped dynamics with *hard* (impenetrable) contacts:

    v_i = (F_i + f_i^contact) / D_i,       x_i <- x_i + v_i dt     (explicit Euler),

with the contact forces found by Chipmunk's sequential-impulse (projected Gauss-Seidel) solver,
warm-started from the previous step's impulses. Velocities are never written by hand: a velocity
written before ``space.step`` would be overwritten by the update above, and one written after it
would discard the solver's correction (droplets then collapse into each other).

Forces (the reference's laws, :mod:`cohesive_hopper.model.laws`, called from the callbacks):

* weight g_s R_i^3 toward -y; plate drag gamma_i = c R_i^2 (a free droplet falls at g_s R_i);
* Asakura-Oosawa depletion between droplets, F = Pi dV_lens/dr for r < R_i + R_j + 2a
  (:func:`~cohesive_hopper.model.laws.depletion_force`), and toward the walls,
  F = -Pi pi h (2 (R + a) - h), h = R + 2a - s
  (:func:`~cohesive_hopper.model.laws.wall_depletion_force`);
* contact viscosity, the reference's ``lagged`` Jacobi pass done once per step: droplets closer
  than ``visc_range (R_i + R_j)`` (walls: s < ``visc_range`` R_i) are viscous neighbours, and

      D_i = c R_i^2 + b n_i,        F_i += b sum_{j in N(i)} v_j^{previous step},

  i.e. v_i = (F_i + b sum_j v_j) / (c R_i^2 + b n_i) before the contact impulses: exactly one
  Jacobi sweep of the reference's system (c diag(R^2) + b L) v = F per step, warm-started from the
  previous step's final (contact-corrected) velocities. A wall contact counts as a neighbour at
  rest. ``numerics.solver = "none"`` switches the coupling off (the reference's uncoupled model).

Attraction through pymunk's collision machinery (``attraction="callback"``, backend
``"pymunk"``): every droplet carries a sensor "halo" circle of radius max(R_i + a, visc_range R_i)
(two halos touch at a gap of at least 2a, so every attracting or viscously coupled pair is
found), and every wall a sensor segment of thickness a (a halo touches it for s < R_i + 2a or
more). Chipmunk's broad and narrow phase find the overlapping halos; their ``pre_solve`` callback
(``space.on_collision``), which runs after the position update and before the velocity update of
the same step, adds the depletion force and the viscous terms to the two bodies. Like the
reference, each wall object (a channel segment and a slanted segment meeting at an exit corner)
acts through its single closest point: the channel segment counts for droplets below the exit
(y < 0), the slanted one above it, so the corner is never counted twice.

Batched attraction (``attraction="batched"``, backend ``"pymunk-batched"``): the same forces
computed with NumPy by the reference's kernels over a Verlet list
(:mod:`cohesive_hopper.engine.neighbors`), at the positions the next step's position update will
reach (x + v dt), and written to the bodies in one call through :mod:`pymunk.batch`
(``set_space_bodies`` with ``BodyFields.FORCE``). Only the friction coefficients D_i whose
neighbour count changed are written one by one (``pymunk.batch`` cannot set masses).

``attraction="off"``: plain hard disks with weight and plate drag only (no depletion, no contact
viscosity): pymunk stepping the scene with its default solver, for cost comparisons.

What differs from the reference (by construction, to be kept in mind when comparing)
-----------------------------------------------------------------------------------
* Contacts are hard: droplets touch at r = R_i + R_j (up to the contact slop and the solver's
  residual), where the reference's Durian springs (f0 = 10) let them overlap by ~F / f0 (0.7 %
  of R_i + R_j for a free cohesive pair at phi_c = 2e-4, 3-4 % in a loaded arch). A cohesive
  pair therefore rests at r = 2R - slop instead of the reference's equilibrium overlap r* < 2R.
  The force that pulls it apart is the depletion force at contact, F_dep(2R), for both models
  (the reference's ``"pulloff"`` reading of F_c, 5-13 % below the ``"equilibrium"`` reading with
  the default a, kT).
* Wall repulsion is hard too (s >= R_i), in place of the reference's durian or linear wall law.
* Time stepping is explicit Euler with one lagged Jacobi pass per step (the reference's RK4 with
  ``lagged`` does one pass per RK stage); ``numerics.integrator`` is not used, ``numerics.solver``
  only decides coupling on/off. Hard contacts have no spring stiffness, so the step is limited
  by the depletion stiffness and by how far droplets move per step, not by t0.
* Contact forces act only along the line of centres (frictionless disks, no rotation), as in the
  reference; the viscous coupling acts on both velocity components, as in the reference.
* Each new contact starts with an overlap of up to |v| dt (Chipmunk has no speculative
  contacts); the solver's position bias removes it over a few steps.

References:
    S. Lemke, Chipmunk2D physics engine, https://chipmunk-physics.net (sequential impulses after
    E. Catto, "Iterative dynamics with temporal coherence", GDC 2005).
    V. Blomqvist, pymunk, https://www.pymunk.org.
    D. J. Durian, Phys. Rev. Lett. 75, 4780 (1995), doi:10.1103/PhysRevLett.75.4780.
    S. Asakura, F. Oosawa, J. Chem. Phys. 22, 1255 (1954), doi:10.1063/1.1740347.

The files, by concept:

* :mod:`.space`: pymunk's import (with its install hint) and one trial's Chipmunk space, its
  bodies and shapes, the records the protocol needs, and its step;
* :mod:`.forces`: the attraction and the viscous coupling, as collision callbacks (``callback``)
  or as NumPy forces over a Verlet list (``batched``);
* :mod:`.simulator`: :class:`PymunkSimulator` (the backend contract over the trials' spaces)
  and :func:`run_trials_pymunk`.
"""

from .simulator import ATTRACTION_MODES, PymunkSimulator, run_trials_pymunk
from .space import INSTALL_HINT, import_pymunk

__all__ = [
    "ATTRACTION_MODES",
    "INSTALL_HINT",
    "PymunkSimulator",
    "import_pymunk",
    "run_trials_pymunk",
]
