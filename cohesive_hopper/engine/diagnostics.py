"""Numerical health of a run: the instability error and the checks that raise it.

A step beyond the stability limit does not always blow up. Far beyond it positions and
velocities become non-finite or run away (:func:`check_finite`) or a droplet jumps by half a
radius in one step; just beyond it a packing that should come to rest chatters forever in a
bounded oscillation and flows too fast (:func:`check_chatter`). Every check raises
:class:`NumericalInstabilityError` naming dt, the integrator and solver, and the linear stability
limit estimated for the packing (:mod:`cohesive_hopper.engine.linear_stability`), so an unstable run
stops with an error that says so and never returns garbage.

The functions take the simulator (any backend) for its parameters, tableau and thresholds.
"""

from __future__ import annotations

import numpy as np

from . import events, linear_stability
from .contract import Engine
from .protocol import max_speed_in_hopper
from .state import DONE, State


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


# chatter: a packing that should come to rest keeps moving (see check_chatter)
CHATTER_MIN_STEPS = 20
CHATTER_WINDOWS = 4  # consecutive advance calls (of >= 20 steps) showing it before raising
CHATTER_PATH_RATIO = 20.0
CHATTER_STAGE_RATIO = 1e3

#: the instability errors estimate the packing's stability limit only up to this many droplets:
#: the estimate builds dense matrices, O(N^2) in memory and O(N^3) in time (about 100 MB and two
#: minutes at 400 droplets; 10,000 droplets would need tens of gigabytes), so above it an error
#: is raised at once, saying the limit was not estimated
LIMIT_MAX_DROPLETS = 1000


def hopper_motion(
    old: State, new: State, path: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`check_chatter` reads of one advance call, per trial [k].

    With m the droplets alive before the call and above the exit after it:

    Returns:
        (paths, net, v_start, v_end, counted): the summed path lengths ``path`` [length] and
        the summed net displacements |x_new - x_old| [length] of the droplets m; the largest
        speed above the exit before and after the call [length / time]; the number of droplets
        m. A compiled backend may compute these itself (sums in another order agree to
        rounding).
    """
    m = new.in_hopper & old.alive
    net = np.sqrt(np.sum((new.pos - old.pos) ** 2, axis=-1))
    return (
        np.sum(np.where(m, path, 0.0), axis=1),
        np.sum(np.where(m, net, 0.0), axis=1),
        max_speed_in_hopper(old),
        max_speed_in_hopper(new),
        m.sum(axis=1),
    )


def check_chatter(
    sim: Engine,
    old: State,
    new: State,
    path: np.ndarray | None,
    last_speed: np.ndarray,
    max_step: np.ndarray,
    n_steps: int,
    h_trial: np.ndarray,
    motion: tuple[np.ndarray, ...] | None = None,
) -> State:
    """Raise :class:`NumericalInstabilityError` if a trial chatters instead of relaxing.

    Returns ``new`` with its chatter counters updated. ``path`` [k, n] is each droplet's path
    length over the call; ``motion`` may give :func:`hopper_motion` instead (then ``path`` is
    not read).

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
    jump = events.jumped(max_step, sim.max_jump)
    if jump.any():
        t = int(np.flatnonzero(jump)[0])
        raise_unstable(
            sim,
            f"a droplet of trial {t} moved {max_step[t]:.3g} R in one step",
            float(h_trial[t]),
            old,
            t,
        )
    if n_steps < CHATTER_MIN_STEPS or sim.tableau.adaptive:
        return new
    pr = sim.params.protocol
    if motion is None:
        motion = hopper_motion(old, new, path)
    P, Nt, v_start, v_end, counted = motion
    running = (old.phase != DONE) & (counted > 0)
    # speeds below the clog threshold, or at rounding level (1e-13 of the contact speed
    # f0 / (c R)), are rest whatever they do
    floor = np.maximum(pr.clog_speed * new.g, 1e-13 * sim.v_runaway / 10.0)
    moving = running & (v_end > floor) & (v_end >= 0.5 * v_start)
    bad = moving & ((P > CHATTER_PATH_RATIO * Nt) | (v_end > CHATTER_STAGE_RATIO * last_speed))
    prev = old.chatter if old.chatter is not None else np.zeros(old.k, np.int64)
    count = np.where(bad, prev + 1, 0)
    new = new.replace(chatter=count)
    if not (count >= CHATTER_WINDOWS).any():
        return new
    t = int(np.flatnonzero(count >= CHATTER_WINDOWS)[0])
    h = float(h_trial[t])
    limit = estimate_limit(sim, new, t)
    t0 = sim.params.t0
    raise NumericalInstabilityError(
        f"numerical instability: trial {t} (seed {int(new.seed[t])}) chatters instead of "
        f"relaxing (fastest droplet {v_end[t]:.3g} = {v_end[t] / new.g[t]:.3g} g_s, paths "
        f"{P[t]:.3g} vs net displacement {Nt[t]:.3g} over the last {n_steps} steps, "
        f"{CHATTER_WINDOWS} windows in a row) at dt = {h:.4g} "
        f"({h / t0:.3g} t0, integrator {sim.tableau.name}, solver "
        f"{sim.params.numerics.solver}); {limit_text(limit, t0, new, t)}; reduce numerics.dt",
        dt=h,
        limit=limit,
    )


def estimate_limit(sim: Engine, state: State, t: int) -> float:
    """Linear stability limit of trial t's packing [time]; NaN if it cannot be found, or
    without trying if the trial holds more than :data:`LIMIT_MAX_DROPLETS` living droplets."""
    if int(np.count_nonzero(state.alive[t])) > LIMIT_MAX_DROPLETS:
        return float("nan")
    try:
        return linear_stability.estimate_limit(sim, state, t)
    except Exception:  # noqa: BLE001 - the estimate must not hide the error itself
        return float("nan")


def limit_text(limit: float, t0: float, state: State, t: int) -> str:
    """The clause of an instability error that quotes the estimated limit (or says why not)."""
    alive = int(np.count_nonzero(state.alive[t]))
    if alive > LIMIT_MAX_DROPLETS:
        return (
            f"linear stability limit not estimated ({alive} droplets; the estimate's dense "
            f"matrices are built up to {LIMIT_MAX_DROPLETS})"
        )
    return (
        f"estimated linear stability limit of this packing dt = {limit:.4g} ({limit / t0:.3g} t0)"
    )


def check_finite(
    sim: Engine, pos: np.ndarray, vel: np.ndarray, h: float, vmax: float | None = None
) -> None:
    """Raise :class:`NumericalInstabilityError` if a position is not finite or a velocity
    component is not finite or exceeds ``sim.v_runaway``. A backend that has the largest
    |velocity component| already passes it as ``vmax`` (NaN if any position or velocity is not
    finite)."""
    if vmax is None:
        vmax = float(np.max(np.abs(vel), initial=0.0))
        if not np.isfinite(pos).all():
            vmax = float("nan")
    if not np.isfinite(vmax) or vmax > sim.v_runaway:
        raise_unstable(sim, f"velocities reached {vmax:.3g} (limit {sim.v_runaway:.3g})", h)


def raise_unstable(
    sim: Engine, what: str, h: float, state: State | None = None, t: int = 0
) -> None:
    """Raise :class:`NumericalInstabilityError` naming dt and, when the state before the
    failure is given, the estimated stability limit of trial t's packing."""
    limit = estimate_limit(sim, state, t) if state is not None else float("nan")
    t0 = sim.params.t0
    est = f"; {limit_text(limit, t0, state, t)}" if state is not None else ""
    raise NumericalInstabilityError(
        f"numerical instability: {what} at dt = {h:.4g} ({h / t0:.3g} t0, "
        f"integrator {sim.tableau.name}, solver {sim.params.numerics.solver}){est}; "
        f"reduce numerics.dt",
        dt=h,
        limit=limit,
    )
