"""Batched Verlet pair lists built from a cell list, and their O(N^2) brute-force twin.

A pair list holds every pair of living droplets of the same trial closer than
``cutoff = interaction range + skin``; it stays valid (a superset of the interacting pairs) until
some droplet has moved more than skin / 2 since the build. Pairs are stored with flat indices
``trial * n + droplet`` and sorted by (i, j), i < j, so that the forces of one trial are summed in
the same order whatever else shares the batch (bit-for-bit batch independence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        return bool(d2.max(initial=0.0) > 0.25 * self.skin * self.skin)


def cell_list_pairs(
    pos: np.ndarray, alive: np.ndarray, cutoff: float
) -> tuple[np.ndarray, np.ndarray]:
    """All pairs (i < j, same trial, both alive) with centre distance < cutoff, via a cell list.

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
    cell = np.floor((p - lo) / cutoff).astype(np.int64)
    ncx = int(cell[:, 0].max()) + 3
    ncy = int(cell[:, 1].max()) + 3
    cell += 1  # a ring of empty cells around, so neighbour offsets never wrap
    key = (trial * ncy + cell[:, 1]) * ncx + cell[:, 0]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    members = idx[order]
    ii_all, jj_all = [], []
    # half stencil: the own cell and 4 of the 8 neighbours, so each pair is seen once
    for dx, dy in ((0, 0), (1, 0), (-1, 1), (0, 1), (1, 1)):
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
    keep = dd[:, 0] ** 2 + dd[:, 1] ** 2 < cutoff * cutoff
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
