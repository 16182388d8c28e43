"""The trial protocol's decisions, as functions of (Params, State), shared by every backend.

Protocol of one trial (the paper's simulation section):

1. draw radii and place the droplets, without overlap, in the hopper closed by a floor
   (:func:`cohesive_hopper.engine.state.initial_state`);
2. let them settle until every droplet above the exit moves slower than ``settle_speed * g_s``;
3. open the exit; a droplet is *discharged* when its centre first crosses y = 0 (its exit time is
   interpolated within the step; the backends record it) and *removed* below
   y = -channel_length;
4. stop when all droplets are discharged (``"empty"``), when every droplet above the exit moves
   slower than ``clog_speed * g_s`` (``"clogged"``), or at ``max_time`` (``"timeout"``).

The backends only integrate (their ``advance``); every decision above is taken here, per trial,
at the fixed step counts the runner checks at, so a trial's result does not depend on its batch.
The tests themselves (settle, clog, exit, removal) are the functions of
:mod:`~cohesive_hopper.engine.events`, which the backends record exits and removals with.
"""

from __future__ import annotations

import dataclasses
import time as _time
from collections.abc import Callable, Sequence

import numpy as np

from ..model.checks import check_int, check_real
from ..model.params import Params
from . import events
from .contract import Backend
from .state import DISCHARGING, DONE, SETTLING, State, TrialResult, drop_removed

#: shrink a batch's arrays once the droplets left in its fullest trial fall to this fraction of n
DROP_FRACTION = 0.8


#: the residual speed of a settled packing under ``bs32`` is about this many times
#: rtol * g_s (measured in docs/speed.md: its step locks onto the stability limit)
BS32_RESIDUAL = 260.0


def check_runnable(params: Params) -> None:
    """Raise ValueError, before any work, for numerics the whole protocol cannot run soundly.

    An adaptive integrator (``bs32``) can run trials only with a tight tolerance: near rest its
    error control grows the step until it locks onto the stability limit of the packing
    (``tests/test_stability.py``), where the stiffest mode keeps a residual oscillation of about
    ``BS32_RESIDUAL * rtol * g_s``; unless that is below the clog threshold
    ``clog_speed * g_s`` the fastest droplet never falls below it and a clog would end as a
    ``"timeout"``. So ``bs32`` needs rtol < clog_speed / BS32_RESIDUAL (3.8e-9 at the
    ``fast`` threshold 1e-6; the speed-accuracy atlas runs it at 1e-9). It stays available for
    ``advance`` at any rtol (trajectories, stability studies).
    """
    num, pr = params.numerics, params.protocol
    if num.integrator == "bs32" and not BS32_RESIDUAL * num.rtol < pr.clog_speed:
        raise ValueError(
            f"numerics.rtol must be < protocol.clog_speed / {BS32_RESIDUAL:g} = "
            f"{pr.clog_speed / BS32_RESIDUAL:.3g} to run trials with the integrator 'bs32', got "
            f"{num.rtol:g}: its error control locks the step onto the packing's stability "
            f"limit, where a residual oscillation of about {BS32_RESIDUAL:g} rtol g_s would keep "
            "every clog above clog_speed (it would end as a timeout); or use euler, heun, rk4"
        )


def max_speed_in_hopper(state: State) -> np.ndarray:
    """Largest droplet speed above the exit, per trial [k] [length / time] (0 if none)."""
    sp = events.norm(state.vel[..., 0], state.vel[..., 1])
    return np.where(state.in_hopper, sp, 0.0).max(axis=1, initial=0.0)


def open_exit(state: State, which: np.ndarray) -> State:
    """Remove the floor of the trials ``which`` (bool [k]) and start their discharge."""
    which = np.asarray(which, bool) & (state.phase == SETTLING)
    return dataclasses.replace(
        state,
        floor=state.floor & ~which,
        phase=np.where(which, DISCHARGING, state.phase).astype(np.int8),
        settle_steps=np.where(which, state.steps, state.settle_steps),
        settle_time=np.where(which, state.time, state.settle_time),
    )


def update(params: Params, state: State) -> State:
    """Apply the protocol's criteria: open settled trials, end empty, clogged or timed-out ones."""
    pr = params.protocol
    vmax = max_speed_in_hopper(state)
    settled = (state.phase == SETTLING) & events.settled(vmax, state.g, pr.settle_speed)
    state = open_exit(state, settled) if settled.any() else state
    dis = state.phase == DISCHARGING
    n_ex = state.n_exited
    empty = dis & (n_ex == state.n)
    vmax = max_speed_in_hopper(state)
    clog = dis & ~empty & events.clogged(vmax, state.g, pr.clog_speed) & (~settled)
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


def result(state: State, t: int, wall_time: float = 0.0) -> TrialResult:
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


def requested_dt(params: Params, dt: float | None) -> float:
    """The step an ``advance`` call takes [time]: ``dt`` when given, else ``params.dt``.

    The one check of a step given to ``advance`` (every backend calls this): a finite number
    > 0. ``params.dt`` itself was checked when the parameters were made (``Numerics.dt``)."""
    if dt is None:
        return params.dt
    return check_real("dt", dt, 0.0, None, lo_open=True)


def check_steps(n_steps: int) -> int:
    """The number of steps of an ``advance`` call: an integer >= 0 (every backend calls this)."""
    return check_int("n_steps", n_steps, 0, None)


def phase_dt(params: Params, state: State, h: float, explicit: bool) -> np.ndarray:
    """Step of each trial [k] [time]: ``numerics.settle_dt`` while settling (if set and no
    explicit step was asked for), else ``h``."""
    sd = params.numerics.settle_dt
    if explicit or sd is None:
        return np.full(state.k, h)
    return np.where(state.phase == SETTLING, sd * params.t0, h)


# ---------------------------------------------------------------------------------------------
# The whole protocol for one batch, on any backend's simulator
# ---------------------------------------------------------------------------------------------


def run_batch_on(
    sim: Backend,
    seeds: Sequence[int],
    progress: Callable[[TrialResult], None] | None = None,
    drop: bool = True,
) -> list[TrialResult]:
    """Run the whole protocol for the trials ``seeds`` in one batch on the simulator ``sim``.

    Trials leave the batch as they finish (so finished trials cost nothing), and with ``drop``
    discharged droplets leave the arrays once they are removed below the channel (see
    :func:`~cohesive_hopper.engine.state.drop_removed`; results are the same bit for bit, only
    cheaper; backends that keep their own bodies, like pymunk, keep every droplet).
    ``progress(result)`` is called for each trial as it ends. Results come back in seed order.
    """
    params = sim.params
    check_runnable(params)
    drop = drop and sim.drops_removed
    state = sim.init(seeds)
    every = params.protocol.check_every
    slot = np.arange(len(seeds))
    out: list[TrialResult | None] = [None] * len(seeds)
    gone: list[list[np.ndarray]] = [[] for _ in seeds]  # exit times of droplets taken out
    t_start = _time.perf_counter()
    while state.k:
        state = sim.advance(state, every)
        state = update(params, state)
        done = state.phase == DONE
        if done.any():
            wall = (_time.perf_counter() - t_start) / len(seeds)
            for t in np.flatnonzero(done):
                res = result(state, t, wall)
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


def settled_piles(sim: Backend, seeds: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(positions [n, 2], radii [n]) of each trial at the moment its exit opens: the settled pile
    of the protocol, from any backend's simulator."""
    st = sim.init(seeds)
    out: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(seeds)
    while any(o is None for o in out):
        st = update(sim.params, sim.advance(st, sim.params.protocol.check_every))
        for t in range(st.k):
            if out[t] is None and st.phase[t] != SETTLING:
                out[t] = (st.pos[t].copy(), st.radius[t].copy())
    return [o for o in out if o is not None]
