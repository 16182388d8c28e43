"""The fast presets: model no more than a scene needs, and check it changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets, run_trials, trial_seed
from cohesive_hopper.engine.state import DISCHARGING, DONE

pytest.importorskip("numba")

SCENE = {"n": 30, "w_over_d": 2.0, "phi_c": 1e-4, "g_s": 0.03}


def _run_to_done(sim, state, max_checks=4000):
    every = sim.params.protocol.check_every
    for _ in range(max_checks):
        state = sim.advance(state, every)
        state = sim.update_protocol(state)
        if (state.phase == DONE).all():
            return state
    raise AssertionError("trials did not finish")


def test_early_clogs_never_flow_again():
    """Trials the fast preset declares clogged (every droplet in the hopper slower than
    1e-6 g_s), continued to the paper's criterion (1e-10 g_s) with the same numerics:
    none of them discharges another droplet, and all of them reach the strict criterion."""
    p = presets.fast(**SCENE)
    sim = make_simulator(p, "numba")
    strict = make_simulator(p.updated({"protocol.clog_speed": 1e-10}), "numba")
    state = _run_to_done(sim, sim.init([trial_seed(77, i) for i in range(10)]))
    clogged = np.flatnonzero(state.status == "clogged")
    assert clogged.size >= 2  # the scene clogs about half the time
    cont = state.select(clogged)
    cont = cont.replace(
        phase=np.full(cont.k, DISCHARGING, np.int8), status=np.full(cont.k, "", "<U8")
    )
    before = cont.n_exited.copy()
    cont = _run_to_done(strict, cont)
    assert (cont.status == "clogged").all()
    np.testing.assert_array_equal(cont.n_exited, before)
    assert (strict.max_speed_in_hopper(cont) < 1e-10 * p.gravity.g_s).all()


def test_settle_dt_is_used_only_while_settling():
    """numerics.settle_dt sets the step of the settling phase; discharge uses dt."""
    p = presets.fast(**SCENE)
    sim = make_simulator(p, "numba")
    s = sim.init([1, 2])
    s = sim.open_exit(s, np.array([True, False]))
    s = sim.advance(s, 10)
    np.testing.assert_allclose(s.time, [10 * p.dt, 10 * p.numerics.settle_dt * p.t0])


def test_presets_are_registered_and_validated():
    assert presets.get("fast").numerics.integrator == "euler"
    # rl is what the Gymnasium environment steps by default
    envs = pytest.importorskip("cohesive_hopper_envs")
    assert presets.get("rl") == envs.default_params()
    assert presets.get("paper").numerics.dt == 0.1
    with pytest.raises(ValueError, match="settle_dt"):
        presets.fast(settle_dt=-1.0)


def test_fast_preset_runs_whole_trials():
    res = run_trials(presets.fast(**SCENE), [trial_seed(5, i) for i in range(3)], backend="numba")
    assert all(r.status in ("empty", "clogged") for r in res)
