"""Batched Verlet pair lists built from a cell list, and their O(N^2) brute-force twin.

A pair list holds every pair of living droplets of the same trial closer than
``cutoff = interaction range + skin``; it stays valid (a superset of the interacting pairs) until
some droplet has moved more than skin / 2 since the build. Pairs are stored with flat indices
``trial * n + droplet`` and sorted by (i, j), i < j, so that the forces of one trial are summed in
the same order whatever else shares the batch (bit-for-bit batch independence).

The cell list's algorithm is one for every backend: its grid, cell numbering, stencil, pair test
and staleness rule are the functions and data below (elementwise), driven here by array sorts
and searches over a whole batch; the compiled backend builds the same list by loops of its own
over one trial (:mod:`cohesive_hopper.engine.backends.numba_backend`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .ops import floor


@dataclass(frozen=True)
class PairList:
    """Verlet list of a batch.

    Attributes:
        i, j: flat droplet indices (trial * n + droplet), i < j, sorted, shape [P].
        ref_pos: positions at build time, shape [k, n, 2].
        cutoff: list radius (interaction range + skin) [length].
        skin: the skin [length].
    """

    i: np.ndarray
    j: np.ndarray
    ref_pos: np.ndarray
    cutoff: float
    skin: float

    def needs_rebuild(self, pos: np.ndarray, alive: np.ndarray) -> bool:
        """True when a living droplet has moved more than skin / 2 since the build."""
        d = pos - self.ref_pos
        d2 = np.where(alive, d[..., 0] ** 2 + d[..., 1] ** 2, 0.0)
        return bool(stale(d2.max(initial=0.0), self.skin))


#: the half stencil of the cell list: a droplet's own cell and 4 of its 8 neighbours (dx, dy),
#: so that each pair of neighbouring cells is looked at once
HALF_STENCIL = ((0, 0), (1, 0), (-1, 1), (0, 1), (1, 1))


def stale(d2: Any, skin: float) -> Any:
    """The Verlet rule: a list is stale once some droplet has moved a squared distance ``d2``
    beyond (skin / 2)^2 since its build."""
    return d2 > 0.25 * skin * skin


def grid(span_x: float, span_y: float, cutoff: float, count: int) -> tuple[float, int, int]:
    """The cell grid over a box of ``span_x`` by ``span_y`` holding ``count`` droplets.

    Cells of side ``cutoff`` (a pair closer than the cutoff lies in one cell or in two
    neighbouring ones), with a ring of empty cells around, so that a neighbour offset never
    leaves the grid; the side doubles while the grid would have more than 4 count + 64 cells (a
    few droplets spread over a large box: any side >= cutoff finds the same pairs).

    Returns:
        (cell side, cells across, cells up).
    """
    size = cutoff
    ncx = int(span_x / size) + 3
    ncy = int(span_y / size) + 3
    while ncx * ncy > 4 * count + 64:
        size *= 2.0
        ncx = int(span_x / size) + 3
        ncy = int(span_y / size) + 3
    return size, ncx, ncy


def cell_of(x: Any, lo: float, size: float) -> Any:
    """The cell coordinate of x in the grid that starts at ``lo`` (as a float; 1 is the first
    occupied column or row, 0 the ring)."""
    return floor((x - lo) / size) + 1.0


def cell_key(group: Any, cx: Any, cy: Any, ncx: int, ncy: int) -> Any:
    """The cell number of cell (cx, cy) of group (trial) ``group``: one numbering of every
    group's grid, row by row."""
    return (group * ncy + cy) * ncx + cx


def within(dx: Any, dy: Any, cutoff: float) -> Any:
    """A pair at offset (dx, dy) is closer than the cutoff."""
    return dx * dx + dy * dy < cutoff * cutoff


def cell_list_pairs(
    pos: np.ndarray, alive: np.ndarray, cutoff: float
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i < j, same trial, both alive) with centre distance < cutoff, via a cell list.

    The algorithm of every backend: the cells of :func:`grid` (:func:`cell_of`,
    :func:`cell_key`), the droplets sorted by cell, each droplet's own cell (j > i) and the
    other cells of the :data:`HALF_STENCIL` looked at, the pairs closer than the cutoff
    (:func:`within`) sorted by (i, j). Here for a whole batch at once, by sorting and searching
    arrays; the compiled backend runs it with loops over one trial
    (:mod:`cohesive_hopper.engine.backends.numba_backend`).

    Args:
        pos: positions [k, n, 2].
        alive: mask of droplets still in the system [k, n].
        cutoff: pair distance [length].

    Returns:
        (i, j) flat indices, sorted by i then j.
    """
    k, n, _ = pos.shape
    flat = pos.reshape(-1, 2)
    idx = np.flatnonzero(alive.reshape(-1))
    if idx.size < 2:
        e = np.empty(0, np.int64)
        return e, e
    p = flat[idx]
    trial = idx // n
    lo = p.min(axis=0)
    hi = p.max(axis=0)
    size, ncx, ncy = grid(float(hi[0] - lo[0]), float(hi[1] - lo[1]), cutoff, idx.size)
    cx = cell_of(p[:, 0], lo[0], size).astype(np.int64)
    cy = cell_of(p[:, 1], lo[1], size).astype(np.int64)
    key = cell_key(trial, cx, cy, ncx, ncy)
    order = np.argsort(key, kind="stable")
    skey = key[order]
    members = idx[order]
    ii_all, jj_all = [], []
    for dx, dy in HALF_STENCIL:
        nkey = key + dy * ncx + dx
        start = np.searchsorted(skey, nkey, side="left")
        stop = np.searchsorted(skey, nkey, side="right")
        cnt = stop - start
        tot = int(cnt.sum())
        if tot == 0:
            continue
        src = np.repeat(idx, cnt)
        first = np.repeat(start - np.cumsum(cnt) + cnt, cnt)
        dst = members[first + np.arange(tot)]
        if dx == 0 and dy == 0:
            keep = src < dst
            src, dst = src[keep], dst[keep]
        ii_all.append(src)
        jj_all.append(dst)
    if not ii_all:
        e = np.empty(0, np.int64)
        return e, e
    a = np.concatenate(ii_all)
    b = np.concatenate(jj_all)
    i = np.minimum(a, b)
    j = np.maximum(a, b)
    dd = flat[i] - flat[j]
    keep = within(dd[:, 0], dd[:, 1], cutoff)
    i, j = i[keep], j[keep]
    o = np.lexsort((j, i))
    return i[o], j[o]


def brute_force_pairs(
    pos: np.ndarray, alive: np.ndarray, cutoff: float
) -> tuple[np.ndarray, np.ndarray]:
    """O(N^2) twin of :func:`cell_list_pairs` (same output, for tests)."""
    k, n, _ = pos.shape
    ii, jj = [], []
    for t in range(k):
        d = pos[t][:, None, :] - pos[t][None, :, :]
        d2 = np.sum(d * d, axis=-1)
        m = (d2 < cutoff * cutoff) & alive[t][:, None] & alive[t][None, :]
        a, b = np.nonzero(np.triu(m, 1))
        ii.append(a + t * n)
        jj.append(b + t * n)
    i = np.concatenate(ii).astype(np.int64)
    j = np.concatenate(jj).astype(np.int64)
    o = np.lexsort((j, i))
    return i[o], j[o]


def build(pos: np.ndarray, alive: np.ndarray, interaction_range: float, skin: float) -> PairList:
    """Build a :class:`PairList` with cutoff = interaction_range + skin."""
    cutoff = interaction_range + skin
    i, j = cell_list_pairs(pos, alive, cutoff)
    return PairList(i=i, j=j, ref_pos=pos.copy(), cutoff=cutoff, skin=skin)
