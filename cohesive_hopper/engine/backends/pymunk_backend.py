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
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...model import geometry, laws
from ...model.params import Params
from .. import events, forces, neighbors, protocol
from ..diagnostics import NumericalInstabilityError
from ..state import DONE, State, TrialResult, initial_state
from ..velocity import solver_kind
from .base import ProtocolMethods

ATTRACTION_MODES = ("callback", "batched", "off")
INSTALL_HINT = "pip install cohesive-hopper[pymunk]"

# collision types and filter bits: hard shapes only meet hard shapes, halos only halos
_HALO, _WALL_HALO = 1, 2
_HARD_BIT, _HALO_BIT = 0b01, 0b10


def import_pymunk() -> Any:
    """Import pymunk (>= 7, with ``pymunk.batch``) or fail with an install hint."""
    try:
        import pymunk
        import pymunk.batch  # noqa: F401  (the batched force path needs it)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"the pymunk backend needs pymunk >= 7 with pymunk.batch: {INSTALL_HINT}"
        ) from exc
    major = int(str(pymunk.version).split(".")[0])
    if major < 7:  # pragma: no cover - depends on the environment
        raise ImportError(
            f"the pymunk backend needs pymunk >= 7 (found {pymunk.version}): {INSTALL_HINT}"
        )
    return pymunk


# ---------------------------------------------------------------------------------------------
# One trial: a pymunk Space holding its state
# ---------------------------------------------------------------------------------------------


class _Trial:
    """The Chipmunk space of one trial and the per-droplet records the protocol needs.

    Attributes:
        pos, vel: centres and velocities after the last step [n, 2].
        alive, exited, exit_time: as in :class:`cohesive_hopper.State` [n].
        time, steps: simulated time and step count of this trial.
    """

    def __init__(
        self, sim: PymunkSimulator, seed: int, radius: np.ndarray, pos: np.ndarray
    ) -> None:
        pm = sim.pm
        p = sim.params
        inter = p.interactions
        self.sim = sim
        self.seed = seed
        self.n = n = len(radius)
        self.radius = radius
        self.gamma = inter.c * radius**2
        self.weight = radius**3
        self.pos = pos.copy()
        self.vel = np.zeros((n, 2))
        self.alive = np.ones(n, bool)
        self.exited = np.zeros(n, bool)
        self.exit_time = np.full(n, np.nan)
        self.time = 0.0
        self.steps = 0
        self.floor_open = False
        self.mass = self.gamma.copy()  # friction coefficient D_i currently set on each body

        space = pm.Space()
        space.gravity = (0.0, 0.0)
        space.damping = 0.0  # v <- 0 * v + f dt / m: no memory of the last step's velocity
        space.iterations = sim.iterations
        space.collision_slop = sim.collision_slop * p.droplets.radius
        self.space = space
        hard = pm.ShapeFilter(categories=_HARD_BIT, mask=_HARD_BIT)
        soft = pm.ShapeFilter(categories=_HALO_BIT, mask=_HALO_BIT)

        self.bodies: list[Any] = []
        self.shapes: list[tuple[Any, ...]] = []
        for i in range(n):
            body = pm.Body(float(self.gamma[i]), math.inf)  # frictionless disks never rotate
            body.position = (float(pos[i, 0]), float(pos[i, 1]))
            body.R = float(radius[i])
            body.idx = i
            disk = pm.Circle(body, float(radius[i]))
            disk.friction = 0.0
            disk.elasticity = 0.0
            disk.filter = hard
            shapes: tuple[Any, ...] = (disk,)
            if sim.halo_factor is not None:
                halo = pm.Circle(body, float(radius[i] * sim.halo_factor(radius[i])))
                halo.sensor = True
                halo.collision_type = _HALO
                halo.filter = soft
                shapes = (disk, halo)
            space.add(body, *shapes)
            self.bodies.append(body)
            self.shapes.append(shapes)

        walls = sim.walls
        self.floor_shapes: list[Any] = []
        for a_pt, b_pt, obj in zip(walls.a, walls.b, walls.obj, strict=True):
            a_t = (float(a_pt[0]), float(a_pt[1]))
            b_t = (float(b_pt[0]), float(b_pt[1]))
            seg = pm.Segment(space.static_body, a_t, b_t, 0.0)
            seg.friction = 0.0
            seg.elasticity = 0.0
            seg.filter = hard
            added = [seg]
            if sim.halo_factor is not None:
                wh = pm.Segment(space.static_body, a_t, b_t, inter.a)
                wh.sensor = True
                wh.collision_type = _WALL_HALO
                wh.filter = soft
                wh.geom = (a_t[0], a_t[1], b_t[0], b_t[1])  # laws.segment_offset's a, b
                # one closest point per wall object: the channel segment (below the exit)
                # speaks for droplets below y = 0, the slanted one for those above
                if obj == geometry.FLOOR:
                    wh.ylim = (-math.inf, math.inf)
                elif max(a_t[1], b_t[1]) <= 0.0:
                    wh.ylim = (-math.inf, 0.0)
                else:
                    wh.ylim = (0.0, math.inf)
                added.append(wh)
            space.add(*added)
            if obj == geometry.FLOOR:
                self.floor_shapes.extend(added)

        if sim.attraction == "callback":
            space.on_collision(_HALO, _HALO, pre_solve=sim._pair_callback)
            space.on_collision(_HALO, _WALL_HALO, pre_solve=sim._wall_callback)

        self.buf = pm.batch.Buffer()
        self._records()
        self.external: np.ndarray | None = None

    def teleport(self, pos: np.ndarray) -> None:
        """Move the living droplets to ``pos`` [n, 2] at rest (controlled scenes, tests)."""
        for i in np.flatnonzero(self.alive):
            body = self.bodies[i]
            body.position = (float(pos[i, 0]), float(pos[i, 1]))
            body.velocity = (0.0, 0.0)
            self.space.reindex_shapes_for_body(body)
        self.pos[self.alive] = pos[self.alive]
        self.vel[:] = 0.0

    # -- bookkeeping ------------------------------------------------------------------------
    def _records(self) -> None:
        """Droplet index of every record in pymunk's native body order (changes on removal).

        The space's static body is iterated too; its records (index -1) get zero force.
        """
        batch = self.sim.pm.batch
        self.buf.clear()
        batch.get_space_bodies(self.space, batch.BodyFields.BODY_ID, self.buf)
        ids = np.frombuffer(self.buf.int_buf(), dtype=np.uintp)
        index = {b.id: b.idx for b in self.bodies if self.alive[b.idx]}
        rec = np.array([index.get(int(x), -1) for x in ids], dtype=np.int64)
        self.is_drop = rec >= 0
        self.rec = rec[self.is_drop]
        self.force_rec = np.zeros((len(rec), 2))
        self.wbuf = batch.Buffer()
        self.wbuf.set_float_buf(self.force_rec.reshape(-1))  # a view: rows written in place

    def open_floor(self) -> None:
        """Remove the temporary floor (and its halo) from the space."""
        if not self.floor_open:
            self.space.remove(*self.floor_shapes)
            self.floor_open = True

    def _read(self) -> None:
        batch = self.sim.pm.batch
        self.buf.clear()
        batch.get_space_bodies(
            self.space, batch.BodyFields.POSITION | batch.BodyFields.VELOCITY, self.buf
        )
        data = np.frombuffer(self.buf.float_buf(), dtype=float).reshape(-1, 4)[self.is_drop]
        self.pos[self.rec] = data[:, 0:2]
        self.vel[self.rec] = data[:, 2:4]

    def _write_forces(self, f: np.ndarray) -> None:
        """Set the force of every living body: f [n, 2] in droplet order [force / time]."""
        batch = self.sim.pm.batch
        self.force_rec[self.is_drop] = f[self.rec]
        batch.set_space_bodies(self.space, batch.BodyFields.FORCE, self.wbuf)

    def _set_masses(self, mass: np.ndarray) -> None:
        """Write the friction coefficients D_i that changed since the last write."""
        changed = np.flatnonzero((mass != self.mass) & self.alive)
        for i in changed:
            self.bodies[i].mass = float(mass[i])
        self.mass[changed] = mass[changed]

    # -- one step ---------------------------------------------------------------------------
    def step(
        self,
        h: float,
        g: float,
        floor_closed: bool,
        batched: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Advance the space by one step of length h and record exits and removals.

        Args:
            h: step [time]; g: gravity of this trial; floor_closed: exit closed.
            batched: (F [n, 2], D [n]) from :func:`batched_forces` (``attraction="batched"``):
                depletion and viscous forces and friction coefficients, weight excluded.
        """
        sim = self.sim
        f = np.zeros((self.n, 2))
        f[:, 1] = -g * self.weight
        if self.external is not None:
            f += self.external
        if batched is not None:
            f += batched[0]
            self._set_masses(batched[1])
        elif sim.attraction == "callback" and sim.coupled:
            # the halo callbacks add b per viscous neighbour to D_i during the step
            self._set_masses(self.gamma)
            self.mass[self.alive] = np.nan  # unknown after the step: rewrite all next time
        f[~self.alive] = 0.0
        self._write_forces(f / h)
        y0 = self.pos[:, 1].copy()
        self.space.step(h)
        self._read()
        y1 = self.pos[:, 1]
        self.exited, self.exit_time = events.record_exits(
            self.exited, self.exit_time, self.alive, not floor_closed, self.time, y0, y1, h
        )
        self.time += h
        self.steps += 1
        gone = np.flatnonzero(events.removed(self.alive, y1, sim.params.hopper.channel_length))
        if gone.size:
            for i in gone:
                self.space.remove(self.bodies[i], *self.shapes[i])
            self.alive[gone] = False
            self.vel[gone] = 0.0
            self._records()


def batched_forces(
    sim: PymunkSimulator,
    trials: Sequence[_Trial],
    h: float,
    cache: tuple[neighbors.PairList, int] | None,
) -> tuple[np.ndarray, np.ndarray, tuple[neighbors.PairList, int]]:
    """Depletion and viscous forces of a batch of trials with NumPy (the reference's kernels).

    Forces are evaluated at x + v dt, where Chipmunk's position update is about to put the
    droplets (up to its contact bias), i.e. where the halo callbacks would evaluate them. One
    array call serves every trial of the batch (pairs never mix trials), so the per-step NumPy
    overhead is shared.

    Args:
        sim: the simulator; trials: its running trials (k of them); h: the step [time];
        cache: (Verlet list, living droplets) of the previous call for these trials, or None.

    Returns:
        (F, D, cache): forces [k, n, 2] (depletion between droplets and toward walls, plus
        b sum_j v_j over viscous neighbours), friction coefficients D = c R^2 + b n_i [k, n], and
        the cache to pass next time.
    """
    inter = sim.params.interactions
    k, n = len(trials), trials[0].n
    alive = np.stack([tr.alive for tr in trials])
    pos = np.stack([tr.pos for tr in trials])
    vel = np.stack([tr.vel for tr in trials])
    rad = np.stack([tr.radius for tr in trials])
    x = np.where(alive[..., None], pos + vel * h, pos)
    n_alive = int(alive.sum())
    if (
        cache is None
        or cache[0].ref_pos.shape != x.shape
        or cache[1] != n_alive  # a removal: drop the removed droplets' pairs
        or cache[0].needs_rebuild(x, alive)
    ):
        cache = (neighbors.build(x, alive, sim.range, sim.skin), n_alive)
    pairs = cache[0]
    m = k * n
    i, j = pairs.i, pairs.j
    xf, vf, rf = x.reshape(m, 2), vel.reshape(m, 2), rad.reshape(m)
    d = xf[i] - xf[j]
    r = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    ri, rj = rf[i], rf[j]
    f = np.zeros((m, 2))
    nb = np.zeros(m)
    if sim.pressure > 0:
        fp = forces.depletion_force(r, ri, rj, inter.a, sim.pressure) / np.maximum(r, 1e-12)
        for c in (0, 1):
            f[:, c] += np.bincount(i, fp * d[:, c], minlength=m)
            f[:, c] -= np.bincount(j, fp * d[:, c], minlength=m)
    f = f.reshape(k, n, 2)
    sep, dist = geometry.closest_points(x, sim.walls)  # [k, n, 3, 2], [k, n, 3]
    on = np.ones((k, n, 3), bool)
    on[:, :, geometry.FLOOR] = np.array([not tr.floor_open for tr in trials])[:, None]
    on &= alive[..., None]
    if sim.pressure > 0 and inter.wall_attraction:
        fw = forces.wall_depletion_force(dist, rad[..., None], inter.a, sim.pressure)
        fw = np.where(on, fw / np.maximum(dist, 1e-12), 0.0)
        f += np.sum(fw[..., None] * sep, axis=2)
    if sim.coupled:
        wv = (r < inter.visc_range * (ri + rj)).astype(float)
        nb += np.bincount(i, wv, minlength=m) + np.bincount(j, wv, minlength=m)
        nb += np.sum(on & (dist < inter.visc_range * rad[..., None]), axis=2).reshape(m)
        fv = np.empty((m, 2))
        for c in (0, 1):
            fv[:, c] = inter.b * (
                np.bincount(i, wv * vf[j, c], minlength=m)
                + np.bincount(j, wv * vf[i, c], minlength=m)
            )
        f += fv.reshape(k, n, 2)
    gamma = np.stack([tr.gamma for tr in trials])
    return f, gamma + inter.b * nb.reshape(k, n), cache


# ---------------------------------------------------------------------------------------------
# The simulator
# ---------------------------------------------------------------------------------------------


class PymunkSimulator(ProtocolMethods):
    """Hard-contact engine with the backend contract (:class:`cohesive_hopper.Backend`).

    Each trial of a batch is its own ``pymunk.Space``; the simulator holds those spaces, and the
    :class:`~cohesive_hopper.State` it returns is filled from their bodies. A state must be passed
    back to the simulator that made it, in order (a space cannot be rewound); trials are found by
    seed, so the seeds of one batch must be distinct. The protocol decisions
    (:meth:`update_protocol`, :meth:`open_exit`, :meth:`result`, :meth:`max_speed_in_hopper`) are
    the reference engine's own code.

    Args:
        params: the scene. ``numerics.dt`` (in t0) sets the step; ``numerics.integrator`` is not
            used (explicit Euler); ``numerics.solver = "none"`` switches the contact viscosity off,
            any other solver gives one lagged Jacobi pass per step.
        attraction: ``"callback"`` (sensor halos and ``pre_solve`` callbacks), ``"batched"``
            (NumPy forces written through ``pymunk.batch``) or ``"off"`` (hard disks with weight
            and drag only).
        iterations: Chipmunk solver iterations per step (its default is 10).
        collision_slop: overlap Chipmunk leaves uncorrected [R] (its default, 0.1, is far too
            loose for droplets that touch at 2R).
    """

    backend = "pymunk"

    #: each trial keeps its own Chipmunk bodies: the droplet axis never shrinks
    drops_removed = False
    #: the placements run as Python (the reference's own placement)
    placement_fit = None

    def __init__(
        self,
        params: Params,
        attraction: str = "callback",
        iterations: int = 20,
        collision_slop: float = 1e-3,
    ) -> None:
        if attraction not in ATTRACTION_MODES:
            raise ValueError(
                f"attraction must be one of {', '.join(ATTRACTION_MODES)}; got {attraction!r}"
            )
        if (
            isinstance(iterations, bool)
            or not isinstance(iterations, int)
            or not (1 <= iterations <= 10_000)
        ):
            raise ValueError(f"iterations must be an integer in [1, 10000], got {iterations!r}")
        if not (isinstance(collision_slop, (int, float)) and 0.0 <= collision_slop <= 0.1):
            raise ValueError(f"collision_slop must be a number in [0, 0.1], got {collision_slop!r}")
        self.pm = import_pymunk()
        self.params = params
        self.attraction = attraction
        self.backend = "pymunk" if attraction == "callback" else f"pymunk-{attraction}"
        self.iterations = iterations
        self.collision_slop = float(collision_slop)
        self.walls = geometry.hopper_walls(params)
        self.dt = params.dt
        inter = params.interactions
        self.pressure = inter.osmotic_pressure
        self.coupled = (
            solver_kind(params.numerics.solver).coupled and inter.b > 0 and attraction != "off"
        )
        self.range = forces.interaction_range(params.r_max, inter)
        self.skin = params.numerics.skin * params.droplets.radius
        # the reference's runaway speed: a full-overlap spring force over the drag
        self.v_runaway = 10.0 * inter.f0 / (inter.c * params.droplets.radius)
        if attraction == "callback":
            # halo radius / R: reaches the depletion range (R + a) and the viscous range
            vf = inter.visc_range if self.coupled else 0.0

            def halo_factor(r: float) -> float:
                return max(1.0 + inter.a / r, vf)

            self.halo_factor: Callable[[float], float] | None = halo_factor
        else:
            self.halo_factor = None
        self._trials: dict[int, _Trial] = {}
        self._pairs: tuple[neighbors.PairList, int] | None = None
        self._pairs_key: tuple[int, ...] = ()
        self._pair_callback = self._make_pair_callback()
        self._wall_callback = self._make_wall_callback()

    # -- callbacks ----------------------------------------------------------------------------
    def _make_pair_callback(self) -> Callable[..., None]:
        inter = self.params.interactions
        a, pressure, b = inter.a, self.pressure, inter.b
        vr = inter.visc_range
        coupled = self.coupled
        dt = self.dt
        dep_range = 2.0 * a

        def pre_solve(arb: Any, space: Any, data: Any) -> None:
            sa, sb = arb.shapes
            ba, bb = sa.body, sb.body
            pa, pb = ba.position, bb.position
            dx, dy = pa.x - pb.x, pa.y - pb.y
            r = math.sqrt(dx * dx + dy * dy)
            ra, rb = ba.R, bb.R
            fax = fay = fbx = fby = 0.0
            if pressure > 0.0 and r < ra + rb + dep_range:
                s = float(laws.depletion_force(r, ra, rb, a, pressure)) / (r * dt)
                fax, fay = s * dx, s * dy
                fbx, fby = -fax, -fay
            if coupled and r < vr * (ra + rb):
                # one lagged Jacobi pass: D_i += b, F_i += b v_j (previous step's velocity)
                va, vb = ba.velocity, bb.velocity
                fax += b * vb.x / dt
                fay += b * vb.y / dt
                fbx += b * va.x / dt
                fby += b * va.y / dt
                ba.mass += b
                bb.mass += b
            if fax or fay or fbx or fby:
                ba.apply_force_at_local_point((fax, fay))
                bb.apply_force_at_local_point((fbx, fby))

        return pre_solve

    def _make_wall_callback(self) -> Callable[..., None]:
        inter = self.params.interactions
        a, pressure, b = inter.a, self.pressure, inter.b
        vr = inter.visc_range
        coupled = self.coupled
        attract = pressure > 0.0 and inter.wall_attraction
        dt = self.dt

        def pre_solve(arb: Any, space: Any, data: Any) -> None:
            sa, sw = arb.shapes
            body = sa.body
            p = body.position
            lo, hi = sw.ylim
            if not lo <= p.y < hi:
                return
            dx, dy, d2 = laws.segment_offset(p.x, p.y, *sw.geom)
            s = math.sqrt(d2)
            rad = body.R
            if attract and s < rad + 2.0 * a:
                fs = float(laws.wall_depletion_force(s, rad, a, pressure)) / (max(s, 1e-12) * dt)
                body.apply_force_at_local_point((fs * dx, fs * dy))
            if coupled and s < vr * rad:
                body.mass += b  # a wall is a viscous neighbour at rest

        return pre_solve

    # -- the engine API --------------------------------------------------------------------------
    def init(self, seeds: Sequence[int]) -> State:
        """A new batch: radii and placement from each seed, exactly as the reference draws them."""
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise ValueError("seeds must hold at least one seed")
        if len(set(seeds)) != len(seeds):
            raise ValueError(
                "seeds must be distinct within one pymunk batch (trials are found by seed)"
            )
        state = initial_state(self.params, seeds)
        self._trials = {
            s: _Trial(self, s, state.radius[t], state.pos[t]) for t, s in enumerate(seeds)
        }
        return state

    def trial_space(self, seed: int) -> Any:
        """The ``pymunk.Space`` of the trial ``seed`` (for drawing or inspection)."""
        return self._trial(int(seed)).space

    def set_positions(self, state: State, pos: np.ndarray) -> State:
        """Move the droplets of every trial to ``pos`` [k, n, 2] at rest; returns the new state.

        For controlled scenes (a pair at a chosen gap, a droplet in free space): the bodies are
        teleported, their velocities zeroed, and the cached contact impulses of the moved
        shapes are dropped by Chipmunk on reindexing.
        """
        pos = np.asarray(pos, float)
        if pos.shape != state.pos.shape or not np.isfinite(pos).all():
            raise ValueError(
                f"pos must be a finite array of shape {state.pos.shape}, got shape {pos.shape}"
            )
        for t in range(state.k):
            self._trial(int(state.seed[t])).teleport(pos[t])
        self._pairs = None
        return dataclasses.replace(
            state,
            pos=np.where(state.alive[..., None], pos, state.pos),
            vel=np.zeros_like(state.vel),
            pairs=None,
        )

    def set_external_force(self, seed: int, force: np.ndarray | None) -> None:
        """Add a constant force [n, 2] [force] to the droplets of trial ``seed`` on every step
        (``None`` removes it). Used to pull a cohesive pair apart."""
        tr = self._trial(int(seed))
        if force is None:
            tr.external = None
            return
        force = np.asarray(force, float)
        if force.shape != (tr.n, 2) or not np.isfinite(force).all():
            raise ValueError(
                f"force must be a finite array of shape ({tr.n}, 2), got shape {force.shape}"
            )
        tr.external = force.copy()

    def _trial(self, seed: int) -> _Trial:
        try:
            return self._trials[seed]
        except KeyError:
            raise ValueError(f"seed {seed} is not a trial of this simulator's batch") from None

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Step every running trial of ``state`` by ``n_steps`` steps of ``dt`` (default
        params.dt); DONE trials are carried along unchanged.

        The floor of a trial is removed from its space once ``state.floor`` is False; the current
        gravity is ``state.g``. Raises :class:`NumericalInstabilityError` on non-finite or
        runaway motion.
        """
        h = protocol.requested_dt(self.params, dt)
        n_steps = protocol.check_steps(n_steps)
        if dt is not None and h != self.dt and self.attraction == "callback":
            raise ValueError(
                "dt must equal params.dt with callback attraction (the callbacks "
                "scale forces by the step)"
            )
        k = state.k
        live = {int(x) for x in state.seed}
        for seed in [x for x in self._trials if x not in live]:
            del self._trials[seed]  # the trial left the batch: release its space
        out = {
            f: getattr(state, f).copy()
            for f in ("pos", "vel", "alive", "exited", "exit_time", "time", "steps")
        }
        run: list[tuple[int, _Trial]] = []
        for t in range(k):
            if state.phase[t] == DONE:
                continue  # finished: carried along unchanged (its space may be released)
            tr = self._trial(int(state.seed[t]))
            if abs(tr.time - float(state.time[t])) > 1e-9 * max(1.0, tr.time):
                raise ValueError(
                    f"state of seed {tr.seed} is at time {state.time[t]:.6g} but its space is at "
                    f"{tr.time:.6g}: pass the latest state of this simulator"
                )
            if not state.floor[t]:
                tr.open_floor()
            run.append((t, tr))
        trials = [tr for _, tr in run]
        gs = [float(state.g[t]) for t, _ in run]
        closed = [bool(state.floor[t]) for t, _ in run]
        key = tuple(tr.seed for tr in trials)
        if key != self._pairs_key:
            self._pairs, self._pairs_key = None, key
        for _ in range(int(n_steps) if trials else 0):
            if self.attraction == "batched":
                fb, db, self._pairs = batched_forces(self, trials, h, self._pairs)
                for q, tr in enumerate(trials):
                    tr.step(h, gs[q], closed[q], (fb[q], db[q]))
            else:
                for q, tr in enumerate(trials):
                    tr.step(h, gs[q], closed[q])
        for t, tr in run:
            out["pos"][t] = tr.pos
            out["vel"][t] = tr.vel
            out["alive"][t] = tr.alive
            out["exited"][t] = tr.exited
            out["exit_time"][t] = tr.exit_time
            out["time"][t] = tr.time
            out["steps"][t] = tr.steps
        self._check_finite(out["pos"], out["vel"], h)
        return dataclasses.replace(state, pairs=None, **out)

    def _check_finite(self, pos: np.ndarray, vel: np.ndarray, h: float) -> None:
        vmax = float(np.max(np.abs(vel), initial=0.0))
        if not (np.isfinite(pos).all() and np.isfinite(vmax)) or vmax > self.v_runaway:
            raise NumericalInstabilityError(
                f"numerical instability in the pymunk backend: velocities reached {vmax:.3g} "
                f"(limit {self.v_runaway:.3g}) at dt = {h:.4g} ({h / self.params.t0:.3g} t0); "
                f"reduce numerics.dt"
            )


def run_trials_pymunk(
    params: Params,
    seeds: Sequence[int],
    progress: Callable[[TrialResult], None] | None = None,
    attraction: str = "callback",
    batch_size: int = 8,
) -> list[TrialResult]:
    """Run the whole protocol for ``seeds`` with the pymunk backend.

    Args:
        params: the scene (see :class:`PymunkSimulator` for which numerics apply).
        seeds: one seed per trial; radii and placement match the reference's for the same seed.
        progress: called with each :class:`TrialResult` as it finishes.
        attraction: ``"callback"``, ``"batched"`` or ``"off"`` (see :class:`PymunkSimulator`).
        batch_size: trials per batch (each trial is its own space; results do not depend on it).

    Returns:
        One :class:`TrialResult` per seed, in seed order.
    """
    if attraction not in ATTRACTION_MODES:
        raise ValueError(
            f"attraction must be one of {', '.join(ATTRACTION_MODES)}; got {attraction!r}"
        )
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    seeds = list(seeds)
    out: list[TrialResult] = []
    for s in range(0, len(seeds), batch_size):
        sim = PymunkSimulator(params, attraction=attraction)
        out.extend(protocol.run_batch_on(sim, seeds[s : s + batch_size], progress))
    return out
