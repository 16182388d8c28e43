"""Draw a :class:`~cohesive_hopper.render.scene.Scene` onto a pygame surface.

pygame is imported lazily, on the first call, so the library runs without it; if it is missing
the call raises :class:`ImportError` with the install hint ``pip install cohesive-hopper[render]``.
:func:`import_pygame` is the one place the package imports pygame (the Gymnasium window and the
interactive program call it too).
The world-to-pixel map is the rasteriser's (:func:`~cohesive_hopper.render.scene.world_to_pixel`),
so both backends frame the scene identically.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from .scene import TEXT_COLOR, Scene, world_to_pixel

INSTALL_HINT = (
    "pygame (pygame-ce) is required for window rendering and the interactive hopper; "
    "install it with `pip install cohesive-hopper[render]`"
)


def import_pygame() -> Any:
    """Import pygame or raise ImportError carrying :data:`INSTALL_HINT`."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # keep stdout to the caller
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    return pygame


_FONTS: dict[int, Any] = {}


def _font(pygame: Any, size: int) -> Any:
    """A cached default font of ``size`` pixels, or None when pygame's font module is absent."""
    if size not in _FONTS:
        try:
            if not pygame.font.get_init():
                pygame.font.init()
            _FONTS[size] = pygame.font.Font(None, size)
        except Exception:  # font support is optional in minimal SDL builds
            _FONTS[size] = None
    return _FONTS[size]


def draw(surface: Any, scene: Scene) -> None:
    """Draw ``scene`` filling ``surface`` (a ``pygame.Surface``): background, walls, droplets
    (disc with a darker rim), the strokes ``scene.lines`` (the tilt gauge), overlay text top
    left.

    Args:
        surface: the target surface; its size sets the frame.
        scene: the primitives.
    """
    pygame = import_pygame()
    width, height = surface.get_size()
    s, ox, oy = world_to_pixel(scene.bounds, width, height)
    surface.fill(scene.background)
    lw = max(2, int(round(scene.line_width * s)))
    for (x0, y0), (x1, y1) in scene.segments:
        a = (x0 * s + ox, oy - y0 * s)
        b = (x1 * s + ox, oy - y1 * s)
        pygame.draw.line(surface, scene.segment_color, a, b, lw)
        # round caps, as in the rasteriser's capsules
        pygame.draw.circle(surface, scene.segment_color, a, lw / 2)
        pygame.draw.circle(surface, scene.segment_color, b, lw / 2)
    # convert the arrays to Python numbers once: per-element numpy scalars cost more than drawing
    cx = (scene.centers[:, 0] * s + ox).tolist()
    cy = (oy - scene.centers[:, 1] * s).tolist()
    rp = np.maximum(scene.radii * s, 1.0).tolist()
    fills = [tuple(c) for c in np.asarray(scene.colors, int).tolist()]
    rims = [tuple(c) for c in (0.55 * np.asarray(scene.colors)).astype(int).tolist()]
    for x, y, r, fill, rim in zip(cx, cy, rp, fills, rims, strict=True):
        if r >= 3.0:
            pygame.draw.circle(surface, rim, (x, y), r)
            pygame.draw.circle(surface, fill, (x, y), r - 1.0)
        else:
            pygame.draw.circle(surface, fill, (x, y), r)
    for ((x0, y0), (x1, y1)), col, w in zip(
        scene.lines.tolist(), scene.line_colors.tolist(), scene.line_widths.tolist(), strict=True
    ):
        a, b = (x0 * s + ox, oy - y0 * s), (x1 * s + ox, oy - y1 * s)
        lw_i = max(1, int(round(w * s)))
        pygame.draw.line(surface, tuple(col), a, b, lw_i)
        pygame.draw.circle(surface, tuple(col), a, lw_i / 2)
        pygame.draw.circle(surface, tuple(col), b, lw_i / 2)
    if scene.texts:
        size = max(12, int(round(height / 30)))
        font = _font(pygame, size)
        if font is None:
            _draw_bitmap_text(pygame, surface, scene, height)
            return
        rendered = [font.render(t, True, TEXT_COLOR) for t in scene.texts]
        pad = 4
        w = max(r.get_width() for r in rendered) + 2 * pad
        h = sum(r.get_height() for r in rendered) + 2 * pad
        box = pygame.Surface((w, h), pygame.SRCALPHA)
        box.fill((255, 255, 255, 178))
        surface.blit(box, (0, 0))
        y = pad
        for r in rendered:
            surface.blit(r, (pad, y))
            y += r.get_height()


def _draw_bitmap_text(pygame: Any, surface: Any, scene: Scene, height: int) -> None:
    """Fallback overlay with the rasteriser's bitmap font (no SDL_ttf)."""
    from .raster import text_mask

    scale = max(1, int(round(height / 240)))
    mask = text_mask(scene.texts, scale)
    pad = 2 * scale
    ys, xs = np.nonzero(mask)
    surface.fill((255, 255, 255), (0, 0, mask.shape[1] + 2 * pad, mask.shape[0] + 2 * pad))
    for y, x in zip(ys, xs, strict=True):
        surface.set_at((int(x) + pad, int(y) + pad), TEXT_COLOR)
