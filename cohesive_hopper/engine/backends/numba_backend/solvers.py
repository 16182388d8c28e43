"""The compiled backend's velocity solves (Jacobi sweeps, conjugate gradients): the algorithms of
:mod:`cohesive_hopper.engine.velocity` as loops over one trial's arrays.
"""

from __future__ import annotations

from ...velocity import JACOBI, UNCOUPLED
from .compiler import _dot, inline_njit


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
def _solve(spec, F, diag, drag, ci, cj, w, nc, v, work):  # pragma: no cover - compiled
    """Overdamped velocities in place of the warm start v [n, 2] (reference: :mod:`velocity`):
    D v - B v = F with the forces F [n, 2], the diagonal ``diag`` [n] (drag ``drag``) and the
    coupled pairs (ci, cj, w) [nc] of :func:`_pair_sums`, by ``spec.solver``; returns the
    iterations (sweeps) taken.

    ``work`` [7, n, 2] holds the neighbour sum, the CG vectors r, z, p, Ap (the Jacobi sweeps'
    second buffer is r), 1 / diag and the scratch of :func:`_neighbour_sum`."""
    n = F.shape[0]
    solver = spec.solver
    ns = work[0]
    isum = work[6]
    if solver == UNCOUPLED:
        for q in range(n):
            v[q, 0] = F[q, 0] / drag[q]
            v[q, 1] = F[q, 1] / drag[q]
        return 0
    if solver == JACOBI:  # (lagged: one sweep)
        nsw = spec.sweeps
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
    target = (spec.cg_tol**2) * _dot(F, F)
    active = _dot(r, r) > target
    it = 0
    while active and it < spec.cg_max_iter:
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
