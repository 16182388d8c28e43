"""Paired statistics: against hand computations, scipy, and simulated synthetic Bernoulli pairs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from cohesive_hopper.analysis import (
    detectable_difference_independent,
    detectable_difference_paired,
    detectable_mean_difference,
    independent_difference,
    observed_order,
    paired_binary,
    paired_real,
    wilson,
)


def _table(n11: int, n10: int, n01: int, n00: int) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1] * n11 + [1] * n10 + [0] * n01 + [0] * n00)
    b = np.array([1] * n11 + [0] * n10 + [1] * n01 + [0] * n00)
    return a, b


def test_paired_binary_against_hand_computation():
    # z_{0.975} = 1.959963984540054 (tables)
    # 100 pairs: 40 both clog, 5 only a, 15 only b, 40 neither
    a, b = _table(40, 5, 15, 40)
    r = paired_binary(a, b, level=0.95)
    assert (r.n, r.n01, r.n10) == (100, 15, 5)
    d = 0.10
    se = math.sqrt((0.20 - d * d) / 100)  # Agresti Eq. 11.2: sqrt((0.2 - 0.01) / 100)
    assert r.difference.value == pytest.approx(d)
    assert r.difference.lo == pytest.approx(d - 1.959963984540054 * se, rel=1e-9)
    assert r.difference.hi == pytest.approx(d + 1.959963984540054 * se, rel=1e-9)
    # exact McNemar: 2 P(X <= 5), X ~ Binomial(20, 1/2), summed by hand
    p_hand = 2 * sum(math.comb(20, k) for k in range(6)) / 2**20
    assert r.p_value == pytest.approx(p_hand, rel=1e-12)
    assert r.discordant.value == pytest.approx(0.20)


def test_paired_binary_no_discordance_and_validation():
    a, b = _table(30, 0, 0, 20)
    r = paired_binary(a, b)
    assert r.p_value == 1.0 and r.difference.value == 0.0 and r.difference.lo == 0.0
    with pytest.raises(ValueError, match="0/1"):
        paired_binary([0, 2], [0, 1])
    with pytest.raises(ValueError, match="same number"):
        paired_binary([0, 1, 1], [0, 1])
    with pytest.raises(ValueError, match="level"):
        paired_binary(a, b, level=1.5)


def test_wilson_against_scipy():
    for k, n in ((0, 20), (7, 20), (20, 20), (33, 160)):
        w = wilson(k, n, 0.95)
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        assert (w.lo, w.hi) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_paired_real_against_scipy_t_test():
    rng = np.random.default_rng(3)
    a = rng.normal(20.0, 5.0, 60)
    b = a + rng.normal(0.5, 1.0, 60)
    r = paired_real(a, b, level=0.9)
    ci = stats.ttest_rel(b, a).confidence_interval(0.9)
    assert (r.difference.lo, r.difference.hi) == pytest.approx((ci.low, ci.high), rel=1e-10)
    assert r.abs_difference.value == pytest.approx(np.mean(np.abs(b - a)))
    assert r.correlation == pytest.approx(np.corrcoef(a, b)[0, 1])


def test_detectable_differences_analytic():
    z = stats.norm.ppf(0.975) + stats.norm.ppf(0.8)
    assert detectable_difference_paired(100, 0.1) == pytest.approx(z * math.sqrt(0.001))
    assert detectable_difference_independent(200, 0.5) == pytest.approx(z * 0.05)
    # independent outcomes on the same seeds: discordance 2 p (1 - p), the designs coincide
    p = 0.3
    assert detectable_difference_paired(80, 2 * p * (1 - p)) == pytest.approx(
        detectable_difference_independent(80, p)
    )
    assert detectable_mean_difference(25, 2.0) == pytest.approx(z * 0.4)
    with pytest.raises(ValueError, match="discordant"):
        detectable_difference_paired(10, 1.5)


def _bernoulli_pairs(rng, reps, n, pa, d, psi):
    """reps x n synthetic pairs: P(a=1) = pa, P(b=1) = pa + d, discordant fraction psi."""
    p01 = (psi + d) / 2  # a = 0, b = 1
    p10 = (psi - d) / 2
    p11 = pa - p10
    u = rng.random((reps, n))
    a = u < p11 + p10
    b = (u < p11) | ((u >= p11 + p10) & (u < p11 + p10 + p01))
    return a, b


@pytest.mark.parametrize("psi", [0.08, 0.2])
def test_detectable_difference_paired_has_its_power(psi):
    # at the detectable difference, McNemar's test (normal form) rejects in ~80 % of samples
    rng = np.random.default_rng(11)
    n, reps = 400, 4000
    d = detectable_difference_paired(n, psi)
    a, b = _bernoulli_pairs(rng, reps, n, 0.4, d, psi)
    n01 = np.sum(~a & b, axis=1)
    n10 = np.sum(a & ~b, axis=1)
    z = (n01 - n10) / np.sqrt(np.maximum(n01 + n10, 1))
    power = np.mean(np.abs(z) > stats.norm.ppf(0.975))
    assert abs(power - 0.8) < 0.04  # 4000 replicates: MC error 0.006; approximation ~0.02


def test_detectable_difference_independent_has_its_power():
    rng = np.random.default_rng(12)
    n, reps, p = 300, 4000, 0.5
    d = detectable_difference_independent(n, p)
    ka = rng.binomial(n, p - d / 2, reps)
    kb = rng.binomial(n, p + d / 2, reps)
    pool = (ka + kb) / (2 * n)
    z = (kb - ka) / n / np.sqrt(pool * (1 - pool) * 2 / n)
    power = np.mean(np.abs(z) > stats.norm.ppf(0.975))
    assert abs(power - 0.8) < 0.03


def test_observed_order_recovers_power_law():
    h = np.array([0.4, 0.1, 0.2, 0.05])
    for p in (1.0, 2.0, 3.0, 4.0):
        f = observed_order(h, 3.0 * h**p)
        assert f.order == pytest.approx(p, rel=1e-12)
        assert f.constant == pytest.approx(3.0, rel=1e-10)
        assert np.allclose(f.local, p)
    # noisy: slope within its stated standard error band of the truth
    rng = np.random.default_rng(0)
    hh = np.geomspace(0.01, 1, 8)
    f = observed_order(hh, hh**2 * np.exp(rng.normal(0, 0.05, hh.size)))
    assert abs(f.order - 2.0) < 4 * f.stderr
    with pytest.raises(ValueError, match="distinct"):
        observed_order([0.1, 0.1], [1.0, 2.0])


def test_independent_difference_matches_newcombes_published_intervals():
    """Newcombe, Stat. Med. 17, 873 (1998), Table II, method 10 (hybrid score), 95 %:
    56/70 - 48/80 gives 0.0524 to 0.3339, 9/10 - 3/10 gives 0.1705 to 0.8090."""
    a = independent_difference(48, 80, 56, 70)
    assert a.value == pytest.approx(0.2)
    assert (round(a.lo, 4), round(a.hi, 4)) == (0.0524, 0.3339)
    b = independent_difference(3, 10, 9, 10)
    assert (round(b.lo, 4), round(b.hi, 4)) == (0.1705, 0.8090)
    assert b.n == 20 and b.level == 0.95
    # the interval of the reversed difference is the mirror image
    c = independent_difference(9, 10, 3, 10)
    assert (c.lo, c.hi) == pytest.approx((-b.hi, -b.lo))
    with pytest.raises(ValueError, match="k"):
        independent_difference(11, 10, 3, 10)
