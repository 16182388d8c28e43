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
from collections.abc import Callable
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
    params: Params,
    radii: np.ndarray,
    rng: np.random.Generator,
    gap: float = PLACEMENT_GAP,
    fit: Callable[..., int] | None = None,
) -> np.ndarray:
    """Non-overlapping initial positions inside the closed hopper, by ``protocol.placement``.

    ``"random"``: :func:`place_random` (random sequential addition); ``"rows"``:
    :func:`place_rows` (jittered rows from the bottom). Both keep every droplet at least
    R_i + gap from the walls and the floor and R_i + R_j + gap from every other droplet, and
    both cost O(N).

    Args:
        params: the scene.
        radii: droplet radii, shape [n] [R].
        rng: the trial's random generator (the only source of randomness).
        gap: smallest surface gap to walls and other droplets [R].
        fit: :func:`fit_attempts` compiled (same positions, faster); ``None`` runs it as Python.

    Returns:
        positions, shape [n, 2] [R].
    """
    if params.protocol.placement == "rows":
        return place_rows(params, radii, rng, gap, fit)
    return place_random(params, radii, rng, gap, fit)


def place_random(
    params: Params,
    radii: np.ndarray,
    rng: np.random.Generator,
    gap: float = PLACEMENT_GAP,
    fit: Callable[..., int] | None = None,
) -> np.ndarray:
    """Random sequential addition of non-overlapping droplets inside the closed hopper.

    Centres are drawn uniformly in the region between the slanted walls above the floor
    (y = h_f, ``protocol.floor_height``) up to h_f + H (:attr:`Params.fill_height`); a candidate
    is kept when it is at least R_i + gap from every wall and the floor and R_i + R_j + gap from
    every droplet already placed. Largest droplets are placed first. Each attempt draws 64
    candidates (64 uniforms for y, then 64 for x) and keeps the first that fits; the region is
    grown by 10 % whenever 2000 candidates in a row fail.

    Cost O(N). The draws are read from ``rng`` in blocks of attempts (``rng.random``: the
    stream ``rng.uniform`` reads), the candidates of a block and their wall test computed
    together as if each droplet fitted at its first attempt, and :func:`fit_attempts` takes
    them in order against a cell grid of the droplets placed (:class:`_CellGrid`), up to the
    first attempt that fails; the block is computed again from the next one. The candidates,
    the tests and the order of the draws are those of the one-attempt-at-a-time algorithm, so
    every ``rng`` gives the same positions bit for bit and is left in the same state.

    Args:
        fit: :func:`fit_attempts` compiled (the numba backend passes its twin); ``None`` runs
            it as Python.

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
    order = np.argsort(-radii, kind="stable")
    r_ord = radii[order]

    def region_grid(h: float) -> _CellGrid:
        half_top = w / 2 + (hf + h) * cot
        return _CellGrid(radii, gap, (-half_top, half_top), (hf, hf + h), fit)

    grid = region_grid(h)
    batch = 64
    placed = fails = 0
    # uniforms drawn but not yet used, whole attempts of 2 * batch: never more than the attempts
    # still certainly needed (one per droplet left), so the stream is never read past its use
    buf = np.empty((0, 2, batch))
    while placed < n:
        if not len(buf):
            buf = rng.random(min(n - placed, _DRAW_BLOCK) * 2 * batch).reshape(-1, 2, batch)
        # attempt j of the block for droplet placed + j, with the region as it is now
        m = min(len(buf), n - placed)
        ri = r_ord[placed : placed + m]
        lo = hf + ri + gap
        # rng.uniform(lo, hi, batch) is lo + (hi - lo) * u, u the next doubles of the stream
        y = lo[:, None] + ((hf + h) - lo)[:, None] * buf[:m, 0]
        half = w / 2 + y * cot
        x = (-1.0 + 2.0 * buf[:m, 1]) * half
        # distance to the slanted walls (lines through the corners), by symmetry on |x|
        rel = np.stack([-np.abs(x) + w / 2, y], axis=-1)  # mirrored onto the left wall frame
        dwall = rel @ nrm_l  # signed distance to the left wall line, >0 inside
        inside = dwall >= (ri + gap)[:, None]
        # the candidates inside the walls first, each attempt's in draw order
        cols = np.argsort(~inside, axis=1, kind="stable")
        done = grid.fit(
            np.take_along_axis(x, cols, axis=1),
            np.take_along_axis(y, cols, axis=1),
            inside.sum(axis=1),
            ri,
        )
        placed += done
        if done:
            fails = 0
        if done < m:
            # attempt `done` failed: the droplet's next attempt reads the next draws, so the
            # block is computed again from there
            fails += batch
            if fails >= 2000:
                h *= 1.1
                fails = 0
                grid = grid.regrown(region_grid(h))
            done += 1
        buf = buf[done:]
    pos = np.empty((n, 2))
    pos[order] = grid.positions()
    return pos


#: attempts drawn from the generator at once by the placements (their uniforms: 1 MB)
_DRAW_BLOCK = 512


def fit_attempts(
    xs, ys, n_in, r, gap, x0, y0, inv, nx, head, nxt, px, py, pr, size
):  # pragma: no cover - run by the placements as Python, compiled by the numba backend
    """Place one droplet per attempt, in order, each at its first candidate clear of every
    droplet placed: the sequential test of the placements, as scalar loops.

    Attempt j offers the candidates (xs[j, c], ys[j, c]), c < n_in[j], for a droplet of radius
    r[j] [R]; a candidate is clear when sqrt(dx^2 + dy^2) >= (r_j + R_k) + gap for every droplet
    k placed (the placements' test, in that order of operations). The droplets placed are a
    cell grid of linked lists: cell (ix, iy) = (int((x - x0) inv), int((y - y0) inv)), its
    flat index iy nx + ix, ``head`` its last droplet and ``nxt`` each droplet's predecessor in
    its cell (-1: none); a cell is at least as wide as the largest contact distance, so a
    candidate is tested against the 3 x 3 cells around its own. Droplet k's centre and radius
    are (px[k], py[k], pr[k]); the first ``size`` are placed. Works on Python lists (the
    placements run it so without numba) and on numpy arrays.

    Returns:
        the attempts that placed their droplet before the first that placed none (all of them,
        len(r), if none failed); those droplets are entries size, size + 1, ... of the grid.
    """
    for j in range(len(r)):
        rj = r[j]
        xj = xs[j]
        yj = ys[j]
        placed = False
        for c in range(n_in[j]):
            x = xj[c]
            y = yj[c]
            ix = int((x - x0) * inv)
            iy = int((y - y0) * inv)
            clear = True
            for cy in range(iy - 1, iy + 2):
                for cx in range(ix - 1, ix + 2):
                    k = head[cy * nx + cx]
                    while k >= 0:
                        dx = x - px[k]
                        dy = y - py[k]
                        if not math.sqrt(dx * dx + dy * dy) >= rj + pr[k] + gap:
                            clear = False
                            break
                        k = nxt[k]
                    if not clear:
                        break
                if not clear:
                    break
            if clear:
                s = size + j
                px[s] = x
                py[s] = y
                pr[s] = rj
                cell = iy * nx + ix
                nxt[s] = head[cell]
                head[cell] = s
                placed = True
                break
        if not placed:
            return j
    return len(r)


class _CellGrid:
    """The droplets placed so far as the cell grid of :func:`fit_attempts`.

    Cells are at least as wide as the largest contact distance 2 R_max + gap (the margin added
    keeps the 3 x 3 test complete under the rounding of the binning) and cover the rectangle
    ``xs`` x ``ys`` of the centres with one spare cell on each side.

    Args:
        radii: the droplets' radii [n] [R]. gap: the placements' gap [R].
        xs, ys: (low, high) of the centres [R].
        fit: :func:`fit_attempts` compiled, over numpy arrays; ``None`` runs it as Python,
            over Python lists (what interpreted scalar code reads fastest).
    """

    def __init__(
        self,
        radii: np.ndarray,
        gap: float,
        xs: tuple[float, float],
        ys: tuple[float, float],
        fit: Callable[..., int] | None,
    ) -> None:
        side = (2.0 * float(radii.max(initial=0.0)) + gap) * (1.0 + 1e-7) + 1e-7
        self.inv = 1.0 / side
        self.x0, self.y0 = xs[0] - side, ys[0] - side
        self.nx = int((xs[1] - xs[0]) * self.inv) + 3
        cells = self.nx * (int((ys[1] - ys[0]) * self.inv) + 3)
        n = len(radii)
        self.gap, self.size, self.compiled = gap, 0, fit is not None
        self._fit = fit_attempts if fit is None else fit
        if self.compiled:
            self.head = np.full(cells, -1, np.int64)
            self.nxt = np.full(n, -1, np.int64)
            self.px, self.py, self.pr = np.empty(n), np.empty(n), np.empty(n)
        else:
            self.head, self.nxt = [-1] * cells, [-1] * n
            self.px, self.py, self.pr = [0.0] * n, [0.0] * n, [0.0] * n

    def fit(self, xs: np.ndarray, ys: np.ndarray, n_in: np.ndarray, r: np.ndarray) -> int:
        """:func:`fit_attempts` on attempts of candidates xs, ys [m, c] (the first n_in [m]
        offered) of radii r [m]; returns the attempts that placed their droplet."""
        if self.compiled:
            args: tuple = (xs, ys, n_in, r)
        else:
            args = (xs.tolist(), ys.tolist(), n_in.tolist(), r.tolist())
        done = self._fit(
            *args,
            self.gap,
            self.x0,
            self.y0,
            self.inv,
            self.nx,
            self.head,
            self.nxt,
            self.px,
            self.py,
            self.pr,
            self.size,
        )
        self.size += done
        return done

    def positions(self) -> np.ndarray:
        """Centres of the droplets placed, in order [size, 2] [R]."""
        s = self.size
        return np.stack([np.asarray(self.px[:s], float), np.asarray(self.py[:s], float)], axis=1)

    def regrown(self, bigger: _CellGrid) -> _CellGrid:
        """``bigger`` (an empty grid of a larger region) holding this grid's droplets."""
        s = self.size
        p = self.positions()
        r = np.asarray(self.pr[:s], float)
        # each droplet offered alone at its own place: clear of the others, so placed in order
        done = bigger.fit(p[:, 0:1], p[:, 1:2], np.ones(s, np.int64), r)
        if done != s:  # pragma: no cover - the droplets were placed clear of each other
            raise AssertionError("placed droplets overlap")
        return bigger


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
    params: Params,
    radii: np.ndarray,
    rng: np.random.Generator,
    gap: float = PLACEMENT_GAP,
    fit: Callable[..., int] | None = None,
) -> np.ndarray:
    """Jittered rows from the bottom (the original code's placement, ``docs/reproduction.md``:
    Protocol).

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
    lo, hi = slots.min(axis=0, initial=0.0) - j, slots.max(axis=0, initial=0.0) + j
    grid = _CellGrid(radii, gap, (lo[0], hi[0]), (lo[1], hi[1]), fit)
    # as place_random: droplets i.. are jittered from the next draws as if each jitter were
    # clear and taken in order by fit_attempts up to the first whose jitter is not; that
    # droplet draws again from the next two uniforms (the draws and tests of one droplet at a
    # time, in O(N))
    i = tries = 0
    buf = np.empty((0, 2))
    while i < n:
        if not len(buf):
            buf = rng.random(2 * min(n - i, _DRAW_BLOCK * 64)).reshape(-1, 2)
        m = min(len(buf), n - i)
        # rng.uniform(-j, j, 2) is -j + (j - -j) u, u the next two doubles of the stream
        cand = slots[i : i + m] + (-j + (j - -j) * buf[:m])
        done = grid.fit(cand[:, 0:1], cand[:, 1:2], np.ones(m, np.int64), radii[i : i + m])
        i += done
        if done:
            tries = 0
        if done < m:
            done += 1
            tries += 1
            if tries == 32:  # the slot, unjittered, is clear of its jittered neighbours
                if (
                    grid.fit(
                        slots[i : i + 1, 0:1],
                        slots[i : i + 1, 1:2],
                        np.ones(1, np.int64),
                        radii[i : i + 1],
                    )
                    != 1
                ):  # pragma: no cover - see Params
                    raise AssertionError("a row slot overlaps a placed droplet")
                i += 1
                tries = 0
        buf = buf[done:]
    return grid.positions()
