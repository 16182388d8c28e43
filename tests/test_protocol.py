"""The trial protocol: emptying, clogs, bookkeeping of exits, batch independence, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import tiny

from cohesive_hopper import NumericalInstabilityError, Simulator, run_trials, trial_seed
from cohesive_hopper.engine.state import DONE


def test_wide_cohesionless_hopper_empties():
    p = tiny(n=12, w_over_d=4.0, phi_c=0.0, g_s=0.04, fill_fraction=0.5)
    res = run_trials(p, [trial_seed(1, i) for i in range(3)], batch_size=3)
    for r in res:
        assert r.status == "empty" and not r.clogged
        assert r.avalanche == 12 and r.left == 0
        assert len(r.exit_times) == 12
        assert np.all(np.diff(r.exit_times) >= 0) and r.exit_times[0] >= 0
        assert r.settle_steps > 0 and r.discharge_steps > 0
        assert r.discharge_time == pytest.approx(r.discharge_steps * p.dt)


def test_constructed_arch_is_a_clog():
    # two droplets wedged in the V of a w = 1.5 d opening, one more resting on them
    p = tiny(n=3, w_over_d=1.5, phi_c=0.0, g_s=0.02, polydispersity=0.0, solver="exact")
    sim = Simulator(p)
    st = sim.init([0])
    w2 = p.opening / 2
    y = np.sqrt(2.0) * 1.0 - (w2 - 0.98)  # on the 45 degree walls: (x + w/2 + y)/sqrt2 = R
    pos = np.array([[[-0.98, y], [0.98, y], [0.0, y + 1.8]]])
    st = sim.open_exit(st.replace(pos=pos), np.array([True]))
    for _ in range(4000):
        st = sim.advance(st, p.protocol.check_every)
        st = sim.update_protocol(st)
        if st.phase[0] == DONE:
            break
    r = sim.result(st, 0)
    assert r.status == "clogged"
    assert r.avalanche == 0 and r.left == 3
    assert np.all(st.pos[0, :, 1] > 0)


def test_narrow_opening_with_cohesion_clogs_and_counts_are_consistent():
    p = tiny(
        n=14,
        w_over_d=1.4,
        phi_c=2e-4,
        g_s=0.01,
        fill_fraction=0.5,
        settle_speed=0.05,
        clog_speed=1e-6,
    )
    sim = Simulator(p)
    st = sim.init([trial_seed(7, i) for i in range(3)])
    seen_time = np.full(st.exit_time.shape, np.nan)
    while (st.phase != DONE).any():
        st = sim.advance(st, p.protocol.check_every)
        st = sim.update_protocol(st)
        # an exit, once recorded, is never changed or undone
        was = ~np.isnan(seen_time)
        assert st.exited[was].all()
        np.testing.assert_array_equal(st.exit_time[was], seen_time[was])
        seen_time = np.where(st.exited, st.exit_time, np.nan)
        assert (st.exited == ~np.isnan(st.exit_time)).all()
        # removed droplets were discharged first
        assert st.exited[~st.alive].all()
    for t in range(3):
        r = sim.result(st, t)
        assert r.avalanche + r.left == 14
        assert len(r.exit_times) == r.avalanche
    assert any(sim.result(st, t).clogged for t in range(3))


def results_equal(a, b):
    for x, y in zip(a, b, strict=True):
        dx, dy = dataclasses.asdict(x), dataclasses.asdict(y)
        for key in dx:
            if key == "wall_time":
                continue
            if key == "exit_times":
                np.testing.assert_array_equal(dx[key], dy[key])
            else:
                assert dx[key] == dy[key], key


def test_batch_equals_one_by_one_bit_for_bit():
    # whole trials (settle, open, discharge, leave the batch, drop removed droplets): looser
    # settle and clog criteria and explicit Euler at 2 t0 keep it short; the same for both runs
    p = tiny(
        integrator="euler",
        dt=2.0,
        n=12,
        w_over_d=2.0,
        phi_c=1.5e-4,
        g_s=0.02,
        fill_fraction=0.5,
        clog_speed=1e-5,
        settle_speed=0.05,
    )
    seeds = [trial_seed(3, i) for i in range(3)]
    together = run_trials(p, seeds, batch_size=3)
    alone = run_trials(p, seeds, batch_size=1)
    results_equal(together, alone)
    assert len({r.settle_steps for r in together}) > 1  # trials left the batch at different times


@pytest.mark.parametrize("solver", ["exact", "lagged", "jacobi", "none"])
def test_batched_stepping_is_bitwise_for_every_solver(solver):
    p = tiny(n=20, phi_c=1e-4, solver=solver, fill_fraction=0.5)
    sim = Simulator(p)
    seeds = [11, 12, 13]
    both = sim.advance(sim.init(seeds), 300)
    for t, s in enumerate(seeds):
        one = Simulator(p).advance(Simulator(p).init([s]), 300)
        np.testing.assert_array_equal(both.pos[t], one.pos[0])
        np.testing.assert_array_equal(both.vel[t], one.vel[0])


def test_same_seed_same_result_and_different_seeds_differ():
    p = tiny(n=10, w_over_d=3.0, fill_fraction=0.5, g_s=0.04, settle_speed=0.05)
    a = run_trials(p, [5, 6], batch_size=2)
    b = run_trials(p, [5, 6], batch_size=2)
    results_equal(a, b)
    assert not np.array_equal(a[0].exit_times, a[1].exit_times)


def test_timeout_is_reported():
    # past the first check (50 steps of 0.2 = 10), far before the pile can settle
    p = tiny(n=10, max_time=12.0)
    (r,) = run_trials(p, [1])
    assert r.status == "timeout" and not r.clogged


def test_instability_raises_instead_of_garbage():
    p = tiny(n=20, dt=40.0, fill_fraction=0.5, g_s=0.04)
    sim = Simulator(p)
    st = sim.init([2])
    with pytest.raises(NumericalInstabilityError, match="dt"):
        for _ in range(50):
            st = sim.advance(st, 20)


def test_bad_run_arguments():
    p = tiny()
    with pytest.raises(ValueError, match="batch_size"):
        run_trials(p, [1], batch_size=0)
    with pytest.raises(ValueError, match="seeds"):
        Simulator(p).init([])
    with pytest.raises(ValueError, match="backend"):
        run_trials(p, [1], backend="gpu")


def test_adaptive_integrator_is_refused_by_the_protocol_before_any_work():
    """bs32's error control locks onto the stability limit near rest, where a residual speed of
    ~260 rtol g_s remains: unless that is below the clog threshold a clog could never be
    declared, so the runner refuses it, naming rtol, its bound and the other integrators."""
    from cohesive_hopper.engine.protocol import BS32_RESIDUAL, check_runnable

    p = tiny(integrator="bs32")
    bound = p.protocol.clog_speed / BS32_RESIDUAL
    with pytest.raises(ValueError, match=r"numerics.rtol must be < protocol.clog_speed / 260") as e:
        run_trials(p, [1, 2])
    assert f"{bound:.3g}" in str(e.value) and "euler, heun, rk4" in str(e.value)
    # a tolerance tight enough for the clog threshold is accepted (the atlas runs such trials)
    check_runnable(p.updated(rtol=0.5e-6 / BS32_RESIDUAL, clog_speed=1e-6))
    with pytest.raises(ValueError, match="numerics.rtol"):
        check_runnable(p.updated(rtol=1.01e-6 / BS32_RESIDUAL, clog_speed=1e-6))
    # the integrator itself still steps (stability studies, trajectories)
    sim = Simulator(p)
    st = sim.advance(sim.init([1]), 30)
    assert np.isfinite(st.pos).all()
