"""Scene description: a simulator state turned into drawing primitives.

A :class:`Scene` holds only what a drawing backend needs, in world coordinates (lengths in R,
y up, the exit corners at (+-w/2, 0)): wall segments, droplet circles with their colours, lines
of overlay text, coloured line strokes (the tilt gauge, :func:`tilt_gauge`), and the world box to
show. Backends map the box onto their pixels with
:func:`world_to_pixel`, so every backend draws the same picture.

Colouring by cohesive cluster uses :func:`cohesive_hopper.analysis.arches.clusters`, the bond
graph the interactive program's arch detection is built on (re-exported here as ``clusters``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..analysis.arches import clusters
from ..engine.contract import Backend
from ..engine.state import State

COLOR_BY = ("speed", "cluster", "plain")

WALL_COLOR = (40, 40, 40)
BACKGROUND = (250, 250, 247)
PLAIN_COLOR = (70, 130, 200)
LONE_COLOR = (170, 170, 170)
HIGHLIGHT_COLOR = (220, 30, 30)
TEXT_COLOR = (20, 20, 20)
GAUGE_COLOR = (214, 39, 40)
GAUGE_BASE_COLOR = (150, 150, 150)

# a colour-blind-safe qualitative palette (Okabe-Ito, without black) for cohesive clusters
CLUSTER_PALETTE = np.array(
    [
        (230, 159, 0),
        (86, 180, 233),
        (0, 158, 115),
        (240, 228, 66),
        (0, 114, 178),
        (213, 94, 0),
        (204, 121, 167),
    ],
    np.uint8,
)

# viridis at 6 nodes, interpolated linearly: speed maps slow (dark blue) -> fast (yellow)
_VIRIDIS = np.array(
    [
        (68, 1, 84),
        (65, 68, 135),
        (42, 120, 142),
        (34, 168, 132),
        (122, 209, 81),
        (253, 231, 37),
    ],
    float,
)


@dataclass(frozen=True)
class Scene:
    """Drawing primitives of one frame, in world coordinates (y up).

    Attributes:
        segments: wall segments [m, 2, 2] (start, end) [R].
        segment_color: RGB colour of the walls.
        centers: droplet centres [c, 2] [R].
        radii: droplet radii [c] [R].
        colors: droplet fill colours [c, 3] uint8.
        texts: overlay text, one string per line (drawn top left).
        bounds: the world box (xmin, xmax, ymin, ymax) mapped onto the frame [R].
        background: RGB background colour.
        line_width: wall thickness [R].
        lines: further strokes drawn over everything else (e.g. the tilt gauge) [l, 2, 2]
            (start, end) [R]; empty by default.
        line_colors: their RGB colours [l, 3] uint8.
        line_widths: their thicknesses [l] [R].
    """

    segments: np.ndarray
    segment_color: tuple[int, int, int]
    centers: np.ndarray
    radii: np.ndarray
    colors: np.ndarray
    texts: list[str] = field(default_factory=list)
    bounds: tuple[float, float, float, float] = (-10.0, 10.0, -10.0, 10.0)
    background: tuple[int, int, int] = BACKGROUND
    line_width: float = 0.3
    lines: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))
    line_colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.uint8))
    line_widths: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        seg = np.asarray(self.segments, float).reshape(-1, 2, 2)
        cen = np.asarray(self.centers, float).reshape(-1, 2)
        rad = np.asarray(self.radii, float).reshape(-1)
        col = np.asarray(self.colors, np.uint8).reshape(-1, 3)
        if not (len(cen) == len(rad) == len(col)):
            raise ValueError(
                f"centers, radii and colors must have the same length, got {len(cen)}, "
                f"{len(rad)}, {len(col)}"
            )
        lin = np.asarray(self.lines, float).reshape(-1, 2, 2)
        lcol = np.asarray(self.line_colors, np.uint8).reshape(-1, 3)
        lwid = np.asarray(self.line_widths, float).reshape(-1)
        if not (len(lin) == len(lcol) == len(lwid)):
            raise ValueError(
                f"lines, line_colors and line_widths must have the same length, got {len(lin)}, "
                f"{len(lcol)}, {len(lwid)}"
            )
        xmin, xmax, ymin, ymax = (float(b) for b in self.bounds)
        if not (xmax > xmin and ymax > ymin):
            raise ValueError(
                f"bounds must be (xmin, xmax, ymin, ymax) with max > min, got {self.bounds!r}"
            )
        object.__setattr__(self, "segments", seg)
        object.__setattr__(self, "centers", cen)
        object.__setattr__(self, "radii", rad)
        object.__setattr__(self, "colors", col)
        object.__setattr__(self, "lines", lin)
        object.__setattr__(self, "line_colors", lcol)
        object.__setattr__(self, "line_widths", lwid)
        object.__setattr__(self, "texts", [str(t) for t in self.texts])
        object.__setattr__(self, "bounds", (xmin, xmax, ymin, ymax))


def world_to_pixel(bounds: Sequence[float], width: int, height: int) -> tuple[float, float, float]:
    """Uniform-scale map of the world box onto a ``width x height`` frame, centred.

    A world point (x, y) lands at pixel column ``u = x * s + ox`` and row ``v = oy - y * s``
    (rows grow downward, world y upward).

    Returns:
        (s, ox, oy): scale [pixels / R] and the offsets [pixels].
    """
    xmin, xmax, ymin, ymax = bounds
    s = min(width / (xmax - xmin), height / (ymax - ymin))
    ox = 0.5 * width - 0.5 * (xmin + xmax) * s
    oy = 0.5 * height + 0.5 * (ymin + ymax) * s
    return s, ox, oy


def speed_colors(speed: np.ndarray, v_ref: float) -> np.ndarray:
    """Viridis colours [c, 3] uint8 of speeds [c], linear in speed from 0 to ``v_ref``."""
    x = np.clip(np.asarray(speed, float) / max(v_ref, 1e-300), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    lo = np.minimum(np.floor(x).astype(int), len(_VIRIDIS) - 2)
    f = (x - lo)[:, None]
    return np.rint(_VIRIDIS[lo] * (1 - f) + _VIRIDIS[lo + 1] * f).astype(np.uint8)


def cluster_colors(labels: np.ndarray) -> np.ndarray:
    """Colours [c, 3] uint8: droplets of multi-droplet clusters share a palette colour, lone
    droplets are grey."""
    labels = np.asarray(labels)
    out = np.tile(np.array(LONE_COLOR, np.uint8), (len(labels), 1))
    if len(labels) == 0:
        return out
    sizes = np.bincount(labels)
    multi = sizes[labels] > 1
    # palette index by rank among multi-droplet clusters, so neighbours rarely share colours
    rank = np.cumsum(sizes > 1) - 1
    out[multi] = CLUSTER_PALETTE[rank[labels[multi]] % len(CLUSTER_PALETTE)]
    return out


def scene_bounds(sim: Backend, margin: float = 1.0) -> tuple[float, float, float, float]:
    """World box of the whole hopper (walls, floor and channel) plus ``margin`` [R].

    It does not depend on the state, so successive frames of a video share one framing."""
    seg = sim.walls.segments(floor=True).reshape(-1, 2)
    lo = seg.min(axis=0) - margin
    hi = seg.max(axis=0) + margin
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def gauge_frame(sim: Backend) -> tuple[float, float, float]:
    """Where the tilt gauge (:func:`tilt_gauge`) sits: ``(x, y, length)`` [R].

    The gauge is a side view of the chamber in the empty lower left corner of the frame (left
    of the channel, below the left wall): a needle of ``length`` from the pivot (x, y) at the
    tilt above a horizontal baseline. The length is the largest whose quarter disc (tilts 0 to
    90 degrees) keeps 1 R clear of the channel, the left wall and the top of the world box
    (:func:`scene_bounds`), times 0.85; it depends on the scene only.
    """
    xmin, _, ymin, ymax = scene_bounds(sim)
    half = 0.5 * float(sim.params.opening)
    alpha = math.radians(float(sim.params.hopper.wall_angle_deg))
    x, y = xmin + 1.0, ymin + 1.0
    # the left wall: points left of it satisfy x + half + y / tan(alpha) < 0; the farthest point
    # of the quarter disc from it lies at distance ... + length / sin(alpha) along that measure
    to_wall = -(x + half + y / math.tan(alpha)) * math.sin(alpha) - 1.0
    length = 0.85 * min(-half - 1.0 - x, to_wall, ymax - y - 1.0)
    return x, y, max(length, 1.0)


def tilt_gauge(
    sim: Backend, tilt_deg: float, width: float = 0.8
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Strokes of the tilt gauge at ``tilt_deg`` (the :class:`Scene` fields ``lines``,
    ``line_colors``, ``line_widths``): a grey horizontal baseline and a needle at the tilt
    above it, from the pivot of :func:`gauge_frame` (a side view of the tilted chamber, as in
    the interactive program's panel).

    Args:
        sim: the simulator (its scene sets the place and size, :func:`gauge_frame`).
        tilt_deg: the tilt to show [deg], clipped to [0, 90].
        width: thickness of the needle [R] (the baseline is a third of it).

    Returns:
        (lines [2, 2, 2] [R], colours [2, 3] uint8, widths [2] [R]).
    """
    x, y, ln = gauge_frame(sim)
    a = math.radians(min(max(float(tilt_deg), 0.0), 90.0))
    lines = np.array(
        [[(x, y), (x + ln, y)], [(x, y), (x + ln * math.cos(a), y + ln * math.sin(a))]], float
    )
    colors = np.array([GAUGE_BASE_COLOR, GAUGE_COLOR], np.uint8)
    return lines, colors, np.array([width / 3.0, width])


def default_overlay(sim: Backend, state: State, trial: int) -> list[str]:
    """Text lines: time, tilt and g_s, droplets out / total, phase."""
    g = float(state.g[trial])
    g_max = float(sim.params.gravity.g_max)
    tilt = math.degrees(math.asin(min(1.0, g / g_max)))
    phase = ("settling", "discharging", "done")[int(state.phase[trial])]
    status = str(state.status[trial])
    return [
        f"t = {float(state.time[trial]):.1f}",
        f"tilt = {tilt:.1f} deg  g_s = {g:.4f}",
        f"out = {int(state.exited[trial].sum())}/{state.n}",
        phase + (f" ({status})" if status else ""),
    ]


def build_scene(
    sim: Backend,
    state: State,
    trial: int = 0,
    color_by: str = "speed",
    overlay_lines: Sequence[str] | None = None,
    highlight: np.ndarray | None = None,
    gauge_tilt: float | None = None,
) -> Scene:
    """Primitives of trial ``trial`` of ``state``: walls, living droplets, overlay text, and
    optionally the tilt gauge.

    Args:
        sim: the simulator (its ``walls`` and ``params`` are read).
        state: a batched state (pos [k, n, 2], radius [k, n], alive [k, n], floor [k], ...).
        trial: which trial of the batch to draw.
        color_by: ``"speed"`` (|v| from 0 to 2 g_s, the free-fall speed of an isolated droplet
            being g_s), ``"cluster"`` (connected components of droplets closer than
            R_i + R_j + 2a: pairs inside each other's depletion range), or ``"plain"``.
        overlay_lines: text lines; ``None`` gives time, tilt, g_s and the droplets out.
        highlight: optional bool mask [n] over all droplets of the trial; marked droplets are
            drawn red (e.g. the arch of a clog).
        gauge_tilt: draw the tilt gauge (:func:`tilt_gauge`) at this tilt [deg]; ``None`` (the
            default) draws none.

    Returns:
        the :class:`Scene`.
    """
    if color_by not in COLOR_BY:
        raise ValueError(f"color_by must be one of {', '.join(COLOR_BY)}; got {color_by!r}")
    k = state.pos.shape[0]
    if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or not 0 <= trial < k:
        raise ValueError(f"trial must be an integer in [0, {k - 1}], got {trial!r}")
    n = state.pos.shape[1]
    alive = np.asarray(state.alive[trial], bool)
    pos = np.asarray(state.pos[trial], float)[alive]
    rad = np.asarray(state.radius[trial], float)[alive]
    if color_by == "speed":
        v = np.asarray(state.vel[trial], float)[alive]
        speed = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
        colors = speed_colors(speed, 2.0 * float(state.g[trial]))
    elif color_by == "cluster":
        colors = cluster_colors(clusters(pos, rad, 2.0 * sim.params.interactions.a))
    else:
        colors = np.tile(np.array(PLAIN_COLOR, np.uint8), (len(pos), 1))
    if highlight is not None:
        hl = np.asarray(highlight, bool)
        if hl.shape != (n,):
            raise ValueError(f"highlight must be a bool mask of shape ({n},), got {hl.shape}")
        colors[hl[alive]] = HIGHLIGHT_COLOR
    lines = default_overlay(sim, state, trial) if overlay_lines is None else list(overlay_lines)
    extra: dict[str, Any] = {}
    if gauge_tilt is not None:
        gl, gc, gw = tilt_gauge(sim, gauge_tilt)
        extra = {"lines": gl, "line_colors": gc, "line_widths": gw}
    return Scene(
        segments=sim.walls.segments(floor=bool(state.floor[trial])),
        segment_color=WALL_COLOR,
        centers=pos,
        radii=rad,
        colors=colors,
        texts=lines,
        bounds=scene_bounds(sim),
        line_width=0.3 * float(sim.params.droplets.radius),
        **extra,
    )
