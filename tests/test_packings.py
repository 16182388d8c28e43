"""Settled packings made once and drawn by seed."""

from __future__ import annotations

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.engine import protocol
from cohesive_hopper.engine.packings import PackingPool, _index, mirrored, settle
from cohesive_hopper.engine.state import DISCHARGING


def _sim():
    p = presets.rl(n=10).updated({"integrator": "euler", "numerics.dt": 2.0})
    return make_simulator(p, "numpy")


def test_settle_brings_every_trial_to_rest_and_opens_it():
    sim = _sim()
    st = settle(sim, [3, 4, 5], g=0.04, max_time=5000.0)
    assert list(st.seed) == [3, 4, 5]
    assert (st.phase == DISCHARGING).all() and not st.floor.any()
    v = protocol.max_speed_in_hopper(st)
    assert (v < sim.params.protocol.settle_speed * 0.04).all()


def test_pool_draws_are_a_function_of_the_seed_and_cached_on_disk(tmp_path, monkeypatch):
    sim = _sim()
    a = PackingPool(sim, g=0.04, max_time=5000.0, size=4, block=2, cache_dir=tmp_path)
    first = a.draw([11, 12, 13])
    assert len(list(tmp_path.iterdir())) >= 1  # blocks written
    b = PackingPool(sim, g=0.04, max_time=5000.0, size=4, block=2, cache_dir=tmp_path)

    def no_settling(*a, **k):
        raise AssertionError("the packings should come from disk")

    monkeypatch.setattr("cohesive_hopper.engine.packings.settle", no_settling)
    again = b.draw([13, 11, 12])  # other order, other pool object, from disk
    for s, t in ((0, 1), (1, 2), (2, 0)):
        np.testing.assert_array_equal(first.pos[s], again.pos[t])
    assert list(again.seed) == [13, 11, 12]
    # the index map is fixed and uses the whole pool, mirrors half of the seeds
    idx = [_index(s, 4) for s in range(400)]
    assert {i for i, _ in idx} == {0, 1, 2, 3}
    assert 150 < sum(m for _, m in idx) < 250


def test_a_mirrored_packing_is_at_rest_too():
    sim = _sim()
    st = settle(sim, [7], g=0.04, max_time=5000.0)
    m = mirrored(st)
    np.testing.assert_array_equal(m.pos[..., 0], -st.pos[..., 0])
    after = sim.advance(m.replace(floor=np.ones(1, bool)), 20)
    assert float(protocol.max_speed_in_hopper(after)[0]) < 0.01 * 0.04 * 2


def test_pool_rejects_bad_sizes():
    with pytest.raises(ValueError, match="size"):
        PackingPool(_sim(), g=0.04, max_time=100.0, size=0)
    with pytest.raises(TypeError, match="seed"):
        PackingPool(_sim(), g=0.04, max_time=100.0, size=2).draw([1.5])


def test_pool_roots_give_other_packings_and_other_cache_files(tmp_path):
    from cohesive_hopper.engine.packings import POOL_ROOT, TEST_POOL_ROOT, start_index
    from cohesive_hopper.engine.runner import trial_seed

    sim = _sim()
    train = PackingPool(sim, g=0.04, max_time=200.0, size=2, cache_dir=tmp_path)
    test = PackingPool(sim, g=0.04, max_time=200.0, size=2, cache_dir=tmp_path, root=TEST_POOL_ROOT)
    assert train.root == POOL_ROOT and train.key != test.key
    assert train.packing(1).seed.tolist() == [trial_seed(POOL_ROOT, 1)]
    assert test.packing(1).seed.tolist() == [trial_seed(TEST_POOL_ROOT, 1)]
    assert not np.array_equal(train.packing(1).pos, test.packing(1).pos)
    assert len(list(tmp_path.iterdir())) == 2  # one block file per root
    # a file whose packings were placed from other seeds is ignored (and replaced)
    path = test._path(0)
    path.unlink()
    train._path(0).rename(path)
    again = PackingPool(
        sim, g=0.04, max_time=200.0, size=2, cache_dir=tmp_path, root=TEST_POOL_ROOT
    )
    np.testing.assert_array_equal(again.packing(1).pos, test.packing(1).pos)
    # starts: packing j // 2, mirrored if j is odd; draw(seed) is start start_index(seed)
    assert train.n_starts == 4
    np.testing.assert_array_equal(train.start(3).pos, mirrored(train.packing(1)).pos)
    drawn = train.draw([5, 6])
    want = train.starts([start_index(5, 2), start_index(6, 2)], [5, 6])
    np.testing.assert_array_equal(drawn.pos, want.pos)
    assert drawn.seed.tolist() == [5, 6]
    with pytest.raises(ValueError, match="start"):
        train.start(4)
