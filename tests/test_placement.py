"""Initial placements (random sequential addition, jittered rows) and the raised floor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.geometry import (
    FLOOR,
    ORIGINAL_PLACEMENT,
    hopper_walls,
    place_droplets,
    row_slots,
)
from cohesive_hopper.params import PLACEMENT_GAP
from cohesive_hopper.state import initial_state

GAP = PLACEMENT_GAP


def _rows(**kw):
    return presets.fast().updated({**ORIGINAL_PLACEMENT, **kw})


def _clearances(p, pos, rad):
    """(pair gap - (R_i + R_j), slanted-wall gap - R_i, floor gap - R_i), all by brute force."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    iu = np.triu_indices(len(rad), 1)
    pair = (d - rad[:, None] - rad[None])[iu]
    al = math.radians(p.hopper.wall_angle_deg)
    w = p.opening
    # signed distance to each slanted wall line through its exit corner, positive inside
    left = (pos[:, 0] + w / 2) * math.sin(al) + pos[:, 1] * math.cos(al)
    right = (w / 2 - pos[:, 0]) * math.sin(al) + pos[:, 1] * math.cos(al)
    wall = np.minimum(left, right) - rad
    floor = pos[:, 1] - p.protocol.floor_height - rad
    return pair, wall, floor


@pytest.mark.parametrize("w_over_d", [1.75, 2.0, 3.0, 6.0])
@pytest.mark.parametrize("placement", ["rows", "random"])
def test_placement_clear_of_droplets_walls_floor(w_over_d, placement):
    p = _rows(w_over_d=w_over_d, polydispersity=0.05, row_pitch=2.5)
    p = p.updated(placement=placement)
    for seed in (0, 7):
        s = initial_state(p, [seed])
        pos, rad = s.pos[0], s.radius[0]
        pair, wall, floor = _clearances(p, pos, rad)
        assert pair.min() >= GAP - 1e-12
        assert wall.min() >= GAP - 1e-12
        assert floor.min() >= GAP - 1e-12
        assert (pos[:, 1] + rad).max() <= p.wall_height


def test_rows_deterministic_by_seed_and_seeds_differ():
    p = _rows()
    a = initial_state(p, [3, 4]).pos
    b = initial_state(p, [3, 4]).pos
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], a[1])


def test_rows_jitter_bounds_and_lattice():
    p = _rows(row_jitter=0.2, row_pitch=2.5)
    j = p.protocol.row_jitter
    slots = row_slots(p, p.droplets.n)
    offs = []
    for seed in range(5):
        pos = initial_state(p, [seed]).pos[0]
        offs.append(pos - slots)
    off = np.concatenate(offs)
    assert np.abs(off).max() <= j
    # the jitter is uniform on [-j, j]: its extremes are reached and its mean is ~0
    assert np.abs(off).max() > 0.95 * j
    assert abs(off.mean()) < 0.02
    # rows from the bottom, pitch apart, the first just clear of the floor
    ys = np.unique(slots[:, 1])
    assert ys[0] == pytest.approx(p.protocol.floor_height + p.r_max + j + GAP)
    assert np.allclose(np.diff(ys), p.protocol.row_pitch)
    for y in ys:
        xs = np.sort(slots[slots[:, 1] == y, 0])
        assert np.allclose(np.diff(xs), p.protocol.row_pitch)
        if y < ys[-1]:  # full rows are centred on the axis
            assert xs[0] == pytest.approx(-xs[-1])


def test_zero_jitter_sits_on_the_slots():
    p = _rows(row_jitter=0.0)
    pos = initial_state(p, [1]).pos[0]
    assert np.array_equal(pos, row_slots(p, p.droplets.n))


def test_rows_overlap_fallback_keeps_droplets_apart():
    # pitch - 2 jitter < 2 R_max: jittered neighbours could touch, so some jitters are redrawn
    p = _rows(row_pitch=2.6, row_jitter=0.35, polydispersity=0.03)
    for seed in range(3):
        s = initial_state(p, [seed])
        pair, _, _ = _clearances(p, s.pos[0], s.radius[0])
        assert pair.min() >= GAP - 1e-12


def test_floor_segment_spans_the_hopper_at_its_height():
    p0 = presets.paper()
    w0 = hopper_walls(p0)
    k = int(np.flatnonzero(w0.obj == FLOOR)[0])
    # the default floor joins the exit corners exactly
    assert w0.a[k].tolist() == [-p0.opening / 2, 0.0]
    assert w0.b[k].tolist() == [p0.opening / 2, 0.0]
    p = p0.updated(floor_height=0.5)
    w = hopper_walls(p)
    al = math.radians(p.hopper.wall_angle_deg)
    for end, sign in ((w.a[k], -1), (w.b[k], 1)):
        assert end[1] == 0.5
        # on the slanted wall line x = +-(w/2 + y cot(alpha))
        assert end[0] == pytest.approx(sign * (p.opening / 2 + 0.5 / math.tan(al)), abs=1e-14)


@pytest.mark.parametrize(
    "change, name",
    [
        ({"placement": "grid"}, "placement"),
        ({"row_jitter": -0.1}, "row_jitter"),
        ({"row_pitch": 1.5}, "row_pitch"),
        ({"floor_height": 9.0}, "floor_height"),
        ({"floor_height": "0.5"}, "floor_height"),
        ({"placement": "rows", "row_pitch": 2.2, "row_jitter": 0.2}, "row_pitch - row_jitter"),
    ],
)
def test_bad_placement_parameters_name_themselves(change, name):
    with pytest.raises((ValueError, TypeError), match=name):
        presets.paper().updated(change)


def test_rows_that_do_not_fit_are_refused():
    # walls too low for any packing: Params refuses them, naming the height
    with pytest.raises(ValueError, match="height must be >="):
        _rows(n=400).updated({"hopper.height": 12.0})
    # walls that hold a random packing but not 400 rows at a wide pitch: the placement refuses
    q = _rows(n=400).updated({"row_pitch": 4.0})
    p = q.updated({"hopper.height": q.min_wall_height + 0.1})
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="row placement"):
        place_droplets(p, np.ones(400), rng)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("floor_height", [0.0, 0.5])
def test_droplet_rests_on_the_raised_floor_at_the_analytic_height(backend, floor_height):
    # one droplet (radius exactly R = 1 after rescaling), no cohesion: the Durian wall spring
    # f0 (1/s - 1/R) carries the weight g R^3, so s = 1 / (1/R + g R^3 / f0)
    g, f0 = 0.01, 10.0
    p = _rows(n=1, phi_c=0.0, g_s=g, floor_height=floor_height)
    sim = make_simulator(p, backend)
    st = sim.advance(sim.init([0]), 3000)
    assert bool(st.floor[0])
    s_exact = 1.0 / (1.0 + g / f0)
    assert 1.0 - s_exact == pytest.approx(g / f0, rel=2e-3)  # the overlap is ~1e-3 R
    assert st.pos[0, 0, 1] == pytest.approx(floor_height + s_exact, abs=1e-9)
    assert abs(st.vel[0, 0, 1]) < 1e-9
