"""Stability limits: engine measurement against linear theory; blow-up and chatter detection."""

from __future__ import annotations

import numpy as np
import pytest

from cohesive_hopper import NumericalInstabilityError, make_simulator, presets, run_trials
from cohesive_hopper.engine import stability as S
from cohesive_hopper.model.tableaux import get

pytest.importorskip("numba")

COMBOS = [(i, s) for i in ("euler", "heun", "rk4") for s in ("exact", "lagged", "jacobi", "none")]


@pytest.fixture(scope="module")
def packing():
    """A settled cohesive packing of 16 droplets on the closed floor, and its linearisation."""
    p = presets.paper(n=16, w_over_d=3.0, phi_c=1e-4, g_s=0.03).updated(
        {"numerics.dt": 1.0, "solver": "exact"}
    )
    st = S.settle(p, 5, speed=1e-6)
    lin = S.linearise(make_simulator(p, "numpy"), st)
    return p, st, lin


def test_jacobian_spectrum(packing):
    """The exact and uncoupled Jacobians have real, non-positive spectra, and the viscous
    coupling softens the stiffest mode (the coupled limit is the larger)."""
    _, _, lin = packing
    for solver in ("exact", "none"):
        ev = np.linalg.eigvals(lin.jacobian(solver))
        assert np.max(np.abs(ev.imag)) < 1e-6 * np.max(np.abs(ev.real))
        assert ev.real.max() < 1e-6 * np.abs(ev.real).max()
    assert np.abs(lin.eigenvalues("exact")).max() < np.abs(lin.eigenvalues("none")).max()


@pytest.mark.parametrize("integrator,solver", COMBOS)
def test_measured_limit_matches_theory(packing, integrator, solver):
    """The engine's largest stable dt agrees with the linear theory within 10 %."""
    p, st, lin = packing
    th = S.theory_limit(lin, integrator, solver)
    if solver in ("exact", "none"):  # the two forms of the theory agree
        lam = np.abs(lin.eigenvalues(solver)).max()
        assert th == pytest.approx(get(integrator).stability_real / lam, rel=1e-4)
    q = p.updated(integrator=integrator, solver=solver)
    measured = S.measure_limit(q, st, 0.8 * th, 1.25 * th, iters=5)
    assert measured == pytest.approx(th, rel=0.10)


@pytest.mark.parametrize("integrator,solver", COMBOS)
def test_above_limit_raises_below_does_not(packing, integrator, solver):
    """10 % above the limit the packing chatters and the engine stops with an error naming dt
    and the estimated limit; 10 % below it relaxes and no error is raised."""
    p, st, lin = packing
    th = S.theory_limit(lin, integrator, solver)
    q = p.updated(integrator=integrator, solver=solver)
    sim = make_simulator(q, "numba")
    s = st
    for _ in range(8):
        s = sim.advance(s, 50, dt=0.9 * th)
    assert sim.max_speed_in_hopper(s)[0] < 1e-6 * q.gravity.g_s
    s = st
    with pytest.raises(NumericalInstabilityError, match=r"dt = .* t0.*limit") as err:
        for _ in range(20):
            s = sim.advance(s, 50, dt=1.1 * th)
    assert err.value.dt == pytest.approx(1.1 * th)
    assert err.value.limit == pytest.approx(th, rel=0.10)


def test_reference_engine_detects_chatter(packing):
    p, st, lin = packing
    q = p.updated(integrator="rk4", solver="lagged")
    th = S.theory_limit(lin, "rk4", "lagged")
    sim = make_simulator(q, "numpy")
    s = st.replace(pairs=None)
    with pytest.raises(NumericalInstabilityError, match="chatters"):
        for _ in range(10):
            s = sim.advance(s, 50, dt=1.3 * th)


def test_blow_up_raises(packing):
    """Far above the limit the step runs away: a NaN / overflow error, not a silent result."""
    p, st, lin = packing
    sim = make_simulator(p.updated(integrator="euler", solver="none"), "numba")
    with pytest.raises(NumericalInstabilityError, match="dt ="):
        sim.advance(st, 200, dt=50 * S.theory_limit(lin, "euler", "none"))


def test_adaptive_bs32_locks_on_its_limit(packing):
    """BS32 started at 3x the RK4 limit on a settled packing: its error control settles the step
    on the linear stability limit 2.51 / |lambda|_max (within 10 %), where the stiffest mode
    hovers at an amplitude set by the tolerance: the residual speed scales with rtol."""
    p, st, lin = packing
    lim = S.theory_limit(lin, "bs32", "exact")
    speed = {}
    for rtol in (1e-6, 1e-8):
        q = p.updated(integrator="bs32", solver="exact", rtol=rtol)
        sim = make_simulator(q, "numba")
        s = sim.advance(st, 200, dt=3 * S.theory_limit(lin, "rk4", "exact"))
        t_mid = s.time[0]
        s = sim.advance(s, 200)
        mean_step = (s.time[0] - t_mid) / 200
        assert mean_step == pytest.approx(lim, rel=0.10)
        speed[rtol] = sim.max_speed_in_hopper(s)[0]
    assert 50 < speed[1e-6] / speed[1e-8] < 200


def test_whole_trial_above_limit_raises_below_runs():
    """The full protocol from a random placement: above the limit settling never ends (the
    packing chatters) and the run stops with the error; below it the trial completes."""
    p = presets.paper(n=16, w_over_d=3.0, phi_c=1e-4, g_s=0.03).updated(
        {"integrator": "euler", "solver": "none", "protocol.clog_speed": 1e-6}
    )
    with pytest.raises(NumericalInstabilityError, match="chatters"):
        run_trials(p.updated({"numerics.dt": 1.4}), [1], backend="numba")
    (res,) = run_trials(p.updated({"numerics.dt": 0.5}), [1], backend="numba")
    assert res.status in ("empty", "clogged")


def test_fast_preset_steps_below_the_limit(packing):
    """The ``fast`` preset's discharge and settling steps sit below the linear stability limit
    of its integrator and solver on a settled packing, with room for the spread of that limit
    between packings (4.04-4.95 t0 over the paper's parameter points at N = 190)."""
    p, _, lin = packing
    f = presets.fast().numerics
    limit = S.theory_limit(lin, f.integrator, f.solver, sweeps=f.sweeps) / p.t0
    assert f.dt < 0.9 * limit
    assert f.settle_dt < 0.9 * limit


def test_large_packing_raises_at_once_without_estimating_the_limit(monkeypatch):
    """Above diagnostics.LIMIT_MAX_DROPLETS living droplets an instability error is raised at
    once, saying the limit was not estimated: the estimate's dense matrices (O(N^2) memory,
    O(N^3) time) would take hours and tens of gigabytes at 10,000 droplets. At or below the
    bound the estimate is attempted."""
    from cohesive_hopper.engine import diagnostics, linear_stability
    from cohesive_hopper.engine.state import at_rest

    calls = []
    monkeypatch.setattr(linear_stability, "estimate_limit", lambda *a: calls.append(a) or 0.5)
    sim = make_simulator(presets.fast(n=16), "numpy")
    m = diagnostics.LIMIT_MAX_DROPLETS + 1
    pos = np.stack([np.arange(m) * 2.1, np.ones(m)], axis=1)[None]
    st = at_rest(pos, np.ones((1, m)), 0.01, [1])
    with pytest.raises(NumericalInstabilityError, match=f"not estimated \\({m} droplets") as err:
        diagnostics.raise_unstable(sim, "a test", 0.35, st, 0)
    assert np.isnan(err.value.limit) and not calls
    # one droplet removed: within the bound, the estimate is made
    st = st.replace(alive=st.alive.copy())
    st.alive[0, 0] = False
    with pytest.raises(NumericalInstabilityError, match="estimated linear stability limit") as err:
        diagnostics.raise_unstable(sim, "a test", 0.35, st, 0)
    assert err.value.limit == 0.5 and len(calls) == 1
