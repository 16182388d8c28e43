"""Renderer: scene primitives, the NumPy rasteriser and the pygame drawer."""

from __future__ import annotations

import os

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.render import Scene, build_scene, rasterize, world_to_pixel
from cohesive_hopper.render.raster import text_mask
from cohesive_hopper.render.scene import BACKGROUND, HIGHLIGHT_COLOR, TEXT_COLOR

RED = (200, 0, 0)
WALL = (0, 0, 255)


def simple_scene(texts: list[str] | None = None) -> Scene:
    """One disc of radius 1 at (2, 1) and one horizontal wall at y = -3, world box 10 x 10."""
    return Scene(
        segments=np.array([[[-4.0, -3.0], [4.0, -3.0]]]),
        segment_color=WALL,
        centers=np.array([[2.0, 1.0]]),
        radii=np.array([1.0]),
        colors=np.array([RED], np.uint8),
        texts=texts or [],
        bounds=(-5.0, 5.0, -5.0, 5.0),
        line_width=0.4,
    )


@pytest.fixture(scope="module")
def tiny() -> tuple:
    p = presets.paper(n=12, w_over_d=3, phi_c=1e-4, g_s=0.03).updated(
        {"numerics.dt": 1.0, "solver": "jacobi"}
    )
    sim = make_simulator(p)
    state = sim.advance(sim.init([3]), 100)
    return sim, state


def test_world_to_pixel_maps_box_corners() -> None:
    s, ox, oy = world_to_pixel((-5, 5, -5, 5), 100, 100)
    assert s == pytest.approx(10.0)
    # world (-5, 5) is the top-left corner, (5, -5) the bottom-right
    assert (-5 * s + ox, oy - 5 * s) == pytest.approx((0.0, 0.0))
    assert (5 * s + ox, oy + 5 * s) == pytest.approx((100.0, 100.0))


def test_frame_shape_and_dtype() -> None:
    img = rasterize(simple_scene(), 120, 80)
    assert img.shape == (80, 120, 3)
    assert img.dtype == np.uint8


def test_disc_and_wall_where_they_belong() -> None:
    img = rasterize(simple_scene(), 100, 100)
    # disc centre (2, 1) -> pixel column 70, row 40; radius 10 px
    assert tuple(img[40, 70]) == RED
    assert tuple(img[40, 77]) == RED
    assert tuple(img[40, 85]) == BACKGROUND  # 15 px from the centre
    red = np.all(img == RED, axis=-1)
    rows, cols = np.nonzero(red)
    assert rows.mean() == pytest.approx(40, abs=0.5)
    assert cols.mean() == pytest.approx(70, abs=0.5)
    # full-colour area ~ pi (r - 1.5 rim)^2 with r = 10 px
    assert 0.8 * np.pi * 8.5**2 < red.sum() < 1.1 * np.pi * 9.0**2
    # wall y = -3 -> row 80, from column 10 to 90, 4 px thick
    assert tuple(img[80, 50]) == WALL
    assert tuple(img[80, 12]) == WALL
    assert tuple(img[80, 95]) == BACKGROUND
    assert tuple(img[86, 50]) == BACKGROUND
    assert tuple(img[5, 5]) == BACKGROUND


def test_bitmap_glyph() -> None:
    one = text_mask(["1"])
    expected = np.array([[0, 1, 0], [1, 1, 0], [0, 1, 0], [0, 1, 0], [1, 1, 1]], bool)
    np.testing.assert_array_equal(one, expected)
    assert text_mask(["a"]).tolist() == text_mask(["A"]).tolist()
    assert text_mask(["AB", "C"], scale=2).shape == (2 * 12, 2 * 7)


def test_text_drawn_top_left() -> None:
    plain = rasterize(simple_scene(), 200, 200)
    text = rasterize(simple_scene(["T = 12.5", "OUT 3/40"]), 200, 200)
    dark = np.all(text[:20, :60] == TEXT_COLOR, axis=-1)
    assert dark.sum() > 30
    assert not np.all(plain[:20, :60] == TEXT_COLOR, axis=-1).any()
    # the rest of the frame is untouched
    np.testing.assert_array_equal(plain[60:], text[60:])


def test_scene_validation() -> None:
    with pytest.raises(ValueError, match="same length"):
        Scene(
            segments=np.zeros((0, 2, 2)),
            segment_color=WALL,
            centers=np.zeros((2, 2)),
            radii=np.ones(1),
            colors=np.zeros((2, 3)),
        )
    with pytest.raises(ValueError, match="bounds"):
        Scene(
            segments=np.zeros((0, 2, 2)),
            segment_color=WALL,
            centers=np.zeros((0, 2)),
            radii=np.ones(0),
            colors=np.zeros((0, 3)),
            bounds=(1, 0, 0, 1),
        )
    with pytest.raises(ValueError, match="width"):
        rasterize(simple_scene(), 2, 100)


def test_build_scene_from_state(tiny: tuple) -> None:
    sim, state = tiny
    sc = build_scene(sim, state)
    assert len(sc.centers) == state.n
    assert sc.segments.shape == (5, 2, 2)  # floor closed while settling
    open_state = sim.open_exit(state, np.array([True]))
    assert build_scene(sim, open_state).segments.shape == (4, 2, 2)
    gone = state.replace(alive=np.concatenate([[False, False], np.ones(state.n - 2, bool)])[None])
    sc2 = build_scene(sim, gone, color_by="plain")
    assert len(sc2.centers) == state.n - 2
    np.testing.assert_allclose(sc2.centers, state.pos[0, 2:])
    hl = np.zeros(state.n, bool)
    hl[5] = True
    sc3 = build_scene(sim, state, color_by="cluster", highlight=hl)
    assert tuple(sc3.colors[5]) == HIGHLIGHT_COLOR
    assert sum(tuple(c) == HIGHLIGHT_COLOR for c in sc3.colors) == 1
    assert sc.texts[0].startswith("t = ")
    assert build_scene(sim, state, overlay_lines=["hi"]).texts == ["hi"]
    # every droplet is drawn inside the frame at its place
    img = rasterize(build_scene(sim, state, color_by="plain", overlay_lines=[]), 300, 300)
    s, ox, oy = world_to_pixel(sc.bounds, 300, 300)
    for x, y in state.pos[0]:
        assert tuple(img[int(oy - y * s), int(x * s + ox)]) == (70, 130, 200)


def test_build_scene_rejects_bad_args(tiny: tuple) -> None:
    sim, state = tiny
    with pytest.raises(ValueError, match="color_by"):
        build_scene(sim, state, color_by="rainbow")
    with pytest.raises(ValueError, match="trial"):
        build_scene(sim, state, trial=1)
    with pytest.raises(ValueError, match="highlight"):
        build_scene(sim, state, highlight=np.zeros(3, bool))


def test_pygame_drawer_matches_rasteriser() -> None:
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    pygame = pytest.importorskip("pygame")
    from cohesive_hopper.render.pygame_draw import draw

    surf = pygame.Surface((100, 100))
    draw(surf, simple_scene(["T = 1"]))
    img = np.transpose(pygame.surfarray.array3d(surf), (1, 0, 2))
    assert tuple(img[40, 70]) == RED
    assert tuple(img[80, 50]) == WALL
    assert tuple(img[90, 10]) == BACKGROUND
    assert np.all(img[:12, :25] == TEXT_COLOR, axis=-1).any()
    ref = rasterize(simple_scene(["T = 1"]), 100, 100)
    below = (slice(30, 100), slice(None))  # outside the text box the backends agree
    close = np.all(np.abs(img[below].astype(int) - ref[below]) < 60, axis=-1)
    assert close.mean() > 0.97


def test_line_strokes_and_the_tilt_gauge(tiny: tuple) -> None:
    from cohesive_hopper.render.scene import GAUGE_COLOR, gauge_frame, tilt_gauge

    with pytest.raises(ValueError, match="line_colors"):
        Scene(
            segments=np.zeros((0, 2, 2)),
            segment_color=WALL,
            centers=np.zeros((0, 2)),
            radii=np.ones(0),
            colors=np.zeros((0, 3)),
            lines=np.zeros((2, 2, 2)),
            line_colors=np.zeros((1, 3)),
            line_widths=np.ones(2),
        )
    # a vertical red stroke at x = -3 over the simple scene, drawn by both backends
    base = simple_scene()
    sc = Scene(
        **{f: getattr(base, f) for f in ("segments", "segment_color", "centers", "radii")},
        colors=base.colors,
        bounds=base.bounds,
        line_width=base.line_width,
        lines=np.array([[[-3.0, -2.0], [-3.0, 4.0]]]),
        line_colors=np.array([GAUGE_COLOR], np.uint8),
        line_widths=np.array([0.6]),
    )
    img = rasterize(sc, 100, 100)
    assert tuple(img[50, 20]) == GAUGE_COLOR and tuple(img[50, 30]) == BACKGROUND
    plain = rasterize(base, 100, 100)  # the stroke changes columns 15-25 only
    np.testing.assert_array_equal(
        np.delete(img, np.s_[15:26], 1), np.delete(plain, np.s_[15:26], 1)
    )
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    pygame = pytest.importorskip("pygame")
    from cohesive_hopper.render.pygame_draw import draw

    surf = pygame.Surface((100, 100))
    draw(surf, sc)
    assert tuple(np.transpose(pygame.surfarray.array3d(surf), (1, 0, 2))[50, 20]) == GAUGE_COLOR
    # the gauge: a baseline and a needle at the tilt from the pivot, clear of the hopper
    sim, state = tiny
    x, y, ln = gauge_frame(sim)
    lines, colors, widths = tilt_gauge(sim, 30.0)
    assert lines.shape == (2, 2, 2) and tuple(colors[1]) == GAUGE_COLOR
    np.testing.assert_allclose(
        lines[1, 1], (x + ln * np.cos(np.pi / 6), y + ln * np.sin(np.pi / 6))
    )
    half = 0.5 * sim.params.opening
    assert x + ln < -half  # left of the channel at every tilt
    for deg in (0, 45, 90):  # below the left wall (45 degrees, through (-half, 0))
        tip = tilt_gauge(sim, deg)[0][1, 1]
        assert tip[1] < -tip[0] - half
    framed = build_scene(sim, state, gauge_tilt=30.0)
    np.testing.assert_array_equal(framed.lines, lines)
    assert len(build_scene(sim, state).lines) == 0  # no gauge unless asked
