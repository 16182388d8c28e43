"""Pure-NumPy rasteriser of a :class:`~cohesive_hopper.render.scene.Scene`.

Needs no display and no optional dependency, so ``rgb_array`` rendering works on headless
machines. Circles and wall segments are anti-aliased by pixel coverage: a pixel whose centre lies
at distance d from a shape's edge is covered by ``clip(0.5 - d, 0, 1)`` (signed d, negative
inside), a one-pixel linear ramp. Text uses a built-in 3 x 5 bitmap font (upper case, digits,
common punctuation; lower case is drawn as upper case).
"""

from __future__ import annotations

import numpy as np

from .scene import TEXT_COLOR, Scene, world_to_pixel

# 3 x 5 glyphs: five octal digits, one per row from the top; bit 4 is the left column.
_GLYPHS = {
    "0": "75557",
    "1": "26227",
    "2": "71747",
    "3": "71317",
    "4": "55711",
    "5": "74717",
    "6": "74757",
    "7": "71122",
    "8": "75757",
    "9": "75717",
    "A": "25755",
    "B": "65656",
    "C": "34443",
    "D": "65556",
    "E": "74647",
    "F": "74644",
    "G": "34553",
    "H": "55755",
    "I": "72227",
    "J": "11152",
    "K": "55655",
    "L": "44447",
    "M": "57755",
    "N": "65555",
    "O": "25552",
    "P": "65644",
    "Q": "25563",
    "R": "65655",
    "S": "34216",
    "T": "72222",
    "U": "55557",
    "V": "55552",
    "W": "55775",
    "X": "55255",
    "Y": "55222",
    "Z": "71247",
    " ": "00000",
    ".": "00002",
    ",": "00024",
    ":": "02020",
    ";": "02024",
    "-": "00700",
    "+": "02720",
    "=": "07070",
    "/": "11244",
    "(": "24442",
    ")": "21112",
    "[": "64446",
    "]": "31113",
    "%": "51245",
    "<": "12421",
    ">": "42124",
    "_": "00007",
    "!": "22202",
    "?": "61202",
    "'": "22000",
    '"': "55000",
    "*": "05250",
    "#": "57575",
    "^": "25000",
    "~": "00360",
    "|": "22222",
    "&": "25253",
    "@": "75547",
    "$": "36236",
}
GLYPH_W, GLYPH_H = 3, 5


def _glyph_bitmap(ch: str) -> np.ndarray:
    code = _GLYPHS.get(ch.upper(), _GLYPHS["?"])
    rows = [int(c, 8) for c in code]
    return np.array([[(r >> (2 - b)) & 1 for b in range(3)] for r in rows], bool)


_BITMAPS = {ch: _glyph_bitmap(ch) for ch in _GLYPHS}


def text_mask(lines: list[str], scale: int = 1) -> np.ndarray:
    """Bool mask [h, w] of text lines in the bitmap font, ``scale`` pixels per font pixel.

    Glyphs advance by 4 font pixels (3 + 1 gap); lines by 7 (5 + 2 gap)."""
    if not lines:
        return np.zeros((0, 0), bool)
    cols = max(len(s) for s in lines)
    h = len(lines) * (GLYPH_H + 2) - 2
    w = max(cols * (GLYPH_W + 1) - 1, 1)
    out = np.zeros((h, w), bool)
    for li, line in enumerate(lines):
        y = li * (GLYPH_H + 2)
        for ci, ch in enumerate(line):
            x = ci * (GLYPH_W + 1)
            out[y : y + GLYPH_H, x : x + GLYPH_W] = _BITMAPS.get(ch.upper(), _BITMAPS["?"])
    return np.kron(out, np.ones((scale, scale), bool)) if scale > 1 else out


def _blend(img: np.ndarray, v0: int, u0: int, alpha: np.ndarray, color: np.ndarray) -> None:
    """img[v0:v0+h, u0:u0+w] <- (1 - alpha) img + alpha color, in place (float image)."""
    h, w = alpha.shape
    sub = img[v0 : v0 + h, u0 : u0 + w]
    sub *= 1.0 - alpha[..., None]
    sub += alpha[..., None] * color


def _capsule(img: np.ndarray, a: np.ndarray, b: np.ndarray, hw: float, rgb: np.ndarray) -> None:
    """Blend a capsule of half-width ``hw`` around the pixel segment a-b into ``img``."""
    height, width = img.shape[:2]
    u0 = max(int(np.floor(min(a[0], b[0]) - hw - 1)), 0)
    u1 = min(int(np.ceil(max(a[0], b[0]) + hw + 1)), width)
    v0 = max(int(np.floor(min(a[1], b[1]) - hw - 1)), 0)
    v1 = min(int(np.ceil(max(a[1], b[1]) + hw + 1)), height)
    if u1 <= u0 or v1 <= v0:
        return
    uu, vv = np.meshgrid(np.arange(u0, u1) + 0.5, np.arange(v0, v1) + 0.5)
    ab = b - a
    t = np.clip(((uu - a[0]) * ab[0] + (vv - a[1]) * ab[1]) / max(ab @ ab, 1e-12), 0, 1)
    d = np.hypot(uu - a[0] - t * ab[0], vv - a[1] - t * ab[1])
    _blend(img, v0, u0, np.clip(hw - d + 0.5, 0.0, 1.0), rgb)


def rasterize(scene: Scene, width: int, height: int) -> np.ndarray:
    """Draw ``scene`` into a new ``[height, width, 3]`` uint8 RGB frame.

    The world box ``scene.bounds`` is fitted into the frame at uniform scale (see
    :func:`~cohesive_hopper.render.scene.world_to_pixel`). Droplets are filled discs with a
    darker one-pixel rim, drawn after the walls; the strokes ``scene.lines`` (the tilt gauge)
    after the droplets; the overlay text sits top left on a pale box.

    Args:
        scene: the primitives.
        width, height: frame size [pixels], each in [8, 8192].

    Returns:
        the frame, ``[height, width, 3]`` uint8.
    """
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 8192:
            raise ValueError(f"{name} must be an integer in [8, 8192], got {v!r}")
    s, ox, oy = world_to_pixel(scene.bounds, width, height)
    img = np.empty((height, width, 3), float)
    img[:] = np.asarray(scene.background, float)

    # walls: coverage of a capsule of half-width hw around each segment
    hw = max(0.5 * scene.line_width * s, 1.0)
    wall_rgb = np.asarray(scene.segment_color, float)
    for (x0, y0), (x1, y1) in scene.segments:
        a = np.array([x0 * s + ox, oy - y0 * s])
        b = np.array([x1 * s + ox, oy - y1 * s])
        _capsule(img, a, b, hw, wall_rgb)

    # droplets: filled disc, rim darkened so touching droplets stay distinct
    for (x, y), r, col in zip(scene.centers, scene.radii, scene.colors, strict=True):
        cu, cv, rp = x * s + ox, oy - y * s, r * s
        u0, u1 = max(int(np.floor(cu - rp - 1)), 0), min(int(np.ceil(cu + rp + 1)), width)
        v0, v1 = max(int(np.floor(cv - rp - 1)), 0), min(int(np.ceil(cv + rp + 1)), height)
        if u1 <= u0 or v1 <= v0:
            continue
        uu, vv = np.meshgrid(np.arange(u0, u1) + 0.5, np.arange(v0, v1) + 0.5)
        d = np.hypot(uu - cu, vv - cv)
        outer = np.clip(rp - d + 0.5, 0.0, 1.0)
        fill = np.asarray(col, float)
        if rp >= 3.0:
            inner = np.clip(rp - 1.0 - d + 0.5, 0.0, 1.0)
            _blend(img, v0, u0, outer, 0.55 * fill)
            _blend(img, v0, u0, inner, fill)
        else:
            _blend(img, v0, u0, outer, fill)

    # strokes over everything else (the tilt gauge), each at least one pixel wide
    for ((x0, y0), (x1, y1)), col, lw in zip(
        scene.lines, scene.line_colors, scene.line_widths, strict=True
    ):
        a = np.array([x0 * s + ox, oy - y0 * s])
        b = np.array([x1 * s + ox, oy - y1 * s])
        _capsule(img, a, b, max(0.5 * lw * s, 0.5), np.asarray(col, float))

    # overlay text
    if scene.texts:
        scale = max(1, int(round(height / 240)))
        mask = text_mask(scene.texts, scale)
        pad = 2 * scale
        h = min(mask.shape[0], height - 2 * pad)
        w = min(mask.shape[1], width - 2 * pad)
        if h > 0 and w > 0:
            box = np.full((h + 2 * pad, w + 2 * pad), 0.7)
            _blend(img, 0, 0, box[:height, :width], np.full(3, 255.0))
            _blend(img, pad, pad, mask[:h, :w].astype(float), np.asarray(TEXT_COLOR, float))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
