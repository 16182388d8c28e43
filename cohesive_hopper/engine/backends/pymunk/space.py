"""One trial of the pymunk backend: a Chipmunk space holding its droplets, walls and floor.

:func:`import_pymunk` imports pymunk (the only place it is imported) or fails with the install
hint; :class:`TrialSpace` builds one trial's space (a body and a hard disk per droplet, with a
sensor halo when the attraction runs through callbacks; static wall segments with their halos;
the removable floor), keeps the per-droplet records of :class:`cohesive_hopper.State` in step
with its bodies (read and written through :mod:`pymunk.batch`), and takes one step: forces
written, ``space.step``, exits and removals recorded by the shared events
(:mod:`cohesive_hopper.engine.events`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from ....model import geometry
from ....model.params import Params
from ... import events

INSTALL_HINT = "pip install cohesive-hopper[pymunk]"

# collision types and filter bits: hard shapes only meet hard shapes, halos only halos
HALO, WALL_HALO = 1, 2
_HARD_BIT, _HALO_BIT = 0b01, 0b10


class SpaceOwner(Protocol):
    """What a trial's space and the forces read of the simulator that owns them (its choices,
    made when it was built: :class:`~.simulator.PymunkSimulator`)."""

    pm: Any  # the pymunk module
    params: Params
    attraction: str
    iterations: int
    collision_slop: float
    walls: geometry.Walls
    dt: float
    pressure: float
    coupled: bool
    range: float
    skin: float
    halo_factor: Callable[[float], float] | None
    _pair_callback: Callable[..., None]
    _wall_callback: Callable[..., None]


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


class TrialSpace:
    """The Chipmunk space of one trial and the per-droplet records the protocol needs.

    Attributes:
        pos, vel: centres and velocities after the last step [n, 2].
        alive, exited, exit_time: as in :class:`cohesive_hopper.State` [n].
        time, steps: simulated time and step count of this trial.
    """

    def __init__(self, sim: SpaceOwner, seed: int, radius: np.ndarray, pos: np.ndarray) -> None:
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
                halo.collision_type = HALO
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
                wh.collision_type = WALL_HALO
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
            space.on_collision(HALO, HALO, pre_solve=sim._pair_callback)
            space.on_collision(HALO, WALL_HALO, pre_solve=sim._wall_callback)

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
            batched: (F [n, 2], D [n]) from :func:`~.forces.batched_forces`
                (``attraction="batched"``): depletion and viscous forces and friction
                coefficients, weight excluded.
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
