"""The compiled backend: the reference engine's whole step loop in numba, parallel over trials.

:class:`NumbaSimulator` has the contract of every backend (same :class:`~cohesive_hopper.State`
in and out, same protocol); it runs the same model with the same code for the physics: the force
laws are the functions of :mod:`cohesive_hopper.model.laws` compiled as they are, the tableau's
padded coefficient arrays and step-control constants come from
:mod:`cohesive_hopper.model.tableaux`, and the choices (wall law, wall attraction, solver, sweeps)
are resolved once when the simulator is built into the integer codes the kernel takes. One call
integrates every trial of the batch, the trials in parallel (``numba.prange``); each trial has its
own Verlet list (cutoff = interaction range + skin, rebuilt when a droplet has moved more than
skin / 2; built by a cell list, so a 20,000-droplet silo costs O(N) per rebuild), and is
integrated exactly as if it were alone, so the results are bit for bit the same on any number of
threads and in any batch.

Agreement with the reference. Every sum is taken in the reference's order: pair forces accumulated
in the (i, j)-sorted pair order exactly as :func:`numpy.bincount` does (the cell list emits the
pairs of each droplet sorted; each droplet's i-side sum runs over one block of pairs and is kept in
registers), the viscous neighbour sums over the same pairs in the same order (each droplet's i-side
and j-side sums apart, then added), the three wall objects summed left to right, the
conjugate-gradient dot products sequentially. Pairs beyond the interaction range contribute an
exact zero, so a per-trial list that differs from the reference's batch list by such pairs gives
the same sums. Short trajectories therefore agree with the reference to rounding (tested to 1e-9
relative over 100 steps for every integrator and solver); over whole trials the flow is chaotic and
the two agree in distribution.

What the kernel writes itself, and why: the velocity solvers (Jacobi sweeps, conjugate gradients)
and the Runge-Kutta stage loop are the algorithms of :mod:`cohesive_hopper.engine.velocity` and
:mod:`cohesive_hopper.engine.integrators` as loops over one trial's arrays, since the reference's
versions are whole-batch array expressions; ``tests/test_numba_backend.py`` holds them to the
reference.

numba is an optional dependency (``pip install cohesive-hopper[fast]``); it is imported here only.
"""

from __future__ import annotations

import dataclasses
import math
import types

import numpy as np

from ...model import geometry, laws
from ...model.params import Params
from .. import diagnostics, events, protocol
from ..state import DONE, State
from ..velocity import CG_MAX_ITER, JACOBI, UNCOUPLED, solver_kind
from .base import SimulatorBase

try:  # optional dependency: the backend registry turns this into an install hint
    import numba
except ImportError as exc:  # pragma: no cover - exercised only without numba
    raise ImportError("the 'numba' backend needs numba: pip install cohesive-hopper[fast]") from exc

_OK, _OVERFLOW = 0, 1
#: below this many droplets the pair list is built by the O(N^2) scan (cheaper than cells)
_CELL_MIN = 64

# division by zero gives inf, as in NumPy (the laws mask such lanes with np.where)
njit = numba.njit(cache=True, nogil=True, error_model="numpy")
pnjit = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
# inlined where it is called, in numba's IR: the helpers called once or more per engine step. An
# ordinary call passes each array as a reference-counted struct, a fixed cost per call: inlining
# them took 7.6 % off an env step (40 droplets, one thread, bit for bit the same results)
inline_njit = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")


# scalar forms of the elementwise operations of the laws and the events (NaN propagates as in
# NumPy), inlined in numba's IR: called as ordinary functions from the step's events in the
# compiled Euler loop, they cost about 3 % of a 190-droplet step (paired runs, one thread)
@inline_njit
def _where(c, x, y):  # pragma: no cover - compiled
    return x if c else y


@inline_njit
def _maximum(x, y):  # pragma: no cover - compiled
    return x if (x > y or x != x) else y


@inline_njit
def _minimum(x, y):  # pragma: no cover - compiled
    return x if (x < y or x != x) else y


@inline_njit
def _absolute(x):  # pragma: no cover - compiled
    return abs(x)


@inline_njit
def _logical_not(x):  # pragma: no cover - compiled
    return not x


#: the scalar forms of the elementwise operations of the shared sources (engine.ops)
_SCALAR_OPS = {
    "where": _where,
    "maximum": _maximum,
    "minimum": _minimum,
    "absolute": _absolute,
    "logical_not": _logical_not,
    "sqrt": math.sqrt,
    "isfinite": math.isfinite,
}


def _compile_module(module: types.ModuleType, jit=njit) -> dict[str, object]:
    """Every function defined in ``module``, compiled from its one definition.

    The functions call one another (``pair_force`` calls ``contact_force``...), so each is
    compiled as a copy of itself whose globals are those of the module with every one of its
    functions replaced by its compiled twin, and the elementwise operations by their scalar
    forms: the source text is the module's, unchanged.
    """
    ns = dict(vars(module))
    ns.update(_SCALAR_OPS)
    out: dict[str, object] = {}
    for name, f in vars(module).items():
        if isinstance(f, types.FunctionType) and f.__module__ == module.__name__:
            g = types.FunctionType(f.__code__, ns, name, f.__defaults__, f.__closure__)
            g.__qualname__ = f.__qualname__
            ns[name] = out[name] = jit(g)
    return out


_LAWS = _compile_module(laws)
_EVENTS = _compile_module(events, inline_njit)
#: the placements' sequential test (random sequential addition, jittered rows), compiled from
#: its one definition: the same positions as run by Python, about 40 times faster
_fit_attempts = njit(geometry.fit_attempts)
_pair_force = _LAWS["pair_force"]
_pair_range = _LAWS["pair_range"]
_wall_depletion_range = _LAWS["wall_depletion_range"]
_viscous_weight = _LAWS["viscous_weight"]
_wall_durian = _LAWS["wall_repulsion_durian"]
_wall_linear = _LAWS["wall_repulsion_linear"]
_wall_depletion = _LAWS["wall_depletion_force"]
_wall_viscous_weight = _LAWS["wall_viscous_weight"]
_segment_offset = _LAWS["segment_offset"]
_norm = _EVENTS["norm"]
_in_hopper = _EVENTS["in_hopper"]
_crosses_exit = _EVENTS["crosses_exit"]
_exit_time = _EVENTS["exit_time"]
_removed = _EVENTS["removed"]
_coordinate_change = _EVENTS["coordinate_change"]

# indices of the packed parameters: floats (prm) and integer codes (cfg)
P_F0, P_B, P_C, P_A, P_PRESSURE, P_VISC, P_CLAMP, P_ATOL = range(8)
P_ERR_EXP, P_SAFETY, P_MIN_FACTOR, P_MAX_FACTOR, P_CG_TOL, P_L, P_CUTOFF, P_SKIN = range(8, 16)
N_PRM = 16
C_WALL_LAW, C_WALL_ATTR, C_SOLVER, C_SWEEPS, C_ADAPTIVE, C_CG_MAX = range(6)
N_CFG = 6
# per-trial outputs of one call
O_TIME, O_H_NEXT, O_LAST_SPEED, O_JUMP = range(4)
O_STATUS, O_NPAIRS, O_STEPS, O_ITERS = range(4)


@dataclasses.dataclass(frozen=True)
class TrialPairs:
    """Per-trial Verlet lists of the compiled backend (lives in ``State.pairs``).

    Attributes:
        i, j: droplet indices within the trial, i < j, sorted by (i, j) [k, cap].
        count: pairs of each trial [k] (-1: build on the next step).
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
def _dot(x, y):  # pragma: no cover - compiled
    """sum(x * y) over a trial's [n, 2] arrays, left to right in (droplet, coordinate) order, as
    the reference's ``np.cumsum`` (sequential, so zero entries of removed droplets, or their
    absence, do not change it)."""
    res = 0.0
    for q in range(x.shape[0]):
        res += x[q, 0] * y[q, 0]
        res += x[q, 1] * y[q, 1]
    return res


@njit
def _scan_pairs(x, alive, cutoff, pi, pj):  # pragma: no cover - compiled
    """All living pairs i < j closer than cutoff, in (i, j) order, by the O(N^2) scan; returns
    the count, or -1 if the capacity of pi / pj is too small."""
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
def _cell_pairs(x, alive, cutoff, pi, pj):  # pragma: no cover - compiled
    """The pairs of :func:`_scan_pairs` (same set, same (i, j) order) from a cell list: O(N)."""
    n = x.shape[0]
    cap = pi.shape[0]
    c2 = cutoff * cutoff
    xmin = math.inf
    ymin = math.inf
    xmax = -math.inf
    ymax = -math.inf
    nal = 0
    for q in range(n):
        if alive[q]:
            nal += 1
            xmin = min(xmin, x[q, 0])
            xmax = max(xmax, x[q, 0])
            ymin = min(ymin, x[q, 1])
            ymax = max(ymax, x[q, 1])
    if nal == 0:
        return 0
    cs = cutoff
    ncx = int((xmax - xmin) / cs) + 1
    ncy = int((ymax - ymin) / cs) + 1
    while ncx * ncy > 4 * nal + 64:  # droplets spread out: coarser cells bound the memory
        cs *= 2.0
        ncx = int((xmax - xmin) / cs) + 1
        ncy = int((ymax - ymin) / cs) + 1
    cell = np.empty(n, np.int64)
    start = np.zeros(ncx * ncy + 1, np.int64)
    for q in range(n):
        if alive[q]:
            cx = min(int((x[q, 0] - xmin) / cs), ncx - 1)
            cy = min(int((x[q, 1] - ymin) / cs), ncy - 1)
            cell[q] = cx + ncx * cy
            start[cell[q] + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    fill = start.copy()
    items = np.empty(nal, np.int64)
    for q in range(n):  # in index order, so each cell lists its droplets sorted
        if alive[q]:
            items[fill[cell[q]]] = q
            fill[cell[q]] += 1
    buf = np.empty(nal, np.int64)
    cnt = 0
    for i in range(n):
        if not alive[i]:
            continue
        xi = x[i, 0]
        yi = x[i, 1]
        cx0 = cell[i] % ncx
        cy0 = cell[i] // ncx
        m = 0
        for cy in range(max(cy0 - 1, 0), min(cy0 + 2, ncy)):
            for cx in range(max(cx0 - 1, 0), min(cx0 + 2, ncx)):
                c = cx + ncx * cy
                for idx in range(start[c], start[c + 1]):
                    j = items[idx]
                    if j > i:
                        dx = xi - x[j, 0]
                        dy = yi - x[j, 1]
                        if dx * dx + dy * dy < c2:
                            buf[m] = j
                            m += 1
        # insertion sort: a droplet has a handful of neighbours
        for a in range(1, m):
            v = buf[a]
            b = a - 1
            while b >= 0 and buf[b] > v:
                buf[b + 1] = buf[b]
                b -= 1
            buf[b + 1] = v
        for a in range(m):
            if cnt >= cap:
                return -1
            pi[cnt] = i
            pj[cnt] = buf[a]
            cnt += 1
    return cnt


@njit
def _build_pairs(x, alive, cutoff, pi, pj):  # pragma: no cover - compiled
    if x.shape[0] < _CELL_MIN:
        return _scan_pairs(x, alive, cutoff, pi, pj)
    return _cell_pairs(x, alive, cutoff, pi, pj)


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


@inline_njit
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
):  # pragma: no cover - compiled
    """Conservative forces F [n, 2] and the diagonal of the viscous matrix [n] at positions x
    (reference: ``SimulatorBase.forces``); the viscously coupled pairs go to ``ci``, ``cj`` with
    their weight b in ``w``, in list order, and their number is returned. ``drag`` [n] is the
    drag c R^2 of each droplet and ``reach_w`` [n] the distance from a wall beyond which every
    wall law is zero (:func:`_wall_reach`), both fixed per trial.

    Exact skips. A listed pair farther than the reach of every pair law (depletion range and
    viscous range) adds exact zeros to every sum (a sum that starts at +0.0 never becomes -0.0,
    and x + 0.0 = x), so it is skipped; so is an uncoupled pair in the velocity solve (its weight
    is 0). ``wn`` [5, 7] holds each segment's line (unit normal, offset) and extent (unit
    direction, offset, length): a segment farther than every wall law's reach is skipped
    likewise (the object's closest point within reach, if any, is on another segment). With
    ``use_mask``, only the segments whose bit is set in the droplet's ``wmask`` [n] are looked
    at: the others are beyond that reach (:func:`_wall_mask`), so the skip above would drop them
    too, and a droplet with no bit set (most of them) costs nothing here."""
    n = x.shape[0]
    f0 = prm[P_F0]
    b = prm[P_B]
    a = prm[P_A]
    pressure = prm[P_PRESSURE]
    visc = prm[P_VISC]
    clamp = prm[P_CLAMP]
    linear_wall = cfg[C_WALL_LAW] == 1
    wall_attr = cfg[C_WALL_ATTR] != 0
    acc[:, :] = 0.0
    nc = 0
    # the pairs are sorted by i, so each droplet's i-side sums (bincount over pi) run over one
    # block of consecutive pairs: they are summed in registers, in the same order
    cur = -1
    s0 = 0.0
    s1 = 0.0
    s4 = 0.0
    for p in range(npairs):
        i = pi[p]
        j = pj[p]
        if i != cur:
            if cur >= 0:
                acc[cur, 0] += s0
                acc[cur, 1] += s1
                acc[cur, 4] += s4
            cur = i
            s0 = 0.0
            s1 = 0.0
            s4 = 0.0
        dx = x[i, 0] - x[j, 0]
        dy = x[i, 1] - x[j, 1]
        r2 = dx * dx + dy * dy
        ri = rad[i]
        rj = rad[j]
        reach = max(_pair_range(ri, rj, a), visc * (ri + rj))
        # beyond every pair law's reach, with a margin for the rounding of r^2 (NaN is kept)
        if r2 > reach * reach * (1.0 + 1e-9):
            continue
        r = math.sqrt(r2)
        # beyond its range the law is exactly zero: skip evaluating it
        f = _pair_force(r, ri, rj, f0, a, pressure) if r < _pair_range(ri, rj, a) else 0.0
        wv = _viscous_weight(r, ri + rj, visc)
        scale = f / max(r, 1e-12)
        fx = scale * dx
        fy = scale * dy
        # bincount(i, .) and bincount(j, .) accumulate separately, in pair order
        s0 += fx
        s1 += fy
        acc[j, 2] += fx
        acc[j, 3] += fy
        s4 += wv
        acc[j, 5] += wv
        if wv != 0.0:
            ci[nc] = i
            cj[nc] = j
            w[nc] = b * wv
            nc += 1
    if cur >= 0:
        acc[cur, 0] += s0
        acc[cur, 1] += s1
        acc[cur, 4] += s4
    for q in range(n):
        fxq = acc[q, 0] - acc[q, 2]
        fyq = acc[q, 1] - acc[q, 3]
        nb = acc[q, 4] + acc[q, 5]
        rq = rad[q]
        if alive[q]:
            wx = 0.0
            wy = 0.0
            wnb = 0.0
            reach = reach_w[q]
            m = wmask[q]
            for obj in range(0 if use_mask and m == 0 else (3 if floor else 2)):
                # (an open floor adds exact zeros: skip it)
                # the object's closest point: segments (0, 1), (2, 3) or (4,)
                s0 = 2 * obj
                s1 = 2 * obj + 1 if obj < 2 else 2 * obj
                # a segment is no nearer than its line, nor than the distance beyond its ends
                # along it: a segment farther than every wall law's reach cannot hold the
                # object's closest point within reach, so only the others are evaluated
                bsx = 0.0
                bsy = 0.0
                bd2 = 0.0
                near = False
                for sg in range(s0, s1 + 1):
                    if use_mask and (m >> sg) & 1 == 0:
                        continue
                    px = x[q, 0]
                    py = x[q, 1]
                    along = wn[sg, 3] * px + wn[sg, 4] * py - wn[sg, 5]
                    lb = max(
                        abs(wn[sg, 0] * px + wn[sg, 1] * py - wn[sg, 2]),
                        max(-along, along - wn[sg, 6]),
                    )
                    if not lb < reach:
                        continue
                    sx, sy, d2 = _segment_offset(px, py, wa[sg, 0], wa[sg, 1], wb[sg, 0], wb[sg, 1])
                    if not near or d2 < bd2:
                        bd2 = d2
                        bsx = sx
                        bsy = sy
                    near = True
                if not near:
                    continue
                dist = math.sqrt(bd2)
                # each law is exactly zero beyond its range: evaluate it only within
                fw = 0.0
                if dist < rq:
                    if linear_wall:
                        fw = _wall_linear(dist, rq, f0, clamp)
                    else:
                        fw = _wall_durian(dist, rq, f0, clamp)
                if wall_attr and dist < _wall_depletion_range(rq, a):
                    fw = fw + _wall_depletion(dist, rq, a, pressure)
                wvw = _wall_viscous_weight(dist, rq, visc)
                sc2 = fw / max(dist, 1e-12)
                # the three objects are summed left to right, as np.sum over the object axis
                if obj == 0:
                    wx = sc2 * bsx
                    wy = sc2 * bsy
                else:
                    wx = wx + sc2 * bsx
                    wy = wy + sc2 * bsy
                wnb = wnb + wvw
            F[q, 0] = fxq + wx
            F[q, 1] = (fyq + wy) - weight[q]
            nb = nb + wnb
            diag[q] = drag[q] + b * nb
        else:
            F[q, 0] = 0.0
            F[q, 1] = 0.0
            diag[q] = drag[q]  # (no pairs: a removed droplet is in no list)
    return nc


@njit
def _wall_reach(rad, prm, drag, reach_w):  # pragma: no cover - compiled
    """Per droplet: the drag c R^2 and the wall distance beyond which no wall law acts
    (repulsion R, viscous coupling visc_range R, depletion R + 2a), with a margin that covers the
    rounding of the distances it is compared with."""
    for q in range(rad.shape[0]):
        rq = rad[q]
        drag[q] = prm[P_C] * (rq * rq)
        reach_w[q] = max(max(rq, prm[P_VISC] * rq), _wall_depletion_range(rq, prm[P_A])) * (
            1.0 + 1e-9
        )


@inline_njit
def _wall_mask(ref, alive, wn, reach_w, bound, wmask):  # pragma: no cover - compiled
    """Per droplet, the wall segments it may reach while it stays within ``bound`` of ``ref``:
    bit sg of ``wmask`` [n] is set unless the segment's distance bound (the larger of the
    distance to its line and the distance beyond its ends along it, as in :func:`_forces`) is
    at least ``reach_w + bound`` at ``ref``. That bound is 1-Lipschitz in the position, so at
    any point within ``bound`` of ``ref`` a segment without its bit is farther than ``reach_w``
    (``bound`` is a full skin where the list keeps every droplet within half of one of ``ref``:
    the other half covers rounding many times over)."""
    for q in range(ref.shape[0]):
        m = 0
        if alive[q]:
            px = ref[q, 0]
            py = ref[q, 1]
            lim = reach_w[q] + bound
            for sg in range(wn.shape[0]):
                along = wn[sg, 3] * px + wn[sg, 4] * py - wn[sg, 5]
                lb = max(
                    abs(wn[sg, 0] * px + wn[sg, 1] * py - wn[sg, 2]),
                    max(-along, along - wn[sg, 6]),
                )
                if not lb >= lim:  # (NaN sets every bit)
                    m |= 1 << sg
        wmask[q] = m


@inline_njit
def _neighbour_sum(v, ci, cj, w, nc, out, isum):  # pragma: no cover - compiled
    """out = sum_j b_ij v_j for every droplet (reference: ``Coupling.neighbour_sum``), from the
    coupled pairs (ci, cj, w) [nc] in list order (sorted by i).

    The reference sums b v_j over the pairs (q, j) and, separately, b v_i over the pairs (i, q),
    each in pair order (two bincounts), then adds the two. One pass over the pairs in their order
    does both: droplet q's i-side pairs are one block of consecutive pairs (summed in registers),
    its j-side terms are scattered into ``out`` as the pairs come. A scatter over the pairs has a
    fixed trip count, where a gather per droplet runs two short loops of varying length. ``isum``
    [n, 2] is scratch."""
    n = out.shape[0]
    for q in range(n):
        out[q, 0] = 0.0
        out[q, 1] = 0.0
    cur = -1
    s0 = 0.0
    s1 = 0.0
    # out holds the j-side sums until the end; the i-side sums of each block are kept apart
    for q in range(n):
        isum[q, 0] = 0.0
        isum[q, 1] = 0.0
    for p in range(nc):
        i = ci[p]
        j = cj[p]
        wp = w[p]
        if i != cur:
            if cur >= 0:
                isum[cur, 0] = s0
                isum[cur, 1] = s1
            cur = i
            s0 = 0.0
            s1 = 0.0
        s0 += wp * v[j, 0]
        s1 += wp * v[j, 1]
        out[j, 0] += wp * v[i, 0]
        out[j, 1] += wp * v[i, 1]
    if cur >= 0:
        isum[cur, 0] = s0
        isum[cur, 1] = s1
    for q in range(n):
        out[q, 0] = isum[q, 0] + out[q, 0]
        out[q, 1] = isum[q, 1] + out[q, 1]


@inline_njit
def _solve(F, diag, drag, ci, cj, w, nc, v, prm, cfg, work):  # pragma: no cover
    """Overdamped velocities in place of the warm start v (reference: :mod:`velocity`), with the
    coupled pairs (ci, cj, w) [nc] of :func:`_forces`.

    ``work`` [7, n, 2] holds the neighbour sum, the CG vectors r, z, p, Ap (the Jacobi sweeps'
    second buffer is r), 1 / diag and the scratch of :func:`_neighbour_sum`."""
    n = F.shape[0]
    solver = cfg[C_SOLVER]
    ns = work[0]
    isum = work[6]
    if solver == UNCOUPLED:
        for q in range(n):
            v[q, 0] = F[q, 0] / drag[q]
            v[q, 1] = F[q, 1] / drag[q]
        return 0
    if solver == JACOBI:  # (lagged: one sweep)
        nsw = cfg[C_SWEEPS]
        inv = work[5, :, 0]
        for q in range(n):
            inv[q] = 1.0 / diag[q]
        # each sweep reads the last one's velocities (src) and writes the next (dst), with the
        # reference's arithmetic: v' = (F + sum_j b_ij v_j) / diag
        src = v
        dst = work[1]
        for _ in range(nsw):
            _neighbour_sum(src, ci, cj, w, nc, ns, isum)
            for q in range(n):
                dst[q, 0] = (F[q, 0] + ns[q, 0]) * inv[q]
                dst[q, 1] = (F[q, 1] + ns[q, 1]) * inv[q]
            src, dst = dst, src
        if nsw % 2 == 1:  # the last sweep wrote into the scratch
            v[:, :] = src
        return nsw
    # exact: Jacobi-preconditioned conjugate gradients to |r| <= cg_tol |F|
    r = work[1]
    z = work[2]
    pv = work[3]
    ap = work[4]
    _neighbour_sum(v, ci, cj, w, nc, ns, isum)
    for q in range(n):
        inv = 1.0 / diag[q]
        for cc in range(2):
            r[q, cc] = F[q, cc] - (diag[q] * v[q, cc] - ns[q, cc])
            z[q, cc] = r[q, cc] * inv
            pv[q, cc] = z[q, cc]
    rz = _dot(r, z)
    target = (prm[P_CG_TOL] ** 2) * _dot(F, F)
    active = _dot(r, r) > target
    it = 0
    while active and it < cfg[C_CG_MAX]:
        _neighbour_sum(pv, ci, cj, w, nc, ns, isum)
        for q in range(n):
            ap[q, 0] = diag[q] * pv[q, 0] - ns[q, 0]
            ap[q, 1] = diag[q] * pv[q, 1] - ns[q, 1]
        pap = _dot(pv, ap)
        alpha = rz / (pap if pap > 0 else 1.0)
        for q in range(n):
            inv = 1.0 / diag[q]
            for cc in range(2):
                v[q, cc] = v[q, cc] + alpha * pv[q, cc]
                r[q, cc] = r[q, cc] - alpha * ap[q, cc]
                z[q, cc] = r[q, cc] * inv
        rz_new = _dot(r, z)
        beta = rz_new / (rz if rz > 0 else 1.0)
        for q in range(n):
            pv[q, 0] = z[q, 0] + beta * pv[q, 0]
            pv[q, 1] = z[q, 1] + beta * pv[q, 1]
        rz = rz_new
        active = _dot(r, r) > target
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


@njit
def _motion(old_pos, old_vel, old_alive, pos, vel, alive, path, out):  # pragma: no cover
    """:func:`cohesive_hopper.engine.diagnostics.hopper_motion` and the largest |velocity component|
    of every trial, in one pass: ``out`` [k, 6] gets (paths, net, v_start, v_end, counted,
    vmax), vmax NaN if a position or velocity is not finite. Sums run in droplet order (the
    reference's NumPy sums agree to rounding)."""
    n = pos.shape[1]
    for k in range(pos.shape[0]):
        paths = 0.0
        net = 0.0
        v_start = 0.0
        v_end = 0.0
        counted = 0
        vmax = 0.0
        finite = True
        for q in range(n):
            if old_alive[k, q] and old_pos[k, q, 1] > 0.0:
                sp = math.sqrt(old_vel[k, q, 0] ** 2 + old_vel[k, q, 1] ** 2)
                if sp > v_start:
                    v_start = sp
            vx = vel[k, q, 0]
            vy = vel[k, q, 1]
            if not (
                math.isfinite(vx)
                and math.isfinite(vy)
                and math.isfinite(pos[k, q, 0])
                and math.isfinite(pos[k, q, 1])
            ):
                finite = False
            vmax = max(vmax, abs(vx), abs(vy))
            if alive[k, q] and pos[k, q, 1] > 0.0:  # alive now implies alive before
                sp = math.sqrt(vx**2 + vy**2)
                if sp > v_end:
                    v_end = sp
                dx = pos[k, q, 0] - old_pos[k, q, 0]
                dy = pos[k, q, 1] - old_pos[k, q, 1]
                paths += path[k, q]
                net += math.sqrt(dx**2 + dy**2)
                counted += 1
        out[k, 0] = paths
        out[k, 1] = net
        out[k, 2] = v_start
        out[k, 3] = v_end
        out[k, 4] = counted
        out[k, 5] = vmax if finite else math.nan


@njit
def _speed_in_hopper(pos, vel, alive, out):  # pragma: no cover - compiled
    """:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper` into ``out`` [k]."""
    for k in range(pos.shape[0]):
        v = 0.0
        for q in range(pos.shape[1]):
            if _in_hopper(alive[k, q], pos[k, q, 1]):
                sp = _norm(vel[k, q, 0], vel[k, q, 1])
                if not sp <= v:  # NaN propagates, as in np.max
                    v = sp
        out[k] = v


@njit
def _band_profile(pos, vel, rad, alive, edges, count, area, vy):  # pragma: no cover
    """:func:`cohesive_hopper.engine.state.band_profile` into count, area, vy [k, nb] (zeroed)."""
    nb = edges.shape[0] - 1
    for k in range(pos.shape[0]):
        for q in range(pos.shape[1]):
            y = pos[k, q, 1]
            if not alive[k, q] or not (y >= edges[0] and y < edges[nb]):
                continue
            b = 0
            while y >= edges[b + 1]:  # edges[b] <= y < edges[b + 1], as searchsorted
                b += 1
            count[k, b] += 1
            area[k, b] += math.pi * rad[k, q] ** 2
            vy[k, b] += vel[k, q, 1]


# the same loop twice: spread over threads, and serial (a batch of one, or one thread, would
# only pay the threads' start-up and barrier, which on a loaded machine costs milliseconds)
_advance_batch = pnjit(_batch_loop)
_serial_loop = types.FunctionType(_batch_loop.__code__, _batch_loop.__globals__, "_serial_loop")
_serial_loop.__qualname__ = "_serial_loop"  # its own entry in numba's disk cache
_advance_batch_serial = njit(_serial_loop)


# ---------------------------------------------------------------------------------------------
# The simulator
# ---------------------------------------------------------------------------------------------


class NumbaSimulator(SimulatorBase):
    """The compiled backend (``"numba"``): the model of the reference, one compiled call per
    :meth:`advance` for the whole batch, trials in parallel.

    The first call compiles the kernels (cached on disk). ``numba.set_num_threads`` sets the
    number of threads the trials are spread over; results do not depend on it.
    """

    backend = "numba"

    def __init__(self, params: Params) -> None:
        super().__init__(params)
        self.placement_fit = _fit_attempts
        tab = self.tableau
        self._ta = tab.a_matrix
        self._tb = tab.b_array
        self._te = tab.e_array
        inter = params.interactions
        num = params.numerics
        prm = np.zeros(N_PRM)
        prm[P_F0], prm[P_B], prm[P_C], prm[P_A] = inter.f0, inter.b, inter.c, inter.a
        prm[P_PRESSURE], prm[P_VISC], prm[P_CLAMP] = (
            self.pressure,
            inter.visc_range,
            inter.wall_clamp,
        )
        prm[P_ATOL] = num.rtol * params.droplets.radius
        prm[P_ERR_EXP], prm[P_SAFETY] = tab.error_exponent, tab.safety
        prm[P_MIN_FACTOR], prm[P_MAX_FACTOR] = tab.min_factor, tab.max_factor
        prm[P_CG_TOL], prm[P_L] = num.cg_tol, params.hopper.channel_length
        prm[P_CUTOFF], prm[P_SKIN] = self.range + self.skin, self.skin
        cfg = np.zeros(N_CFG, np.int64)
        cfg[C_WALL_LAW] = laws.WALL_LAW_CODES[inter.wall_law]
        cfg[C_WALL_ATTR] = int(self.wall_attraction)
        kind = solver_kind(num.solver)
        cfg[C_SOLVER] = kind.method
        cfg[C_SWEEPS] = kind.sweeps(num.sweeps)
        cfg[C_ADAPTIVE] = int(tab.adaptive)
        cfg[C_CG_MAX] = CG_MAX_ITER
        self._prm, self._cfg = prm, cfg
        # each wall segment's line: unit normal (nx, ny) and offset c, |n . x - c| its
        # distance; unit direction (ux, uy), offset u . a and length L, u . x - u . a the
        # position along it (beyond [0, L]: off its ends)
        d = self.walls.b - self.walls.a
        length = np.hypot(d[:, 0], d[:, 1])
        u = d / length[:, None]
        nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
        self._wn = np.ascontiguousarray(
            np.concatenate(
                [
                    nrm,
                    np.sum(nrm * self.walls.a, axis=1)[:, None],
                    u,
                    np.sum(u * self.walls.a, axis=1)[:, None],
                    length[:, None],
                ],
                axis=1,
            )
        )

    def _new_pairs(self, state: State, cap: int | None = None) -> TrialPairs:
        n = state.n
        if cap is None:
            # a disc has at most 7 neighbours within the default cutoff (1.2 diameters) in 2D, so
            # 4 pairs per droplet hold any packing; a list that outgrows its room (a larger
            # skin) makes the call run again with twice the room, kept for later calls. The
            # lists are copied at every call: room to spare costs time.
            cap = max(1, min(n * (n - 1) // 2, 4 * n))
        return TrialPairs(
            i=np.zeros((state.k, cap), np.int32),
            j=np.zeros((state.k, cap), np.int32),
            count=np.full(state.k, -1, np.int64),
            ref_pos=state.pos.copy(),
        )

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every trial by ``n_steps`` steps (see :meth:`NumpySimulator.advance`)."""
        h, h_trial = self.step_size(state, dt)
        n_steps = protocol.check_steps(n_steps)
        run = state.phase != DONE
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
        weight = state.g[:, None] * state.radius**3
        while True:
            pos = np.ascontiguousarray(state.pos, float).copy()
            vel = np.ascontiguousarray(state.vel, float).copy()
            alive = state.alive.copy()
            exited = state.exited.copy()
            exit_time = state.exit_time.copy()
            pi, pj = pairs.i.copy(), pairs.j.copy()
            ref = pairs.ref_pos.copy()
            path = np.zeros(state.alive.shape)
            out_f = np.zeros((state.k, 4))
            out_i = np.zeros((state.k, 4), np.int64)
            threads = numba.get_num_threads()
            parallel = state.k > 1 and threads > 1
            kernel = _advance_batch if parallel else _advance_batch_serial
            # the trials go out in chunks of about a quarter of a thread's share, each to the next
            # thread that comes free (instead of one fixed share per thread): a thread that
            # wakes late, as after the caller's own work between two env steps, then takes fewer
            # trials. Measured on the env's vector scene with work between the steps: 7 % more
            # steps per second. The results do not depend on it (each trial is integrated alone).
            prev_chunk = numba.set_parallel_chunksize(max(1, state.k // (4 * threads)))
            try:
                kernel(
                    pos,
                    vel,
                    np.ascontiguousarray(state.radius, float),
                    alive,
                    exited,
                    exit_time,
                    np.ascontiguousarray(state.floor, bool),
                    np.ascontiguousarray(run, bool),
                    hvec,
                    weight,
                    ref,
                    pi,
                    pj,
                    pairs.count,
                    self.walls.a,
                    self.walls.b,
                    self._wn,
                    self._ta,
                    self._tb,
                    self._te,
                    self._prm,
                    self._cfg,
                    int(n_steps),
                    state.time.astype(float),
                    state.steps.astype(np.int64),
                    path,
                    out_f,
                    out_i,
                )
            finally:
                numba.set_parallel_chunksize(prev_chunk)
            if not (out_i[:, O_STATUS] == _OVERFLOW).any():
                break
            # a trial's list outgrew its capacity: redo the call with twice the room
            pairs = self._new_pairs(state, 2 * pairs.i.shape[1])
        self.solve_iterations += int(out_i[:, O_ITERS].sum())
        motion = np.empty((state.k, 6))
        _motion(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.alive, bool),
            pos,
            vel,
            alive,
            path,
            motion,
        )
        diagnostics.check_finite(
            self, pos, vel, float(h_trial.max(initial=h)), vmax=float(motion[:, 5].max())
        )
        step_size = None
        if self.tableau.adaptive:
            prev = state.step_size if state.step_size is not None else np.full(state.k, h)
            step_size = np.where(run, out_f[:, O_H_NEXT], prev)
        new = state.replace(
            pos=pos,
            vel=vel,
            alive=alive,
            exited=exited,
            exit_time=exit_time,
            time=out_f[:, O_TIME].copy(),
            steps=out_i[:, O_STEPS].copy(),
            pairs=TrialPairs(i=pi, j=pj, count=out_i[:, O_NPAIRS].copy(), ref_pos=ref),
            step_size=step_size,
        )
        return diagnostics.check_chatter(
            self,
            state,
            new,
            path,
            out_f[:, O_LAST_SPEED].copy(),
            out_f[:, O_JUMP].copy(),
            int(n_steps),
            h_trial,
            motion=tuple(motion[:, c].copy() for c in range(5)),
        )

    def band_profile(
        self, state: State, edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`cohesive_hopper.engine.state.band_profile`, compiled (the same sums, in the same
        order)."""
        nb = len(edges) - 1
        count = np.zeros((state.k, nb), np.int64)
        area = np.zeros((state.k, nb))
        vy = np.zeros((state.k, nb))
        _band_profile(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.radius, float),
            np.ascontiguousarray(state.alive, bool),
            np.ascontiguousarray(edges, float),
            count,
            area,
            vy,
        )
        return count, area, vy

    def max_speed_in_hopper(self, state: State) -> np.ndarray:
        """:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper`, compiled."""
        out = np.empty(state.k)
        _speed_in_hopper(
            np.ascontiguousarray(state.pos, float),
            np.ascontiguousarray(state.vel, float),
            np.ascontiguousarray(state.alive, bool),
            out,
        )
        return out
