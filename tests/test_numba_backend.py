"""The compiled backend against the NumPy reference: trajectories, whole trials, batching."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets, run_trials, trial_seed
from cohesive_hopper.engine.state import DISCHARGING
from cohesive_hopper.model.params import INTEGRATORS, SOLVERS

pytest.importorskip("numba")


def _scene(**kw):
    # strong driving so that droplets cross the exit and leave within 100 steps
    p = presets.paper(n=30, w_over_d=3.0, phi_c=1e-4, g_s=0.3, g_max=1.0)
    return p.updated({"numerics.dt": 1.0, **kw})


@pytest.fixture(scope="module")
def discharging_state():
    """A batch of 2 trials mid-discharge: droplets cross the exit and leave the channel."""
    p = _scene(solver="jacobi", integrator="rk4")
    sim = make_simulator(p, "numba")
    s = sim.init([trial_seed(11, 0), trial_seed(11, 1)])
    s = sim.advance(s, 1500)
    s = sim.open_exit(s, np.ones(s.k, bool))
    s = sim.advance(s, 350)
    return s


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_trajectory_matches_reference(discharging_state, integrator, solver):
    """100 steps (20 for the adaptive bs32) from a discharging cohesive state: positions within
    1e-9 relative, and the same discharge records.

    The two backends differ by single rounding errors from time to time; a fixed-step method
    keeps them below 1e-9 over 100 steps, but bs32's accept/reject decisions and step-size
    control amplify them faster (in the stiff uncoupled model, to ~1e-7 in 100 steps), so its
    horizon is shorter. Whole trials agree in distribution (test_whole_trials_agree_*)."""
    p = _scene(solver=solver, integrator=integrator)
    ref, fast = make_simulator(p, "numpy"), make_simulator(p, "numba")
    s0 = discharging_state.replace(pairs=None)
    steps = 20 if integrator == "bs32" else 100
    a = ref.advance(s0, steps)
    b = fast.advance(s0, steps)
    scale = np.max(np.abs(a.pos))
    assert np.max(np.abs(a.pos - b.pos)) <= 1e-9 * scale
    assert np.max(np.abs(a.vel - b.vel)) <= 1e-9 * max(np.max(np.abs(a.vel)), 1e-300)
    np.testing.assert_array_equal(a.exited, b.exited)
    np.testing.assert_array_equal(a.alive, b.alive)
    np.testing.assert_allclose(a.exit_time, b.exit_time, rtol=1e-9, equal_nan=True)
    np.testing.assert_allclose(a.time, b.time, rtol=1e-9)
    np.testing.assert_array_equal(a.steps, b.steps)
    # the window covers discharges and removals (guards the scene; bs32's 20 adaptive steps
    # cover less time)
    assert (s0.phase == DISCHARGING).all()
    if steps == 100:
        assert a.n_exited.sum() > s0.n_exited.sum()
        assert (~a.alive).sum() > (~s0.alive).sum()


def test_trials_with_removed_droplets_match_reference(discharging_state):
    """A call that starts with droplets already removed packs the living ones (and renumbers
    their pair list) before stepping: from such a state, with the compiled backend's own list
    carried over, 100 steps match the reference to rounding, and the state unpacks back into
    its droplet slots (removed ones untouched)."""
    p = _scene(solver="jacobi", integrator="rk4")
    ref, fast = make_simulator(p, "numpy"), make_simulator(p, "numba")
    s1 = fast.advance(discharging_state, 100)
    assert (~s1.alive).sum() >= 2 and s1.pairs is not None
    a = ref.advance(s1.replace(pairs=None), 100)
    b = fast.advance(s1, 100)
    scale = np.max(np.abs(a.pos))
    assert np.max(np.abs(a.pos - b.pos)) <= 1e-9 * scale
    assert np.max(np.abs(a.vel - b.vel)) <= 1e-9 * np.max(np.abs(a.vel))
    np.testing.assert_array_equal(a.alive, b.alive)
    np.testing.assert_array_equal(a.exited, b.exited)
    np.testing.assert_allclose(a.exit_time, b.exit_time, rtol=1e-9, equal_nan=True)
    gone = ~s1.alive
    np.testing.assert_array_equal(b.pos[gone], s1.pos[gone])
    # the list handed back is in droplet numbers: the pairs a build at its reference positions
    # gives
    from cohesive_hopper.engine.backends import numba_backend as nbb

    for k in range(b.k):
        cap = b.pairs.i.shape[1]
        pi, pj = np.zeros(cap, np.int32), np.zeros(cap, np.int32)
        cnt = nbb._build_pairs(b.pairs.ref_pos[k], b.alive[k], fast._spec.cutoff, pi, pj)
        assert cnt == b.pairs.count[k] > 0
        np.testing.assert_array_equal(b.pairs.i[k, :cnt], pi[:cnt])
        np.testing.assert_array_equal(b.pairs.j[k, :cnt], pj[:cnt])


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_wall_segments_skipped_between_list_builds(integrator):
    """The kernel looks only at the wall segments each droplet could reach since the last list
    build. With a 1.5 R skin the list is rarely rebuilt and droplets travel up to 0.75 R between
    builds, so droplets that start beyond the reach of every wall come into contact with one
    in between (here: the fill, droplets falling from their random places onto the walls and
    the floor): the trajectory must still match the reference (which evaluates every wall for
    every droplet at every stage) to rounding."""
    from cohesive_hopper.model import geometry

    p = _scene(solver="jacobi", integrator=integrator, skin=1.5)
    ref, fast = make_simulator(p, "numpy"), make_simulator(p, "numba")
    s0 = ref.init([trial_seed(12, 0), trial_seed(12, 1)])
    a = ref.advance(s0, 100)
    b = fast.advance(s0, 100)
    scale = np.max(np.abs(a.pos))
    assert np.max(np.abs(a.pos - b.pos)) <= 1e-9 * scale
    assert np.max(np.abs(a.vel - b.vel)) <= 1e-9 * np.max(np.abs(a.vel))
    np.testing.assert_array_equal(a.alive, b.alive)
    # guards the scene: some droplet starts out of every wall's reach (1.1 R: the viscous
    # coupling) and ends within it, while staying alive
    walls = ref.walls
    d0 = geometry.closest_points(s0.pos, walls, floor=True)[1].min(axis=-1)
    d1 = geometry.closest_points(b.pos, walls, floor=True)[1].min(axis=-1)
    came = s0.alive & b.alive & (d0 > 1.1 * p.droplets.radius) & (d1 < 1.0 * p.droplets.radius)
    assert came.sum() >= 2


def test_batch_independence_bitwise():
    """k trials batched give bit-for-bit the results of the same trials one by one."""
    p = presets.paper(n=12, w_over_d=3, phi_c=1e-4, g_s=0.03).updated(
        {"numerics.dt": 1.0, "solver": "lagged", "protocol.clog_speed": 1e-6}
    )
    seeds = [trial_seed(3, i) for i in range(5)]
    one = run_trials(p, seeds, batch_size=1, backend="numba")
    many = run_trials(p, seeds, batch_size=5, backend="numba")
    for a, b in zip(one, many, strict=True):
        assert (a.status, a.avalanche, a.settle_steps, a.discharge_steps) == (
            b.status,
            b.avalanche,
            b.settle_steps,
            b.discharge_steps,
        )
        np.testing.assert_array_equal(a.exit_times, b.exit_times)


def test_whole_trials_agree_statistically():
    """Full trials (settle, open, discharge, clog or empty) on a reduced scene: the clog
    probability and the mean number discharged of the two backends agree (two-proportion and
    Welch tests at |z| < 3), each backend over its own independent seeds."""
    p = presets.paper(n=10, w_over_d=1.5, phi_c=1e-4, g_s=0.03).updated(
        {
            "numerics.dt": 1.0,
            "integrator": "euler",
            "solver": "lagged",
            "protocol.clog_speed": 1e-4,
            "protocol.settle_speed": 0.05,
        }
    )
    m = 20
    ref = run_trials(p, [trial_seed(7, i) for i in range(m)], batch_size=20, backend="numpy")
    fast = run_trials(p, [trial_seed(8, i) for i in range(m)], batch_size=20, backend="numba")
    pa = np.mean([r.clogged for r in ref])
    pb = np.mean([r.clogged for r in fast])
    pool = (pa + pb) / 2
    se = math.sqrt(max(pool * (1 - pool), 1 / m) * 2 / m)
    assert abs(pa - pb) / se < 3.0
    sa = np.array([r.avalanche for r in ref], float)
    sb = np.array([r.avalanche for r in fast], float)
    se_s = math.sqrt(sa.var(ddof=1) / m + sb.var(ddof=1) / m + 1e-12)
    assert abs(sa.mean() - sb.mean()) / se_s < 3.0
    # a scene where both outcomes occur, so the test can tell the backends apart
    assert 0 < pa + pb < 2


def test_same_seeds_same_results_as_reference():
    """On the same seeds whole trials of the compiled backend reproduce the reference's
    outcomes (the sums are taken in the reference's order)."""
    p = presets.paper(n=10, w_over_d=1.5, phi_c=1e-4, g_s=0.03).updated(
        {
            "numerics.dt": 1.0,
            "integrator": "euler",
            "solver": "lagged",
            "protocol.clog_speed": 1e-4,
            "protocol.settle_speed": 0.05,
        }
    )
    seeds = [trial_seed(9, i) for i in range(3)]
    ref = run_trials(p, seeds, batch_size=3, backend="numpy")
    fast = run_trials(p, seeds, batch_size=3, backend="numba")
    for a, b in zip(ref, fast, strict=True):
        assert (a.status, a.avalanche, a.settle_steps) == (b.status, b.avalanche, b.settle_steps)
        np.testing.assert_allclose(a.exit_times, b.exit_times, rtol=1e-9)


def test_missing_numba_gives_install_hint(monkeypatch):
    for mod in [m for m in sys.modules if m.startswith("cohesive_hopper.engine.backends.numba")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, "numba", None)
    with pytest.raises(ImportError, match=r"pip install cohesive-hopper\[fast\]"):
        make_simulator(presets.paper(n=5), "numba")


def test_unknown_backend():
    with pytest.raises(ValueError, match="backend must be one of"):
        make_simulator(presets.paper(n=5), "fortran")


def test_band_profile_compiled_equals_reference_and_brute_force(discharging_state):
    """Droplets, area and vertical velocity per band: the compiled sums equal NumPy's bit for
    bit, and both equal a droplet-by-droplet count (edges included: a droplet exactly on an
    edge belongs to the band above it)."""
    st = discharging_state
    p = _scene(solver="jacobi", integrator="rk4")
    edges = np.array([-4.0, -1.0, 0.0, 1.5, 3.0, 7.0])
    # put one living droplet exactly on an inner edge
    pos = st.pos.copy()
    q = int(np.flatnonzero(st.alive[0])[0])
    pos[0, q, 1] = 1.5
    st = st.replace(pos=pos)
    ref = make_simulator(p, "numpy").band_profile(st, edges)
    fast = make_simulator(p, "numba").band_profile(st, edges)
    for a, b in zip(ref, fast, strict=True):
        assert np.array_equal(a, b)
    count = np.zeros((st.k, 5), np.int64)
    area = np.zeros((st.k, 5))
    vy = np.zeros((st.k, 5))
    for k in range(st.k):
        for i in range(st.n):
            y = st.pos[k, i, 1]
            for b in range(5):
                if st.alive[k, i] and edges[b] <= y < edges[b + 1]:
                    count[k, b] += 1
                    area[k, b] += math.pi * st.radius[k, i] ** 2
                    vy[k, b] += st.vel[k, i, 1]
    assert np.array_equal(ref[0], count) and count[0, 3] >= 1
    np.testing.assert_allclose(ref[1], area, rtol=1e-14)
    np.testing.assert_allclose(ref[2], vy, rtol=1e-12, atol=1e-300)


def test_state_replace_is_a_shallow_copy_that_refuses_unknown_fields(discharging_state):
    st = discharging_state
    g = np.full(st.k, 0.5)
    new = st.replace(g=g)
    assert new is not st and new.g is g and new.pos is st.pos and st.g is not g
    assert type(new) is type(st) and new.k == st.k
    with pytest.raises(TypeError, match="no field"):
        st.replace(gravity=g)
    with pytest.raises(AttributeError):
        new.g = g  # still frozen


def test_hertz_trajectory_matches_reference(discharging_state):
    """contact_law = "hertz" on both backends: 100 steps from a discharging state agree to
    1e-9 relative, and differ from the durian trajectory (the law is the one applied)."""
    p = _scene(solver="jacobi", integrator="rk4", contact_law="hertz")
    s0 = discharging_state.replace(pairs=None)
    a = make_simulator(p, "numpy").advance(s0, 100)
    b = make_simulator(p, "numba").advance(s0, 100)
    scale = np.max(np.abs(a.pos))
    assert np.max(np.abs(a.pos - b.pos)) <= 1e-9 * scale
    np.testing.assert_array_equal(a.exited, b.exited)
    np.testing.assert_array_equal(a.alive, b.alive)
    durian = make_simulator(_scene(solver="jacobi", integrator="rk4"), "numba").advance(s0, 100)
    assert np.max(np.abs(durian.pos - b.pos)) > 1e-6 * scale
