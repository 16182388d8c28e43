"""The compiled backend's step loop: one trial's Runge-Kutta stages, step control, exits and list
checks (:func:`_advance_trial`), and the loop over the trials of a batch, threaded and serial.
"""

from __future__ import annotations

import math
import types

import numpy as np

from .compiler import (
    _OK,
    _OVERFLOW,
    C_ADAPTIVE,
    O_H_NEXT,
    O_ITERS,
    O_JUMP,
    O_LAST_SPEED,
    O_NPAIRS,
    O_STATUS,
    O_STEPS,
    O_TIME,
    P_ATOL,
    P_CUTOFF,
    P_ERR_EXP,
    P_L,
    P_MAX_FACTOR,
    P_MIN_FACTOR,
    P_SAFETY,
    P_SKIN,
    _coordinate_change,
    _crosses_exit,
    _exit_time,
    _norm,
    _removed,
    njit,
    numba,
    pnjit,
)
from .forces import _forces, _wall_mask, _wall_reach
from .pairs import _build_pairs, _needs_rebuild
from .solvers import _solve


@njit
def _advance_trial(
    x,
    vel,
    rad,
    alive,
    exited,
    exit_time,
    floor,
    run,
    h0,
    weight,
    ref,
    pi,
    pj,
    npairs0,
    wa,
    wb,
    wn,
    ta,
    tb,
    te,
    prm,
    cfg,
    n_steps,
    t_start,
    steps0,
    path,
    out_f,
    out_i,
):  # pragma: no cover - compiled
    """``n_steps`` steps of one trial, in place; ``path`` [n] accumulates each droplet's path.

    Writes into ``out_f`` (time, next step size, largest displacement speed of the last step,
    largest coordinate change of any step) and ``out_i`` (status, pair count, steps, solve
    iterations).

    Droplets removed in earlier calls take no part in any force, solve or update, but each loop
    over droplets would still pass them; so when some are gone the living ones are packed, in
    their order, into arrays of their own for the steps, and unpacked after. Their order is kept,
    so the pair list (sorted by (i, j), renumbered) and every sum run in the same order: the
    results are the same, bit for bit."""
    n_all = x.shape[0]
    m = 0
    for q in range(n_all):
        if alive[q]:
            m += 1
    packed = m < n_all
    # the caller's arrays; with ``packed`` the steps run on packed copies
    x_all, vel_all, alive_all, exited_all, time_all, ref_all, path_all = (
        x, vel, alive, exited, exit_time, ref, path,
    )  # fmt: skip
    idx = np.empty(m, np.int64)
    if packed:
        new = np.full(n_all, -1, np.int64)
        c = 0
        for q in range(n_all):
            if alive[q]:
                idx[c] = q
                new[q] = c
                c += 1
        x = np.empty((m, 2))
        vel = np.empty((m, 2))
        rad_p = np.empty(m)
        alive = np.ones(m, np.bool_)
        exited = np.empty(m, np.bool_)
        exit_time = np.empty(m)
        weight_p = np.empty(m)
        ref = np.empty((m, 2))
        path = np.zeros(m)
        for c in range(m):
            q = idx[c]
            x[c, 0] = x_all[q, 0]
            x[c, 1] = x_all[q, 1]
            vel[c, 0] = vel_all[q, 0]
            vel[c, 1] = vel_all[q, 1]
            rad_p[c] = rad[q]
            exited[c] = exited_all[q]
            exit_time[c] = time_all[q]
            weight_p[c] = weight[q]
            ref[c, 0] = ref_all[q, 0]
            ref[c, 1] = ref_all[q, 1]
        rad = rad_p
        weight = weight_p
        # a list holds living droplets only (it is rebuilt after every removal)
        for p in range(max(npairs0, 0)):
            pi[p] = new[pi[p]]
            pj[p] = new[pj[p]]
    n = x.shape[0]
    S = tb.shape[0]
    F = np.empty((n, 2))
    diag = np.empty(n)
    drag = np.empty(n)
    reach_w = np.empty(n)
    _wall_reach(rad, prm, drag, reach_w)
    w = np.empty(pi.shape[0])
    ci = np.empty(pi.shape[0], pi.dtype)
    cj = np.empty(pi.shape[0], pi.dtype)
    acc = np.empty((n, 6))
    work = np.empty((7, n, 2))
    ks = np.empty((S, n, 2))
    xs = np.empty((n, 2))
    xn = np.empty((n, 2))
    v = vel.copy()
    adaptive = cfg[C_ADAPTIVE] != 0
    L = prm[P_L]
    cutoff = prm[P_CUTOFF]
    skin = prm[P_SKIN]
    npairs = npairs0
    tk = t_start
    steps = steps0
    h = h0 if run else 0.0
    iters = 0
    last_speed = 0.0
    jump = 0.0
    # explicit Euler (one stage, fixed step) needs no stage copies: its update, paths, exits and
    # the next step's list check run in one pass over the droplets, with the same arithmetic
    fused = S == 1 and not adaptive
    open_ = (not floor) and run  # the exit is open in a running trial
    b0 = tb[0]
    lim = 0.25 * skin * skin
    stale = npairs >= 0 and _needs_rebuild(x, alive, ref, skin)
    # the wall segments near each droplet, refreshed with the list: between two builds every
    # droplet stays within skin / 2 of ref at the start of a step; a later stage that strays
    # further than a skin looks at every segment
    wmask = np.empty(n, np.int64)
    if npairs >= 0 and not stale:  # (a stale or missing list is rebuilt, with the mask, first)
        _wall_mask(ref, alive, wn, reach_w, skin, wmask)
    for _ in range(n_steps):
        if npairs < 0 or stale:
            npairs = _build_pairs(x, alive, cutoff, pi, pj)
            if npairs < 0:
                out_i[O_STATUS] = _OVERFLOW
                return
            ref[:, :] = x
            _wall_mask(ref, alive, wn, reach_w, skin, wmask)
        # stages: xs = x + sum_l (h a_sl) k_l, then k_s = v(xs) warm-started from the last v
        for st in range(S):
            xst = x  # the first stage is at x itself
            use_mask = True
            if st > 0:
                xs[:, :] = x
                for l in range(st):
                    coef = ta[st, l]
                    if coef != 0.0:
                        hc = h * coef
                        for q in range(n):
                            xs[q, 0] = xs[q, 0] + hc * ks[l, q, 0]
                            xs[q, 1] = xs[q, 1] + hc * ks[l, q, 1]
                xst = xs
                far2 = 0.0
                for q in range(n):
                    if alive[q]:
                        ex = xs[q, 0] - ref[q, 0]
                        ey = xs[q, 1] - ref[q, 1]
                        far2 = max(far2, ex * ex + ey * ey)
                use_mask = far2 <= skin * skin  # (NaN: every segment)
            nc = _forces(
                xst,
                rad,
                alive,
                floor,
                weight,
                pi,
                pj,
                npairs,
                wa,
                wb,
                wn,
                prm,
                cfg,
                F,
                diag,
                drag,
                reach_w,
                wmask,
                use_mask,
                ci,
                cj,
                w,
                acc,
            )
            iters += _solve(F, diag, drag, ci, cj, w, nc, v, prm, cfg, work)
            if not fused:
                ks[st] = v
        if not fused:
            for q in range(n):
                for cc in range(2):
                    incr = ks[0, q, cc] * tb[0]
                    for l in range(1, S):
                        incr = incr + tb[l] * ks[l, q, cc]
                    xn[q, cc] = x[q, cc] + h * incr
        h_used = h
        h_next = h
        if adaptive:
            err = 0.0
            bad = False
            for q in range(n):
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
            err = err / prm[P_ATOL]
            ok = (not bad) and err <= 1.0 and h > 0
            if bad:
                fac = prm[P_MIN_FACTOR]
            elif err > 0:
                fac = min(
                    max(prm[P_SAFETY] * err ** (-prm[P_ERR_EXP]), prm[P_MIN_FACTOR]),
                    prm[P_MAX_FACTOR],
                )
            else:
                fac = prm[P_MAX_FACTOR]
            h_next = h * fac if h > 0 else 0.0
            if not ok:
                h_used = 0.0
                xn[:, :] = x
                v[:, :] = vel  # a rejected attempt keeps the previous warm start
        gone = False
        big = 0.0
        far = 0.0
        for q in range(n):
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
            y1 = xn1
            if _crosses_exit(exited[q], True, open_, y0, y1):
                exit_time[q] = _exit_time(tk, y0, y1, h_used)
                exited[q] = True
            x[q, 0] = xn0
            x[q, 1] = xn1
            if _removed(True, y1, L):
                alive[q] = False
                gone = True
            else:  # the list check of the next step (_needs_rebuild), on the way
                ex = xn0 - ref[q, 0]
                ey = xn1 - ref[q, 1]
                d2 = ex * ex + ey * ey
                if d2 > far:
                    far = d2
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
                    vel[q, 0] = 0.0
                    vel[q, 1] = 0.0
                    v[q, 0] = 0.0
                    v[q, 1] = 0.0
            npairs = -1  # rebuild at the next step (removed droplets leave the list)
    if not adaptive:
        vel[:, :] = v
    if npairs < 0:
        npairs = _build_pairs(x, alive, cutoff, pi, pj)
        if npairs < 0:
            out_i[O_STATUS] = _OVERFLOW
            return
        ref[:, :] = x
    out_f[O_TIME] = tk
    out_f[O_H_NEXT] = h
    out_f[O_LAST_SPEED] = last_speed
    out_f[O_JUMP] = jump
    out_i[O_STATUS] = _OK
    out_i[O_NPAIRS] = npairs
    out_i[O_STEPS] = steps
    out_i[O_ITERS] = iters
    if packed:
        for c in range(m):
            q = idx[c]
            x_all[q, 0] = x[c, 0]
            x_all[q, 1] = x[c, 1]
            vel_all[q, 0] = vel[c, 0]
            vel_all[q, 1] = vel[c, 1]
            alive_all[q] = alive[c]
            exited_all[q] = exited[c]
            time_all[q] = exit_time[c]
            ref_all[q, 0] = ref[c, 0]
            ref_all[q, 1] = ref[c, 1]
            path_all[q] += path[c]
        for p in range(npairs):
            pi[p] = idx[pi[p]]
            pj[p] = idx[pj[p]]


def _batch_loop(
    pos,
    vel,
    rad,
    alive,
    exited,
    exit_time,
    floor,
    run,
    hvec,
    weight,
    ref,
    pi,
    pj,
    count,
    wa,
    wb,
    wn,
    ta,
    tb,
    te,
    prm,
    cfg,
    n_steps,
    t,
    steps,
    path,
    out_f,
    out_i,
):  # pragma: no cover - compiled
    """:func:`_advance_trial` for every trial of the batch (``prange``: in parallel when
    compiled with ``parallel=True``, one after the other otherwise)."""
    for k in numba.prange(pos.shape[0]):
        _advance_trial(
            pos[k],
            vel[k],
            rad[k],
            alive[k],
            exited[k],
            exit_time[k],
            floor[k],
            run[k],
            hvec[k],
            weight[k],
            ref[k],
            pi[k],
            pj[k],
            count[k],
            wa,
            wb,
            wn,
            ta,
            tb,
            te,
            prm,
            cfg,
            n_steps,
            t[k],
            steps[k],
            path[k],
            out_f[k],
            out_i[k],
        )


# the same loop twice: spread over threads, and serial (a batch of one, or one thread, would
# only pay the threads' start-up and barrier, which on a loaded machine costs milliseconds)
_advance_batch = pnjit(_batch_loop)
_serial_loop = types.FunctionType(_batch_loop.__code__, _batch_loop.__globals__, "_serial_loop")
_serial_loop.__qualname__ = "_serial_loop"  # its own entry in numba's disk cache
_advance_batch_serial = njit(_serial_loop)
