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
