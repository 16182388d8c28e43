"""Hopper geometry: walls as analytic line segments, closest points, initial placement.

The hopper is a V of two straight walls through the exit corners (+-w/2, 0) rising at the wall
angle alpha above the horizontal, continued below the exit by vertical channel walls x = +-w/2
down to y = -L (Hong et al. 2017, the original code of this model). Each side is one *wall
object* made of two segments (channel + slanted). A droplet interacts with each object through
the object's single closest point, so the exit corner, where both segments end, acts as one
point and is never counted twice. A temporary floor (a third object, the segment joining the
corners) closes the exit while the droplets settle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import Params

LEFT, RIGHT, FLOOR = 0, 1, 2


@dataclass(frozen=True)
class Walls:
    """Wall segments of a hopper.

    Attributes:
        a: segment start points, shape [m, 2].
        b: segment end points, shape [m, 2].
        obj: wall object of each segment (LEFT, RIGHT, FLOOR), shape [m].
        n_obj: number of wall objects (3).
    """

    a: np.ndarray
    b: np.ndarray
    obj: np.ndarray
    n_obj: int = 3

    def segments(self, floor: bool = True) -> np.ndarray:
        """Segments as an array [m, 2, 2] (start, end), without the floor if ``floor`` is False."""
        keep = np.ones(len(self.obj), bool) if floor else self.obj != FLOOR
        return np.stack([self.a[keep], self.b[keep]], axis=1)


def hopper_walls(params: Params) -> Walls:
    """Build the wall segments of ``params``' hopper (left, right, floor objects)."""
    w = params.opening
    h = params.wall_height
    L = params.hopper.channel_length
    al = math.radians(params.hopper.wall_angle_deg)
    run = h / math.tan(al)
    a = np.array(
        [
            [-w / 2, -L],  # left channel, bottom -> corner
            [-w / 2, 0.0],  # left slanted, corner -> top
            [w / 2, -L],
            [w / 2, 0.0],
            [-w / 2, 0.0],  # floor, corner -> corner
        ]
    )
    b = np.array(
        [
            [-w / 2, 0.0],
            [-w / 2 - run, h],
            [w / 2, 0.0],
            [w / 2 + run, h],
            [w / 2, 0.0],
        ]
    )
    obj = np.array([LEFT, LEFT, RIGHT, RIGHT, FLOOR])
    return Walls(a=a, b=b, obj=obj)


def closest_points(
    pos: np.ndarray, walls: Walls, floor: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Closest point of every wall object to every position.

    Args:
        pos: positions, shape [..., 2].
        walls: the hopper's walls.
        floor: include the floor object (else only LEFT and RIGHT are returned).

    Returns:
        (sep, dist): ``sep`` [..., n_obj, 2] is position minus the object's closest point,
        ``dist`` [..., n_obj] its length (n_obj = 3 with the floor, else 2).
    """
    shape = pos.shape[:-1]
    p = pos.reshape(-1, 2)
    nseg = 5 if floor else 4
    a, ab = walls.a[:nseg], walls.b[:nseg] - walls.a[:nseg]
    apx = p[:, 0:1] - a[:, 0]  # [m, s]
    apy = p[:, 1:2] - a[:, 1]
    t = np.clip((apx * ab[:, 0] + apy * ab[:, 1]) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    sx = apx - t * ab[:, 0]
    sy = apy - t * ab[:, 1]
    d2 = sx * sx + sy * sy
    # each side is one object of two segments (channel 0/2, slanted 1/3): keep the nearer one,
    # so the exit corner shared by both acts as a single point
    lo = d2[:, 0] <= d2[:, 1]
    ro = d2[:, 2] <= d2[:, 3]
    cols_x = [np.where(lo, sx[:, 0], sx[:, 1]), np.where(ro, sx[:, 2], sx[:, 3])]
    cols_y = [np.where(lo, sy[:, 0], sy[:, 1]), np.where(ro, sy[:, 2], sy[:, 3])]
    if floor:
        cols_x.append(sx[:, 4])
        cols_y.append(sy[:, 4])
    sep = np.stack([np.stack(cols_x, axis=1), np.stack(cols_y, axis=1)], axis=-1)
    dist = np.sqrt(sep[..., 0] ** 2 + sep[..., 1] ** 2)
    no = len(cols_x)
    return sep.reshape(*shape, no, 2), dist.reshape(*shape, no)


def draw_radii(params: Params, rng: np.random.Generator) -> np.ndarray:
    """Radii [n]: Gaussian with relative width sigma, clipped at +-3 sigma, rescaled to mean R."""
    n, r0, s = params.droplets.n, params.droplets.radius, params.droplets.polydispersity
    x = np.clip(rng.standard_normal(n), -3.0, 3.0)
    r = 1.0 + s * x
    return r0 * r / r.mean()


def place_droplets(
    params: Params, radii: np.ndarray, rng: np.random.Generator, gap: float = 0.02
) -> np.ndarray:
    """Random sequential addition of non-overlapping droplets inside the closed hopper.

    Centres are drawn uniformly in the region between the slanted walls above the floor (y = 0);
    a candidate is kept when it is at least R_i + gap from every wall and R_i + R_j + gap from
    every droplet already placed. Largest droplets are placed first. The region is grown by 10 %
    whenever 2000 candidates in a row fail.

    Returns:
        positions, shape [n, 2].
    """
    n = len(radii)
    w = params.opening
    al = math.radians(params.hopper.wall_angle_deg)
    cot = 1.0 / math.tan(al)
    nrm_l = np.array([math.sin(al), math.cos(al)])  # inward normal of the left slanted wall
    h = params.fill_height
    pos = np.empty((n, 2))
    order = np.argsort(-radii, kind="stable")
    placed = 0
    batch = 64
    fails = 0
    while placed < n:
        i = order[placed]
        ri = radii[i]
        y = rng.uniform(ri + gap, h, batch)
        half = w / 2 + y * cot
        x = rng.uniform(-1.0, 1.0, batch) * half
        cand = np.stack([x, y], axis=1)
        # distance to the slanted walls (lines through the corners), by symmetry on |x|
        rel = np.stack([-np.abs(x) + w / 2, y], axis=1)  # mirrored onto the left wall frame
        dwall = rel @ nrm_l  # signed distance to the left wall line, >0 inside
        ok = dwall >= ri + gap
        if placed:
            d = np.linalg.norm(cand[:, None, :] - pos[order[:placed]][None], axis=-1)
            ok &= np.all(d >= ri + radii[order[:placed]][None] + gap, axis=1)
        hit = np.flatnonzero(ok)
        if hit.size:
            pos[i] = cand[hit[0]]
            placed += 1
            fails = 0
        else:
            fails += batch
            if fails >= 2000:
                h *= 1.1
                fails = 0
    return pos
