"""Initial placements (random sequential addition, jittered rows) and the raised floor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.engine.state import initial_state
from cohesive_hopper.model import geometry
from cohesive_hopper.model.geometry import (
    FLOOR,
    ORIGINAL_PLACEMENT,
    draw_radii,
    hopper_walls,
    place_droplets,
    row_slots,
)
from cohesive_hopper.model.params import PLACEMENT_GAP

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


# -- the O(N) placements against the O(N^2) algorithms they replaced ---------------------------


def _brute_random(params, radii, rng, gap=GAP):
    """The former random sequential addition, verbatim: every candidate against every droplet."""
    n = len(radii)
    w = params.opening
    al = math.radians(params.hopper.wall_angle_deg)
    cot = 1.0 / math.tan(al)
    nrm_l = np.array([math.sin(al), math.cos(al)])
    h = params.fill_height
    hf = params.protocol.floor_height
    pos = np.empty((n, 2))
    order = np.argsort(-radii, kind="stable")
    placed = 0
    batch = 64
    fails = 0
    while placed < n:
        i = order[placed]
        ri = radii[i]
        y = rng.uniform(hf + ri + gap, hf + h, batch)
        half = w / 2 + y * cot
        x = rng.uniform(-1.0, 1.0, batch) * half
        cand = np.stack([x, y], axis=1)
        rel = np.stack([-np.abs(x) + w / 2, y], axis=1)
        dwall = rel @ nrm_l
        ok = dwall >= ri + gap
        if placed:
            d = np.linalg.norm(cand[:, None, :] - pos[order[:placed]][None], axis=-1)
            ok &= np.all(d >= ri + radii[order[:placed]][None] + gap, axis=1)
        hit = np.flatnonzero(ok)
        if hit.size:
            pos[i] = cand[hit[0]]
            placed += 1
            fails = 0
        else:
            fails += batch
            if fails >= 2000:
                h *= 1.1
                fails = 0
    return pos


def _brute_rows(params, radii, rng, gap=GAP):
    """The former jittered rows, verbatim: every jitter against every droplet placed."""
    n = len(radii)
    j = params.protocol.row_jitter
    slots = row_slots(params, n, gap)
    pos = slots.copy()
    for i in range(n):
        for _ in range(32):
            cand = slots[i] + rng.uniform(-j, j, 2)
            d = np.linalg.norm(pos[:i] - cand, axis=1)
            if np.all(d >= radii[:i] + radii[i] + gap):
                pos[i] = cand
                break
        else:
            pos[i] = slots[i]
    return pos


def _compiled_fit():
    numba_backend = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    return numba_backend._fit_attempts


@pytest.fixture(params=["python", "numba"])
def fit(request):
    """The placements' sequential test as Python (None) and compiled by the numba backend."""
    return None if request.param == "python" else _compiled_fit()


def _same_as_brute(p, seeds, brute, fit):
    for seed in seeds:
        rng_new, rng_old = np.random.default_rng(seed), np.random.default_rng(seed)
        rad = draw_radii(p, rng_new)
        assert np.array_equal(rad, draw_radii(p, rng_old))
        new = place_droplets(p, rad, rng_new, fit=fit)
        old = brute(p, rad, rng_old)
        assert np.array_equal(new, old), f"seed {seed}: placements differ"
        # the generator is left where the old algorithm left it (nothing drawn ahead)
        assert rng_new.bit_generator.state == rng_old.bit_generator.state


@pytest.mark.parametrize("n", [1, 2, 30, 190, 700])
def test_random_placement_is_the_brute_force_one_bit_for_bit(n, fit):
    _same_as_brute(presets.fast(n=n), range(12 if n < 700 else 3), _brute_random, fit)


@pytest.mark.parametrize(
    "change",
    [
        {"w_over_d": 1.75, "polydispersity": 0.05},  # narrow exit, wide spread of radii
        {"fill_fraction": 0.5, "floor_height": 0.5},  # dense: many attempts fail, blocks redone
        {"fill_fraction": 0.6, "wall_angle_deg": 60.0},  # region grown by 10 % (2000 failures)
    ],
)
def test_random_placement_bit_for_bit_where_attempts_fail(change, fit):
    _same_as_brute(presets.fast(n=300).updated(change), range(4), _brute_random, fit)


@pytest.mark.parametrize(
    "change",
    [
        {"n": 190},
        {"n": 600, "polydispersity": 0.05, "row_pitch": 2.5},
        # pitch - 2 jitter < 2 R_max: jitters are redrawn and some droplets fall back to the slot
        {"n": 300, "row_pitch": 2.6, "row_jitter": 0.35, "polydispersity": 0.03},
    ],
)
def test_row_placement_is_the_brute_force_one_bit_for_bit(change, fit):
    _same_as_brute(_rows(**change), range(6), _brute_rows, fit)


def test_dense_placement_redraws_blocks_and_grows_the_region(monkeypatch):
    """The cases above reach the paths they are there for: failed attempts at fill 0.5, and at
    fill 0.6 a region grown beyond the fill height (a centre above it)."""
    calls = []
    real = geometry.fit_attempts

    def counting(xs, ys, n_in, r, *rest):
        done = real(xs, ys, n_in, r, *rest)
        calls.append(done < len(r))
        return done

    monkeypatch.setattr(geometry, "fit_attempts", counting)
    p = presets.fast(n=300, fill_fraction=0.5)
    rng = np.random.default_rng(0)
    place_droplets(p, draw_radii(p, rng), rng)
    assert sum(calls) >= 5  # attempts failed, and their blocks were computed again
    p = presets.fast(n=300, fill_fraction=0.6, wall_angle_deg=60.0)
    rng = np.random.default_rng(0)
    pos = place_droplets(p, draw_radii(p, rng), rng)
    assert pos[:, 1].max() > p.fill_height


def test_numba_backend_places_with_the_compiled_test():
    """Its simulators start from the placement of every other backend, by the compiled test."""
    fit = _compiled_fit()
    p = presets.fast(n=150)
    sim = make_simulator(p, "numba")
    assert sim.placement_fit is fit
    assert np.array_equal(sim.init([5, 6]).pos, initial_state(p, [5, 6]).pos)
