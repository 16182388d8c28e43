"""The interactive hopper: tilt the chamber and tune the cohesion live (``cohesive-hopper play``).

The window around a :class:`~cohesive_hopper.interactive.session.Session`, the experiment without a
window (state, fixed-step clock, tilt, cohesion, refill, clog detection; see
:mod:`cohesive_hopper.interactive.session` for the physics it controls and its phases). The window
turns keys, mouse drags and slider moves into calls of the session, and draws:

* the hopper through the shared renderer (:func:`cohesive_hopper.render.scene.build_scene`, drawn
  by :func:`cohesive_hopper.render.pygame_draw.draw`), with the clogging arch red and the rest of
  its cohesive cluster amber (paper Fig. 1c; the arch is
  :func:`cohesive_hopper.analysis.arches.find_arch`'s);
* a panel: the heads-up display (:meth:`Session.hud`: tilt, g_s, delta/d, w/delta, phase,
  discharged, avalanche, clog, tally, rates), a side view of the tilt, and the sliders
  (:class:`~cohesive_hopper.interactive.widgets.Slider`);
* screenshots and recordings (:class:`~cohesive_hopper.interactive.widgets.Recorder`).

The frame rate and the physics are decoupled (fixed dt, see :meth:`Session.update`); with
``min_fps`` the window gives the physics what is left of each frame after drawing.

pygame is imported lazily, when a :class:`HopperApp` is built, through
:func:`cohesive_hopper.render.pygame_draw.import_pygame`: without it the session works and
:class:`HopperApp` raises ImportError with the hint ``pip install cohesive-hopper[render]``.
``python -m cohesive_hopper.interactive.app ARGS`` is ``cohesive-hopper play ARGS``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..model.checks import check_choice, check_int, check_real
from ..render.pygame_draw import INSTALL_HINT, draw, import_pygame
from ..render.scene import COLOR_BY, build_scene
from .session import CLEAR_TILT, PHASE_NAMES, TILT_MAX, Session, phase_value
from .settings import N_STEPS, PHI_C_STEPS, SPEED_STEPS, W_OVER_D_STEPS, default_params
from .widgets import Recorder, Slider

__all__ = ["INSTALL_HINT", "KEYS", "HopperApp", "Session", "default_params", "play"]

# the key list (shown by the help overlay; docs/interactive.md lists the same)
KEYS: tuple[tuple[str, str], ...] = (
    ("Up / Down", "tilt +1 / -1 deg (Shift: 5 deg)"),
    ("Right / Left", "tilt +0.2 / -0.2 deg (Shift: 1 deg)"),
    ("mouse drag", "in the hopper view: up or right tilts up"),
    ("C / Shift+C", "cohesion phi_c up / down (carries the state over)"),
    ("W / Shift+W", "opening w/d +0.25 / -0.25 (rebuilds and refills)"),
    ("N / Shift+N", "droplets N up / down in steps of 10 (rebuilds and refills)"),
    ("+ / -", "simulation speed x2 / /2 (simulated time per second)"),
    ("Space", "pause / resume"),
    ("S", "single physics step (pauses)"),
    ("O", "open the exit now (skip settling)"),
    ("F", "refill: next trial"),
    ("R", "reset with a new seed (clears the tally)"),
    ("tilt > 90 deg", "clears the hopper; back below 90 refills"),
    ("K", "colour by speed / cluster / plain"),
    ("P", "screenshot (PNG)"),
    ("G", "start / stop recording (GIF, or numbered PNGs without Pillow)"),
    ("H", "help on / off"),
    ("Esc / Q", "quit"),
)


PANEL_WIDTH = 330
HUD_TOP, HUD_ROW, GAUGE_HEIGHT, SLIDER_ROW = 34, 19, 62, 54  # panel layout [pixels]
BG_PANEL = (236, 236, 232)
FG_TEXT = (25, 25, 25)
FG_DIM = (105, 105, 105)
FG_ALERT = (200, 30, 30)
CLUSTER_TINT = (240, 190, 40)  # the droplets holding on to a clogging arch (paper Fig. 1c)
COLOR_MODES = COLOR_BY  # the renderer's colourings
MIN_BUDGET, MAX_BUDGET = 0.002, 0.04  # [s] physics per frame when the window adapts it


class HopperApp:
    """The pygame window around a :class:`~cohesive_hopper.interactive.session.Session`: events,
    drawing, screenshots, recording.

    Args:
        session: the experiment (default: a new :class:`Session` from ``session_kw``).
        size: window size (width, height) [pixels]; the right ``PANEL_WIDTH`` pixels hold the
            HUD and the sliders.
        fps: frame-rate cap of :meth:`run`.
        min_fps: frame rate to hold: each frame's physics budget becomes 1 / min_fps minus the
            drawing time (kept within [2, 40] ms); None keeps the session's fixed budget.
        out_dir: folder for screenshots and recordings.
        color_by: initial droplet colouring (``"speed"``, ``"cluster"``, ``"plain"``).
        **session_kw: passed to :class:`Session` when ``session`` is None.

    Raises:
        ValueError, TypeError: an argument out of range (one line naming it), before pygame
            is imported.
        ImportError: pygame is missing (with the install hint).
    """

    def __init__(
        self,
        session: Session | None = None,
        size: tuple[int, int] = (1180, 740),
        fps: float = 60.0,
        min_fps: float | None = 40.0,
        out_dir: str | Path = ".",
        color_by: str = "speed",
        **session_kw: Any,
    ) -> None:
        # every argument is checked before pygame opens a window or a session is built
        color_by = check_choice("color_by", color_by, COLOR_MODES)
        if len(size) != 2:
            raise ValueError(f"size must be (width, height), got {size!r}")
        width = check_int("size[0] (width)", size[0], PANEL_WIDTH + 200, 8192)
        height = check_int("size[1] (height)", size[1], 700, 8192)
        fps = check_real("fps", fps, 0, None, lo_open=True)
        if min_fps is not None:
            min_fps = check_real("min_fps", min_fps, 0, 500, lo_open=True)
        if session is not None and session_kw:
            raise ValueError(
                f"pass either a session or session arguments, got both ({', '.join(session_kw)})"
            )
        pg = import_pygame()
        self.pg = pg
        self.session = session if session is not None else Session(**session_kw)
        pg.display.init()
        pg.font.init()
        self.screen = pg.display.set_mode((width, height))
        pg.display.set_caption("cohesive-hopper")
        pg.key.set_repeat(250, 30)
        self.font = pg.font.Font(None, 21)
        self.font_small = pg.font.Font(None, 18)
        self.scene_rect = pg.Rect(0, 0, width - PANEL_WIDTH, height)
        self.panel_rect = pg.Rect(width - PANEL_WIDTH, 0, PANEL_WIDTH, height)
        self.fps = fps
        self.min_fps = min_fps
        self._draw_cost = 0.005  # [s] running estimate of drawing one frame
        self.out_dir = Path(out_dir)
        self.color_by = color_by
        self.show_help = False
        self.running = True
        self.recorder = Recorder()
        self.clock = pg.time.Clock()
        self._drag_tilt = False
        self._slider: Slider | None = None
        self._shots = 0
        self.last_saved: Path | None = None
        self.sliders = self._make_sliders()

    # -- layout ------------------------------------------------------------------------------
    def _make_sliders(self) -> list[Slider]:
        s = self.session
        sliders = [
            Slider(
                "tilt [deg]",
                lambda: s.tilt_deg,
                s.set_tilt,
                lambda v: f"{v:.1f}",
                lo=0.0,
                hi=TILT_MAX,
                live=True,
            ),
            Slider("phi_c", lambda: s.phi_c, s.set_phi_c, lambda v: f"{v:.3g}", values=PHI_C_STEPS),
            Slider(
                "w/d",
                lambda: s.w_over_d,
                s.set_w_over_d,
                lambda v: f"{v:.2f}",
                values=W_OVER_D_STEPS,
            ),
            Slider(
                "droplets N",
                lambda: s.n,
                lambda v: s.set_n(int(v)),
                lambda v: f"{int(v)}",
                values=N_STEPS,
            ),
            Slider(
                "speed [time/s]",
                lambda: s.speed,
                s.set_speed,
                lambda v: f"{v:g}",
                values=SPEED_STEPS,
                live=True,
            ),
        ]
        x0 = self.panel_rect.x + 16
        y0 = HUD_TOP + HUD_ROW * len(self.session.hud()) + GAUGE_HEIGHT
        for i, sl in enumerate(sliders):
            sl.rect = self.pg.Rect(x0, y0 + SLIDER_ROW * i + 24, PANEL_WIDTH - 32, 10)
        return sliders

    # -- events ------------------------------------------------------------------------------
    def handle(self, ev: Any) -> None:
        """Act on one pygame event."""
        pg = self.pg
        if ev.type == pg.QUIT:
            self.running = False
        elif ev.type == pg.KEYDOWN:
            self._key(ev.key, getattr(ev, "mod", 0))
        elif ev.type == pg.MOUSEBUTTONDOWN and ev.button == 1:
            for sl in self.sliders:
                if sl.rect.inflate(10, 18).collidepoint(ev.pos):
                    self._slider = sl
                    self._slide(ev.pos[0])
                    return
            if self.scene_rect.collidepoint(ev.pos):
                self._drag_tilt = True
        elif ev.type == pg.MOUSEMOTION:
            if self._slider is not None:
                self._slide(ev.pos[0])
            elif self._drag_tilt:
                dx, dy = ev.rel
                self.session.tilt_by(0.25 * (dx - dy))
        elif ev.type == pg.MOUSEBUTTONUP and ev.button == 1:
            if self._slider is not None:
                sl = self._slider
                if sl.preview is not None:
                    sl.set(sl.preview)
                sl.preview = None
                self._slider = None
            self._drag_tilt = False

    def _slide(self, x: float) -> None:
        sl = self._slider
        v = sl.value_at(x)
        if sl.live:
            sl.set(v)
        else:
            sl.preview = v

    def _key(self, key: int, mod: int) -> None:
        pg, s = self.pg, self.session
        shift = bool(mod & pg.KMOD_SHIFT)
        sign = -1 if shift else 1
        if key in (pg.K_ESCAPE, pg.K_q):
            self.running = False
        elif key == pg.K_UP:
            s.tilt_by(5.0 if shift else 1.0)
        elif key == pg.K_DOWN:
            s.tilt_by(-5.0 if shift else -1.0)
        elif key == pg.K_RIGHT:
            s.tilt_by(1.0 if shift else 0.2)
        elif key == pg.K_LEFT:
            s.tilt_by(-1.0 if shift else -0.2)
        elif key == pg.K_c:
            s.step_phi_c(sign)
        elif key == pg.K_w:
            s.step_w_over_d(sign)
        elif key == pg.K_n:
            s.step_n(sign)
        elif key in (pg.K_PLUS, pg.K_EQUALS, pg.K_KP_PLUS):
            s.step_speed(+1)
        elif key in (pg.K_MINUS, pg.K_KP_MINUS):
            s.step_speed(-1)
        elif key == pg.K_SPACE:
            s.toggle_pause()
        elif key == pg.K_s:
            s.single_step()
        elif key == pg.K_o:
            s.open_exit()
        elif key == pg.K_f:
            s.refill()
        elif key == pg.K_r:
            s.reset()
        elif key == pg.K_k:
            self.color_by = COLOR_MODES[(COLOR_MODES.index(self.color_by) + 1) % len(COLOR_MODES)]
        elif key == pg.K_h:
            self.show_help = not self.show_help
        elif key == pg.K_p:
            self.screenshot()
        elif key == pg.K_g:
            self.toggle_recording()

    # -- frames ------------------------------------------------------------------------------
    def step_frame(self, real_dt: float) -> bool:
        """One frame: handle pending events, advance the physics by ``real_dt`` wall seconds,
        draw and show. Returns False once the app should quit."""
        for ev in self.pg.event.get():
            self.handle(ev)
        if not self.running:
            return False
        self.session.update(real_dt)
        t0 = time.perf_counter()
        self.draw()
        self.pg.display.flip()
        self.recorder.offer(self.pg, self.screen)
        if self.min_fps is not None:
            # the physics gets what is left of the frame after drawing (running estimate)
            self._draw_cost = 0.8 * self._draw_cost + 0.2 * (time.perf_counter() - t0)
            self.session.budget = float(
                np.clip(1.0 / self.min_fps - self._draw_cost, MIN_BUDGET, MAX_BUDGET)
            )
        return self.running

    def run(
        self, max_frames: int | None = None, until: int | str | None = None
    ) -> dict[str, float]:
        """The main loop, capped at ``fps``; ``max_frames`` ends it early, and so does reaching
        the phase ``until`` (a phase constant of :mod:`cohesive_hopper.interactive.session` or its
        name, e.g. ``"clogged"``; headless runs).

        Returns:
            frames drawn, wall seconds, mean frames per second, simulated time per second.
        """
        if max_frames is not None:
            max_frames = check_int("max_frames", max_frames, 0)
        if until is not None:
            try:
                until = phase_value(until)
            except ValueError:
                names = ", ".join(PHASE_NAMES.values())
                raise ValueError(f"until must be one of {names}; got {until!r}") from None
        t_start = time.perf_counter()
        sim0 = self.session.sim_time
        frames = 0
        self.clock.tick()
        while self.running and (max_frames is None or frames < max_frames):
            real_dt = self.clock.tick(self.fps) / 1000.0
            self.step_frame(real_dt)
            frames += 1
            if until is not None and self.session.phase == until:
                break
        wall = time.perf_counter() - t_start
        if self.recorder.active:
            self.toggle_recording()
        return {
            "frames": frames,
            "wall_s": wall,
            "fps": frames / max(wall, 1e-9),
            "sim_time_per_s": (self.session.sim_time - sim0) / max(wall, 1e-9),
        }

    def frame(self) -> np.ndarray:
        """The window's current picture [H, W, 3] uint8."""
        return self.pg.surfarray.array3d(self.screen).swapaxes(0, 1).copy()

    def _stamp(self, stem: str) -> Path:
        self._shots += 1
        return self.out_dir / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}-{self._shots:03d}"

    def screenshot(self, path: str | Path | None = None) -> Path:
        """Save the window as PNG (default: a time-stamped name in ``out_dir``)."""
        p = Path(path) if path is not None else self._stamp("hopper").with_suffix(".png")
        p.parent.mkdir(parents=True, exist_ok=True)
        self.pg.image.save(self.screen, str(p))
        self.last_saved = p
        self.session.message = f"saved {p}"
        return p

    def toggle_recording(self) -> Path | None:
        """Start, or stop and write, a recording. Returns what was written on stop."""
        if not self.recorder.active:
            self.recorder.start()
            self._rec_path = self._stamp("hopper-rec")
            self.session.message = "recording ..."
            return None
        out = self.recorder.stop(self._rec_path, self.fps, self.pg)
        self.session.message = f"saved {out}" if out else "recording empty"
        self.last_saved = out
        return out

    def close(self) -> None:
        """Close the window."""
        self.pg.display.quit()

    # -- drawing -----------------------------------------------------------------------------
    def scene(self) -> Any:
        """The shared renderer's scene of the current state, with the clog marked: the arch
        red (the renderer's highlight), the rest of its cohesive cluster amber (as in the
        paper's Fig. 1c)."""
        s = self.session
        arch = s.arch if s.clogged else None
        scene = build_scene(
            s.sim,
            s.state,
            0,
            color_by=self.color_by,
            overlay_lines=[],
            highlight=None if arch is None else arch.mask,
        )
        if arch is not None:
            alive = s.state.alive[0]
            tint = (arch.cluster_mask & ~arch.mask)[alive]
            if tint.any():
                colors = scene.colors.copy()
                colors[tint] = CLUSTER_TINT
                scene = dataclasses.replace(scene, colors=colors)
        return scene

    def draw(self) -> None:
        """Draw the scene (shared renderer), the panel and, if on, the help overlay."""
        pg = self.pg
        draw(self.screen.subsurface(self.scene_rect), self.scene())
        self._draw_panel()
        if self.show_help:
            self._draw_help()
        if self.recorder.active:
            pg.draw.circle(self.screen, FG_ALERT, (self.scene_rect.right - 18, 18), 8)

    def _text(
        self,
        txt: str,
        pos: tuple[int, int],
        color: tuple[int, int, int] = FG_TEXT,
        small: bool = False,
    ) -> None:
        font = self.font_small if small else self.font
        self.screen.blit(font.render(txt, True, color), pos)

    def _draw_panel(self) -> None:
        pg, s = self.pg, self.session
        pr = self.panel_rect
        pg.draw.rect(self.screen, BG_PANEL, pr)
        x = pr.x + 14
        self._text("cohesive hopper", (x, 10))
        y = HUD_TOP
        for label, value in s.hud():
            col = FG_ALERT if label == "clog" and s.clogged else FG_TEXT
            self._text(label, (x, y), FG_DIM)
            self._text(value, (x + 100, y), col)
            y += HUD_ROW
        self._draw_gauge(x, y)
        for sl in self.sliders:
            v = sl.preview if sl.preview is not None else sl.get()
            self._text(f"{sl.label}: {sl.fmt(v)}", (sl.rect.x, sl.rect.y - 20))
            pg.draw.rect(self.screen, (190, 190, 185), sl.rect, border_radius=4)
            kx = sl.rect.x + sl.fraction(v) * sl.rect.w
            pg.draw.circle(self.screen, (60, 90, 160), (kx, sl.rect.centery), 8)
        msg = s.message[:48]
        self._text(msg, (x, pr.bottom - 44), FG_DIM, small=True)
        self._text("H: keys   P: screenshot   G: record", (x, pr.bottom - 24), FG_DIM, small=True)

    def _draw_gauge(self, x: int, y: int) -> None:
        """Side view of the chamber: a bar at the tilt angle above the horizontal."""
        pg, s = self.pg, self.session
        cx, cy, ln = x + 10, y + 52, 44
        pg.draw.line(self.screen, FG_DIM, (cx - 4, cy), (cx + ln + 6, cy), 1)
        pg.draw.line(self.screen, FG_DIM, (cx, cy), (cx, cy - ln - 4), 1)
        a = math.radians(s.tilt_deg)
        end = (cx + ln * math.cos(a), cy - ln * math.sin(a))
        col = FG_ALERT if s.tilt_deg > CLEAR_TILT else (60, 90, 160)
        pg.draw.line(self.screen, col, (cx, cy), end, 5)
        self._text("chamber tilt (side view)", (cx + 60, cy - 30), FG_DIM, small=True)
        self._text("> 90 deg clears", (cx + 60, cy - 14), FG_DIM, small=True)

    def _draw_help(self) -> None:
        pg = self.pg
        r = self.scene_rect.inflate(-60, -60)
        box = pg.Surface(r.size, pg.SRCALPHA)
        box.fill((255, 255, 255, 225))
        self.screen.blit(box, r.topleft)
        y = r.y + 16
        self._text("keys", (r.x + 16, y))
        y += 26
        for k, what in KEYS:
            self._text(k, (r.x + 16, y))
            self._text(what, (r.x + 170, y), FG_DIM)
            y += 21


def play(
    session_kw: dict[str, Any] | None = None,
    size: tuple[int, int] = (1180, 740),
    fps: float = 60.0,
    min_fps: float | None = 40.0,
    out_dir: str | Path = ".",
    max_frames: int | None = None,
    screenshot: str | Path | None = None,
    color_by: str = "speed",
    until: str | None = None,
) -> dict[str, Any]:
    """Open the window and run until closed (or ``max_frames``, or the phase ``until``);
    optionally save a screenshot of the last frame. Returns the loop's statistics (see
    :meth:`HopperApp.run`) with the start-up time, the backend and N."""
    t0 = time.perf_counter()
    app = HopperApp(
        size=size,
        fps=fps,
        min_fps=min_fps,
        out_dir=out_dir,
        color_by=color_by,
        **(session_kw or {}),
    )
    startup = time.perf_counter() - t0
    try:
        stats: dict[str, Any] = dict(app.run(max_frames, until))
        if screenshot is not None:
            app.screenshot(screenshot)
    finally:
        app.close()
    stats["startup_s"] = startup
    stats["backend"] = app.session.backend
    stats["n"] = app.session.n
    return stats


if __name__ == "__main__":  # pragma: no cover - ``python -m cohesive_hopper.interactive.app ARGS``
    import runpy
    import sys

    # the same as ``cohesive-hopper play ARGS``: argv goes to the package's command line, which
    # owns the options and imports this module for ``play`` (the app never imports the CLI)
    sys.argv = ["cohesive-hopper", "play", *sys.argv[1:]]
    runpy.run_module("cohesive_hopper", run_name="__main__", alter_sys=True)
