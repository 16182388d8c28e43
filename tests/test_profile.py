"""Minima of chi2 profiles: a parabola through grid points, a spline plus an exact part."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.analysis import profile_minimum, spline_minimum

A = np.array([0.01, 0.02, 0.046, 0.1, 0.2])


def test_profile_minimum_of_an_exact_parabola():
    u0, curv = math.log(0.05), 20.0
    chi2 = curv * (np.log(A) - u0) ** 2 + 3.0
    est = profile_minimum(A, chi2)
    assert est.bracketed
    assert est.value == pytest.approx(0.05, rel=1e-6)
    assert est.chi2_min == pytest.approx(3.0, abs=1e-6)
    s = 1 / math.sqrt(curv)
    assert est.err_hi == pytest.approx(0.05 * (math.exp(s) - 1), rel=1e-5)
    edge = profile_minimum(A, np.log(A))
    assert not edge.bracketed and edge.value == 0.01 and "lower grid edge" in edge.note


def test_spline_minimum_of_two_parabolas_is_their_weighted_mean():
    # the grid part A1 (u - u1)^2, the exact part A2 (u - u2)^2 + c2 wherever asked: the sum has
    # its minimum at (A1 u1 + A2 u2) / (A1 + A2), curvature A1 + A2, and value
    # c2 + A1 A2 / (A1 + A2) (u1 - u2)^2
    A1, u1, A2, u2, c2 = 40.0, math.log(0.03), 900.0, math.log(0.05), 14.0
    asked = []

    def exact(x: float) -> float:
        asked.append(x)
        return A2 * (math.log(x) - u2) ** 2 + c2

    est = spline_minimum(A, A1 * (np.log(A) - u1) ** 2, exact)
    u0 = (A1 * u1 + A2 * u2) / (A1 + A2)
    assert est.bracketed and est.note == ""
    assert est.value == pytest.approx(math.exp(u0), rel=1e-6)
    assert est.chi2_min == pytest.approx(c2 + A1 * A2 / (A1 + A2) * (u1 - u2) ** 2, rel=1e-6)
    s = 1.0 / math.sqrt(A1 + A2)
    assert est.err_lo == pytest.approx(math.exp(u0) - math.exp(u0 - s), rel=1e-5)
    assert est.err_hi == pytest.approx(math.exp(u0 + s) - math.exp(u0), rel=1e-5)
    assert A[0] <= min(asked) and max(asked) <= A[-1]  # asked only within the grid
    # a grid part falling steeply to the upper end drags the minimum to the grid's edge
    edge = spline_minimum(A, -1e6 * np.log(A / A[0]), exact)
    assert not edge.bracketed and "upper grid edge" in edge.note


def test_spline_minimum_on_two_points_names_the_best_total():
    # the grid part prefers 0.1, the exact part far more strongly 0.046: the best grid point is
    # the total's
    est = spline_minimum([0.046, 0.1], [151.0, 71.0], lambda a: 1e4 * abs(a - 0.046))
    assert not est.bracketed and est.note == "fewer than 3 grid points"
    assert est.value == 0.046 and est.chi2_min == pytest.approx(151.0)
    none = spline_minimum(A, np.full(A.size, np.nan), lambda a: 0.0)
    assert not none.bracketed and none.note == "no finite chi2"
