"""What every engine backend decides once when it is built, and the contract it meets.

A backend turns one :class:`~cohesive_hopper.model.params.Params` into a simulator with the methods
of :class:`Backend` (defined in :mod:`cohesive_hopper.engine.contract`, re-exported here). The
trial runner (:mod:`cohesive_hopper.engine.runner`), the sweeps, the Gymnasium layer and the
interactive program use only these; the protocol's decisions are functions of (Params, State) in
:mod:`cohesive_hopper.engine.protocol`, shared by every backend.

:class:`SimulatorBase` holds what the backends of this model share, chosen once at build time
(as JAX-MD's factories do): the walls, the integrator (an object built from its tableau), the
wall law, the velocity solver, the interaction range and the instability thresholds; and the
reference force evaluation (:meth:`SimulatorBase.forces`) that the linear stability analysis
differentiates.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ...model import geometry
from ...model.params import Params
from .. import diagnostics, forces, neighbors, protocol
from ..contract import Backend, Engine
from ..integrators import make_integrator
from ..state import State, TrialResult, band_profile, initial_state
from ..velocity import Coupling, make_solver

__all__ = ["Backend", "Engine", "ProtocolMethods", "SimulatorBase"]


class ProtocolMethods:
    """The protocol's functions as methods, for callers that hold a simulator (the env, the
    interactive session): the same functions as :mod:`cohesive_hopper.engine.protocol`."""

    params: Params

    def max_speed_in_hopper(self, state: State) -> np.ndarray:
        """:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper`."""
        return protocol.max_speed_in_hopper(state)

    def band_profile(
        self, state: State, edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`cohesive_hopper.engine.state.band_profile` (count, area, vertical velocity)."""
        return band_profile(state, edges)

    def open_exit(self, state: State, which: np.ndarray) -> State:
        """:func:`cohesive_hopper.engine.protocol.open_exit`."""
        return protocol.open_exit(state, which)

    def update_protocol(self, state: State) -> State:
        """:func:`cohesive_hopper.engine.protocol.update` with this simulator's params."""
        return protocol.update(self.params, state)

    def result(self, state: State, t: int, wall_time: float = 0.0) -> TrialResult:
        """:func:`cohesive_hopper.engine.protocol.result`."""
        return protocol.result(state, t, wall_time)


class SimulatorBase(ProtocolMethods):
    """Build-time decisions and the shared reference force evaluation of this model's engines.

    Args:
        params: the scene. Its choices (integrator, solver, wall law, wall attraction) are
            resolved here, once; the step only runs them.
    """

    backend = "base"
    drops_removed = True
    #: the placements' sequential test, compiled (``None``: run as Python; see ``init``)
    placement_fit: Callable[..., int] | None = None

    def __init__(self, params: Params) -> None:
        self.params = params
        self.walls = geometry.hopper_walls(params)
        num = params.numerics
        self.integrator = make_integrator(num.integrator, num.rtol * params.droplets.radius)
        self.tableau = self.integrator.tableau
        self.solver = make_solver(num.solver, num.sweeps, num.cg_tol)
        inter = params.interactions
        self.pressure = inter.osmotic_pressure
        self.wall_repulsion = forces.WALL_REPULSION[inter.wall_law]
        self.wall_attraction = bool(inter.wall_attraction) and self.pressure > 0
        self.range = forces.interaction_range(params.r_max, inter)
        self.skin = num.skin * params.droplets.radius
        self.dt = params.dt
        # a speed above this means the step blew up: in a sound step no droplet moves faster than
        # a full-overlap spring force over the drag
        self.v_runaway = 10.0 * inter.f0 / (inter.c * params.droplets.radius)
        # nor does any droplet jump by half a radius in one step: that would let it tunnel through
        # a neighbour or a wall (the step is far beyond its stability limit)
        self.max_jump = 0.5 * params.droplets.radius * (1 - 3 * params.droplets.polydispersity)
        self.solve_iterations = 0
        self._radii_cache: tuple | None = None

    # -- construction -------------------------------------------------------------------------
    def init(self, seeds: Sequence[int]) -> State:
        """A new batch: radii and placement from each trial's seed, exit closed."""
        return initial_state(self.params, seeds, self.placement_fit)

    # -- the reference force evaluation -------------------------------------------------------
    def forces(
        self,
        pos: np.ndarray,
        radius: np.ndarray,
        alive: np.ndarray,
        floor: np.ndarray,
        g: np.ndarray,
        pairs: neighbors.PairList,
    ) -> tuple[np.ndarray, Coupling]:
        """Conservative forces and the viscous coupling at positions ``pos`` [k, n, 2].

        The laws of :mod:`cohesive_hopper.model.laws` lifted over the pair list and the wall
        objects: pair forces are summed per droplet with :func:`numpy.bincount` in pair order, the
        three wall objects left to right, then gravity -g_s R^3 along y.

        Returns:
            (F, coupling): F flat [k * n, 2]; the coupling for the velocity solve.
        """
        k, n, _ = pos.shape
        m = k * n
        inter = self.params.interactions
        flat = pos.reshape(m, 2)
        rflat = radius.reshape(m)
        i, j = pairs.i, pairs.j
        ri, rj = self._pair_radii(pairs, radius)
        dx = flat[i, 0] - flat[j, 0]
        dy = flat[i, 1] - flat[j, 1]
        r = np.sqrt(dx * dx + dy * dy)
        f, wv = forces.pair_kernel(r, ri, rj, inter, self.pressure)
        scale = f / np.maximum(r, 1e-12)
        fx = scale * dx
        fy = scale * dy
        F = np.empty((m, 2))
        F[:, 0] = np.bincount(i, fx, minlength=m) - np.bincount(j, fx, minlength=m)
        F[:, 1] = np.bincount(i, fy, minlength=m) - np.bincount(j, fy, minlength=m)
        nb = (np.bincount(i, wv, minlength=m) + np.bincount(j, wv, minlength=m)).astype(float)
        # walls: one closest point per wall object; the floor only where the exit is closed
        any_floor = bool(floor.any())
        sep, dist = geometry.closest_points(flat, self.walls, floor=any_floor)  # [m,o,2], [m,o]
        fw, wvw = forces.wall_kernel(
            dist, rflat[:, None], inter, self.pressure, self.wall_repulsion, self.wall_attraction
        )
        on = alive.reshape(m)[:, None]
        if any_floor:
            on = on & np.stack([np.ones(k, bool), np.ones(k, bool), floor], axis=1).repeat(n, 0)
        fw = np.where(on, fw, 0.0)
        wvw = np.where(on, wvw, 0.0)
        fs = fw / np.maximum(dist, 1e-12)
        F[:, 0] += np.sum(fs * sep[..., 0], axis=1)
        F[:, 1] += np.sum(fs * sep[..., 1], axis=1)
        nb += wvw.sum(axis=1)
        F[:, 1] -= (g[:, None] * radius**3).reshape(m)
        af = alive.reshape(m)
        F[~af] = 0.0
        drag = inter.c * rflat**2
        cp = Coupling(i=i, j=j, w=inter.b * wv, diag=drag + inter.b * nb * af, drag=drag, k=k, n=n)
        return F, cp

    def _pair_radii(
        self, pairs: neighbors.PairList, radius: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Radii of the pair members [P], gathered once per pair list and radius array."""
        cache = self._radii_cache
        if cache is None or cache[0] is not pairs or cache[1] is not radius:
            rflat = radius.reshape(-1)
            cache = (pairs, radius, rflat[pairs.i], rflat[pairs.j])
            self._radii_cache = cache
        return cache[2], cache[3]

    def pair_list(self, state: State) -> neighbors.PairList:
        """The reference Verlet list of ``state`` (its own if still valid, else rebuilt)."""
        p = state.pairs
        if (
            not isinstance(p, neighbors.PairList)
            or p.ref_pos.shape != state.pos.shape
            or p.needs_rebuild(state.pos, state.alive)
        ):
            p = neighbors.build(state.pos, state.alive, self.range, self.skin)
        return p

    def velocity(
        self, pos: np.ndarray, v_guess: np.ndarray, state: State, pairs: neighbors.PairList
    ) -> np.ndarray:
        """Overdamped velocities [k, n, 2] at ``pos`` (warm start ``v_guess``)."""
        k, n, _ = pos.shape
        F, cp = self.forces(pos, state.radius, state.alive, state.floor, state.g, pairs)
        v, it = self.solver(F, cp, v_guess.reshape(k * n, 2))
        self.solve_iterations += it
        return v.reshape(k, n, 2)

    # -- numerical health -------------------------------------------------------------------
    def estimate_limit(self, state: State, t: int) -> float:
        """Linear stability limit of trial t's packing [time] (NaN if it cannot be found)."""
        return diagnostics.estimate_limit(self, state, t)

    def step_size(self, state: State, dt: float | None) -> tuple[float, np.ndarray]:
        """(h, h_trial): the step asked for (``dt`` or params.dt) and each trial's [k]."""
        h = protocol.requested_dt(self.params, dt)
        return h, protocol.phase_dt(self.params, state, h, dt is not None)
