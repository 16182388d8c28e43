"""Integrators: order by refinement, stability limits from the tableaux, adaptive step control."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.engine import integrators
from cohesive_hopper.model import tableaux

NOMINAL = {"euler": 1, "heun": 2, "rk4": 4, "bs32": 3, "ssprk3": 3}


def _cluster(solver: str):
    """Three overlapping droplets far from the walls, pushing apart (a smooth field: all pairs
    stay in contact and viscously coupled over the horizon)."""
    p = presets.paper(n=3, w_over_d=3.0, phi_c=1e-4, g_s=0.03).updated(
        {"solver": solver, "cg_tol": 1e-14, "polydispersity": 0.0}
    )
    sim = make_simulator(p, "numpy")
    s = sim.init([1])
    pos = np.array([[[-0.8, 20.0], [0.8, 20.0], [0.1, 21.3]]])
    return sim, s.replace(pos=pos)


def _fixed(sim, s, name: str, h: float, T: float) -> np.ndarray:
    """Positions after time T with fixed steps h of the method ``name`` (no error control)."""
    tab = tableaux.get(name)
    x = s.pos
    v = s.vel
    pairs = sim.pair_list(s)
    steps = round(T / h)
    hv = np.full(1, h)

    def field(xx, vg):
        return sim.velocity(xx, vg, s, pairs)

    for _ in range(steps):
        x, v = integrators.rk_step(x, v, hv, field, tab)
    return x


@pytest.mark.parametrize("solver", ["exact", "none"])
@pytest.mark.parametrize("name", list(tableaux.REGISTRY))
def test_order_by_refinement(name, solver):
    """Global error at T = 1 t0 against a tiny-step RK4 solution falls as h^p."""
    sim, s = _cluster(solver)
    T = 0.1
    ref = _fixed(sim, s, "rk4", T / 512, T)
    hs = [T / 8, T / 16, T / 32] if name != "euler" else [T / 32, T / 64, T / 128]
    err = [np.max(np.abs(_fixed(sim, s, name, h, T) - ref)) for h in hs]
    orders = [math.log2(err[i] / err[i + 1]) for i in range(len(hs) - 1)]
    assert abs(orders[-1] - NOMINAL[name]) < 0.25, (err, orders)
    assert tableaux.get(name).order == NOMINAL[name]


@pytest.mark.parametrize("name", list(tableaux.REGISTRY))
def test_documented_stability_limit(name):
    """The documented real-axis limit is where |R(-x)| = 1 for the tableau's polynomial."""
    tab = tableaux.get(name)
    x = brentq(lambda z: abs(complex(tab.amplification(-z))) - 1.0, 0.5, 4.0, xtol=1e-13)
    assert x == pytest.approx(tab.stability_real, rel=1e-9)
    # and R is the Taylor polynomial of exp up to the order
    z = 1e-2
    assert abs(complex(tab.amplification(z)) - math.exp(z)) < 10 * z ** (tab.order + 1)


def test_adaptive_step_follows_tolerance():
    """BS32: the local error per step is O(h^3), so h ~ rtol^(1/3): a 1000x tighter tolerance
    takes ~10x more steps, and the error over the horizon falls with the tolerance."""
    T = 0.1
    out = {}
    for rtol in (1e-5, 1e-8):
        sim, s = _cluster("exact")
        sim2 = make_simulator(sim.params.updated(integrator="bs32", rtol=rtol), "numpy")
        ref = _fixed(sim, s, "rk4", T / 512, T)
        st = s
        n = 0
        while st.time[0] < T * (1 - 1e-12):
            h_next = st.step_size[0] if st.step_size is not None else sim2.dt
            if st.time[0] + h_next > T:  # land on T exactly
                st = st.replace(step_size=np.array([T - st.time[0]]))
            st = sim2.advance(st, 1)
            n += 1
        out[rtol] = (n, np.max(np.abs(st.pos - ref)))
    (n1, e1), (n2, e2) = out[1e-5], out[1e-8]
    assert 6 < n2 / n1 < 16, out
    assert e2 < e1 / 100, out
    assert e1 < 1e-5 * 10, out


def test_each_tableau_has_its_method_object():
    """A method is its tableau as class data: one class per tableau of the registry, found by
    name; any other tableau gets a class made for it (a new method is one tableau)."""
    assert set(integrators.METHODS) == set(tableaux.REGISTRY)
    for name, cls in integrators.METHODS.items():
        m = integrators.make_integrator(name, atol=1e-6)
        assert type(m) is cls and m.tableau is tableaux.REGISTRY[name] and m.name == name
        assert m.method.adaptive == m.adaptive and m.method.atol == 1e-6
        np.testing.assert_array_equal(m.method.a, tableaux.REGISTRY[name].a_matrix)
    ralston = tableaux.Tableau("ralston", 2, ((), (2 / 3,)), (0.25, 0.75), 2.0)
    m = integrators.make_integrator(ralston)
    assert isinstance(m, integrators.RungeKutta) and m.tableau is ralston and m.order == 2


def test_step_control_by_hand():
    """h_next = h clip(0.9 err^(-1/3), 0.2, 5); accepted for a finite err <= 1 and h > 0."""
    ctl = (0.9, 1 / 3, 0.2, 5.0)
    ok, h = integrators.step_control(0.125, 2.0, *ctl)
    assert ok and h == 2.0 * (0.9 * 0.125 ** (-1 / 3))  # 0.9 * 2 = 1.8, within the clip
    assert integrators.step_control(0.0, 2.0, *ctl) == (True, 10.0)  # no error: grow by 5
    ok, h = integrators.step_control(1e6, 2.0, *ctl)
    assert not ok and h == 0.4  # shrink by at most 5
    for bad in (np.inf, np.nan):
        ok, h = integrators.step_control(np.float64(bad), 2.0, *ctl)
        assert not ok and h == 0.4
    ok, h = integrators.step_control(0.5, 0.0, *ctl)
    assert not ok and h == 0.0  # a trial that does not move proposes nothing


def _linear_field(x, vg):
    return -x * np.array([1.0, 3.0])  # dx/dt = -lambda x, lambda = 1 (x) and 3 (y)


def test_fixed_step_is_the_tableau_and_counts_its_evaluations():
    """RK4 on dx/dt = -lambda x takes x -> R(-h lambda) x with R the tableau's amplification
    factor; the counters count every stage of every moving trial."""
    m = integrators.make_integrator("rk4")
    x = np.full((2, 3, 2), 1.0)
    h = np.array([0.1, 0.0])
    x1, v1, used, nxt = m.step(x, np.zeros_like(x), h, _linear_field)
    R = [complex(m.tableau.amplification(-0.1 * lam)).real for lam in (1.0, 3.0)]
    np.testing.assert_allclose(x1[0], np.tile(R, (3, 1)), rtol=1e-14)
    np.testing.assert_array_equal(x1[1], x[1])  # h = 0: the trial stays
    np.testing.assert_array_equal(used, h) and np.testing.assert_array_equal(nxt, h)
    assert (m.nfev, m.n_accepted, m.n_rejected) == (4, 1, 0)
    # the functional form takes the same step, bit for bit
    y, w = integrators.rk_step(x, np.zeros_like(x), h, _linear_field, m.tableau)
    np.testing.assert_array_equal(y, x1)
    np.testing.assert_array_equal(w, v1)


def test_adaptive_step_rejects_and_keeps_the_warm_start():
    """BS32 with a tolerance far below the step's error rejects the step: the trial stays, its
    warm start is kept, its next step shrinks by min_factor; a loose one accepts and grows."""
    x = np.full((1, 2, 2), 1.0)
    v0 = np.full_like(x, 7.0)
    tight = integrators.make_integrator("bs32", atol=1e-12)
    x1, v1, used, nxt = tight.step(x, v0, np.array([0.5]), _linear_field)
    np.testing.assert_array_equal(x1, x) and np.testing.assert_array_equal(v1, v0)
    assert used[0] == 0.0 and nxt[0] == pytest.approx(0.5 * 0.2)
    assert (tight.n_accepted, tight.n_rejected, tight.nfev) == (0, 1, 4)
    loose = integrators.make_integrator("bs32", atol=1.0)
    x1, v1, used, nxt = loose.step(x, v0, np.array([0.01]), _linear_field)
    assert used[0] == 0.01 and nxt[0] > 0.01 and (x1 < x).all()
    assert (loose.n_accepted, loose.n_rejected) == (1, 0)
