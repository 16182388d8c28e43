"""Bonds, clusters and arches on hand-built and random packings, against brute force."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from cohesive_hopper import presets
from cohesive_hopper.analysis.arches import bond_gap, bonds, clusters, find_arch
from cohesive_hopper.model import geometry

SQ2 = math.sqrt(2.0)


def walls_of(w_over_d: float) -> geometry.Walls:
    """The paper's 45-degree hopper with opening w = 2 w/d (unit radius)."""
    return geometry.hopper_walls(presets.paper(n=4, w_over_d=w_over_d))


def row(k: int, y0: float, spacing: float = 2.0) -> np.ndarray:
    """k unit droplets in a horizontal row at height y0, centred on the hopper axis."""
    x = (np.arange(k) - 0.5 * (k - 1)) * spacing
    return np.stack([x, np.full(k, y0)], axis=1)


def wall_distances(p: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance [c] of centres p [c, 2] to the left and the right wall object of a 45-degree
    hopper with exit corners (+-w/2, 0): slanted wall above y = 0, corner, channel below
    (written from the geometry, independently of :mod:`cohesive_hopper.model.geometry`)."""

    def left(q: np.ndarray) -> np.ndarray:
        x, y = q[:, 0] + w / 2, q[:, 1]  # corner at the origin, slanted wall along (-1, 1)
        t = np.maximum((-x + y) / SQ2, 0.0)  # projection onto the wall direction, clipped
        slanted = np.hypot(x + t / SQ2, y - t / SQ2)
        channel = np.where(y < 0, np.abs(x), np.hypot(x, y))
        return np.minimum(slanted, channel)

    return left(p), left(p * np.array([-1.0, 1.0]))


# ---------------------------------------------------------------------------------------------
# hand-built configurations
# ---------------------------------------------------------------------------------------------


def test_arch_of_a_row_touching_both_walls() -> None:
    # w = 6 (w/d = 3): a unit droplet at (x, y) touches the left 45-degree wall when
    # (x + w/2 + y) / sqrt(2) = 1, so 4 touching droplets at x = -3, -1, 1, 3 need y = sqrt(2)
    walls = walls_of(3.0)
    pos = row(4, SQ2)
    arch = find_arch(pos, np.ones(4), np.ones(4, bool), walls, gap=0.02)
    assert arch is not None
    assert list(arch.indices) == [0, 1, 2, 3]  # ordered from the left wall to the right wall
    assert arch.size == 4 and arch.mask.all() and arch.cluster_mask.all()
    # a missing link breaks it; so does ignoring a droplet through the mask
    assert find_arch(pos[[0, 2, 3]], np.ones(3), np.ones(3, bool), walls, gap=0.02) is None
    mask = np.array([True, True, False, True])
    assert find_arch(pos, np.ones(4), mask, walls, gap=0.02) is None
    # lifted by 0.1 the end droplets clear the walls by 0.1 / sqrt(2) = 0.07 > gap
    assert find_arch(row(4, SQ2 + 0.1), np.ones(4), np.ones(4, bool), walls, gap=0.02) is None


def test_two_droplets_on_the_exit_corners() -> None:
    # w/d = 1.75: corners at (+-1.75, 0). Unit droplets at (+-1, y) touch each other and, for
    # y = sqrt(1 - 0.75^2), the corners (closest point of each wall object: the projection onto
    # the slanted wall falls below the corner, t = (y - 0.75) / sqrt(2) < 0)
    y = math.sqrt(1.0 - 0.75**2)
    pos = np.array([[-1.0, y], [1.0, y]])
    arch = find_arch(pos, np.ones(2), np.ones(2, bool), walls_of(1.75), gap=1e-9)
    assert arch is not None and list(arch.indices) == [0, 1]
    # the same pair in a hopper 0.2 wider misses the corners by hypot(0.85, y) - 1 = 0.077
    assert find_arch(pos, np.ones(2), np.ones(2, bool), walls_of(1.85), gap=0.02) is None
    # ... and reaches them again once the bond gap exceeds that miss
    assert find_arch(pos, np.ones(2), np.ones(2, bool), walls_of(1.85), gap=0.08) is not None


def test_chain_from_one_wall_does_not_span_until_closed() -> None:
    # three droplets of the row at y = sqrt(2), x = -3, -1, 1, touch the left wall and each
    # other, not the right wall (the last one is hypot(2, sqrt 2) = 2.45 from the right corner):
    # one cluster, no arch
    walls = walls_of(3.0)
    chain = row(4, SQ2)[:3]
    assert find_arch(chain, np.ones(3), np.ones(3, bool), walls, gap=0.02) is None
    assert list(clusters(chain, np.ones(3), 0.02)) == [0, 0, 0]
    # a droplet resting on the chain's end, touching it but not the right wall, changes nothing
    dangling = np.vstack([chain, chain[-1] + [0.0, 2.0]])
    dl, dr = wall_distances(dangling, 6.0)
    assert dr[-1] > 1.02
    assert find_arch(dangling, np.ones(4), np.ones(4, bool), walls, gap=0.02) is None
    # the fourth droplet of the row closes it
    closed = np.vstack([dangling, row(4, SQ2)[3]])
    arch = find_arch(closed, np.ones(5), np.ones(5, bool), walls, gap=0.02)
    assert arch is not None and list(arch.indices) == [0, 1, 2, 4]
    assert sorted(arch.cluster) == [0, 1, 2, 3, 4]  # the dangling droplet holds on to it


def test_droplets_below_y_min_are_ignored() -> None:
    # the same row below the exit, in the channel (w/d = 4: channel walls at x = +-4, droplets
    # at x = -3 ... 3 touch them) spans the channel but is not an arch above the exit
    walls = walls_of(4.0)
    pos = row(4, -3.0)
    assert find_arch(pos, np.ones(4), np.ones(4, bool), walls, gap=0.02, y_min=-5.0) is not None
    assert find_arch(pos, np.ones(4), np.ones(4, bool), walls, gap=0.02) is None  # y_min -1


def test_arch_bonds_reach_as_far_as_the_depletion_range() -> None:
    # spacing 2.05: surface gaps of 0.05, inside 2a = 0.092 (cohesion) but outside the 0.02
    # contact tolerance; y0 puts the end droplets on the walls: 1.5 s = 3 + y0 - sqrt(2)
    s = 2.05
    y0 = 1.5 * s - 3.0 + SQ2
    coh = presets.paper(n=4, w_over_d=3.0, phi_c=1e-4)
    dry = coh.updated(phi_c=0.0)
    assert bond_gap(coh) == pytest.approx(2 * coh.interactions.a)
    assert bond_gap(dry) == pytest.approx(0.02)
    walls = geometry.hopper_walls(coh)
    pos = row(4, y0, s)
    assert find_arch(pos, np.ones(4), np.ones(4, bool), walls, bond_gap(coh)) is not None
    assert find_arch(pos, np.ones(4), np.ones(4, bool), walls, bond_gap(dry)) is None


def test_lowest_of_two_arches_and_its_cluster() -> None:
    # a 4-row at y = sqrt(2) and a 6-row at y = 2 + sqrt(2) (x = -5 ... 5) resting on it:
    # both span the hopper; the arch is the low row, the cluster is all ten droplets
    walls = walls_of(3.0)
    pos = np.concatenate([row(6, 2 + SQ2), row(4, SQ2)])
    arch = find_arch(pos, np.ones(10), np.ones(10, bool), walls, gap=0.02)
    assert arch is not None
    assert list(arch.indices) == [6, 7, 8, 9]
    assert sorted(arch.cluster) == list(range(10))


# ---------------------------------------------------------------------------------------------
# against brute force
# ---------------------------------------------------------------------------------------------


def brute_clusters(pos: np.ndarray, rad: np.ndarray, reach: float) -> list[set[int]]:
    """Clusters by repeated merging over all pairs (O(n^3), independent of the graph code)."""
    groups = [{i} for i in range(len(pos))]
    merged = True
    while merged:
        merged = False
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                if any(
                    np.linalg.norm(pos[i] - pos[j]) < rad[i] + rad[j] + reach
                    for i in groups[a]
                    for j in groups[b]
                ):
                    groups[a] |= groups.pop(b)
                    merged = True
                    break
            if merged:
                break
    return groups


def test_clusters_match_brute_force() -> None:
    rng = np.random.default_rng(0)
    pos = rng.uniform(0, 12, (40, 2))
    rad = rng.uniform(0.8, 1.2, 40)
    lab = clusters(pos, rad, 0.1)
    got = sorted(sorted(np.flatnonzero(lab == c).tolist()) for c in np.unique(lab))
    want = sorted(sorted(g) for g in brute_clusters(pos, rad, 0.1))
    assert got == want
    assert len(want) < 40  # the test does exercise merging
    # numbered by lowest droplet index: label c first appears after labels 0 ... c-1
    first = [int(np.flatnonzero(lab == c)[0]) for c in range(lab.max() + 1)]
    assert first == sorted(first)


def test_bonds_match_all_pairs() -> None:
    rng = np.random.default_rng(1)
    pos = rng.uniform(0, 10, (30, 2))
    rad = rng.uniform(0.9, 1.1, 30)
    pairs, d = bonds(pos, rad, 0.3)
    want = [
        (i, j)
        for i, j in itertools.combinations(range(30), 2)
        if np.linalg.norm(pos[i] - pos[j]) < rad[i] + rad[j] + 0.3
    ]
    assert [tuple(p) for p in pairs.tolist()] == want  # sorted, i < j
    np.testing.assert_allclose(d, [np.linalg.norm(pos[i] - pos[j]) for i, j in want])
    assert len(want) > 5


def brute_arch(
    pos: np.ndarray, rad: np.ndarray, w: float, gap: float, hw: float = 1.0
) -> tuple[float, list[int] | None]:
    """The least cost over every simple bonded path from a left-touching to a right-touching
    droplet, by exhaustive depth-first enumeration (cost as in find_arch's docstring)."""
    n = len(pos)
    dl, dr = wall_distances(pos, w)
    h = pos[:, 1] - pos[:, 1].min() + 1.0
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    bonded = (dist < rad[:, None] + rad[None] + gap) & ~np.eye(n, dtype=bool)
    best: tuple[float, list[int] | None] = (math.inf, None)

    def walk(path: list[int], cost: float) -> None:
        nonlocal best
        i = path[-1]
        if dr[i] < rad[i] + gap:
            total = cost + hw * 0.5 * h[i]
            if total < best[0]:
                best = (total, list(path))
        for j in np.flatnonzero(bonded[i]):
            if j not in path:
                walk([*path, int(j)], cost + dist[i, j] + hw * 0.5 * (h[i] + h[j]))

    for s in range(n):
        if dl[s] < rad[s] + gap:
            walk([s], hw * 0.5 * h[s])
    return best


def test_find_arch_is_the_least_cost_spanning_path() -> None:
    # random packings of 8 droplets across a w/d = 2 exit: about a quarter span it
    w, gap = 4.0, 0.05
    walls = walls_of(2.0)
    found = missed = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        pos = np.stack([rng.uniform(-3.5, 3.5, 8), rng.uniform(0.5, 2.5, 8)], axis=1)
        rad = rng.uniform(0.9, 1.1, 8)
        cost, path = brute_arch(pos, rad, w, gap)
        arch = find_arch(pos, rad, np.ones(8, bool), walls, gap)
        assert (arch is None) == (path is None), seed
        if arch is None:
            missed += 1
            continue
        found += 1
        idx = list(arch.indices)
        h = pos[:, 1] - pos[:, 1].min() + 1.0
        got = 0.5 * (h[idx[0]] + h[idx[-1]]) + sum(
            np.linalg.norm(pos[i] - pos[j]) + 0.5 * (h[i] + h[j])
            for i, j in itertools.pairwise(idx)
        )
        assert got == pytest.approx(cost, rel=1e-12), seed
        # the cluster is the brute-force component holding the arch
        comp = next(g for g in brute_clusters(pos, rad, gap) if idx[0] in g)
        assert sorted(arch.cluster) == sorted(comp)
    assert found >= 10 and missed >= 10  # both outcomes exercised


def test_bad_input_is_named() -> None:
    walls = walls_of(3.0)
    pos = row(4, SQ2)
    with pytest.raises(ValueError, match="radius must have shape"):
        find_arch(pos, np.ones(3), np.ones(4, bool), walls, 0.02)
    with pytest.raises(ValueError, match="mask must have shape"):
        find_arch(pos, np.ones(4), np.ones(3, bool), walls, 0.02)
    with pytest.raises(ValueError, match="gap must lie in"):
        find_arch(pos, np.ones(4), np.ones(4, bool), walls, -0.1)
    with pytest.raises(ValueError, match="height_weight must lie in"):
        find_arch(pos, np.ones(4), np.ones(4, bool), walls, 0.02, height_weight=0.0)
    with pytest.raises(ValueError, match="pos must have shape"):
        clusters(np.zeros((3, 3)), np.ones(3), 0.1)
    assert len(clusters(np.zeros((0, 2)), np.zeros(0), 0.1)) == 0
