"""Pile and flow observables against analytic values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.analysis.observables import (
    compression,
    cover_fraction,
    discharge_rate,
    two_proportion_p,
    two_proportion_z,
)


def test_cover_fraction_of_one_disc():
    pos, rad = np.array([[0.0, 0.0]]), np.array([1.0])
    assert cover_fraction(pos, rad, (-2.0, 2.0, -2.0, 2.0), m=400) == pytest.approx(
        math.pi / 16, rel=0.01
    )


def test_compression_of_a_pair():
    pos = np.array([[0.0, 0.0], [1.8, 0.0]])
    assert compression(pos, np.array([1.0, 1.0])) == pytest.approx(0.81)
    assert compression(pos * 2, np.array([1.0, 1.0])) == 1.0  # no overlap: a hard pile


def test_discharge_rate_of_a_steady_flow():
    times = np.arange(100) / 2.5  # 2.5 droplets per unit time
    assert discharge_rate(times, 100) == pytest.approx(2.5)
    assert math.isnan(discharge_rate(times[:50], 100))  # stopped before the window ends


def test_two_proportion_p():
    assert two_proportion_p(50, 100, 50, 100) == 1.0
    assert two_proportion_p(0, 10, 0, 10) == 1.0
    # z = 0.2 / sqrt(0.5 * 0.5 * 2 / 100) = 2.828...: p = erfc(z / sqrt 2)
    assert two_proportion_p(60, 100, 40, 100) == pytest.approx(math.erfc(2.8284271 / math.sqrt(2)))
    assert two_proportion_z(60, 100, 40, 100) == pytest.approx(2.8284271)
    assert two_proportion_z(40, 100, 60, 100) == pytest.approx(-2.8284271)
    assert two_proportion_z(10, 10, 10, 10) == 0.0
