"""Pair and wall kernels: F = -dU/dr, continuity at cutoffs, lens volume limits and Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.engine import forces
from cohesive_hopper.model.params import Interactions

INTER = Interactions(phi_c=2e-4)
P = INTER.osmotic_pressure


def central_diff(u, r, h=1e-6):
    return -(u(r + h) - u(r - h)) / (2 * h)


@pytest.mark.parametrize("ri,rj", [(1.0, 1.0), (0.97, 1.03), (1.02, 0.99)])
def test_pair_forces_are_minus_energy_gradient(ri, rj):
    rsum = ri + rj
    r = np.linspace(0.8 * rsum, rsum + 2 * INTER.a + 0.05, 2001)
    r = r[np.abs(r - rsum) > 1e-4]  # the spring's kink at contact
    f_rep = forces.repulsion_force(r, rsum, INTER.f0)
    num = central_diff(lambda x: forces.repulsion_energy(x, rsum, INTER.f0), r)
    np.testing.assert_allclose(f_rep, num, rtol=1e-6, atol=1e-9)
    f_dep = forces.depletion_force(r, ri, rj, INTER.a, P)
    num = central_diff(lambda x: forces.depletion_energy(x, ri, rj, INTER.a, P), r)
    np.testing.assert_allclose(f_dep, num, rtol=1e-5, atol=1e-10)
    assert (f_dep[r < rsum + 2 * INTER.a - 1e-6] < 0).all()  # attractive in range


def test_equal_radius_depletion_closed_form():
    R, a = 1.0, INTER.a
    r = np.linspace(1.9, 2 * R + 2 * a, 50)
    expected = -3 * INTER.phi_c * INTER.kT * (4 * (R + a) ** 2 - r**2) / (16 * a**3)
    np.testing.assert_allclose(
        forces.depletion_force(r, R, R, a, P), expected, rtol=1e-12, atol=1e-15
    )


@pytest.mark.parametrize("law", ["durian", "linear"])
def test_wall_forces_are_minus_energy_gradient(law):
    inter = Interactions(phi_c=2e-4, wall_law=law)
    R = 1.01
    s = np.linspace(0.3, R + 2 * inter.a + 0.05, 3001)
    s = s[np.abs(s - R) > 1e-4]
    f = forces.wall_repulsion_force(s, R, inter)
    num = central_diff(lambda x: forces.wall_repulsion_energy(x, R, inter), s)
    np.testing.assert_allclose(f, num, rtol=1e-6, atol=1e-9)
    fd = forces.wall_depletion_force(s, R, inter.a, P)
    num = central_diff(lambda x: forces.wall_depletion_energy(x, R, inter.a, P), s)
    np.testing.assert_allclose(fd, num, rtol=1e-5, atol=1e-10)


def test_forces_continuous_at_cutoffs():
    eps = 1e-9
    R = 1.0
    rsum = 2 * R
    cut = rsum + 2 * INTER.a
    assert abs(forces.repulsion_force(np.array(rsum - eps), rsum, INTER.f0)) < 1e-7
    assert abs(forces.depletion_force(np.array(cut - eps), R, R, INTER.a, P)) < 1e-6
    assert forces.depletion_force(np.array(cut + eps), R, R, INTER.a, P) == 0
    for law in ("durian", "linear"):
        inter = Interactions(wall_law=law)
        assert abs(forces.wall_repulsion_force(np.array(R - eps), R, inter)) < 1e-7
    assert abs(forces.wall_depletion_force(np.array(R + 2 * INTER.a - eps), R, INTER.a, P)) < 1e-6
    # the lower end of the lens range (one exclusion sphere inside the other)
    p, q = 1.3, 1.0
    lo = p - q
    assert abs(forces.lens_volume_derivative(np.array(lo + 1e-7), p, q)) < 1e-5


def test_wall_attraction_twice_pair_at_contact():
    R, a = 1.0, INTER.a
    pair = -forces.depletion_force(np.array(2 * R), R, R, a, P)
    wall = -forces.wall_depletion_force(np.array(R), R, a, P)
    assert wall / pair == pytest.approx(2 / (1 + a / (2 * R)), rel=1e-12)
    assert 1.9 < wall / pair < 2.0


def test_lens_volume_limits():
    p, q = 1.05, 0.98
    assert forces.lens_volume(np.array(p + q), p, q) == 0.0
    assert forces.lens_volume(np.array(p + q - 1e-9), p, q) < 1e-15
    # fully overlapped equal spheres: the whole sphere
    r0 = 1e-9
    v = forces.lens_volume(np.array(r0), 1.0, 1.0)
    assert v == pytest.approx(4 / 3 * math.pi, rel=1e-6)
    # one sphere inside the other: the smaller sphere
    assert forces.lens_volume(np.array(0.05), p, q) == pytest.approx(4 / 3 * math.pi * q**3)


@pytest.mark.parametrize("r,p,q", [(1.9, 1.046, 1.046), (1.5, 1.2, 0.9), (0.6, 1.0, 0.7)])
def test_lens_volume_monte_carlo(r, p, q):
    rng = np.random.default_rng(42)
    n = 2_000_000
    # sample the bounding box of the smaller sphere q centred at (r, 0, 0)
    pts = rng.uniform(-q, q, size=(n, 3))
    in_q = np.sum(pts**2, axis=1) < q * q
    pts[:, 0] += r
    in_p = np.sum(pts**2, axis=1) < p * p
    box = (2 * q) ** 3
    frac = np.mean(in_q & in_p)
    est = box * frac
    err = box * math.sqrt(frac * (1 - frac) / n)
    v = forces.lens_volume(np.array(r), p, q)
    assert abs(est - v) < 4 * err + 1e-12
