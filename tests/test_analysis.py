"""Fits of the paper's laws recover known parameters with correct uncertainty coverage.

Synthetic data are drawn from each law with a fixed generator; over R replicates the fraction of
fits whose 1-sigma interval holds the true value must match 68.27 % within a binomial tolerance
(3.5 standard deviations of a binomial proportion over R replicates).
"""

import math

import numpy as np
import pytest

from cohesive_hopper import presets
from cohesive_hopper.analysis import (
    FitError,
    binomial_stderr,
    experiment_delta,
    fit_cohesion_constant,
    fit_line_origin,
    fit_master_pc,
    fit_master_s,
    fit_sigmoid,
    master_pc,
    master_s,
    mean_sem,
    poisson_error,
    sigmoid,
    simulation_delta_over_d,
    wilson_interval,
)
from cohesive_hopper.model import data

R = 300
ONE_SIGMA = math.erf(1 / math.sqrt(2))  # 0.6827
TOL = 3.5 * math.sqrt(ONE_SIGMA * (1 - ONE_SIGMA) / R)


def _coverage(hits: int) -> None:
    frac = hits / R
    assert abs(frac - ONE_SIGMA) < TOL, f"1-sigma coverage {frac:.3f}, expected {ONE_SIGMA:.3f}"


def test_sigmoid_fit_recovers_g0_and_b_with_coverage():
    rng = np.random.default_rng(11)
    g0, b = 0.0101, 0.0009  # the paper's phi_c = 1e-4 values
    g = np.array([0.0075, 0.009, 0.01, 0.011, 0.0125, 0.015])
    n = np.full(g.size, 100)
    hit_g0 = hit_b = 0
    est = []
    for _ in range(R):
        k = rng.binomial(n, sigmoid(g, g0, b))
        f = fit_sigmoid(g, k, n)
        (vg, eg), (vb, eb) = f["g0"], f["b"]
        hit_g0 += abs(vg - g0) < eg
        hit_b += abs(vb - b) < eb
        est.append(vg)
    _coverage(hit_g0)
    _coverage(hit_b)
    # unbiased within the scatter of the mean of R estimates
    est = np.array(est)
    assert abs(est.mean() - g0) < 4 * est.std() / math.sqrt(R)


def test_sigmoid_fit_is_exact_on_noise_free_counts():
    g = np.linspace(0.005, 0.02, 7)
    n = np.full(7, 10**8)
    k = np.round(n * sigmoid(g, 0.012, 0.002))
    f = fit_sigmoid(g, k, n)
    assert f["g0"][0] == pytest.approx(0.012, rel=1e-5)
    assert f["b"][0] == pytest.approx(0.002, rel=1e-4)
    assert f.covariance.shape == (2, 2)


def test_sigmoid_fit_refuses_separated_or_flat_data():
    g = np.array([0.01, 0.02, 0.03])
    with pytest.raises(FitError):
        fit_sigmoid(g, [10, 0, 0], [10, 10, 10])
    with pytest.raises(FitError):
        fit_sigmoid([0.01, 0.01], [3, 4], [10, 10])
    with pytest.raises(ValueError, match="clogs"):
        fit_sigmoid(g, [11, 0, 0], [10, 10, 10])


def test_master_pc_fit_recovers_C_with_coverage():
    rng = np.random.default_rng(12)
    C = 0.69
    x = np.linspace(1.75, 3.6, 9)  # P_c from ~1 to ~0.03 at N = 190
    n = np.full(x.size, 100)
    hits = 0
    for _ in range(R):
        k = rng.binomial(n, master_pc(x, C, N=190))
        v, e = fit_master_pc(x, k, n, N=190)["C"]
        hits += abs(v - C) < e
    _coverage(hits)


def test_master_laws_match_hand_values():
    # Eq. 5 at x = 2, C = 0.5: exp(1.5) - 1; Eq. 6 with N = 190
    assert master_s(2.0, 0.5) == pytest.approx(math.exp(1.5) - 1)
    assert master_pc(2.0, 0.5, N=190) == pytest.approx(1 - math.exp(-190 / (math.exp(1.5) - 1)))
    assert master_pc(1.0, 0.5) == 1.0


def test_master_s_fit_recovers_C_with_coverage():
    rng = np.random.default_rng(13)
    C = 0.4
    x = np.linspace(1.5, 3.0, 8)
    truth = master_s(x, C)
    err = 0.08 * truth + 0.3
    hits = 0
    for _ in range(R):
        v, e = fit_master_s(x, truth + err * rng.standard_normal(x.size), err)["C"]
        hits += abs(v - C) < e
    _coverage(hits)


def test_line_through_origin_coverage_and_unweighted():
    rng = np.random.default_rng(14)
    x = np.array([7.5e-5, 1e-4, 1.5e-4, 2e-4])
    k_true = 95.0
    e = 0.03 * k_true * x + 2e-4
    hits = hits_u = 0
    for _ in range(R):
        y = k_true * x + e * rng.standard_normal(4)
        v, s = fit_line_origin(x, y, e)["k"]
        hits += abs(v - k_true) < s
    _coverage(hits)
    # unweighted: equal errors, residual-based variance; t-distribution with 3 dof covers
    # P(|t_3| < 1) = 0.6090 at one standard error
    p_t3 = 0.6090
    for _ in range(R):
        y = k_true * x + 4e-4 * rng.standard_normal(4)
        v, s = fit_line_origin(x, y)["k"]
        hits_u += abs(v - k_true) < s
    assert abs(hits_u / R - p_t3) < 3.5 * math.sqrt(p_t3 * (1 - p_t3) / R)


def test_error_bars_hand_values():
    assert poisson_error(9, 100) == pytest.approx(0.03)
    assert binomial_stderr(50, 100) == pytest.approx(0.05)
    lo, hi = wilson_interval(0, 10, z=1.0)
    # (0 + 1/20 +- sqrt(0 + 1/400)) / (1 + 1/10)
    assert lo == pytest.approx(0.0, abs=1e-15)
    assert hi == pytest.approx(0.1 / 1.1)
    lo, hi = wilson_interval(5, 10, z=1.0)
    assert (lo + hi) / 2 == pytest.approx(0.5)
    m = mean_sem(np.array([1.0, 2.0, 3.0, 4.0]))
    assert m.mean == 2.5 and m.sem == pytest.approx(math.sqrt(5 / 3) / 2)


def test_wilson_interval_coverage():
    rng = np.random.default_rng(15)
    n, p = 100, 0.3
    k = rng.binomial(n, p, size=4000)
    lo, hi = wilson_interval(k, n)
    frac = np.mean((lo <= p) & (p <= hi))
    assert abs(frac - ONE_SIGMA) < 0.05  # discreteness of k moves it by a few percent


def test_supplemental_tables_load_as_printed():
    t1 = data.load("table1_simulation")
    assert list(t1["phi_c"]) == [7.5e-5, 1e-4, 1.5e-4, 2e-4]
    assert t1["g0"][2] == 14.7e-3 and t1["b_err"][3] == 0.3e-3
    e1 = data.load("table1_experiment")
    assert math.isnan(e1["b"][3]) and e1["g0"][3] == 7.2
    t2 = data.load("table2_simulation")
    assert len(t2["g_s"]) == 19
    t3 = data.load("table3_experiment")
    assert t3["C"][1] == 3.21
    with pytest.raises(ValueError, match="table must be one of"):
        data.load("table9")


def test_experiment_table2_follows_delta_law():
    # delta = sqrt(A / (drho g_e)): delta^2 g_e constant per concentration. The printed values
    # scatter by up to 4.3 % (35 mM at 0.88 m/s^2); a transcription slip would show far more.
    t = data.load("table2_experiment")
    for cm in np.unique(t["C_m_mM"]):
        sel = t["C_m_mM"] == cm
        a, e = fit_cohesion_constant(t["g_e"][sel], t["delta_um"][sel])
        est = t["delta_um"][sel] ** 2 * t["g_e"][sel]
        assert np.all(np.abs(est / a - 1) < 0.05)
        assert e > 0
    # and the SI helper against a hand value: A = 1e-6 N/m, drho = 100, g = 9.81, 30 degrees
    assert experiment_delta(1e-6, 100.0, 9.81, math.radians(30)) == pytest.approx(
        math.sqrt(1e-6 / (100 * 9.81 * 0.5))
    )


def test_simulation_delta_matches_paper_table2():
    t2 = data.load("table2_simulation")
    for phi, g, d in zip(t2["phi_c"], t2["g_s"], t2["delta"], strict=True):
        p = presets.paper(phi_c=float(phi), g_s=float(g), g_max=0.04)
        assert simulation_delta_over_d(p) == pytest.approx(d, rel=0.012)


def test_wilson_interval_holds_p_at_the_edges():
    n = np.arange(1, 300)
    lo, hi = wilson_interval(n, n)
    assert np.all(hi >= 1.0) and np.all(lo < 1.0)
    lo, hi = wilson_interval(0 * n, n)
    assert np.all(lo <= 0.0) and np.all(hi > 0.0)
