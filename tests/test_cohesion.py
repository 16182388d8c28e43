"""Cohesion strength F_c and the cohesive length against the paper's Supplemental Table 2."""

from __future__ import annotations

import math

import pytest

from cohesive_hopper.engine import forces
from cohesive_hopper.model import cohesion
from cohesive_hopper.model.params import Interactions

# Supplemental Table 2 (right): delta at g_s = 0.01, in units of the diameter
TABLE = {7.5e-5: 0.898, 1e-4: 1.04, 1.5e-4: 1.30, 2e-4: 1.53}


@pytest.mark.parametrize("phi_c,expected", TABLE.items())
def test_default_calibration_reproduces_table(phi_c, expected):
    d = cohesion.delta_over_d(Interactions(phi_c=phi_c), 0.01)
    assert d == pytest.approx(expected, rel=0.01)


def test_other_table_rows_follow_inverse_sqrt_g():
    # delta ~ g^(-1/2) at fixed phi_c: the table's other rows (phi_c = 1e-4)
    inter = Interactions(phi_c=1e-4)
    for g, expected in [(0.03, 0.603), (0.02, 0.739), (0.015, 0.853), (0.0075, 1.21)]:
        assert cohesion.delta_over_d(inter, g) == pytest.approx(expected, rel=0.01)


def test_equilibrium_distance_closed_form():
    # equal radii: f0 (1 - r/2R) = A (4 (R+a)^2 - r^2), A = 3 phi kT / (16 a^3), a quadratic in r
    inter = Interactions(phi_c=1.5e-4)
    R, a, f0 = 1.0, inter.a, inter.f0
    A = 3 * inter.phi_c * inter.kT / (16 * a**3)
    qa, qb, qc = A, -f0 / (2 * R), f0 - 4 * A * (R + a) ** 2
    root = (-qb - math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    assert cohesion.equilibrium_distance(inter) == pytest.approx(root, rel=1e-12)
    fc = cohesion.cohesion_force(inter)
    assert fc == pytest.approx(f0 * (1 - root / (2 * R)), rel=1e-10)


def test_pulloff_reading_is_contact_force_and_smaller():
    for phi in TABLE:
        inter = Interactions(phi_c=phi)
        eq = cohesion.cohesion_force(inter, reading="equilibrium")
        po = cohesion.cohesion_force(inter, reading="pulloff")
        contact = -forces.depletion_force(2.0, 1.0, 1.0, inter.a, inter.osmotic_pressure)
        assert po == pytest.approx(float(contact))
        # equal radii: |F_dep| ~ 4 (R + a)^2 - r^2, so the ratio is fixed by r_eq alone
        r_eq = cohesion.equilibrium_distance(inter)
        s2 = 4 * (1 + inter.a) ** 2
        assert po / eq == pytest.approx((s2 - 4.0) / (s2 - r_eq**2), rel=1e-10)
        assert 0.03 < 1 - po / eq < 0.15


def test_literal_reading_is_four_times_smaller():
    inter = Interactions(phi_c=1e-4)
    d_r = cohesion.delta(inter, 0.01)
    fc = cohesion.cohesion_force(inter)
    assert fc == pytest.approx(0.75 * 0.01 * d_r**2)
    assert cohesion.delta_over_d(inter, 0.01) == pytest.approx(d_r / 2)


def test_bad_inputs():
    with pytest.raises(ValueError, match="reading"):
        cohesion.cohesion_force(Interactions(), reading="max")
    with pytest.raises(ValueError, match="g_s"):
        cohesion.delta(Interactions(), 0.0)
