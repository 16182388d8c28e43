"""The compiled backend's forces: the laws lifted over one trial's pair list and walls, and the
wall masks, in the reference's summation order.
"""

from __future__ import annotations

import math

from .compiler import (
    _pair_force,
    _pair_range,
    _segment_offset,
    _viscous_weight,
    _wall_depletion,
    _wall_depletion_range,
    _wall_durian,
    _wall_linear,
    _wall_viscous_weight,
    inline_njit,
    njit,
)


@inline_njit
def _pair_sums(spec, x, rad, pi, pj, npairs, acc, ci, cj, w):  # pragma: no cover - compiled
    """The pair forces and the viscous neighbour weights of one trial's list, summed per droplet
    into ``acc`` [n, 6] (i-side force x, y; j-side force x, y; i-side and j-side weight sums) at
    positions x [n, 2] with radii ``rad`` [n], over the list (pi, pj) [npairs]; the viscously
    coupled pairs go to ``ci``, ``cj`` with their weight b in ``w``, in list order, and their
    number is returned.

    A listed pair farther than the reach of every pair law (depletion range and viscous range)
    adds exact zeros to every sum (a sum that starts at +0.0 never becomes -0.0, and
    x + 0.0 = x), so it is skipped; so is an uncoupled pair in the velocity solve (its weight is
    0)."""
    f0, a, pressure, visc, b = spec.f0, spec.a, spec.pressure, spec.visc, spec.b
    contact = spec.contact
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
        f = 0.0
        if r < _pair_range(ri, rj, a):
            f = _pair_force(r, ri, rj, f0, a, pressure, contact)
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
    return nc


@inline_njit
def _forces(
    spec, x, rad, alive, weight, floor, walls, use_mask, wmask, acc, drag, reach_w, F, diag
):  # pragma: no cover - compiled
    """Conservative forces F [n, 2] and the diagonal of the viscous matrix ``diag`` [n] of the
    droplets at positions x [n, 2] (radii ``rad``, living ``alive``, weights g R^3 ``weight``)
    (reference: ``SimulatorBase.forces``): per droplet its pair sums ``acc`` (of
    :func:`_pair_sums`), the walls and the weight. ``drag`` [n] is the drag c R^2 of each
    droplet and ``reach_w`` [n] the distance from a wall beyond which every wall law is zero
    (:func:`_wall_reach`), both fixed per trial; ``walls`` is (wa, wb [5, 2] the segments' ends,
    wn [5, 7] their lines: unit normal, offset; unit direction, offset, length).

    The three wall objects (left wall, right wall, floor; ``floor``: closed) are summed left to
    right, as ``np.sum`` over the object axis of the reference; an open floor adds exact zeros
    and is skipped. Each object's closest point is on one of its segments (0, 1), (2, 3) or
    (4,): a segment is no nearer than its line, nor than the distance beyond its ends along it,
    so a segment farther than every wall law's reach is skipped, and an object with no segment
    within reach too. With ``use_mask``, only the segments whose bit is set in the droplet's
    ``wmask`` are looked at (:func:`_wall_mask`: the others are beyond reach), and a droplet
    with no bit set (most of them) costs nothing here."""
    wa, wb, wn = walls
    f0, a, pressure, visc, clamp, b = spec.f0, spec.a, spec.pressure, spec.visc, spec.clamp, spec.b
    linear_wall, wall_attr = spec.linear_wall, spec.wall_attraction
    for q in range(x.shape[0]):
        fxq = acc[q, 0] - acc[q, 2]
        fyq = acc[q, 1] - acc[q, 3]
        nb = acc[q, 4] + acc[q, 5]
        if not alive[q]:
            F[q, 0] = 0.0
            F[q, 1] = 0.0
            diag[q] = drag[q]  # (no pairs: a removed droplet is in no list)
            continue
        rq = rad[q]
        px = x[q, 0]
        py = x[q, 1]
        reach = reach_w[q]
        m = wmask[q]
        wx = 0.0
        wy = 0.0
        wnb = 0.0
        for obj in range(0 if use_mask and m == 0 else (3 if floor else 2)):
            s0 = 2 * obj
            s1 = 2 * obj + 1 if obj < 2 else 2 * obj
            bsx = 0.0
            bsy = 0.0
            bd2 = 0.0
            near = False
            for sg in range(s0, s1 + 1):
                if use_mask and (m >> sg) & 1 == 0:
                    continue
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


@njit
def _wall_reach(rad, spec, drag, reach_w):  # pragma: no cover - compiled
    """Per droplet: the drag c R^2 and the wall distance beyond which no wall law acts
    (repulsion R, viscous coupling visc_range R, depletion R + 2a), with a margin that covers the
    rounding of the distances it is compared with."""
    for q in range(rad.shape[0]):
        rq = rad[q]
        drag[q] = spec.c * (rq * rq)
        reach_w[q] = max(max(rq, spec.visc * rq), _wall_depletion_range(rq, spec.a)) * (1.0 + 1e-9)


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
