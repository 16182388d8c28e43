"""Pair and wall kernels: F = -dU/dr, continuity at cutoffs, lens volume limits and Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper.engine import forces
from cohesive_hopper.model import laws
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


def test_hertz_force_is_the_three_halves_power_of_the_overlap():
    """F = f0 (1 - d / (R_i + R_j))^(3/2) along the centre line, zero beyond contact; at the
    same overlap the Durian force (alpha = 2) is f0 (1 - d / (R_i + R_j))."""
    rsum = np.array([2.0, 1.97, 2.05])
    for delta in (1e-3, 0.01, 0.1, 0.5):
        r = rsum * (1.0 - delta)
        np.testing.assert_allclose(laws.hertz_force(r, rsum, 10.0), 10.0 * delta**1.5, rtol=1e-11)
        np.testing.assert_allclose(laws.contact_force(r, rsum, 10.0), 10.0 * delta, rtol=1e-11)
    assert (laws.hertz_force(rsum * (1 + np.array([0.0, 1e-12, 0.3])), rsum, 10.0) == 0).all()
    assert float(laws.hertz_force(0.0, 2.0, 10.0)) == 10.0  # full overlap


@pytest.mark.parametrize("ri,rj", [(1.0, 1.0), (0.97, 1.03)])
def test_hertz_force_is_minus_energy_gradient(ri, rj):
    rsum = ri + rj
    r = np.linspace(0.8 * rsum, rsum + 0.05, 2001)
    r = r[np.abs(r - rsum) > 1e-4]
    f = laws.hertz_force(r, rsum, INTER.f0)
    num = central_diff(lambda x: forces.hertz_energy(x, rsum, INTER.f0), r)
    np.testing.assert_allclose(f, num, rtol=1e-6, atol=1e-9)
    # continuous at contact, with zero stiffness there
    eps = 1e-8
    assert abs(laws.hertz_force(np.array(rsum - eps), rsum, INTER.f0)) < 1e-10
    assert forces.hertz_energy(np.array(rsum + eps), rsum, INTER.f0) == 0


def test_hertz_pair_forces_over_the_list_equal_a_brute_force_sum():
    """The numpy backend's forces over its Verlet list, hertz minus durian, equal the O(N^2) sum
    of the two laws' difference over every pair of the trial."""
    from cohesive_hopper import make_simulator, presets

    p = presets.paper(n=40, w_over_d=3.0, phi_c=2e-4, g_s=0.03)
    sim_d = make_simulator(p, "numpy")
    sim_h = make_simulator(p.updated(contact_law="hertz"), "numpy")
    s = sim_d.init([3, 4])
    rng = np.random.default_rng(1)
    # squeeze the packing so that many pairs overlap
    pos = s.pos * np.array([0.93, 0.93]) + 0.02 * rng.standard_normal(s.pos.shape)
    s = s.replace(pos=pos)
    pairs = sim_d.pair_list(s)
    args = (pos, s.radius, s.alive, s.floor, s.g, pairs)
    diff = sim_h.forces(*args)[0] - sim_d.forces(*args)[0]
    k, n, _ = pos.shape
    brute = np.zeros((k, n, 2))
    for t in range(k):
        d = pos[t][:, None, :] - pos[t][None, :, :]
        r = np.sqrt(np.sum(d * d, axis=-1))
        rsum = s.radius[t][:, None] + s.radius[t][None, :]
        np.fill_diagonal(r, np.inf)
        df = laws.hertz_force(r, rsum, p.interactions.f0) - laws.contact_force(
            r, rsum, p.interactions.f0
        )
        brute[t] = np.sum((df / r)[..., None] * d, axis=1)
    assert np.count_nonzero(np.abs(brute) > 1e-3) > 20  # the scene has overlaps
    np.testing.assert_allclose(diff.reshape(k, n, 2), brute, rtol=1e-9, atol=1e-12)
