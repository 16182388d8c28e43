"""Bonds, cohesive clusters and clogging arches of a droplet packing (numpy + scipy only).

Two droplets i, j are *bonded* when their surfaces are closer than a gap,

    |r_i - r_j| < R_i + R_j + gap,

and a droplet touches a wall object (left or right: slanted wall, exit corner and channel wall,
:mod:`cohesive_hopper.model.geometry`) when its centre is closer than R_i + gap to it. With the gap
set to the depletion range 2a the excluded layers of bonded droplets overlap, so they attract
(:func:`bond_gap`). On that bond graph:

* :func:`clusters` labels its connected components: the cohesive clusters the renderer colours;
* :func:`find_arch` finds the lowest path from the left wall to the right wall: the arch that
  blocks a two-dimensional hopper (Hoggarth et al., Fig. 1c; To, Lai and Pak, Phys. Rev. Lett.
  86, 71 (2001), doi:10.1103/PhysRevLett.86.71, for arches as wall-to-wall chains).

Both read arrays (centres, radii, a mask) and the hopper's walls; neither reaches into a
simulator, so the interactive program and the renderer share one implementation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from ..model import geometry
from ..model.checks import check_real
from ..model.params import Params

#: contact tolerance without cohesion, in units of R (see :func:`bond_gap`)
CONTACT_TOLERANCE = 0.02


def _arrays(pos: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres [c, 2] and radii [c] as float arrays, or a ValueError naming the mismatch."""
    p = np.asarray(pos, float)
    r = np.asarray(radius, float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"pos must have shape [c, 2], got {p.shape}")
    if r.shape != (len(p),):
        raise ValueError(f"radius must have shape ({len(p)},) like pos, got {r.shape}")
    return p, r


def bonds(pos: np.ndarray, radius: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """Bonded pairs: droplets whose surfaces are closer than ``gap``.

    Candidates come from a k-d tree query within 2 max(R) + gap, then the exact test
    |r_i - r_j| < R_i + R_j + gap is applied to each.

    Args:
        pos: centres [c, 2] [R].
        radius: radii [c] [R].
        gap: largest surface gap of a bond [R], >= 0.

    Returns:
        (pairs, dist): index pairs [b, 2] (int64, i < j, sorted by i then j, so the result does
        not depend on the tree's internal order) and centre distances [b] [R].
    """
    p, r = _arrays(pos, radius)
    gap = check_real("gap", gap, 0.0)
    if len(p) < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    pairs = cKDTree(p).query_pairs(2.0 * float(r.max()) + gap, output_type="ndarray")
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    keep = d < r[pairs[:, 0]] + r[pairs[:, 1]] + gap
    pairs, d = pairs[keep], d[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], d[order]


def _labels(c: int, pairs: np.ndarray) -> np.ndarray:
    """Connected components of ``c`` nodes joined by ``pairs`` [b, 2], numbered 0, 1, ... in the
    order of each component's lowest index (independent of scipy's internal numbering)."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(c, c))
    _, raw = connected_components(graph, directed=False)
    _, first = np.unique(raw, return_index=True)
    return np.argsort(np.argsort(first))[raw]


def clusters(pos: np.ndarray, radius: np.ndarray, reach: float) -> np.ndarray:
    """Cohesive clusters: connected components of droplets closer than R_i + R_j + reach.

    With ``reach = 2a`` (twice the micelle radius) two droplets are linked when their depletion
    layers overlap, i.e. when they attract.

    Args:
        pos: centres [c, 2] [R].
        radius: radii [c] [R].
        reach: extra gap [R], >= 0.

    Returns:
        labels [c] (int64), clusters numbered by their lowest droplet index (0, 1, ...).
    """
    p, _ = _arrays(pos, radius)
    pairs, _ = bonds(pos, radius, reach)
    if len(p) == 0:
        return np.zeros(0, np.int64)
    return _labels(len(p), pairs).astype(np.int64)


def bond_gap(params: Params) -> float:
    """Largest surface gap [R] at which two droplets (or a droplet and a wall) count as bonded.

    With cohesion it is the depletion range 2a (the micelle-excluded layers overlap, so the pair
    attracts); without cohesion, a contact tolerance of 2 % of R (a static packing under gravity
    is compressed, so real contacts overlap; the tolerance only admits round-off)."""
    inter = params.interactions
    if inter.phi_c > 0 and inter.kT > 0:
        return 2.0 * inter.a
    return CONTACT_TOLERANCE * params.droplets.radius


@dataclass(frozen=True)
class Arch:
    """A clogging arch: a chain of bonded droplets from the left wall to the right wall.

    Attributes:
        indices: droplet indices of the arch, ordered from the left wall to the right wall [a].
        cluster: indices of the whole cohesive cluster holding the arch [c] (c >= a).
        mask: bool mask [n] of the arch droplets (what the renderer highlights).
        cluster_mask: bool mask [n] of the cluster.
    """

    indices: np.ndarray
    cluster: np.ndarray
    mask: np.ndarray
    cluster_mask: np.ndarray

    @property
    def size(self) -> int:
        """Droplets in the arch."""
        return len(self.indices)


def find_arch(
    pos: np.ndarray,
    radius: np.ndarray,
    mask: np.ndarray,
    walls: geometry.Walls,
    gap: float,
    height_weight: float = 1.0,
    y_min: float = -1.0,
) -> Arch | None:
    """The lowest arch of bonded droplets spanning the hopper from wall to wall, if any.

    An arch is a path through the bond graph (:func:`bonds`) from a droplet touching the left
    wall object to one touching the right wall object; a spanning path is what blocks a 2D
    hopper. Among all of them the one of least cost is returned, with cost

        sum over bonds (i, j) of |r_i - r_j| + height_weight (h_i + h_j) / 2
        + height_weight (h_first + h_last) / 2,

    h_i = y_i - min(y) + 1 the height above the lowest droplet considered (+1 keeps every weight
    positive), so the arch found is short and low: the one right above the exit. The path is
    found by Dijkstra's algorithm (Numer. Math. 1, 269 (1959), doi:10.1007/BF01386390) on the
    bond graph with two virtual wall nodes.

    Args:
        pos: centres [n, 2] [R].
        radius: radii [n] [R].
        mask: droplets to consider [n] (alive, not yet discharged).
        walls: the hopper walls (the floor object is ignored).
        gap: bond gap (see :func:`bond_gap`) [R], >= 0.
        height_weight: weight of height against length in the path cost [-], > 0 (at 0 the
            wall links would weigh nothing, which the sparse graph reads as no link).
        y_min: droplets with centres below this are ignored [R] (y = 0 is the exit).

    Returns:
        the :class:`Arch`, or None if no bonded path joins the walls.
    """
    pos, radius = _arrays(pos, radius)
    mask = np.asarray(mask, bool)
    if mask.shape != (len(pos),):
        raise ValueError(f"mask must have shape ({len(pos)},) like pos, got {mask.shape}")
    gap = check_real("gap", gap, 0.0)
    height_weight = check_real("height_weight", height_weight, 0.0, lo_open=True)
    y_min = check_real("y_min", y_min)
    n = len(pos)
    sel = np.flatnonzero(mask & (pos[:, 1] > y_min))
    m = len(sel)
    if m == 0:
        return None
    p, r = pos[sel], radius[sel]
    _, dist = geometry.closest_points(p, walls)  # [m, 3]
    left = dist[:, geometry.LEFT] < r + gap
    right = dist[:, geometry.RIGHT] < r + gap
    if not (left.any() and right.any()):
        return None
    pairs, d = bonds(p, r, gap)
    h = p[:, 1] - p[:, 1].min() + 1.0  # > 0: csgraph reads zero weights as missing edges
    wb = d + height_weight * 0.5 * (h[pairs[:, 0]] + h[pairs[:, 1]])
    src, snk = m, m + 1
    li, ri = np.flatnonzero(left), np.flatnonzero(right)
    rows = np.concatenate([pairs[:, 0], np.full(len(li), src), ri])
    cols = np.concatenate([pairs[:, 1], li, np.full(len(ri), snk)])
    wts = np.concatenate([wb, height_weight * 0.5 * h[li], height_weight * 0.5 * h[ri]])
    graph = coo_matrix((wts, (rows, cols)), shape=(m + 2, m + 2)).tocsr()
    cost, pred = dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    if not np.isfinite(cost[snk]):
        return None
    path = []
    node = pred[snk]
    while node != src:
        path.append(int(node))
        node = pred[node]
    path.reverse()  # left wall -> right wall
    label = _labels(m, pairs)
    arch = sel[np.asarray(path, np.int64)]
    cluster = sel[np.flatnonzero(label == label[path[0]])]
    amask = np.zeros(n, bool)
    amask[arch] = True
    cmask = np.zeros(n, bool)
    cmask[cluster] = True
    return Arch(indices=arch, cluster=cluster, mask=amask, cluster_mask=cmask)
