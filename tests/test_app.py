"""The interactive hopper, run headless: synthetic events in, state and pixels checked out."""

from __future__ import annotations

import copy
import math
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before pygame initialises a display
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest
from test_session import clogged_session, session

from cohesive_hopper import cli
from cohesive_hopper.interactive.app import INSTALL_HINT, HopperApp
from cohesive_hopper.interactive.session import (
    CLEARED,
    CLOGGED,
    DISCHARGING,
    PHI_C_STEPS,
    SETTLING,
    Session,
)


@pytest.fixture()
def clogged() -> Session:
    """A copy of the clogged session of the session tests."""
    s = copy.deepcopy(clogged_session())
    assert s.phase == CLOGGED
    return s


# ---------------------------------------------------------------------------------------------
# the window, headless, driven by synthetic events
# ---------------------------------------------------------------------------------------------


@pytest.fixture()
def app(tmp_path):
    pygame = pytest.importorskip("pygame")
    a = HopperApp(session=session(speed=50.0), size=(900, 700), out_dir=tmp_path)
    pygame.event.clear()
    yield a
    a.close()


def key(app: HopperApp, k: int, shift: bool = False, frames: int = 1) -> None:
    pg = app.pg
    pg.event.post(
        pg.event.Event(
            pg.KEYDOWN, key=k, mod=pg.KMOD_LSHIFT if shift else 0, unicode="", scancode=0
        )
    )
    for _ in range(frames):
        app.step_frame(1 / 30)


def test_arrow_keys_tilt_and_set_gravity(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    assert s.tilt_deg == pytest.approx(30.0)
    key(app, pg.K_UP)
    assert s.tilt_deg == pytest.approx(31.0)
    assert float(s.state.g[0]) == pytest.approx(0.04 * math.sin(math.radians(31.0)))
    key(app, pg.K_DOWN, shift=True)
    key(app, pg.K_LEFT)
    assert s.tilt_deg == pytest.approx(25.8)
    assert float(s.state.g[0]) == pytest.approx(0.04 * math.sin(math.radians(25.8)))


def test_mouse_drag_tilts(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    c = app.scene_rect.center
    for ev in (
        pg.event.Event(pg.MOUSEBUTTONDOWN, button=1, pos=c),
        pg.event.Event(pg.MOUSEMOTION, pos=(c[0] + 20, c[1]), rel=(20, 0), buttons=(1, 0, 0)),
        pg.event.Event(pg.MOUSEBUTTONUP, button=1, pos=(c[0] + 20, c[1])),
    ):
        pg.event.post(ev)
    app.step_frame(1 / 30)
    assert s.tilt_deg == pytest.approx(35.0)  # 0.25 deg per pixel


def test_slider_drag_sets_phi_c_on_release(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    sl = next(x for x in app.sliders if x.label == "phi_c")
    right = (sl.rect.right, sl.rect.centery)
    pg.event.post(pg.event.Event(pg.MOUSEBUTTONDOWN, button=1, pos=sl.rect.center))
    pg.event.post(
        pg.event.Event(pg.MOUSEMOTION, pos=right, rel=(sl.rect.w // 2, 0), buttons=(1, 0, 0))
    )
    app.step_frame(1 / 30)
    assert s.phi_c == pytest.approx(1e-4)  # a rebuild waits for the release
    pg.event.post(pg.event.Event(pg.MOUSEBUTTONUP, button=1, pos=right))
    app.step_frame(1 / 30)
    assert s.phi_c == pytest.approx(PHI_C_STEPS[-1])


def test_physics_runs_pause_stops_time_single_step(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    for _ in range(3):
        app.step_frame(1 / 30)
    t = s.time
    assert t > 0
    key(app, pg.K_SPACE, frames=4)
    assert s.paused and s.time == t
    key(app, pg.K_s)
    assert s.time == pytest.approx(t + s.dt)
    key(app, pg.K_SPACE, frames=2)
    assert not s.paused and s.time > t + s.dt


def test_reset_and_refill_give_new_packings(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    app.step_frame(1 / 30)
    before, root = s.state.pos.copy(), s.root
    key(app, pg.K_r)
    assert s.root != root and s.trial == 0
    assert not np.allclose(s.state.pos, before, atol=0.5)
    assert s.state.floor[0] and s.phase == SETTLING
    before = s.state.pos.copy()
    key(app, pg.K_f)
    assert s.trial == 1 and s.root != root
    assert not np.allclose(s.state.pos, before, atol=0.5)


def test_phi_c_key_rebuilds_the_simulator_and_keeps_the_state(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    key(app, pg.K_SPACE)  # paused: the frame after the key takes no step
    pos, t = s.state.pos.copy(), s.time
    pressure = s.sim.pressure
    key(app, pg.K_c)
    assert s.phi_c == pytest.approx(1.5e-4)
    assert s.sim.params.interactions.phi_c == pytest.approx(1.5e-4)
    # the osmotic pressure Pi = phi_c kT / (4/3 pi a^3) is linear in phi_c
    assert s.sim.pressure == pytest.approx(1.5 * pressure)
    np.testing.assert_array_equal(s.state.pos, pos)
    assert s.time == t
    key(app, pg.K_c, shift=True)
    assert s.phi_c == pytest.approx(1e-4)
    key(app, pg.K_SPACE, frames=2)
    assert s.time > t  # the rebuilt simulator integrates the carried-over state


def test_opening_count_and_speed_keys(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    key(app, pg.K_w)
    assert s.w_over_d == pytest.approx(3.25)
    corners = s.sim.walls.segments(floor=True)[-1]  # the floor joins the exit corners
    np.testing.assert_allclose(corners[:, 0], [-3.25, 3.25])
    key(app, pg.K_n)  # N moves along the grid 10, 20, 30, ...
    assert s.n == 20 and s.state.n == 20
    key(app, pg.K_n, shift=True)
    key(app, pg.K_n, shift=True)
    assert s.n == 10 and s.state.n == 10
    key(app, pg.K_EQUALS)
    assert s.speed == pytest.approx(100.0)
    key(app, pg.K_MINUS)
    key(app, pg.K_MINUS)
    assert s.speed == pytest.approx(20.0)


def test_open_key_and_rotation_past_90_clears_then_refills(app: HopperApp) -> None:
    pg, s = app.pg, app.session
    key(app, pg.K_o)
    assert s.phase == DISCHARGING and not s.state.floor[0]
    for _ in range(12):  # 30 -> 90 in steps of 5
        key(app, pg.K_UP, shift=True)
    assert s.tilt_deg == pytest.approx(90.0) and s.state.alive.all()
    key(app, pg.K_UP)
    assert s.phase == CLEARED and not s.state.alive.any()
    trial = s.trial
    key(app, pg.K_DOWN)
    assert s.phase == SETTLING and s.trial == trial + 1 and s.state.alive.all()


def test_captured_frame_shows_the_droplets(app: HopperApp) -> None:
    from cohesive_hopper.render.scene import BACKGROUND, world_to_pixel

    for _ in range(3):
        app.step_frame(1 / 30)
    img = app.frame()
    assert img.shape == (700, 900, 3) and img.dtype == np.uint8
    scene = app.scene()
    sc, ox, oy = world_to_pixel(scene.bounds, app.scene_rect.w, app.scene_rect.h)
    hits = 0
    for (x, y), col in zip(scene.centers, scene.colors, strict=True):
        u, v = int(round(x * sc + ox)), int(round(oy - y * sc))
        hits += np.abs(img[v, u].astype(int) - col.astype(int)).max() <= 2
    assert hits >= len(scene.centers) - 1  # droplet centres carry their colour
    view = img[:, : app.scene_rect.w]
    assert (np.abs(view.astype(int) - np.array(BACKGROUND)).max(axis=2) > 0).mean() > 0.02
    panel = img[:, app.scene_rect.w :]
    assert len(np.unique(panel.reshape(-1, 3), axis=0)) > 10  # HUD text and sliders


def test_clog_arch_drawn_red(clogged: Session) -> None:
    pygame = pytest.importorskip("pygame")
    from cohesive_hopper.render.scene import HIGHLIGHT_COLOR, world_to_pixel

    a = HopperApp(session=clogged, size=(900, 700))
    pygame.event.clear()
    try:
        clogged.paused = True
        a.step_frame(1 / 30)
        img = a.frame()
        scene = a.scene()
        sc, ox, oy = world_to_pixel(scene.bounds, a.scene_rect.w, a.scene_rect.h)
        for x, y in clogged.state.pos[0][clogged.arch.indices]:
            u, v = int(round(x * sc + ox)), int(round(oy - y * sc))
            assert tuple(img[v, u]) == HIGHLIGHT_COLOR
    finally:
        a.close()


def test_screenshot_and_recording(app: HopperApp, tmp_path) -> None:
    pg = app.pg
    key(app, pg.K_p)
    png = app.last_saved
    assert png is not None and png.suffix == ".png" and png.parent == tmp_path
    assert pg.image.load(str(png)).get_size() == (900, 700)
    key(app, pg.K_g, frames=6)
    key(app, pg.K_g)
    out = app.last_saved
    assert out is not None and out.exists()
    if out.suffix == ".gif":
        from PIL import Image

        with Image.open(out) as im:
            assert im.size == (450, 350)
            assert im.n_frames == 3  # every second of the 6 frames drawn while recording
    else:  # pragma: no cover - without Pillow: numbered PNGs
        assert len(list(out.glob("frame_*.png"))) == 3


def test_cli_play_headless_writes_a_screenshot(tmp_path, capsys) -> None:
    pytest.importorskip("pygame")
    shot = tmp_path / "app.png"
    rc = cli.main(
        [
            "play",
            "--headless",
            "--backend",
            "numpy",
            "--n",
            "12",
            "--frames",
            "3",
            "--screenshot",
            str(shot),
        ]
    )
    assert rc == 0 and shot.exists()
    assert "3 frames" in capsys.readouterr().out


def test_cli_play_rejects_bad_input(capsys) -> None:
    pytest.importorskip("pygame")
    rc = cli.main(["play", "--headless", "--backend", "numpy", "--n", "12", "--tilt", "200"])
    assert rc == 2
    assert "tilt_deg must lie in [0, 120]" in capsys.readouterr().err


def test_run_stops_at_the_requested_phase(app: HopperApp) -> None:
    pg = app.pg
    pg.event.post(pg.event.Event(pg.KEYDOWN, key=pg.K_o, mod=0, unicode="o", scancode=0))
    stats = app.run(max_frames=50, until="flowing")
    assert stats["frames"] == 1 and app.session.phase == DISCHARGING
    assert app.run(max_frames=50, until=DISCHARGING)["frames"] == 1  # a constant works too
    with pytest.raises(ValueError, match="until"):
        app.run(max_frames=1, until="jammed")


def test_module_entry_point_runs_headless(tmp_path) -> None:
    pytest.importorskip("pygame")
    import subprocess

    shot = tmp_path / "m.png"
    cmd = [
        sys.executable,
        "-m",
        "cohesive_hopper.interactive.app",
        "--headless",
        "--backend",
        "numpy",
        "--n",
        "12",
        "--frames",
        "2",
        "--screenshot",
        str(shot),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=True).stdout
    assert "2 frames" in out and shot.exists()


def test_missing_pygame_gives_the_install_hint(monkeypatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "pygame", None)  # import pygame now raises ImportError
    with pytest.raises(ImportError, match=r"pip install cohesive-hopper\[render\]"):
        HopperApp(session=session())
    assert cli.main(["play", "--headless", "--backend", "numpy", "--n", "12"]) == 1
    assert INSTALL_HINT in capsys.readouterr().err
