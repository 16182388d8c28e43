"""The pymunk backend's simulator: the backend contract over one Chipmunk space per trial."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ....model import geometry
from ....model.params import Params
from ... import forces, neighbors, protocol
from ...diagnostics import NumericalInstabilityError
from ...state import DONE, State, TrialResult, initial_state
from ...velocity import solver_kind
from ..base import ProtocolMethods
from .forces import batched_forces, pair_callback, wall_callback
from .space import TrialSpace, import_pymunk

ATTRACTION_MODES = ("callback", "batched", "off")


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
        law = params.interactions.contact_law
        if law != "durian":
            raise ValueError(
                "the pymunk backends take contact_law 'durian' only (their contacts are hard "
                f"discs); got contact_law={law!r}: run it on the numpy or numba backend"
            )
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
        self._trials: dict[int, TrialSpace] = {}
        self._pairs: tuple[neighbors.PairList, int] | None = None
        self._pairs_key: tuple[int, ...] = ()
        self._pair_callback = pair_callback(self)
        self._wall_callback = wall_callback(self)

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
            s: TrialSpace(self, s, state.radius[t], state.pos[t]) for t, s in enumerate(seeds)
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

    def _trial(self, seed: int) -> TrialSpace:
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
        run: list[tuple[int, TrialSpace]] = []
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
