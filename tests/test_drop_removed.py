"""Discharged droplets leave the arrays (state.drop_removed): same trajectories, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import tiny
from test_protocol import results_equal

from cohesive_hopper import make_simulator, run_trials, trial_seed
from cohesive_hopper.engine import protocol, state
from cohesive_hopper.engine.state import DISCHARGING

SOLVERS = ["exact", "lagged", "jacobi", "none"]


def _flowing(**over):
    """A wide hopper that empties; a short channel (droplets removed 2 R below the exit) brings
    the removals early."""
    base = dict(
        n=12, w_over_d=4.0, g_s=0.04, fill_fraction=0.5, settle_speed=0.05, channel_length=2.0
    )
    if over.get("solver") == "none":
        base["dt"] = 0.3  # the uncoupled model's Euler limit is ~0.4 t0
    return tiny(**{**base, **over})


def _discharging(p, seeds, backend="numpy"):
    """A batch in mid-discharge with droplets removed, and its simulator."""
    sim = make_simulator(p, backend)
    st = sim.init(seeds)
    for _ in range(2000):
        st = sim.update_protocol(sim.advance(st, p.protocol.check_every))
        if (st.phase == DISCHARGING).all() and ((~st.alive).sum(axis=1) >= 3).all():
            return sim, st
    raise AssertionError("scene did not reach a discharge with removals")  # pragma: no cover


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("solver", SOLVERS)
def test_shrunk_arrays_integrate_the_same_droplets_bit_for_bit(solver, backend):
    if backend == "numba":
        pytest.importorskip("numba")
    p = _flowing(solver=solver)
    sim, st = _discharging(p, [trial_seed(4, 1), trial_seed(4, 2)], backend)
    small, gone = state.drop_removed(st)
    left = st.alive.sum(axis=1)
    assert small.n == left.max() < st.n
    for t in range(st.k):
        # the trial's remaining droplets, in their order, then removed ones; the rest is out
        kept = np.flatnonzero(st.alive[t])
        np.testing.assert_array_equal(small.pos[t, : kept.size], st.pos[t, kept])
        assert not small.alive[t, kept.size :].any()
        assert gone[t].size == st.n - small.n
        assert small.exited[t].sum() + gone[t].size == st.exited[t].sum()
        assert np.isin(gone[t], st.exit_time[t][~st.alive[t]]).all()
    a = sim.advance(st, 200)
    b = sim.advance(small, 200)
    for t in range(st.k):
        kept = np.flatnonzero(st.alive[t])
        np.testing.assert_array_equal(a.pos[t, kept], b.pos[t, : kept.size])
        np.testing.assert_array_equal(a.vel[t, kept], b.vel[t, : kept.size])
        np.testing.assert_array_equal(a.exit_time[t, kept], b.exit_time[t, : kept.size])
    np.testing.assert_array_equal(a.time, b.time)
    assert (a.n_exited > st.n_exited).any()  # the window covers more exits


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_whole_trials_are_the_same_with_and_without_dropping(backend, monkeypatch):
    if backend == "numba":
        pytest.importorskip("numba")
    calls = []
    real = protocol.drop_removed

    def counting(st):
        calls.append(st.n)
        return real(st)

    monkeypatch.setattr(protocol, "drop_removed", counting)
    p = _flowing(phi_c=5e-5)
    seeds = [trial_seed(9, i) for i in range(3)]
    kept = run_trials(p, seeds, batch_size=3, backend=backend, drop=False)
    assert not calls
    dropped = run_trials(p, seeds, batch_size=3, backend=backend)
    assert calls  # the arrays shrank
    results_equal(kept, dropped)
    assert any(r.status == "empty" for r in kept)
    for r in dropped:
        assert r.avalanche + r.left == 12 and len(r.exit_times) == r.avalanche
