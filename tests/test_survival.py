"""Clog hazard and avalanche statistics on synthetic trials of known hazard."""

from __future__ import annotations

import numpy as np
import pytest

from cohesive_hopper.analysis import (
    avalanches,
    fit_geometric,
    fit_gompertz,
    geometric_gof,
    kaplan_meier,
    life_table,
    nelson_aalen,
    simulate_avalanches,
)

N = 190


def _gompertz(alpha: float, beta: float, n: int = N) -> np.ndarray:
    x = np.arange(n) / n
    return -np.expm1(-np.exp(alpha + beta * x))


def test_at_risk_and_exposures_by_hand():
    # three trials, N = 4: clog after 0 and 2 droplets, one emptied
    av = avalanches(np.array([0, 2, 4]), np.array([True, True, False]), 4)
    assert av.exposure.tolist() == [1, 3, 4]
    R, d = av.at_risk()
    assert R.tolist() == [3, 2, 2, 1]
    assert d.tolist() == [1, 0, 1, 0]
    geo = fit_geometric(av)
    assert geo.h == pytest.approx(2 / 8)
    assert geo.pc == pytest.approx(1 - 0.75**4)


@pytest.mark.parametrize(
    "s, clogged, match",
    [
        ([190], [True], "0 <= s < n"),
        ([100], [False], "emptied"),
        ([1.5], [True], "whole numbers"),
        ([], [], "same non-zero length"),
    ],
)
def test_bad_avalanches_are_refused(s, clogged, match):
    with pytest.raises(ValueError, match=match):
        avalanches(np.array(s), np.array(clogged, bool), N)


def test_geometric_fit_recovers_a_constant_hazard():
    h = 0.006
    av = simulate_avalanches(np.full(N, h), 4000, np.random.default_rng(1))
    geo = fit_geometric(av)
    assert abs(geo.h - h) < 3 * geo.h_err
    assert geo.pc == pytest.approx(1 - (1 - h) ** N, abs=0.02)
    # the Fisher error matches the spread of the estimate over repeated samples
    hs = [
        fit_geometric(simulate_avalanches(np.full(N, h), 400, np.random.default_rng(s))).h
        for s in range(60)
    ]
    err = fit_geometric(simulate_avalanches(np.full(N, h), 400, np.random.default_rng(99))).h_err
    assert np.std(hs, ddof=1) == pytest.approx(err, rel=0.3)


def test_life_table_and_nelson_aalen_cover_the_true_hazard():
    h = 0.01
    av = simulate_avalanches(np.full(N, h), 3000, np.random.default_rng(2))
    lt = life_table(av, width=19)
    assert lt.lo[0] == 1 and lt.hi[-1] == N
    inside = (lt.hazard_lo <= h) & (h <= lt.hazard_hi)
    assert inside.mean() >= 0.8  # 95 % intervals, 10 bins
    assert lt.left_mid[0] == pytest.approx(N - lt.discharged_mid[0])
    na = nelson_aalen(av)
    for k in (20, 60, 120):
        i = int(np.flatnonzero(na.k == k)[0])
        true_H = k * h  # sum of d/R estimates sum h, not -log(1 - h)
        assert na.lo[i] <= true_H <= na.hi[i]
    km = kaplan_meier(av)
    i = int(np.flatnonzero(km.k == 100)[0])
    assert km.lo[i] <= (1 - h) ** 100 <= km.hi[i]
    # S(N) is one minus the clog fraction
    assert km.value[-1] == pytest.approx(1 - av.clogged.mean(), abs=1e-12)


def test_constant_hazard_passes_the_geometric_test():
    for seed in (3, 4, 5):
        av = simulate_avalanches(np.full(N, 0.005), 600, np.random.default_rng(seed))
        t = geometric_gof(av, n_boot=299, seed=seed)
        assert t.chi2_p > 0.01
        assert t.ks_p > 0.01
        assert t.dof == len(t.cells) - 2
        assert sum(c[2] for c in t.cells) == 600
        g = fit_gompertz(av)
        assert abs(g.beta) < 3 * g.beta_err


def test_chi_square_is_calibrated_under_the_null():
    # with the fitted parameter taken into account the test rejects ~5 % of true nulls
    rng = np.random.default_rng(6)
    p = [
        geometric_gof(simulate_avalanches(np.full(N, 0.008), 200, rng), n_boot=0).chi2_p
        for _ in range(300)
    ]
    rate = np.mean(np.array(p) < 0.05)
    assert 0.02 <= rate <= 0.09


def test_ks_bootstrap_is_calibrated_under_the_null():
    # the bootstrap refits h on every resample, so the p value is uniform under the null
    rng = np.random.default_rng(7)
    p = [
        geometric_gof(simulate_avalanches(np.full(N, 0.008), 150, rng), n_boot=99, seed=i).ks_p
        for i in range(300)
    ]
    rate = np.mean(np.array(p) < 0.1)
    assert 0.055 <= rate <= 0.15  # +-2.7 binomial standard deviations around 0.1


def test_rising_gompertz_hazard_is_rejected_and_recovered():
    # the hazard rises ~e^2.5 ~ 12x from a full to an empty hopper, same mean clog fraction
    alpha, beta = -6.8, 2.5
    av = simulate_avalanches(_gompertz(alpha, beta), 3000, np.random.default_rng(8))
    t = geometric_gof(av, n_boot=199, seed=8)
    assert t.chi2_p < 1e-4
    assert t.ks_p <= 0.01
    g = fit_gompertz(av)
    assert g.p_value < 1e-6
    assert abs(g.beta - beta) < 3 * g.beta_err
    assert abs(g.alpha - alpha) < 3 * g.alpha_err
    assert g.hazard(np.array([0.0]))[0] == pytest.approx(_gompertz(alpha, beta)[0], rel=0.2)


def test_missing_lifelines_gives_an_install_hint(monkeypatch):
    import builtins

    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "lifelines":
            raise ImportError("no lifelines")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    av = avalanches(np.array([3, N]), np.array([True, False]), N)
    with pytest.raises(ImportError, match=r"cohesive-hopper\[survival\]"):
        nelson_aalen(av)
