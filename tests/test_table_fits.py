"""The paper's Supplemental Tables 1 and 2 as statistics: chi2 of the cohesive lengths, the kT
Table 2 sets, Table 2's own minimum, and Eq. 1's g0 and b against Table 1 on synthetic counts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.analysis import sigmoid
from cohesive_hopper.analysis import table_fits as tf

PHI = (7.5e-5, 1e-4, 1.5e-4, 2e-4)
_phi, _g, _, _ = tf.table2()
#: Fig. 2's g_s at each phi_c (those of Table 2)
G = {p: sorted(float(g) for q, g in zip(_phi, _g, strict=True) if q == p) for p in PHI}


def _outcomes(g0: dict, b: dict, trials: int, rng: np.random.Generator) -> dict:
    """{(phi, g): (clogs, trials)} drawn from Eq. 1 with the given g0, b per phi."""
    out = {}
    for p in PHI:
        for g in G[p]:
            out[(p, g)] = (int(rng.binomial(trials, sigmoid(np.array(g), g0[p], b[p]))), trials)
    return out


def test_table2_has_19_entries_with_rounding_errors():
    phi, g, d, sd = tf.table2()
    assert phi.size == 19
    # three significant figures: 1.04 -> +-0.005, 0.733 -> +-0.0005, uniform
    i = int(np.flatnonzero((phi == 1e-4) & (g == 0.01))[0])
    assert sd[i] == pytest.approx(0.005 / math.sqrt(3))
    j = int(np.flatnonzero((phi == 7.5e-5) & (g == 0.015))[0])
    assert sd[j] == pytest.approx(0.0005 / math.sqrt(3))


def test_kT_from_table2_finds_the_published_default():
    # docs/reproduction.md, Cohesion: a = 0.04598, kT = 0.4206 reproduce Table 2 under the
    # diameter reading (the default calibration, a = 0.046 R, kT = 0.42)
    kT, chi2 = tf.kT_from_table2(0.04598)
    assert kT == pytest.approx(0.4206, rel=0.01)
    # and the kT it picks is a minimum of chi2_T2
    assert chi2 < tf.table2_chi2(0.04598, kT * 1.01)
    assert chi2 < tf.table2_chi2(0.04598, kT * 0.99)
    assert tf.table2_profile(0.04598) == chi2


def test_table1_chi2_recovers_known_g0_and_b():
    rng = np.random.default_rng(0)
    paper = tf.table1()
    g0 = {p: paper[p][0] for p in PHI}
    b = {p: paper[p][2] * 2.5 for p in PHI}  # wide enough for every g point to carry weight
    out = _outcomes(g0, b, 2000, rng)
    for p in PHI:
        gs = np.array(G[p])
        k = np.array([out[(p, g)][0] for g in G[p]])
        n = np.array([out[(p, g)][1] for g in G[p]])
        f = tf.table1_chi2(gs, k, n, paper[p])
        assert abs(f.g0 - g0[p]) < 3.5 * f.g0_err
        assert abs(f.b - b[p]) < 3.5 * f.b_err


def test_table1_chi2_is_chi2_distributed_under_the_paper_values():
    # outcomes drawn from the paper's own (g0, b), compared with a reference whose error is the
    # fit's own: chi2 over the 4 phi_c is chi2 with 8 degrees of freedom
    rng = np.random.default_rng(1)
    paper = tf.table1()
    g0 = {p: paper[p][0] for p in PHI}
    b = {p: paper[p][2] * 3.0 for p in PHI}
    vals = []
    for _ in range(60):
        out = _outcomes(g0, b, 400, rng)
        tot = 0.0
        for p in PHI:
            k = np.array([out[(p, g)][0] for g in G[p]])
            n = np.array([out[(p, g)][1] for g in G[p]])
            tot += tf.table1_chi2(np.array(G[p]), k, n, (g0[p], 0.0, b[p], 0.0)).chi2
        vals.append(tot)
    assert np.mean(vals) == pytest.approx(8.0, rel=0.25)


def test_table2_fit_calibration_is_the_table2_minimum():
    from cohesive_hopper.model.cohesion import CALIBRATIONS

    a, kT, chi2, dof = tf.table2_minimum()
    named = CALIBRATIONS["table2-fit-diameter-equilibrium"]
    assert named.a == pytest.approx(a, abs=1e-4)
    assert named.kT == pytest.approx(kT, rel=2e-3)
    # the rounded named values sit within Delta chi2 = 0.5 of the minimum, and the table's
    # printed digits are reproduced to their rounding (chi2 ~ dof)
    assert tf.table2_chi2(named.a, named.kT) < chi2 + 0.5
    assert chi2 < dof + 3 * math.sqrt(2 * dof)
    assert tf.birge_ratio() == max(1.0, math.sqrt(chi2 / dof))


def test_combined_minimum_with_a_flat_table1_part_is_table2s_own_minimum():
    a_t2, _, c_t2, _ = tf.table2_minimum()
    a = np.array([0.02, 0.046, 0.1])
    est = tf.combined_minimum(a, np.full(3, 5.0))
    assert est.bracketed
    assert est.value == pytest.approx(a_t2, rel=1e-4)
    assert est.chi2_min == pytest.approx(5.0 + c_t2, abs=1e-3)
    # at the ends of the interval Table 2 alone rises by 1 from its minimum
    for x in (est.value - est.err_lo, est.value + est.err_hi):
        assert tf.table2_profile(x) - c_t2 == pytest.approx(1.0, abs=1e-3)
    # and the interval is narrow: Table 2 pins a to about a per cent
    assert 0.002 < est.err_lo / est.value < 0.03


def test_combined_minimum_is_the_spline_minimum_with_table2_exact(monkeypatch):
    # the Table 2 part enters weighted, evaluated exactly where the search asks for it
    monkeypatch.setattr(
        tf, "table2_profile", lambda a, reading="equilibrium", base=None: 1e4 * abs(a - 0.046)
    )
    est = tf.combined_minimum([0.046, 0.1], [151.0, 71.0])
    assert not est.bracketed and est.note == "fewer than 3 grid points"
    assert est.value == 0.046 and est.chi2_min == pytest.approx(151.0)
    light = tf.combined_minimum([0.046, 0.1], [151.0, 71.0], t2_weight=1e-3)
    assert light.value == 0.1 and light.chi2_min == pytest.approx(71.0 + 1e-3 * 1e4 * 0.054)
