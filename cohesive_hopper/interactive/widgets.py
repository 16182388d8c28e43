"""Widgets of the interactive hopper's window: sliders and the frame recorder (GIF or PNGs).

Neither imports pygame: a :class:`Slider` is pure geometry and values (its track is a
``pygame.Rect`` the window assigns), and :class:`Recorder` receives the pygame module from the
window (:mod:`cohesive_hopper.interactive.app`), which imported it through
:func:`cohesive_hopper.render.pygame_draw.import_pygame`. Pillow, for GIFs, is imported when a
recording is written; without it the frames are written as numbered PNGs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..model.checks import check_int, check_real
from .settings import nearest_index


@dataclass
class Slider:
    """A horizontal slider over a sorted list of values, or over [lo, hi] if ``values`` is None.

    ``live`` sliders apply while dragged; the others on release (a rebuild per pixel would stall
    the program)."""

    label: str
    get: Callable[[], float]
    set: Callable[[float], None]
    fmt: Callable[[float], str]
    values: Sequence[float] | None = None
    lo: float = 0.0
    hi: float = 1.0
    live: bool = False
    rect: Any = None  # pygame.Rect of the track
    preview: float | None = None

    def fraction(self, v: float) -> float:
        """Knob position in [0, 1] of the value ``v``."""
        if self.values is not None:
            return nearest_index(self.values, v) / max(1, len(self.values) - 1)
        return (v - self.lo) / (self.hi - self.lo)

    def value_at(self, x: float) -> float:
        """Value under pixel column ``x``."""
        f = float(np.clip((x - self.rect.x) / max(1, self.rect.w), 0.0, 1.0))
        if self.values is not None:
            return self.values[int(round(f * (len(self.values) - 1)))]
        return self.lo + f * (self.hi - self.lo)


class Recorder:
    """Frames of a recording, kept in memory and written on stop as a GIF (Pillow) or as
    numbered PNGs (without Pillow).

    Args:
        every: keep one frame in ``every``.
        scale: resize factor of the kept frames.
        max_frames: stop keeping frames beyond this (a minute at 15 frames per second).
    """

    def __init__(self, every: int = 2, scale: float = 0.5, max_frames: int = 900) -> None:
        self.every = check_int("every", every, 1)
        self.scale = check_real("scale", scale, 0.0, 1.0, lo_open=True)
        self.max_frames = check_int("max_frames", max_frames, 1)
        self.frames: list[np.ndarray] = []
        self.active = False
        self._count = 0

    def start(self) -> None:
        """Begin a recording."""
        self.frames = []
        self.active = True
        self._count = 0

    def offer(self, pygame: Any, surface: Any) -> None:
        """Keep this frame if it is the ``every``-th one."""
        if not self.active or len(self.frames) >= self.max_frames:
            return
        if self._count % self.every == 0:
            w, h = surface.get_size()
            small = pygame.transform.smoothscale(
                surface, (max(1, int(w * self.scale)), max(1, int(h * self.scale)))
            )
            self.frames.append(pygame.surfarray.array3d(small).swapaxes(0, 1).copy())
        self._count += 1

    def stop(self, path: Path, fps: float, pygame: Any) -> Path | None:
        """Write the frames: ``path`` with suffix .gif, or a folder of PNGs without Pillow.

        Returns:
            what was written, or None if no frame was kept.
        """
        self.active = False
        if not self.frames:
            return None
        duration = int(round(1000.0 * self.every / max(fps, 1.0)))
        try:
            from PIL import Image
        except ImportError:
            folder = path.with_suffix("")
            folder.mkdir(parents=True, exist_ok=True)
            for i, fr in enumerate(self.frames):
                pygame.image.save(
                    pygame.surfarray.make_surface(fr.swapaxes(0, 1)),
                    str(folder / f"frame_{i:05d}.png"),
                )
            self.frames = []
            return folder
        gif = path.with_suffix(".gif")
        gif.parent.mkdir(parents=True, exist_ok=True)
        imgs = [Image.fromarray(fr) for fr in self.frames]
        imgs[0].save(gif, save_all=True, append_images=imgs[1:], duration=max(duration, 20), loop=0)
        self.frames = []
        return gif
