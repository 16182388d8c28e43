"""The compiled backend's Verlet lists: the O(N^2) scan, the cell list (the grid, numbering and
stencil of :mod:`cohesive_hopper.engine.neighbors`), and the staleness test.
"""

from __future__ import annotations

import math

import numpy as np

from .compiler import _CELL_MIN, njit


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
