"""The compiled backend: the whole inner step loop of the reference engine in numba.

:class:`NumbaSimulator` is a drop-in for :class:`cohesive_hopper.engine.Simulator` (same methods,
same :class:`~cohesive_hopper.engine.State` in and out, same protocol); only :meth:`advance`
differs, and it runs the same model: Durian contact repulsion plus Asakura-Oosawa depletion
over a Verlet list (cutoff = interaction range + skin, rebuilt when a droplet has moved more than
skin / 2), the segment walls with their single closest point per wall object, the overdamped
velocity solve (exact / lagged / jacobi / none, see :mod:`cohesive_hopper.velocity`), the
integrator's stages (any tableau of :mod:`cohesive_hopper.integrators`, with the error control
of the adaptive ones), exit recording and removal below the channel.

Agreement with the reference. Every trial is integrated on its own (a loop over trials, each with
its own Verlet list), and every sum is taken in the reference's order: pair forces accumulated in
the (i, j)-sorted pair order exactly as :func:`numpy.bincount` does, the three wall objects summed
left to right, and the conjugate-gradient dot products sequentially, as the reference does. Pairs
beyond the interaction range contribute an exact zero, so a per-trial list that differs from the
reference's batch list by such pairs gives the same sums. Short trajectories therefore agree with
the reference to rounding (tested to 1e-9 relative over 100 steps for every integrator and
solver); over whole trials the flow is chaotic and the two agree in distribution.

numba is an optional dependency (``pip install cohesive-hopper[fast]``); it is imported here only.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..engine import DONE, Simulator, State
from ..params import Params

try:  # optional dependency: the backend registry turns this into an install hint
    import numba
except ImportError as exc:  # pragma: no cover - exercised only without numba
    raise ImportError("the 'numba' backend needs numba: pip install cohesive-hopper[fast]") from exc

_SOLVERS = {"exact": 0, "lagged": 1, "jacobi": 2, "none": 3}
_OK, _OVERFLOW = 0, 1

njit = numba.njit(cache=True, nogil=True)


@dataclasses.dataclass(frozen=True)
class TrialPairs:
    """Per-trial Verlet lists of the compiled backend (lives in ``State.pairs``).

    Attributes:
        i, j: droplet indices within the trial, i < j, sorted by (i, j) [k, cap].
        count: pairs of each trial [k].
        ref_pos: positions at each trial's last build [k, n, 2].
    """

    i: np.ndarray
    j: np.ndarray
    count: np.ndarray
    ref_pos: np.ndarray


# ---------------------------------------------------------------------------------------------
# Compiled kernels (one trial at a time; arrays are that trial's [n, ...] slices)
# ---------------------------------------------------------------------------------------------


@njit
def _dot(x, y, tmp):  # pragma: no cover - compiled
    """sum(x * y) over a trial's [n, 2] arrays, left to right in (droplet, coordinate) order, as
    the reference's ``np.cumsum`` (sequential, so zero entries of removed droplets, or their
    absence, do not change it)."""
    n = x.shape[0]
    res = 0.0
    for q in range(n):
        res += x[q, 0] * y[q, 0]
        res += x[q, 1] * y[q, 1]
    return res


@njit
def _build_pairs(x, alive, cutoff, pi, pj):  # pragma: no cover - compiled
    """All living pairs i < j closer than cutoff, in (i, j) order; returns the count, or -1
    if the capacity of pi / pj is too small."""
    n = x.shape[0]
    cap = pi.shape[0]
    c2 = cutoff * cutoff
    cnt = 0
    for i in range(n):
        if not alive[i]:
            continue
        xi = x[i, 0]
        yi = x[i, 1]
        for j in range(i + 1, n):
            if not alive[j]:
                continue
            dx = xi - x[j, 0]
            dy = yi - x[j, 1]
            if dx * dx + dy * dy < c2:
                if cnt >= cap:
                    return -1
                pi[cnt] = i
                pj[cnt] = j
                cnt += 1
    return cnt


@njit
def _needs_rebuild(x, alive, ref, skin):  # pragma: no cover - compiled
    lim = 0.25 * skin * skin
    m = 0.0
    for q in range(x.shape[0]):
        if alive[q]:
            dx = x[q, 0] - ref[q, 0]
            dy = x[q, 1] - ref[q, 1]
            d2 = dx * dx + dy * dy
            if d2 > m:
                m = d2
    return m > lim


@njit
def _forces(
    x,
    rad,
    alive,
    floor,
    weight,
    pi,
    pj,
    npairs,
    wa,
    wb,
    f0,
    b,
    c,
    a,
    pressure,
    visc,
    wall_durian,
    wall_clamp,
    wall_attr,
    F,
    diag,
    drag,
    w,
    acc,
):  # pragma: no cover
    """Conservative forces F [n, 2], the diagonal of the viscous matrix [n] and the coupling
    weight b of each pair [P], at positions x (reference: ``Simulator.forces``)."""
    n = x.shape[0]
    for q in range(n):
        acc[q, 0] = 0.0
        acc[q, 1] = 0.0
        acc[q, 2] = 0.0
        acc[q, 3] = 0.0
        acc[q, 4] = 0.0
        acc[q, 5] = 0.0
    c12 = math.pi / 12.0
    for p in range(npairs):
        i = pi[p]
        j = pj[p]
        dx = x[i, 0] - x[j, 0]
        dy = x[i, 1] - x[j, 1]
        r = math.sqrt(dx * dx + dy * dy)
        ri = rad[i]
        rj = rad[j]
        rsum = ri + rj
        f = f0 * (1.0 - r / rsum) if r < rsum else 0.0
        if pressure > 0:
            pp = ri + a
            qq = rj + a
            s = pp + qq
            m = (pp - qq) * (pp - qq)
            u = s - r
            rr = max(r, 1e-300)
            dv = c12 * (
                -2.0 * u * (r * r + 2 * r * s - 3 * m) / rr + u * u * (r * r + 3 * m) / (rr * rr)
            )
            if not (r < s and r > abs(pp - qq)):
                dv = 0.0
            f = f + pressure * dv
        wv = 1.0 if r < visc * rsum else 0.0
        scale = f / max(r, 1e-12)
        fx = scale * dx
        fy = scale * dy
        # bincount(i, .) and bincount(j, .) accumulate separately, in pair order
        acc[i, 0] += fx
        acc[i, 1] += fy
        acc[j, 2] += fx
        acc[j, 3] += fy
        acc[i, 4] += wv
        acc[j, 5] += wv
        w[p] = b * wv
    for q in range(n):
        fxq = acc[q, 0] - acc[q, 2]
        fyq = acc[q, 1] - acc[q, 3]
        nb = acc[q, 4] + acc[q, 5]
        rq = rad[q]
        af = 1.0 if alive[q] else 0.0
        if alive[q]:
            wx = 0.0
            wy = 0.0
            wn = 0.0
            for obj in range(3):
                # closest point of the object: segments (0, 1), (2, 3) or (4,)
                s0 = 2 * obj
                s1 = 2 * obj + 1 if obj < 2 else 2 * obj
                bsx = 0.0
                bsy = 0.0
                bd2 = 0.0
                for sg in range(s0, s1 + 1):
                    abx = wb[sg, 0] - wa[sg, 0]
                    aby = wb[sg, 1] - wa[sg, 1]
                    ab2 = abx * abx + aby * aby
                    apx = x[q, 0] - wa[sg, 0]
                    apy = x[q, 1] - wa[sg, 1]
                    t = (apx * abx + apy * aby) / ab2
                    t = min(max(t, 0.0), 1.0)
                    sx = apx - t * abx
                    sy = apy - t * aby
                    d2 = sx * sx + sy * sy
                    if sg == s0 or d2 < bd2:
                        bd2 = d2
                        bsx = sx
                        bsy = sy
                dist = math.sqrt(bd2)
                if obj == 2 and not floor:
                    fw = 0.0
                    wvw = 0.0
                else:
                    if wall_durian:
                        sc = max(dist, wall_clamp)
                        fw = f0 * (1.0 / sc - 1.0 / rq) if dist < rq else 0.0
                    else:
                        fw = f0 * (1.0 - dist / rq) if dist < rq else 0.0
                    if pressure > 0 and wall_attr:
                        pw = rq + a
                        h = min(max(rq + 2 * a - dist, 0.0), 2 * pw)
                        fw = fw + (-pressure * math.pi * h * (2 * pw - h) if h > 0 else 0.0)
                    wvw = 1.0 if dist < visc * rq else 0.0
                sc2 = fw / max(dist, 1e-12)
                # the three objects are summed left to right, as np.sum over the object axis
                if obj == 0:
                    wx = sc2 * bsx
                    wy = sc2 * bsy
                else:
                    wx = wx + sc2 * bsx
                    wy = wy + sc2 * bsy
                wn = wn + wvw
            fxq = fxq + wx
            fyq = fyq + wy
            nb = nb + wn
            fyq = fyq - weight[q]
            F[q, 0] = fxq
            F[q, 1] = fyq
        else:
            F[q, 0] = 0.0
            F[q, 1] = 0.0
        drag[q] = c * (rq * rq)
        diag[q] = drag[q] + b * nb * af


@njit
def _neighbour_sum(v, pi, pj, npairs, w, out, acc):  # pragma: no cover - compiled
    """out = sum_j b_ij v_j (reference: ``Coupling.neighbour_sum``)."""
    n = v.shape[0]
    for q in range(n):
        acc[q, 0] = 0.0
        acc[q, 1] = 0.0
        acc[q, 2] = 0.0
        acc[q, 3] = 0.0
    for p in range(npairs):
        i = pi[p]
        j = pj[p]
        wi = w[p]
        acc[i, 0] += wi * v[j, 0]
        acc[i, 1] += wi * v[j, 1]
        acc[j, 2] += wi * v[i, 0]
        acc[j, 3] += wi * v[i, 1]
    for q in range(n):
        out[q, 0] = acc[q, 0] + acc[q, 2]
        out[q, 1] = acc[q, 1] + acc[q, 3]


@njit
def _solve(
    F, diag, drag, pi, pj, npairs, w, v, solver, sweeps, cg_tol, ns, acc, r, z, pv, ap, tmp
):  # pragma: no cover - compiled
    """Overdamped velocities in place of the warm start v (reference: :mod:`velocity`)."""
    n = F.shape[0]
    if solver == 3:  # none
        for q in range(n):
            v[q, 0] = F[q, 0] / drag[q]
            v[q, 1] = F[q, 1] / drag[q]
        return 0
    if solver == 1 or solver == 2:  # lagged = jacobi with one sweep
        nsw = 1 if solver == 1 else sweeps
        for _ in range(nsw):
            _neighbour_sum(v, pi, pj, npairs, w, ns, acc)
            for q in range(n):
                inv = 1.0 / diag[q]
                v[q, 0] = (F[q, 0] + ns[q, 0]) * inv
                v[q, 1] = (F[q, 1] + ns[q, 1]) * inv
        return nsw
    # exact: Jacobi-preconditioned conjugate gradients to |r| <= cg_tol |F|
    _neighbour_sum(v, pi, pj, npairs, w, ns, acc)
    for q in range(n):
        inv = 1.0 / diag[q]
        for cc in range(2):
            r[q, cc] = F[q, cc] - (diag[q] * v[q, cc] - ns[q, cc])
            z[q, cc] = r[q, cc] * inv
            pv[q, cc] = z[q, cc]
    rz = _dot(r, z, tmp)
    target = (cg_tol**2) * _dot(F, F, tmp)
    active = _dot(r, r, tmp) > target
    it = 0
    while active and it < 10_000:
        _neighbour_sum(pv, pi, pj, npairs, w, ns, acc)
        for q in range(n):
            ap[q, 0] = diag[q] * pv[q, 0] - ns[q, 0]
            ap[q, 1] = diag[q] * pv[q, 1] - ns[q, 1]
        pap = _dot(pv, ap, tmp)
        alpha = rz / (pap if pap > 0 else 1.0)
        for q in range(n):
            inv = 1.0 / diag[q]
            for cc in range(2):
                v[q, cc] = v[q, cc] + alpha * pv[q, cc]
                r[q, cc] = r[q, cc] - alpha * ap[q, cc]
                z[q, cc] = r[q, cc] * inv
        rz_new = _dot(r, z, tmp)
        beta = rz_new / (rz if rz > 0 else 1.0)
        for q in range(n):
            pv[q, 0] = z[q, 0] + beta * pv[q, 0]
            pv[q, 1] = z[q, 1] + beta * pv[q, 1]
        rz = rz_new
        active = _dot(r, r, tmp) > target
        it += 1
    return it


@njit
def _advance_trial(
    x,
    vel,
    rad,
    alive,
    exited,
    exit_time,
    tk,
    steps,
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
    f0,
    b,
    c,
    a,
    pressure,
    visc,
    wall_durian,
    wall_clamp,
    wall_attr,
    ta,
    tb,
    te,
    adaptive,
    err_exp,
    atol,
    n_steps,
    solver,
    sweeps,
    cg_tol,
    L,
    cutoff,
    skin,
    path,
):  # pragma: no cover - compiled
    """``n_steps`` steps of one trial, in place (``path`` [n] accumulates each droplet's path
    length). Returns (status, pair count, time, steps taken, next step size, solve iterations,
    largest displacement speed of the last step, largest displacement of any step)."""
    n = x.shape[0]
    S = tb.shape[0]
    F = np.empty((n, 2))
    diag = np.empty(n)
    drag = np.empty(n)
    cap = pi.shape[0]
    w = np.empty(cap)
    acc = np.empty((n, 6))
    ns = np.empty((n, 2))
    r = np.empty((n, 2))
    z = np.empty((n, 2))
    pv = np.empty((n, 2))
    ap = np.empty((n, 2))
    tmp = np.empty(2 * n)
    ks = np.empty((S, n, 2))
    xs = np.empty((n, 2))
    xn = np.empty((n, 2))
    v = np.empty((n, 2))
    npairs = npairs0
    h = h0 if run else 0.0
    iters = 0
    last_speed = 0.0
    jump = 0.0
    for q in range(n):
        v[q, 0] = vel[q, 0]
        v[q, 1] = vel[q, 1]
    for _ in range(n_steps):
        if npairs < 0 or _needs_rebuild(x, alive, ref, skin):
            npairs = _build_pairs(x, alive, cutoff, pi, pj)
            if npairs < 0:
                return _OVERFLOW, npairs, tk, steps, h, iters, last_speed, jump
            for q in range(n):
                ref[q, 0] = x[q, 0]
                ref[q, 1] = x[q, 1]
        # stages: xs = x + sum_l (h a_sl) k_l, then k_s = v(xs) warm-started from the last v
        for st in range(S):
            for q in range(n):
                xs[q, 0] = x[q, 0]
                xs[q, 1] = x[q, 1]
            for l in range(st):
                coef = ta[st, l]
                if coef != 0.0:
                    hc = h * coef
                    for q in range(n):
                        xs[q, 0] = xs[q, 0] + hc * ks[l, q, 0]
                        xs[q, 1] = xs[q, 1] + hc * ks[l, q, 1]
            _forces(
                xs,
                rad,
                alive,
                floor,
                weight,
                pi,
                pj,
                npairs,
                wa,
                wb,
                f0,
                b,
                c,
                a,
                pressure,
                visc,
                wall_durian,
                wall_clamp,
                wall_attr,
                F,
                diag,
                drag,
                w,
                acc,
            )
            iters += _solve(
                F,
                diag,
                drag,
                pi,
                pj,
                npairs,
                w,
                v,
                solver,
                sweeps,
                cg_tol,
                ns,
                acc,
                r,
                z,
                pv,
                ap,
                tmp,
            )
            for q in range(n):
                ks[st, q, 0] = v[q, 0]
                ks[st, q, 1] = v[q, 1]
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
            err = err / atol
            ok = (not bad) and err <= 1.0 and h > 0
            if bad:
                fac = 0.2
            elif err > 0:
                fac = min(max(0.9 * err ** (-err_exp), 0.2), 5.0)
            else:
                fac = 5.0
            h_next = h * fac if h > 0 else 0.0
            if not ok:
                h_used = 0.0
                for q in range(n):
                    xn[q, 0] = x[q, 0]
                    xn[q, 1] = x[q, 1]
                    # a rejected attempt keeps the previous warm start
                    v[q, 0] = vel[q, 0]
                    v[q, 1] = vel[q, 1]
        gone = False
        big = 0.0
        for q in range(n):
            if not alive[q]:
                continue
            ddx = xn[q, 0] - x[q, 0]
            ddy = xn[q, 1] - x[q, 1]
            dl = math.sqrt(ddx * ddx + ddy * ddy)
            path[q] += dl
            if dl > big:
                big = dl
            # the jump check of the reference: largest coordinate change (NaN counts as a jump)
            cm = max(abs(ddx), abs(ddy))
            if not cm <= jump:
                jump = cm if math.isfinite(cm) else math.inf
            y0 = x[q, 1]
            y1 = xn[q, 1]
            if (not exited[q]) and y1 < 0.0 and (not floor) and run:
                frac = y0 / (y0 - y1)
                exit_time[q] = tk + min(max(frac, 0.0), 1.0) * h_used
                exited[q] = True
            x[q, 0] = xn[q, 0]
            x[q, 1] = xn[q, 1]
            if y1 < -L:
                alive[q] = False
                gone = True
        for q in range(n):
            vel[q, 0] = v[q, 0]
            vel[q, 1] = v[q, 1]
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
    if npairs < 0:
        npairs = _build_pairs(x, alive, cutoff, pi, pj)
        if npairs < 0:
            return _OVERFLOW, npairs, tk, steps, h, iters, last_speed, jump
        for q in range(n):
            ref[q, 0] = x[q, 0]
            ref[q, 1] = x[q, 1]
    return _OK, npairs, tk, steps, h, iters, last_speed, jump


# ---------------------------------------------------------------------------------------------
# The simulator
# ---------------------------------------------------------------------------------------------


class NumbaSimulator(Simulator):
    """Compiled drop-in for :class:`~cohesive_hopper.engine.Simulator` (backend ``"numba"``).

    Same constructor, methods and outputs; :meth:`advance` runs the whole step loop compiled,
    one trial after the other (each trial has its own Verlet list, so a trial's result does not
    depend on its batch, bit for bit). The first call compiles the kernels (cached on disk).
    """

    backend = "numba"

    def __init__(self, params: Params) -> None:
        super().__init__(params)
        tab = self.tableau
        s = len(tab.b)
        self._ta = np.zeros((s, s))
        for i, row in enumerate(tab.a):
            self._ta[i, : len(row)] = row
        self._tb = np.asarray(tab.b, float)
        self._te = np.asarray(tab.e if tab.e is not None else np.zeros(s), float)
        self._err_exp = 1.0 / (tab.error_order + 1)
        self._solver = _SOLVERS[params.numerics.solver]
        self._cutoff = self.range + self.skin

    def _new_pairs(self, state: State) -> TrialPairs:
        n = state.n
        cap = max(1, min(n * (n - 1) // 2, 16 * n))
        return TrialPairs(
            i=np.zeros((state.k, cap), np.int32),
            j=np.zeros((state.k, cap), np.int32),
            count=np.full(state.k, -1, np.int64),
            ref_pos=state.pos.copy(),
        )

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every trial by ``n_steps`` steps (see :meth:`Simulator.advance`)."""
        h = self.dt if dt is None else float(dt)
        if not h > 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 0:
            raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
        p = self.params
        inter = p.interactions
        num = p.numerics
        run = state.phase != DONE
        h_trial = self._phase_dt(state, h, dt)
        hvec = h_trial.copy()
        if self.tableau.adaptive and state.step_size is not None and dt is None:
            hvec = np.asarray(state.step_size, float).copy()
        pairs = state.pairs
        if not (
            isinstance(pairs, TrialPairs)
            and pairs.i.shape[0] == state.k
            and pairs.ref_pos.shape == state.pos.shape
        ):
            pairs = self._new_pairs(state)
        while True:
            pos = np.ascontiguousarray(state.pos, float).copy()
            vel = np.ascontiguousarray(state.vel, float).copy()
            alive = state.alive.copy()
            exited = state.exited.copy()
            exit_time = state.exit_time.copy()
            t = state.time.astype(float).copy()
            steps = state.steps.astype(np.int64).copy()
            pi, pj = pairs.i.copy(), pairs.j.copy()
            count = pairs.count.copy()
            ref = pairs.ref_pos.copy()
            weight = state.g[:, None] * state.radius**3
            h_next = np.where(run, hvec, 0.0)
            path = np.zeros(state.alive.shape)
            last_speed = np.zeros(state.k)
            max_step = np.zeros(state.k)
            overflow = False
            for k in range(state.k):
                st, cnt, tk, sk, hn, it, ls, ms = _advance_trial(
                    pos[k],
                    vel[k],
                    state.radius[k],
                    alive[k],
                    exited[k],
                    exit_time[k],
                    float(t[k]),
                    int(steps[k]),
                    bool(state.floor[k]),
                    bool(run[k]),
                    float(hvec[k]),
                    weight[k],
                    ref[k],
                    pi[k],
                    pj[k],
                    int(count[k]),
                    self.walls.a,
                    self.walls.b,
                    inter.f0,
                    inter.b,
                    inter.c,
                    inter.a,
                    self.pressure,
                    inter.visc_range,
                    inter.wall_law == "durian",
                    inter.wall_clamp,
                    bool(inter.wall_attraction),
                    self._ta,
                    self._tb,
                    self._te,
                    self.tableau.adaptive,
                    self._err_exp,
                    num.rtol * p.droplets.radius,
                    int(n_steps),
                    self._solver,
                    num.sweeps,
                    num.cg_tol,
                    p.hopper.channel_length,
                    self._cutoff,
                    self.skin,
                    path[k],
                )
                if st == _OVERFLOW:
                    overflow = True
                    break
                count[k] = cnt
                t[k] = tk
                steps[k] = sk
                last_speed[k] = ls
                max_step[k] = ms
                if run[k]:
                    h_next[k] = hn
                self.solve_iterations += it
            if not overflow:
                break
            # a trial's list outgrew its capacity: redo the call with twice the room
            cap = 2 * pairs.i.shape[1]
            pairs = TrialPairs(
                i=np.zeros((state.k, cap), np.int32),
                j=np.zeros((state.k, cap), np.int32),
                count=np.full(state.k, -1, np.int64),
                ref_pos=state.pos.copy(),
            )
        self._check_finite(pos, vel, float(h_trial.max(initial=h)))
        step_size = None
        if self.tableau.adaptive:
            prev = state.step_size if state.step_size is not None else np.full(state.k, h)
            step_size = np.where(run, h_next, prev)
        new = dataclasses.replace(
            state,
            pos=pos,
            vel=vel,
            alive=alive,
            exited=exited,
            exit_time=exit_time,
            time=t,
            steps=steps,
            pairs=TrialPairs(i=pi, j=pj, count=count, ref_pos=ref),
            step_size=step_size,
        )
        return self._check_chatter(state, new, path, last_speed, max_step, int(n_steps), h_trial)
