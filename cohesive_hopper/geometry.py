"""Hopper geometry: walls as analytic line segments, closest points, initial placement.

The hopper is a V of two straight walls through the exit corners (+-w/2, 0) rising at the wall
angle alpha above the horizontal, continued below the exit by vertical channel walls x = +-w/2
down to y = -L (Hong et al. 2017, the original code of this model). Each side is one *wall
object* made of two segments (channel + slanted). A droplet interacts with each object through
the object's single closest point, so the exit corner, where both segments end, acts as one
point and is never counted twice. A temporary floor (a third object) closes the exit while the
droplets settle: the segment joining the corners at ``protocol.floor_height = 0`` (the default),
or, raised to y = h_f, the segment across the hopper from slanted wall to slanted wall at that
height (the original code settles on a floor at y = 0.5).

Two placements (``protocol.placement``), both from the trial's own random generator:

* ``"random"``: random sequential addition at area fraction ``protocol.fill_fraction``;
* ``"rows"``: rows from the bottom at pitch ``protocol.row_pitch`` in both directions, each centre
  jittered uniformly by +-``protocol.row_jitter`` in x and y (the original cohesionless code of
  this group: pitch 2.3 R, jitter +-0.15 R, settled on a floor at y = 0.5; see
  :data:`ORIGINAL_PLACEMENT`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import PLACEMENT_GAP, Params

LEFT, RIGHT, FLOOR = 0, 1, 2

#: the placement of the original cohesionless code of this group (Hong et al. 2017, Tao et al.
#: 2021): jittered rows settled on a temporary floor at y = 0.5 R. Use as
#: ``params.updated(ORIGINAL_PLACEMENT)``.
ORIGINAL_PLACEMENT: dict[str, object] = {
    "protocol.placement": "rows",
    "protocol.row_pitch": 2.3,
    "protocol.row_jitter": 0.15,
    "protocol.floor_height": 0.5,
}
#: the default placement (random sequential addition, floor through the exit corners)
RANDOM_PLACEMENT: dict[str, object] = {"protocol.placement": "random", "protocol.floor_height": 0.0}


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
    """Build the wall segments of ``params``' hopper (left, right, floor objects).

    The floor (segment 4, object FLOOR) runs at y = h_f = ``protocol.floor_height`` from the left
    slanted wall to the right one, (-w/2 - h_f cot(alpha), h_f) -> (w/2 + h_f cot(alpha), h_f):
    at h_f = 0 the segment joining the exit corners. The backends read the segment's end points,
    so a raised floor needs nothing else.
    """
    w = params.opening
    h = params.wall_height
    L = params.hopper.channel_length
    al = math.radians(params.hopper.wall_angle_deg)
    run = h / math.tan(al)
    hf = params.protocol.floor_height
    fx = w / 2 + hf / math.tan(al)  # = w/2 exactly at hf = 0
    a = np.array(
        [
            [-w / 2, -L],  # left channel, bottom -> corner
            [-w / 2, 0.0],  # left slanted, corner -> top
            [w / 2, -L],
            [w / 2, 0.0],
            [-fx, hf],  # floor, left wall -> right wall at y = hf
        ]
    )
    b = np.array(
        [
            [-w / 2, 0.0],
            [-w / 2 - run, h],
            [w / 2, 0.0],
            [w / 2 + run, h],
            [fx, hf],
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
    params: Params, radii: np.ndarray, rng: np.random.Generator, gap: float = PLACEMENT_GAP
) -> np.ndarray:
    """Non-overlapping initial positions inside the closed hopper, by ``protocol.placement``.

    ``"random"``: :func:`place_random` (random sequential addition); ``"rows"``:
    :func:`place_rows` (jittered rows from the bottom). Both keep every droplet at least
    R_i + gap from the walls and the floor and R_i + R_j + gap from every other droplet.

    Args:
        params: the scene.
        radii: droplet radii, shape [n] [R].
        rng: the trial's random generator (the only source of randomness).
        gap: smallest surface gap to walls and other droplets [R].

    Returns:
        positions, shape [n, 2] [R].
    """
    if params.protocol.placement == "rows":
        return place_rows(params, radii, rng, gap)
    return place_random(params, radii, rng, gap)


def place_random(
    params: Params, radii: np.ndarray, rng: np.random.Generator, gap: float = PLACEMENT_GAP
) -> np.ndarray:
    """Random sequential addition of non-overlapping droplets inside the closed hopper.

    Centres are drawn uniformly in the region between the slanted walls above the floor
    (y = h_f, ``protocol.floor_height``) up to h_f + H (:attr:`Params.fill_height`); a candidate
    is kept when it is at least R_i + gap from every wall and the floor and R_i + R_j + gap from
    every droplet already placed. Largest droplets are placed first. The region is grown by 10 %
    whenever 2000 candidates in a row fail.

    Returns:
        positions, shape [n, 2] [R].
    """
    n = len(radii)
    w = params.opening
    al = math.radians(params.hopper.wall_angle_deg)
    cot = 1.0 / math.tan(al)
    nrm_l = np.array([math.sin(al), math.cos(al)])  # inward normal of the left slanted wall
    h = params.fill_height
    hf = params.protocol.floor_height
    pos = np.empty((n, 2))
    order = np.argsort(-radii, kind="stable")
    placed = 0
    batch = 64
    fails = 0
    while placed < n:
        i = order[placed]
        ri = radii[i]
        # hf = 0 adds exact zeros: the default draws are bit for bit those of a floor at y = 0
        y = rng.uniform(hf + ri + gap, hf + h, batch)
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


def row_slots(params: Params, n: int, gap: float = PLACEMENT_GAP) -> np.ndarray:
    """Unjittered centres of the first ``n`` slots of the row lattice, bottom row first.

    Rows are ``protocol.row_pitch`` = p apart from y_0 = h_f + R_max + j + gap (h_f the floor
    height, j = ``protocol.row_jitter``), so a jittered droplet clears the floor. Each row holds
    the largest number m of slots, p apart and centred on the hopper axis, whose outermost slot
    stays R_max + gap + j (sin(alpha) + cos(alpha)) from the slanted wall (the worst case of a
    jitter of +-j in x and y): with the left wall's inward normal (sin(alpha), cos(alpha)) through
    the corner (-w/2, 0), (w/2 - |x|) sin(alpha) + y cos(alpha) >= margin, so
    m = floor(2 x_max / p) + 1 with x_max = w/2 + (y cos(alpha) - margin) / sin(alpha).

    Args:
        params: the scene.
        n: number of slots wanted.
        gap: smallest surface gap [R].

    Returns:
        slot centres, shape [n, 2] [R], row by row, left to right.

    Raises:
        ValueError: the rows would rise above the slanted walls (``hopper.height`` too small).
    """
    pr = params.protocol
    p, j = pr.row_pitch, pr.row_jitter
    r_max = params.r_max
    w = params.opening
    al = math.radians(params.hopper.wall_angle_deg)
    sa, ca = math.sin(al), math.cos(al)
    margin = r_max + gap + j * (sa + ca)
    top = params.wall_height - r_max - j
    out: list[tuple[float, float]] = []
    y = pr.floor_height + r_max + j + gap
    while len(out) < n:
        if y > top:
            raise ValueError(
                f"row placement of {n} droplets needs rows above the slanted walls (top row "
                f"at y = {y:.3g} > {top:.3g}); raise hopper.height or lower row_pitch"
            )
        x_max = w / 2 + (y * ca - margin) / sa
        if x_max >= 0:
            m = int(math.floor(2 * x_max / p + 1e-12)) + 1
            xs = (np.arange(m) - (m - 1) / 2) * p
            out.extend((float(x), y) for x in xs)
        y += p
    return np.array(out[:n])


def place_rows(
    params: Params, radii: np.ndarray, rng: np.random.Generator, gap: float = PLACEMENT_GAP
) -> np.ndarray:
    """Jittered rows from the bottom (the original code's placement, ``physics.md`` section 8).

    Droplet i takes slot i of :func:`row_slots` (the radii are already in random order) and is
    shifted by independent uniform jitters in [-j, j] in x and in y (j = ``protocol.row_jitter``).
    A jitter that would bring it closer than R_i + R_k + gap to a droplet k already placed (only
    possible when p - 2j < 2 R_max + gap) is drawn again, up to 32 times, after which the droplet
    sits on its slot unjittered: the parameters guarantee p - j >= 2 R_max + gap, so an
    unjittered slot is always clear of its jittered neighbours. Deterministic for a given ``rng``.

    Returns:
        positions, shape [n, 2] [R].
    """
    n = len(radii)
    j = params.protocol.row_jitter
    slots = row_slots(params, n, gap)
    pos = slots.copy()
    for i in range(n):
        for _ in range(32):
            cand = slots[i] + rng.uniform(-j, j, 2)
            d = np.linalg.norm(pos[:i] - cand, axis=1)
            if np.all(d >= radii[:i] + radii[i] + gap):
                pos[i] = cand
                break
        else:
            pos[i] = slots[i]
    return pos
