"""The batched reference engine: state, force evaluation, stepping, exits and the trial protocol.

The state carries a leading trial axis: positions are ``[k, n, 2]`` for k independent trials of
n droplets each. Every trial evolves as if it were alone: pair lists never mix trials, forces of a
trial are summed in a fixed order, the velocity solve stops on each trial's own residual, and the
protocol decisions (open the exit, declare a clog) are taken per trial at fixed step counts. Hence
k trials in one batch equal the same trials run one by one, bit for bit.

Protocol of one trial (the paper's simulation section):

1. draw radii and place the droplets at random, without overlap, in the hopper closed by a floor;
2. let them settle until every droplet above the exit moves slower than ``settle_speed * g_s``;
3. open the exit; a droplet is *discharged* when its centre first crosses y = 0 (its exit time is
   interpolated within the step) and *removed* below y = -channel_length;
4. stop when all droplets are discharged (``"empty"``), when every droplet above the exit moves
   slower than ``clog_speed * g_s`` (``"clogged"``), or at ``max_time`` (``"timeout"``).
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import forces, geometry, integrators, neighbors
from .params import Params
from .velocity import Coupling, make_solver

SETTLING, DISCHARGING, DONE = 0, 1, 2


class NumericalInstabilityError(RuntimeError):
    """The integration blew up (non-finite or runaway velocities) or chatters; dt is too large.

    Attributes:
        dt: the step that failed [time].
        limit: the estimated linear stability limit of the packing [time] (NaN if unknown).
    """

    def __init__(self, message: str, dt: float = float("nan"), limit: float = float("nan")) -> None:
        super().__init__(message)
        self.dt = dt
        self.limit = limit


# chatter: a packing that should come to rest keeps moving (see Simulator._check_chatter)
CHATTER_MIN_STEPS = 20
CHATTER_WINDOWS = 4  # consecutive advance calls (of >= 20 steps) showing it before raising
CHATTER_PATH_RATIO = 20.0
CHATTER_STAGE_RATIO = 1e3


@dataclass(frozen=True)
class State:
    """Batched simulation state (immutable; :meth:`Simulator.advance` returns a new one).

    Attributes:
        pos: droplet centres [k, n, 2] [length].
        vel: velocities of the last evaluation [k, n, 2] [length / time].
        radius: radii [k, n] [length].
        alive: droplet still in the system (not removed below the channel) [k, n].
        exited: centre has crossed below the exit (counted once) [k, n].
        exit_time: time of that crossing, NaN if none [k, n] [time].
        time: simulated time of each trial [k] [time].
        g: current effective gravity of each trial [k].
        floor: exit closed by the temporary floor [k].
        phase: SETTLING, DISCHARGING or DONE [k].
        steps: steps taken [k]; settle_steps, settle_time: at the opening [k].
        seed: the seed of each trial [k].
        status: "" while running, then "empty", "clogged" or "timeout" [k].
        pairs: the batch's Verlet list (internal).
        step_size: the next step of each trial for an adaptive integrator [k] [time]; ``None``
            until the first adaptive step (then ``params.dt`` is the first step).
        chatter: consecutive :meth:`Simulator.advance` calls in which each trial showed the
            signature of chatter [k] (internal; ``None`` before the first call).
    """

    pos: np.ndarray
    vel: np.ndarray
    radius: np.ndarray
    alive: np.ndarray
    exited: np.ndarray
    exit_time: np.ndarray
    time: np.ndarray
    g: np.ndarray
    floor: np.ndarray
    phase: np.ndarray
    steps: np.ndarray
    settle_steps: np.ndarray
    settle_time: np.ndarray
    seed: np.ndarray
    status: np.ndarray
    pairs: neighbors.PairList | None = field(default=None, repr=False)
    step_size: np.ndarray | None = None
    chatter: np.ndarray | None = None

    @property
    def k(self) -> int:
        """Number of trials in the batch."""
        return self.pos.shape[0]

    @property
    def n(self) -> int:
        """Droplets per trial."""
        return self.pos.shape[1]

    @property
    def n_exited(self) -> np.ndarray:
        """Droplets discharged so far [k]."""
        return self.exited.sum(axis=1)

    @property
    def in_hopper(self) -> np.ndarray:
        """Droplets alive and above the exit [k, n]."""
        return self.alive & (self.pos[..., 1] > 0.0)

    def select(self, idx: np.ndarray | Sequence[int]) -> State:
        """Sub-batch of the trials ``idx`` (their pair list is rebuilt on the next step)."""
        idx = np.asarray(idx)
        kw = {
            f.name: getattr(self, f.name)[idx]
            for f in dataclasses.fields(self)
            if f.name != "pairs" and getattr(self, f.name) is not None
        }
        return State(**kw, pairs=None)

    def replace(self, **kw: Any) -> State:
        """Copy with fields replaced (e.g. ``state.replace(g=new_g)`` to tilt)."""
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True)
class TrialResult:
    """Outcome of one trial.

    Attributes:
        seed: the trial's seed.
        status: "empty" (all discharged), "clogged", or "timeout".
        clogged: status == "clogged".
        avalanche: droplets discharged before the clog (s); n if the hopper emptied.
        left: droplets not discharged.
        exit_times: exit time of every discharged droplet, sorted, measured from the opening
            [time].
        settle_time, discharge_time: simulated time of the two phases [time].
        settle_steps, discharge_steps: steps of the two phases.
        wall_time: seconds of computing (the batch's wall time shared equally).
    """

    seed: int
    status: str
    clogged: bool
    avalanche: int
    left: int
    exit_times: np.ndarray
    settle_time: float
    discharge_time: float
    settle_steps: int
    discharge_steps: int
    wall_time: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = dataclasses.asdict(self)
        d["exit_times"] = [float(x) for x in self.exit_times]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialResult:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["exit_times"] = np.asarray(d["exit_times"], float)
        return cls(**d)


def initial_state(params: Params, seeds: Sequence[int]) -> State:
    """A new batch at rest with the exit closed: radii and random non-overlapping placement from
    each trial's own ``numpy.random.default_rng(seed)`` (every backend starts from this)."""
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    k, n = len(seeds), params.droplets.n
    pos = np.empty((k, n, 2))
    rad = np.empty((k, n))
    for t, s in enumerate(seeds):
        rng = np.random.default_rng(s)
        rad[t] = geometry.draw_radii(params, rng)
        pos[t] = geometry.place_droplets(params, rad[t], rng)
    return State(
        pos=pos,
        vel=np.zeros((k, n, 2)),
        radius=rad,
        alive=np.ones((k, n), bool),
        exited=np.zeros((k, n), bool),
        exit_time=np.full((k, n), np.nan),
        time=np.zeros(k),
        g=np.full(k, params.gravity.g_s),
        floor=np.ones(k, bool),
        phase=np.zeros(k, np.int8),
        steps=np.zeros(k, np.int64),
        settle_steps=np.zeros(k, np.int64),
        settle_time=np.zeros(k),
        seed=np.asarray(seeds, np.int64),
        status=np.full(k, "", dtype="<U8"),
    )


class Simulator:
    """The reference (NumPy) engine for one :class:`Params`, decided once.

    Choices (solver, integrator, wall law) are bound when the simulator is built; the step only
    runs them. Use :meth:`init` for a new batch, :meth:`advance` to integrate, and
    :func:`run_trials` for the whole protocol.
    """

    backend = "numpy"
    #: the droplet axis may shrink between calls (see :func:`drop_removed`)
    drops_removed = True

    def __init__(self, params: Params) -> None:
        self.params = params
        self.walls = geometry.hopper_walls(params)
        num = params.numerics
        self.tableau = integrators.get(num.integrator)
        self.solver = make_solver(num.solver, num.sweeps, num.cg_tol)
        inter = params.interactions
        self.pressure = inter.osmotic_pressure
        r_max = params.droplets.radius * (1 + 3 * params.droplets.polydispersity)
        self.range = forces.interaction_range(r_max, inter)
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

    # -- construction -----------------------------------------------------------------------
    def init(self, seeds: Sequence[int]) -> State:
        """A new batch: radii and random non-overlapping placement from each trial's seed."""
        return initial_state(self.params, seeds)

    # -- physics ------------------------------------------------------------------------------
    def forces(
        self,
        pos: np.ndarray,
        radius: np.ndarray,
        alive: np.ndarray,
        floor: np.ndarray,
        g: np.ndarray,
        pairs: neighbors.PairList,
    ) -> tuple[np.ndarray, Coupling]:
        """Conservative forces and the viscous coupling at positions ``pos``.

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
        fw, wvw = forces.wall_kernel(dist, rflat[:, None], inter, self.pressure)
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

    def velocity(
        self, pos: np.ndarray, v_guess: np.ndarray, state: State, pairs: neighbors.PairList
    ) -> np.ndarray:
        """Overdamped velocities [k, n, 2] at ``pos`` (warm start ``v_guess``)."""
        k, n, _ = pos.shape
        F, cp = self.forces(pos, state.radius, state.alive, state.floor, state.g, pairs)
        v, it = self.solver(F, cp, v_guess.reshape(k * n, 2))
        self.solve_iterations += it
        return v.reshape(k, n, 2)

    # -- stepping -----------------------------------------------------------------------------
    def _pairs(self, state: State) -> neighbors.PairList:
        p = state.pairs
        if (
            not isinstance(p, neighbors.PairList)
            or p.ref_pos.shape != state.pos.shape
            or p.needs_rebuild(state.pos, state.alive)
        ):
            p = neighbors.build(state.pos, state.alive, self.range, self.skin)
        return p

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every trial of ``state`` by ``n_steps`` steps of ``dt`` (default params.dt).

        Trials whose phase is DONE are carried along unchanged. Exits and removals are recorded
        after every step. Raises :class:`NumericalInstabilityError` if positions or velocities
        become non-finite or run away.

        With an adaptive integrator (``bs32``) each of the ``n_steps`` is one *attempted* step
        per trial (counted in ``steps``); a rejected attempt leaves the trial where it was and
        shrinks its step. The first step is ``dt`` (default params.dt), later ones follow each
        trial's error control (``state.step_size``).
        """
        h = self.dt if dt is None else float(dt)
        if not h > 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        L = self.params.hopper.channel_length
        run = state.phase != DONE
        h_trial = self._phase_dt(state, h, dt)
        hvec = np.where(run, h_trial, 0.0)
        if self.tableau.adaptive and state.step_size is not None and dt is None:
            hvec = np.where(run, state.step_size, 0.0)
        pos, vel = state.pos, state.vel
        alive, exited = state.alive.copy(), state.exited.copy()
        exit_time, t = state.exit_time.copy(), state.time.copy()
        steps = state.steps.copy()
        path = np.zeros(alive.shape)
        last_speed = np.zeros(state.k)
        max_step = np.zeros(state.k)
        pairs = self._pairs(state)
        cur = dataclasses.replace(state, alive=alive)

        def field_fn(x: np.ndarray, vg: np.ndarray) -> np.ndarray:
            # reads `cur` and `pairs` as they are when called (both change on removals/rebuilds)
            return self.velocity(x, vg, cur, pairs)

        for _ in range(n_steps):
            if pairs.needs_rebuild(pos, alive):
                pairs = neighbors.build(pos, alive, self.range, self.skin)
            new_pos, vel, h_used, hvec = self._step(pos, vel, hvec, field_fn, alive)
            new_pos = np.where(alive[..., None], new_pos, pos)
            jumps = np.abs(new_pos - pos).reshape(state.k, -1).max(axis=1, initial=0.0)
            if not (jumps <= self.max_jump).all():  # also catches NaN
                bad = int(np.argmax(~(jumps <= self.max_jump)))
                self._raise_unstable(
                    f"a droplet of trial {bad} moved {jumps[bad]:.3g} R in one step",
                    float(h_trial[bad]),
                    state,
                    bad,
                )
            step_len = np.sqrt(np.sum((new_pos - pos) ** 2, axis=-1))
            path += step_len
            max_step = np.maximum(max_step, jumps)
            last_speed = step_len.max(axis=1, initial=0.0) / np.where(h_used > 0, h_used, np.inf)
            # discharge: first crossing of y = 0 with the exit open, time interpolated
            y0, y1 = pos[..., 1], new_pos[..., 1]
            cross = (~exited) & alive & (y1 < 0.0) & (~state.floor[:, None]) & run[:, None]
            if cross.any():
                frac = np.where(cross, y0 / np.where(cross, y0 - y1, 1.0), 0.0)
                exit_time = np.where(
                    cross, t[:, None] + np.clip(frac, 0, 1) * h_used[:, None], exit_time
                )
                exited = exited | cross
            gone = alive & (y1 < -L)
            pos = new_pos
            t = t + h_used
            steps = steps + run
            if gone.any():
                alive = alive & ~gone
                vel = np.where(alive[..., None], vel, 0.0)
                cur = dataclasses.replace(state, alive=alive)
                pairs = neighbors.build(pos, alive, self.range, self.skin)
        self._check_finite(pos, vel, float(h_trial.max(initial=h)))
        step_size = np.where(run, hvec, state.step_size if state.step_size is not None else h)
        new = dataclasses.replace(
            state,
            pos=pos,
            vel=vel,
            alive=alive,
            exited=exited,
            exit_time=exit_time,
            time=t,
            steps=steps,
            pairs=pairs,
            step_size=step_size if self.tableau.adaptive else None,
        )
        return self._check_chatter(state, new, path, last_speed, max_step, n_steps, h_trial)

    def _phase_dt(self, state: State, h: float, dt: float | None) -> np.ndarray:
        """Step of each trial [k]: ``numerics.settle_dt`` while settling (if set and no explicit
        ``dt`` is given), else ``h``."""
        sd = self.params.numerics.settle_dt
        if dt is not None or sd is None:
            return np.full(state.k, h)
        return np.where(state.phase == SETTLING, sd * self.params.t0, h)

    def _step(
        self,
        pos: np.ndarray,
        vel: np.ndarray,
        hvec: np.ndarray,
        field_fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
        alive: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One step of every trial: (new positions, last velocities, step taken [k], next [k]).

        Fixed-step methods take ``hvec``; an adaptive one takes it only where its error estimate
        accepts the step (else 0: the trial stays) and proposes the next step.
        """
        if not self.tableau.adaptive:
            new_pos, v = integrators.rk_step(pos, vel, hvec, field_fn, self.tableau)
            return new_pos, v, hvec, hvec
        atol = self.params.numerics.rtol * self.params.droplets.radius
        new_pos, v, ok, h_next = integrators.embedded_step(
            pos, vel, hvec, field_fn, self.tableau, alive, atol
        )
        return new_pos, v, np.where(ok, hvec, 0.0), np.where(hvec > 0, h_next, 0.0)

    def _check_chatter(
        self,
        old: State,
        new: State,
        path: np.ndarray,
        last_speed: np.ndarray,
        max_step: np.ndarray,
        n_steps: int,
        h_trial: np.ndarray,
    ) -> State:
        """Raise :class:`NumericalInstabilityError` if a trial chatters instead of relaxing.

        Returns ``new`` with its chatter counters updated.

        Just above the stability limit a packing does not blow up: its stiffest mode saturates
        into a bounded oscillation and the packing never comes to rest.
        Over the ``n_steps`` (>= 20) of one call a trial chatters when its fastest droplet in
        the hopper is not slowing down (speed at the end >= half the speed at the start, and
        above the clog threshold), while either

        * the droplets' paths are more than 20 times their net displacements (they oscillate
          step to step: Euler-like flips of an unstable real mode), or
        * the reported velocity (the last stage's) exceeds the actual displacement per step
          of the last step by 1000 times (the stages oscillate while the positions do not:
          the multi-stage form seen with RK4 and the lagged solve).

        A droplet squeezed into a stiff spot (a wall corner) can oscillate for a while and
        then move on, so the error is raised only when a trial has shown the signature in
        ``CHATTER_WINDOWS`` consecutive calls.

        Speeds at rounding level (1e-13 f0 / (c R)) never count. In a stable run both ratios stay
        near 1 (smooth overdamped flow), and at most ~100
        for the stiffest mode decaying just below the limit. Adaptive methods are exempt:
        their error control shrinks the step instead.

        Far above the limit a step can fling droplets apart (through the walls, into free
        fall) without any non-finite value: a droplet moving more than ``max_jump`` in one step
        (largest coordinate change ``max_step`` [k]) is an instability too, whatever the method
        (the reference checks it after every step; a backend may report it here).
        """
        jump = ~(max_step <= self.max_jump)
        if jump.any():
            t = int(np.flatnonzero(jump)[0])
            self._raise_unstable(
                f"a droplet of trial {t} moved {max_step[t]:.3g} R in one step",
                float(h_trial[t]),
                old,
                t,
            )
        if n_steps < CHATTER_MIN_STEPS or self.tableau.adaptive:
            return new
        pr = self.params.protocol
        m = new.in_hopper & old.alive
        net = np.sqrt(np.sum((new.pos - old.pos) ** 2, axis=-1))
        P = np.sum(np.where(m, path, 0.0), axis=1)
        Nt = np.sum(np.where(m, net, 0.0), axis=1)
        v_end = self.max_speed_in_hopper(new)
        v_start = self.max_speed_in_hopper(old)
        running = (old.phase != DONE) & (m.sum(axis=1) > 0)
        # speeds below the clog threshold, or at rounding level (1e-13 of the contact speed
        # f0 / (c R)), are rest whatever they do
        floor = np.maximum(pr.clog_speed * new.g, 1e-13 * self.v_runaway / 10.0)
        moving = running & (v_end > floor) & (v_end >= 0.5 * v_start)
        bad = moving & ((P > CHATTER_PATH_RATIO * Nt) | (v_end > CHATTER_STAGE_RATIO * last_speed))
        prev = old.chatter if old.chatter is not None else np.zeros(old.k, np.int64)
        count = np.where(bad, prev + 1, 0)
        new = dataclasses.replace(new, chatter=count)
        if not (count >= CHATTER_WINDOWS).any():
            return new
        t = int(np.flatnonzero(count >= CHATTER_WINDOWS)[0])
        h = float(h_trial[t])
        limit = self._estimate_limit(new, t)
        t0 = self.params.t0
        raise NumericalInstabilityError(
            f"numerical instability: trial {t} (seed {int(new.seed[t])}) chatters instead of "
            f"relaxing (fastest droplet {v_end[t]:.3g} = {v_end[t] / new.g[t]:.3g} g_s, paths "
            f"{P[t]:.3g} vs net displacement {Nt[t]:.3g} over the last {n_steps} steps, "
            f"{CHATTER_WINDOWS} windows in a row) at dt = {h:.4g} "
            f"({h / t0:.3g} t0, integrator {self.tableau.name}, solver "
            f"{self.params.numerics.solver}); estimated linear stability limit of this packing "
            f"dt = {limit:.4g} ({limit / t0:.3g} t0); reduce numerics.dt",
            dt=h,
            limit=limit,
        )

    def _estimate_limit(self, state: State, t: int) -> float:
        """Linear stability limit of trial t's packing [time]; NaN if it cannot be found."""
        try:
            from .stability import estimate_limit

            return estimate_limit(self, state, t)
        except Exception:  # noqa: BLE001 - the estimate must not hide the error itself
            return float("nan")

    def _check_finite(self, pos: np.ndarray, vel: np.ndarray, h: float) -> None:
        vmax = float(np.max(np.abs(vel), initial=0.0))
        if not (np.isfinite(pos).all() and np.isfinite(vmax)) or vmax > self.v_runaway:
            self._raise_unstable(f"velocities reached {vmax:.3g} (limit {self.v_runaway:.3g})", h)

    def _raise_unstable(self, what: str, h: float, state: State | None = None, t: int = 0) -> None:
        """Raise :class:`NumericalInstabilityError` naming dt and, when the state before the
        failure is given, the estimated stability limit of trial t's packing."""
        limit = self._estimate_limit(state, t) if state is not None else float("nan")
        t0 = self.params.t0
        est = (
            f"; estimated linear stability limit of this packing dt = {limit:.4g} "
            f"({limit / t0:.3g} t0)"
            if state is not None
            else ""
        )
        raise NumericalInstabilityError(
            f"numerical instability: {what} at dt = {h:.4g} ({h / t0:.3g} t0, "
            f"integrator {self.tableau.name}, solver {self.params.numerics.solver}){est}; "
            f"reduce numerics.dt",
            dt=h,
            limit=limit,
        )

    # -- protocol decisions ------------------------------------------------------------------
    def max_speed_in_hopper(self, state: State) -> np.ndarray:
        """Largest droplet speed above the exit, per trial [k] (0 if none)."""
        sp = np.sqrt(state.vel[..., 0] ** 2 + state.vel[..., 1] ** 2)
        return np.where(state.in_hopper, sp, 0.0).max(axis=1, initial=0.0)

    def open_exit(self, state: State, which: np.ndarray) -> State:
        """Remove the floor of the trials ``which`` (bool [k]) and start their discharge."""
        which = np.asarray(which, bool) & (state.phase == SETTLING)
        return dataclasses.replace(
            state,
            floor=state.floor & ~which,
            phase=np.where(which, DISCHARGING, state.phase).astype(np.int8),
            settle_steps=np.where(which, state.steps, state.settle_steps),
            settle_time=np.where(which, state.time, state.settle_time),
        )

    def update_protocol(self, state: State) -> State:
        """Apply the protocol's criteria: open settled trials, end empty/clogged/timed-out ones."""
        pr = self.params.protocol
        vmax = self.max_speed_in_hopper(state)
        settled = (state.phase == SETTLING) & (vmax < pr.settle_speed * state.g)
        state = self.open_exit(state, settled) if settled.any() else state
        dis = state.phase == DISCHARGING
        n_ex = state.n_exited
        empty = dis & (n_ex == state.n)
        vmax = self.max_speed_in_hopper(state)
        clog = dis & ~empty & (vmax < pr.clog_speed * state.g) & (~settled)
        timeout = (state.phase != DONE) & ~empty & ~clog & (state.time >= pr.max_time)
        status = state.status.copy()
        status[empty] = "empty"
        status[clog] = "clogged"
        status[timeout] = "timeout"
        done = empty | clog | timeout
        if not done.any():
            return state
        return dataclasses.replace(
            state, status=status, phase=np.where(done, DONE, state.phase).astype(np.int8)
        )

    def result(self, state: State, t: int, wall_time: float = 0.0) -> TrialResult:
        """The :class:`TrialResult` of trial ``t`` of a finished batch."""
        ex = state.exited[t]
        times = np.sort(state.exit_time[t][ex] - state.settle_time[t])
        n_ex = int(ex.sum())
        status = str(state.status[t])
        return TrialResult(
            seed=int(state.seed[t]),
            status=status,
            clogged=status == "clogged",
            avalanche=n_ex,
            left=state.n - n_ex,
            exit_times=times,
            settle_time=float(state.settle_time[t]),
            discharge_time=float(state.time[t] - state.settle_time[t]),
            settle_steps=int(state.settle_steps[t]),
            discharge_steps=int(state.steps[t] - state.settle_steps[t]),
            wall_time=wall_time,
        )


#: shrink a batch's arrays once the droplets left in its fullest trial fall to this fraction of n
DROP_FRACTION = 0.8


def drop_removed(state: State) -> tuple[State, list[np.ndarray]]:
    """Take the droplets removed below the channel out of the batch's arrays.

    Each trial keeps its droplets in their order, those still in the system first; the droplet
    axis shrinks to the largest number left in any trial (in the other trials the extra slots
    hold removed droplets, masked as before). Every droplet taken out has been discharged, so
    ``n - n_exited`` (droplets left) and the empty criterion ``n_exited == n`` keep their
    meaning; what the arrays no longer hold is the exit time of each droplet taken out, which is
    returned per trial. Pairs are relabelled in the same order, every per-droplet sum runs over
    the same terms in the same order, and the sums over the droplet axis (the conjugate-gradient
    dot products) are sequential, so the trajectories are unchanged bit for bit.

    Returns:
        (state, gone): the shrunk state (its pair list is rebuilt on the next step) and, for each
        trial, the absolute exit times of the droplets taken out [time].
    """
    left = state.alive.sum(axis=1)
    keep = int(left.max(initial=0))
    order = np.argsort(~state.alive, axis=1, kind="stable")  # alive first, each in its order
    kept, out = order[:, :keep], order[:, keep:]
    if not np.take_along_axis(state.exited, out, axis=1).all():  # pragma: no cover - invariant
        raise AssertionError("a droplet removed from the system was never discharged")
    gone = [state.exit_time[t, out[t]] for t in range(state.k)]

    def take(a: np.ndarray) -> np.ndarray:
        idx = kept if a.ndim == 2 else kept[..., None]
        return np.take_along_axis(a, idx, axis=1)

    new = dataclasses.replace(
        state,
        pos=take(state.pos),
        vel=take(state.vel),
        radius=take(state.radius),
        alive=take(state.alive),
        exited=take(state.exited),
        exit_time=take(state.exit_time),
        pairs=None,
    )
    return new, gone


def settled_piles(sim: Simulator, seeds: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(positions [n, 2], radii [n]) of each trial at the moment its exit opens: the settled pile
    of the protocol, from any backend's simulator."""
    st = sim.init(seeds)
    out: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(seeds)
    while any(o is None for o in out):
        st = sim.update_protocol(sim.advance(st, sim.params.protocol.check_every))
        for t in range(st.k):
            if out[t] is None and st.phase[t] != SETTLING:
                out[t] = (st.pos[t].copy(), st.radius[t].copy())
    return [o for o in out if o is not None]


def run_batch(
    params: Params,
    seeds: Sequence[int],
    backend: str = "numpy",
    progress: Callable[[TrialResult], None] | None = None,
    drop: bool = True,
) -> list[TrialResult]:
    """Run the whole protocol for the trials ``seeds`` in one batch.

    Trials leave the batch as they finish (so finished trials cost nothing), and with ``drop``
    discharged droplets leave the arrays once they are removed below the channel (see
    :func:`drop_removed`; results are the same bit for bit, only cheaper; backends that keep
    their own bodies, like pymunk, keep every droplet). ``progress(result)`` is called for each
    trial as it ends. Results come back in seed order.
    """
    from .backends import make_simulator

    sim = make_simulator(params, backend)
    drop = drop and getattr(sim, "drops_removed", False)
    state = sim.init(seeds)
    every = params.protocol.check_every
    slot = np.arange(len(seeds))
    out: list[TrialResult | None] = [None] * len(seeds)
    gone: list[list[np.ndarray]] = [[] for _ in seeds]  # exit times of droplets taken out
    t_start = _time.perf_counter()
    while state.k:
        state = sim.advance(state, every)
        state = sim.update_protocol(state)
        done = state.phase == DONE
        if done.any():
            wall = (_time.perf_counter() - t_start) / len(seeds)
            for t in np.flatnonzero(done):
                res = sim.result(state, t, wall)
                if gone[slot[t]]:
                    res = _with_gone(res, gone[slot[t]], float(state.settle_time[t]))
                out[slot[t]] = res
                if progress is not None:
                    progress(res)
            keep = np.flatnonzero(~done)
            state = state.select(keep)
            slot = slot[keep]
        if (
            drop
            and state.k
            and state.n
            and state.alive.sum(axis=1).max() <= DROP_FRACTION * state.n
        ):
            state, taken = drop_removed(state)
            for t, times in enumerate(taken):
                gone[slot[t]].append(times)
    return [r for r in out if r is not None]


def _with_gone(res: TrialResult, gone: list[np.ndarray], settle_time: float) -> TrialResult:
    """``res`` with the droplets taken out of the arrays (:func:`drop_removed`) counted back."""
    times = np.concatenate(gone) - settle_time
    return dataclasses.replace(
        res,
        avalanche=res.avalanche + times.size,
        exit_times=np.sort(np.concatenate([res.exit_times, times])),
    )


def run_trials(
    params: Params,
    seeds: Sequence[int],
    batch_size: int = 8,
    backend: str = "numpy",
    progress: Callable[[TrialResult], None] | None = None,
    drop: bool = True,
) -> list[TrialResult]:
    """Run trials with the given seeds, ``batch_size`` at a time; same results for any batch size.

    Args:
        params: the scene.
        seeds: one seed per trial (see :func:`trial_seed`).
        batch_size: trials integrated together in one array.
        backend: engine backend name.
        progress: called with each :class:`TrialResult` as it finishes.
        drop: take removed droplets out of the arrays (:func:`drop_removed`); same results.
    """
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    seeds = list(seeds)
    out: list[TrialResult] = []
    for s in range(0, len(seeds), batch_size):
        out.extend(run_batch(params, seeds[s : s + batch_size], backend, progress, drop))
    return out


def trial_seed(root: int, *key: int) -> int:
    """Seed of one trial derived from a root seed and the trial's integer key (e.g. its index).

    Uses :class:`numpy.random.SeedSequence` (entropy ``root``, spawn key ``key``), so each trial
    is reproducible on its own whatever runs it and in whatever order.
    """
    ss = np.random.SeedSequence(int(root), spawn_key=tuple(int(x) for x in key))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
