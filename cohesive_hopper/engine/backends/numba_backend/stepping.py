"""The compiled backend's step loop: one trial's Runge-Kutta stage points (:func:`_stage_point`),
update (:func:`_combine`), step control (:func:`_control`), exits and list checks
(:func:`_move`), the loop over its steps (:func:`_run`), the packing of its living droplets, and
the loop over the trials of a batch, threaded and serial (:func:`_advance_batch`,
:func:`_advance_batch_serial`).

The kernel's arguments are the records of :mod:`.records`, passed from Python as plain tuples and
named again at the entry.
"""

from __future__ import annotations

import math
import types

import numpy as np

from .compiler import (
    _coordinate_change,
    _crosses_exit,
    _exit_time,
    _norm,
    _removed,
    inline_njit,
    njit,
    numba,
    pnjit,
)
from .forces import _forces, _pair_sums, _wall_mask, _wall_reach
from .pairs import _build_pairs, _needs_rebuild
from .records import (
    _OK,
    _OVERFLOW,
    O_H_NEXT,
    O_ITERS,
    O_JUMP,
    O_LAST_SPEED,
    O_NPAIRS,
    O_STATUS,
    O_STEPS,
    O_TIME,
    Drops,
    Lists,
    Out,
    Scratch,
    Spec,
    Tables,
    Trials,
)
from .solvers import _solve


@inline_njit
def _scratch(n, cap, stages, index):  # pragma: no cover - compiled
    """A trial's scratch (:data:`~.records.Scratch`) for n droplets, a list of ``cap`` pairs of
    the integer type of ``index`` and a method of ``stages`` stages."""
    return Scratch(
        np.empty((n, 2)),
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty((n, 6)),
        np.empty(cap, index.dtype),
        np.empty(cap, index.dtype),
        np.empty(cap),
        np.empty(n, np.int64),
        np.empty((7, n, 2)),
        np.empty((stages, n, 2)),
        np.empty((n, 2)),
        np.empty((n, 2)),
        np.empty((n, 2)),
    )


@inline_njit
def _stage_point(x, ks, ta, st, h, xs, alive, ref, skin):  # pragma: no cover - compiled
    """The point of stage st > 0 of a step h from x [n, 2]: xs = x + sum_l (h a_sl) k_l over
    the earlier stages' velocities ``ks`` [s, n, 2]. Returns whether every living droplet is
    still within a skin of ``ref`` there (so that the wall masks hold; NaN: they do not)."""
    n = x.shape[0]
    xs[:, :] = x
    for l in range(st):
        coef = ta[st, l]
        if coef != 0.0:
            hc = h * coef
            for q in range(n):
                xs[q, 0] = xs[q, 0] + hc * ks[l, q, 0]
                xs[q, 1] = xs[q, 1] + hc * ks[l, q, 1]
    far2 = 0.0
    for q in range(n):
        if alive[q]:
            ex = xs[q, 0] - ref[q, 0]
            ey = xs[q, 1] - ref[q, 1]
            far2 = max(far2, ex * ex + ey * ey)
    return far2 <= skin * skin


@inline_njit
def _combine(tb, ks, x, h, xn):  # pragma: no cover - compiled
    """The update xn = x + h sum_l b_l k_l [n, 2], summed from the first stage."""
    S = tb.shape[0]
    for q in range(x.shape[0]):
        for cc in range(2):
            incr = ks[0, q, cc] * tb[0]
            for l in range(1, S):
                incr = incr + tb[l] * ks[l, q, cc]
            xn[q, cc] = x[q, cc] + h * incr


@inline_njit
def _control(spec, te, ks, alive, h):  # pragma: no cover - compiled
    """The step control of an embedded pair: the error of the step h (largest |h sum_l e_l k_l|
    over the living droplets' coordinates, over ``spec.atol``) accepts or rejects it (a
    non-finite error rejects it) and sets the next step. Returns (accepted, the next step)."""
    S = te.shape[0]
    err = 0.0
    bad = False
    for q in range(alive.shape[0]):
        if not alive[q]:
            continue
        for cc in range(2):
            ev = ks[0, q, cc] * te[0]
            for l in range(1, S):
                ev = ev + te[l] * ks[l, q, cc]
            ev = abs(h * ev)
            if not math.isfinite(ev):
                bad = True
            elif ev > err:
                err = ev
    err = err / spec.atol
    ok = (not bad) and err <= 1.0 and h > 0
    if bad:
        fac = spec.min_factor
    elif err > 0:
        fac = min(max(spec.safety * err ** (-spec.err_exp), spec.min_factor), spec.max_factor)
    else:
        fac = spec.max_factor
    return ok, h * fac if h > 0 else 0.0


@inline_njit
def _move(x, xn, v, fused, b0, h, alive, exited, exit_time, ref, path, event):  # pragma: no cover
    """The step's move of the living droplets of x [n, 2] to their new positions (``xn``, or
    for ``fused`` explicit Euler x + h v b_0 computed here, with the same arithmetic): adds each
    one's step length to ``path``, records exits (:func:`~cohesive_hopper.engine.events.
    crosses_exit`, times interpolated in the step from time t of length h_used) and removals
    below y = -L, and measures the next step's list check on the way; ``event`` is
    (h_used, t, exit open, L, the largest coordinate change so far).

    Returns (a droplet was removed, the longest step, the largest squared distance from
    ``ref`` of the droplets left, the largest coordinate change so far (NaN counts as
    infinite))."""
    h_used, t, open_, L, jump = event
    gone = False
    big = 0.0
    far = 0.0
    for q in range(x.shape[0]):
        if not alive[q]:
            continue
        if fused:  # x + h k_0 b_0 with k_0 = v, as the general update
            xn0 = x[q, 0] + h * (v[q, 0] * b0)
            xn1 = x[q, 1] + h * (v[q, 1] * b0)
        else:
            xn0 = xn[q, 0]
            xn1 = xn[q, 1]
        ddx = xn0 - x[q, 0]
        ddy = xn1 - x[q, 1]
        dl = _norm(ddx, ddy)
        path[q] += dl
        if dl > big:
            big = dl
        # the jump check of the reference: largest coordinate change (NaN counts as a jump)
        cm = _coordinate_change(ddx, ddy)
        if not cm <= jump:
            jump = cm if math.isfinite(cm) else math.inf
        y0 = x[q, 1]
        if _crosses_exit(exited[q], True, open_, y0, xn1):
            exit_time[q] = _exit_time(t, y0, xn1, h_used)
            exited[q] = True
        x[q, 0] = xn0
        x[q, 1] = xn1
        if _removed(True, xn1, L):
            alive[q] = False
            gone = True
        else:  # the list check of the next step (_needs_rebuild), on the way
            ex = xn0 - ref[q, 0]
            ey = xn1 - ref[q, 1]
            d2 = ex * ex + ey * ey
            if d2 > far:
                far = d2
    return gone, big, far, jump


@njit
def _run(spec, tables, d, pi, pj, npairs, clock, n_steps, out_f, out_i):  # pragma: no cover
    """``n_steps`` steps of the droplets ``d`` of one trial, in place, from its list (pi, pj)
    [npairs] (-1: none) and its ``clock`` (floor closed, running, step h, time, step count);
    the outputs to ``out_f`` (time, next step size, largest displacement speed of the last step,
    largest coordinate change of any step) and ``out_i`` (status, pair count, steps, solve
    iterations). Returns the pair count, or -1 if the list outgrew its room (status overflow).

    The records are taken apart here, once per call, and the step's parts get the arrays they
    use: a record passed in the step loop costs a reference count taken and dropped per array
    of it, per pass (the kernel on records passed down was 0.87-0.92 as fast at 40 droplets).
    Called once per trial and call, it is compiled on its own rather than inlined (inlined with
    the packing, the first compilation took twice as long), and it allocates its scratch itself
    (from a function of its own, the compiled step does not see the arrays as new, and a
    40-droplet step ran at 0.86)."""
    x, vel, rad, alive, exited, exit_time, weight, ref, path = d
    ta, tb, te, wa, wb, wn = tables
    floor, run, h, tk, steps = clock
    n = x.shape[0]
    S = tb.shape[0]
    F, diag, drag, reach_w, acc, ci, cj, w, wmask, work, ks, xs, xn, v = _scratch(
        n, pi.shape[0], S, pi
    )
    _wall_reach(rad, spec, drag, reach_w)
    v[:, :] = vel
    adaptive = spec.adaptive
    skin = spec.skin
    h = h if run else 0.0
    iters = 0
    last_speed = 0.0
    jump = 0.0
    # explicit Euler (one stage, fixed step) needs no stage copies: its update, paths, exits and
    # the next step's list check run in one pass over the droplets, with the same arithmetic
    fused = S == 1 and not adaptive
    open_ = (not floor) and run  # the exit is open in a running trial
    walls = (wa, wb, wn)
    lim = 0.25 * skin * skin  # (the list check of _needs_rebuild: moved beyond skin / 2)
    stale = npairs >= 0 and _needs_rebuild(x, alive, ref, skin)
    # the wall segments near each droplet, refreshed with the list: between two builds every
    # droplet stays within skin / 2 of ref at the start of a step
    if npairs >= 0 and not stale:  # (a stale or missing list is rebuilt, with the mask, first)
        _wall_mask(ref, alive, wn, reach_w, skin, wmask)
    for _ in range(n_steps):
        if npairs < 0 or stale:
            npairs = _build_pairs(x, alive, spec.cutoff, pi, pj)
            if npairs < 0:
                out_i[O_STATUS] = _OVERFLOW
                return -1
            ref[:, :] = x
            _wall_mask(ref, alive, wn, reach_w, skin, wmask)
        # stages: k_s = v(x_s), each solve warm-started from the last v
        for st in range(S):
            xst = x  # the first stage is at x itself, where the wall masks hold
            use_mask = True
            if st > 0:
                use_mask = _stage_point(x, ks, ta, st, h, xs, alive, ref, skin)
                xst = xs
            nc = _pair_sums(spec, xst, rad, pi, pj, npairs, acc, ci, cj, w)
            _forces(
                spec,
                xst,
                rad,
                alive,
                weight,
                floor,
                walls,
                use_mask,
                wmask,
                acc,
                drag,
                reach_w,
                F,
                diag,
            )
            iters += _solve(spec, F, diag, drag, ci, cj, w, nc, v, work)
            if not fused:
                ks[st] = v
        if not fused:
            _combine(tb, ks, x, h, xn)
        h_used = h
        h_next = h
        if adaptive:
            ok, h_next = _control(spec, te, ks, alive, h)
            if not ok:  # a rejected attempt stays at x and keeps the previous warm start
                h_used = 0.0
                xn[:, :] = x
                v[:, :] = vel
        event = (h_used, tk, open_, spec.channel_length, jump)
        gone, big, far, jump = _move(
            x, xn, v, fused, tb[0], h, alive, exited, exit_time, ref, path, event
        )
        stale = far > lim
        if adaptive:  # (a rejected attempt restarts from the last accepted velocities)
            vel[:, :] = v
        last_speed = big / h_used if h_used > 0 else 0.0
        tk = tk + h_used
        if run:
            steps += 1
        h = h_next
        if gone:
            for q in range(n):
                if not alive[q]:
                    vel[q, 0] = vel[q, 1] = v[q, 0] = v[q, 1] = 0.0
            npairs = -1  # rebuild at the next step (removed droplets leave the list)
    if not adaptive:
        vel[:, :] = v
    if npairs < 0:
        npairs = _build_pairs(x, alive, spec.cutoff, pi, pj)
        if npairs < 0:
            out_i[O_STATUS] = _OVERFLOW
            return -1
        ref[:, :] = x
    out_f[O_TIME], out_f[O_H_NEXT], out_f[O_LAST_SPEED], out_f[O_JUMP] = tk, h, last_speed, jump
    out_i[O_STATUS], out_i[O_NPAIRS], out_i[O_STEPS], out_i[O_ITERS] = _OK, npairs, steps, iters
    return npairs


@njit
def _pack(d, pi, pj, npairs):  # pragma: no cover - compiled
    """The living droplets of ``d`` in arrays of their own, in their order: (their indices in
    ``d``, the packed droplets); the list (pi, pj) [npairs] is renumbered in place (a list holds
    living droplets only: it is rebuilt after every removal)."""
    x, vel, rad, alive, exited, exit_time, weight, ref, _ = d
    n_all = alive.shape[0]
    m = 0
    for q in range(n_all):
        if alive[q]:
            m += 1
    idx = np.empty(m, np.int64)
    new = np.full(n_all, -1, np.int64)
    c = 0
    for q in range(n_all):
        if alive[q]:
            idx[c] = q
            new[q] = c
            c += 1
    px, pvel, prad = np.empty((m, 2)), np.empty((m, 2)), np.empty(m)
    pexited, ptime, pweight, pref = (
        np.empty(m, np.bool_),
        np.empty(m),
        np.empty(m),
        np.empty((m, 2)),
    )
    for c in range(m):
        q = idx[c]
        px[c, 0] = x[q, 0]
        px[c, 1] = x[q, 1]
        pvel[c, 0] = vel[q, 0]
        pvel[c, 1] = vel[q, 1]
        prad[c] = rad[q]
        pexited[c] = exited[q]
        ptime[c] = exit_time[q]
        pweight[c] = weight[q]
        pref[c, 0] = ref[q, 0]
        pref[c, 1] = ref[q, 1]
    for k in range(max(npairs, 0)):
        pi[k] = new[pi[k]]
        pj[k] = new[pj[k]]
    p = Drops(px, pvel, prad, np.ones(m, np.bool_), pexited, ptime, pweight, pref, np.zeros(m))
    return idx, p


@njit
def _unpack(d, p, idx, pi, pj, npairs):  # pragma: no cover - compiled
    """The packed droplets ``p`` back into their slots ``idx`` of ``d`` (removed ones untouched,
    paths added), the list (pi, pj) [npairs] renumbered back."""
    x, vel, _, alive, exited, exit_time, _, ref, path = d
    px, pvel, _, palive, pexited, ptime, _, pref, ppath = p
    for c in range(idx.shape[0]):
        q = idx[c]
        x[q, 0] = px[c, 0]
        x[q, 1] = px[c, 1]
        vel[q, 0] = pvel[c, 0]
        vel[q, 1] = pvel[c, 1]
        alive[q] = palive[c]
        exited[q] = pexited[c]
        exit_time[q] = ptime[c]
        ref[q, 0] = pref[c, 0]
        ref[q, 1] = pref[c, 1]
        path[q] += ppath[c]
    for k in range(npairs):
        pi[k] = idx[pi[k]]
        pj[k] = idx[pj[k]]


@njit
def _advance_trial(spec, tables, trials, lists, out, k, n_steps):  # pragma: no cover - compiled
    """``n_steps`` steps of trial k of the batch, in place (:func:`_run`); ``trials.path`` [k, n]
    accumulates each droplet's path.

    Droplets removed in earlier calls take no part in any force, solve or update, but each loop
    over droplets would still pass them; so when some are gone the living ones are packed, in
    their order, into arrays of their own for the steps, and unpacked after. Their order is kept,
    so the pair list (sorted by (i, j), renumbered) and every sum run in the same order: the
    results are the same, bit for bit."""
    whole = Drops(
        trials.pos[k],
        trials.vel[k],
        trials.rad[k],
        trials.alive[k],
        trials.exited[k],
        trials.exit_time[k],
        trials.weight[k],
        lists.ref[k],
        trials.path[k],
    )
    pi = lists.i[k]
    pj = lists.j[k]
    npairs = lists.count[k]
    packed = not whole.alive.all()
    d = whole
    idx = np.empty(0, np.int64)
    if packed:
        idx, d = _pack(whole, pi, pj, npairs)
    clock = (trials.floor[k], trials.run[k], trials.h[k], trials.time[k], trials.steps[k])
    npairs = _run(spec, tables, d, pi, pj, npairs, clock, n_steps, out.f[k], out.i[k])
    if packed and npairs >= 0:
        _unpack(whole, d, idx, pi, pj, npairs)


def _batch_loop(spec, tables, trials, lists, out, n_steps):  # pragma: no cover - compiled
    """:func:`_advance_trial` for every trial of the batch (``prange``: in parallel when
    compiled with ``parallel=True``, one after the other otherwise)."""
    for k in numba.prange(trials.pos.shape[0]):
        _advance_trial(spec, tables, trials, lists, out, k, n_steps)


# the same loop twice: spread over threads, and serial (a batch of one, or one thread, would
# only pay the threads' start-up and barrier, which on a loaded machine costs milliseconds)
_batch_parallel = pnjit(_batch_loop)
_serial_loop = types.FunctionType(_batch_loop.__code__, _batch_loop.__globals__, "_serial_loop")
_serial_loop.__qualname__ = "_serial_loop"  # its own entry in numba's disk cache
_batch_serial = njit(_serial_loop)


@njit
def _advance_batch(spec, tables, trials, lists, out, n_steps):  # pragma: no cover - compiled
    """The kernel: ``n_steps`` steps of every trial of a batch, the trials in parallel. Its
    arguments are the records of :mod:`.records` as plain tuples (:data:`~.records.Spec`,
    :data:`~.records.Tables`, :data:`~.records.Trials`, :data:`~.records.Lists`,
    :data:`~.records.Out`), named here."""
    _batch_parallel(
        Spec(*spec), Tables(*tables), Trials(*trials), Lists(*lists), Out(*out), n_steps
    )


@njit
def _advance_batch_serial(spec, tables, trials, lists, out, n_steps):  # pragma: no cover
    """:func:`_advance_batch` with the trials one after the other."""
    _batch_serial(Spec(*spec), Tables(*tables), Trials(*trials), Lists(*lists), Out(*out), n_steps)
