"""The interactive hopper, run headless: synthetic events in, state and pixels checked out."""

from __future__ import annotations

import math
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before pygame initialises a display
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np
import pytest

from cohesive_hopper import cli, geometry
from cohesive_hopper.app import (
    INSTALL_HINT,
    PHI_C_STEPS,
    HopperApp,
    Session,
    bond_gap,
    default_params,
    find_arch,
)

SQ2 = math.sqrt(2.0)


def tiny_params(**over: object):
    """12 droplets, w/d = 3: a few milliseconds per step with the NumPy engine."""
    p = default_params("numpy", n=12, w_over_d=3.0, phi_c=1e-4)
    return p.updated(over) if over else p


def session(**kw: object) -> Session:
    kw.setdefault("params", tiny_params())
    kw.setdefault("backend", "numpy")
    kw.setdefault("seed", 1)
    return Session(**kw)


# ---------------------------------------------------------------------------------------------
# arch detection on constructed geometry (no pygame needed)
# ---------------------------------------------------------------------------------------------


def row(k: int, y0: float, spacing: float = 2.0) -> np.ndarray:
    """k unit droplets in a horizontal row at height y0, centred on the hopper axis."""
    x = (np.arange(k) - 0.5 * (k - 1)) * spacing
    return np.stack([x, np.full(k, y0)], axis=1)


def test_arch_of_a_row_touching_both_walls() -> None:
    # w = 6 (w/d = 3): a unit droplet at (x, y) touches the left 45-degree wall when
    # (x + w/2 + y) / sqrt(2) = 1, so 4 touching droplets at x = -3, -1, 1, 3 need y = sqrt(2)
    walls = geometry.hopper_walls(default_params("numpy", n=4, w_over_d=3.0))
    pos = row(4, SQ2)
    arch = find_arch(pos, np.ones(4), np.ones(4, bool), walls, gap=0.02)
    assert arch is not None
    assert list(arch.indices) == [0, 1, 2, 3]  # ordered from the left wall to the right wall
    assert arch.mask.all() and arch.cluster_mask.all()
    # a missing link breaks it; so does ignoring a droplet through the mask
    assert find_arch(pos[[0, 2, 3]], np.ones(3), np.ones(3, bool), walls, gap=0.02) is None
    mask = np.array([True, True, False, True])
    assert find_arch(pos, np.ones(4), mask, walls, gap=0.02) is None
    # lifted by 0.1 the end droplets clear the walls by 0.1 / sqrt(2) = 0.07 > gap
    assert find_arch(row(4, SQ2 + 0.1), np.ones(4), np.ones(4, bool), walls, gap=0.02) is None


def test_arch_bonds_reach_as_far_as_the_depletion_range() -> None:
    # spacing 2.05: surface gaps of 0.05, inside 2a = 0.092 (cohesion) but outside the 0.02
    # contact tolerance; y0 puts the end droplets on the walls: 1.5 s = 3 + y0 - sqrt(2)
    s = 2.05
    y0 = 1.5 * s - 3.0 + SQ2
    coh = default_params("numpy", n=4, w_over_d=3.0, phi_c=1e-4)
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
    walls = geometry.hopper_walls(default_params("numpy", n=10, w_over_d=3.0))
    pos = np.concatenate([row(6, 2 + SQ2), row(4, SQ2)])
    arch = find_arch(pos, np.ones(10), np.ones(10, bool), walls, gap=0.02)
    assert arch is not None
    assert list(arch.indices) == [6, 7, 8, 9]
    assert sorted(arch.cluster) == list(range(10))


# ---------------------------------------------------------------------------------------------
# the session: protocol, clog detection, fixed step
# ---------------------------------------------------------------------------------------------


def run_open(
    w_over_d: float, phi_c: float, seed: int, g_max: float = 0.04, max_time: float = 3000.0
) -> Session:
    """12 droplets dropped into an open hopper at a 90 degree tilt (g_s = g_max), integrated
    until the session declares a clog or an empty hopper."""
    p = default_params("numpy", n=12, w_over_d=w_over_d, phi_c=phi_c).updated(g_max=g_max)
    s = Session(
        params=p, backend="numpy", seed=seed, tilt_deg=90.0, speed=1e6, budget=0.05, auto_open=False
    )
    s.open_exit()
    while s.phase == "flowing" and s.time < max_time:
        s.update(0.05)
    return s


def wall_distances(p: np.ndarray, w: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance [c] of centres p [c, 2] to the left and the right wall object of a 45-degree
    hopper with exit corners (+-w/2, 0): slanted wall above y = 0, corner, channel below."""

    def left(q: np.ndarray) -> np.ndarray:
        x, y = q[:, 0] + w / 2, q[:, 1]  # corner at the origin, slanted wall along (-1, 1)
        t = np.maximum((-x + y) / SQ2, 0.0)  # projection onto the wall direction, clipped
        slanted = np.hypot(x + t / SQ2, y - t / SQ2)
        channel = np.where(y < 0, np.abs(x), np.hypot(x, y))
        return np.minimum(slanted, channel)

    return left(p), left(p * np.array([-1.0, 1.0]))


@pytest.fixture(scope="module")
def clogged() -> Session:
    # w/d = 1.75 with strong cohesion: this packing clogs after a few droplets
    s = run_open(1.75, 2e-4, seed=1)
    assert s.phase == "clogged"
    return s


def test_detected_clog_is_a_static_arch_across_the_exit(clogged: Session) -> None:
    s = clogged
    st = s.state
    speed = np.linalg.norm(st.vel[0], axis=1)[st.in_hopper[0]]
    assert speed.max() < s.clog_speed * s.g
    idx = s.arch.indices
    pos, rad = st.pos[0][idx], st.radius[0][idx]
    gap = bond_gap(s.params)
    # a bonded chain ...
    link = np.linalg.norm(pos[1:] - pos[:-1], axis=1)
    assert np.all(link < rad[1:] + rad[:-1] + gap)
    # ... from the left wall to the right wall
    dl, dr = wall_distances(pos, s.params.opening)
    assert dl[0] < rad[0] + gap and dr[-1] < rad[-1] + gap
    assert s.discharged < s.n
    assert (s.tally.trials, s.tally.clogs, s.tally.avalanches) == (1, 1, [s.discharged])
    assert dict(s.hud())["clog"].startswith("YES")
    # integration goes on after a clog (a steeper tilt could break it); this one holds
    out, t = s.discharged, s.time
    while s.time < t + 100:
        s.update(0.05)
    assert s.discharged == out and s.phase == "clogged"


def test_removing_the_arch_breaks_the_clog_and_starts_a_new_avalanche(clogged: Session) -> None:
    import copy

    s = copy.deepcopy(clogged)
    s.paused = False
    out = s.discharged
    arch = s.arch.indices
    # poke the arch out (as a needle would): the droplets it held fall through the exit
    alive = s.state.alive.copy()
    alive[0, arch] = False
    s.state = s.state.replace(alive=alive, pairs=None)
    s.update(0.05)
    assert s.phase == "flowing" and s.arch is None
    while s.phase == "flowing" and s.discharged < out + 2 and s.time < clogged.time + 2000:
        s.update(0.05)
    assert s.discharged >= out + 2
    assert s.avalanche == s.discharged - out  # counted from the clog
    assert s.tally.trials == 1  # the trial's outcome was its first clog


def test_wide_opening_without_cohesion_empties() -> None:
    s = run_open(5.0, 0.0, seed=1, g_max=0.2)  # without cohesion g_s only sets the pace
    assert s.phase == "empty"
    assert s.discharged == 12 and s.arch is None
    assert (s.tally.trials, s.tally.clogs) == (1, 0)


def test_fixed_step_does_not_depend_on_the_frame_rate() -> None:
    # 0.1 s of wall time at 20 time units per second owes 2.0 / dt = 10 steps of dt = 0.2,
    # whether it comes as one frame or as ten
    a = session(speed=20.0, budget=10.0, auto_open=False)
    b = session(speed=20.0, budget=10.0, auto_open=False)
    assert a.dt == pytest.approx(0.2)
    assert a.update(0.1) == 10
    assert sum(b.update(0.01) for _ in range(10)) == 10
    assert a.time == pytest.approx(b.time) == pytest.approx(2.0)
    np.testing.assert_allclose(a.state.pos, b.state.pos, rtol=0, atol=1e-12)


def test_frame_budget_caps_the_steps_and_drops_the_backlog() -> None:
    s = session(speed=1e6, budget=1e-9, auto_open=False)  # one step per frame at most
    for _ in range(5):
        assert s.update(0.05) == 1
    assert s._acc <= s.dt + 1e-12  # no backlog carried over


def test_auto_backend_falls_back_to_numpy(monkeypatch) -> None:

    import importlib.util

    from cohesive_hopper import backends

    real = importlib.util.find_spec
    monkeypatch.setattr(
        backends.importlib.util, "find_spec", lambda n, *a: None if n == "numba" else real(n, *a)
    )
    assert backends.resolve_backend("auto") == "numpy"
    assert backends.resolve_backend("numpy") == "numpy"
    assert default_params("numpy").droplets.n == 50  # interactive with the reference engine
    assert default_params("numba").droplets.n == 190  # the paper's


def test_session_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="tilt_deg"):
        session(tilt_deg=150.0)
    with pytest.raises(ValueError, match="speed"):
        session(speed=0.0)
    s = session()
    with pytest.raises(ValueError, match="real_dt"):
        s.update(-1.0)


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
    assert s.state.floor[0] and s.phase == "settling"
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
    assert s.phase == "flowing" and not s.state.floor[0]
    for _ in range(12):  # 30 -> 90 in steps of 5
        key(app, pg.K_UP, shift=True)
    assert s.tilt_deg == pytest.approx(90.0) and s.state.alive.all()
    key(app, pg.K_UP)
    assert s.phase == "cleared" and not s.state.alive.any()
    trial = s.trial
    key(app, pg.K_DOWN)
    assert s.phase == "settling" and s.trial == trial + 1 and s.state.alive.all()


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
    assert stats["frames"] == 1 and app.session.phase == "flowing"
    with pytest.raises(ValueError, match="until"):
        app.run(max_frames=1, until="jammed")


def test_module_entry_point_runs_headless(tmp_path) -> None:
    pytest.importorskip("pygame")
    import subprocess

    shot = tmp_path / "m.png"
    cmd = [
        sys.executable,
        "-m",
        "cohesive_hopper.app",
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
