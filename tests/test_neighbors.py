"""Cell-list pair lists equal an O(N^2) brute force, during motion and after droplets leave."""

from __future__ import annotations

import numpy as np
from conftest import tiny

from cohesive_hopper import Simulator
from cohesive_hopper.engine import neighbors


def same_pairs(pos, alive, cutoff):
    a = neighbors.cell_list_pairs(pos, alive, cutoff)
    b = neighbors.brute_force_pairs(pos, alive, cutoff)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    return len(a[0])


def test_random_configurations():
    rng = np.random.default_rng(3)
    for k, n, cut in [(1, 50, 2.5), (4, 80, 2.5), (3, 30, 7.0), (2, 200, 1.0)]:
        pos = rng.uniform(-10, 10, size=(k, n, 2))
        alive = rng.random((k, n)) > 0.2
        assert same_pairs(pos, alive, cut) > 0


def test_pairs_never_mix_trials():
    pos = np.zeros((3, 5, 2))  # all droplets of all trials on one point
    i, j = neighbors.cell_list_pairs(pos, np.ones((3, 5), bool), 1.0)
    assert len(i) == 3 * 10
    assert np.all(i // 5 == j // 5)


def test_pairs_during_motion_and_after_exits():
    p = tiny(n=20, w_over_d=2.5, g_s=0.04, channel_length=3.0)
    sim = Simulator(p)
    st = sim.init([1, 2])
    cutoff = sim.range + sim.skin
    for _ in range(6):
        st = sim.advance(st, 150)
        st = sim.update_protocol(st)
        same_pairs(st.pos, st.alive, cutoff)
        # the engine's own (possibly older) list covers every pair within the interaction range
        bi, bj = neighbors.brute_force_pairs(st.pos, st.alive, sim.range)
        have = set(zip(st.pairs.i.tolist(), st.pairs.j.tolist(), strict=True))
        assert set(zip(bi.tolist(), bj.tolist(), strict=True)) <= have
    st = sim.open_exit(st, np.ones(2, bool))
    for _ in range(40):
        st = sim.advance(st, 100)
        if (~st.alive).sum() >= 3:
            break
    assert (~st.alive).sum() >= 3, "droplets should have left the hopper"
    same_pairs(st.pos, st.alive, cutoff)
    dead = np.flatnonzero(~st.alive.reshape(-1))
    assert not np.isin(st.pairs.i, dead).any() and not np.isin(st.pairs.j, dead).any()
