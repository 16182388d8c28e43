"""Interaction kernels: Durian contact repulsion, Asakura-Oosawa depletion, walls.

Each interaction comes in tiers (as in JAX-MD's ``energy.py``): a scalar kernel of the distance
returning the force along the separation (positive = repulsive) and, for tests, its energy; the
same lifted to a whole batch over a pair list (:func:`pair_forces`); and a wall variant
(:func:`wall_forces`).

References:
    D. J. Durian, Phys. Rev. Lett. 75, 4780 (1995), doi:10.1103/PhysRevLett.75.4780 (bubble model).
    S. Asakura, F. Oosawa, J. Chem. Phys. 22, 1255 (1954), doi:10.1063/1.1740347 (depletion).
    J. C. Crocker et al., Phys. Rev. Lett. 82, 4352 (1999), doi:10.1103/PhysRevLett.82.4352
    (overlap-volume free energy, valid for overlapping spheres).
"""

from __future__ import annotations

import math

import numpy as np

from .params import Interactions

# ---------------------------------------------------------------------------------------------
# Scalar kernels (arrays broadcast elementwise)
# ---------------------------------------------------------------------------------------------


def repulsion_force(r: np.ndarray, rsum: np.ndarray, f0: float) -> np.ndarray:
    """Durian contact repulsion along the separation: F = f0 (1 - r / (R_i + R_j)) for r < R_i+R_j.

    Vector form F_ij = f0 (1/r - 1/(R_i+R_j)) (r_i - r_j). Zero beyond contact (continuous there).
    """
    return np.where(r < rsum, f0 * (1.0 - r / rsum), 0.0)


def repulsion_energy(r: np.ndarray, rsum: np.ndarray, f0: float) -> np.ndarray:
    """U = f0 (R_i + R_j - r)^2 / (2 (R_i + R_j)) for r < R_i + R_j, else 0."""
    return np.where(r < rsum, 0.5 * f0 * (rsum - r) ** 2 / rsum, 0.0)


def lens_volume(r: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Overlap volume of two spheres of radii p, q at centre distance r.

    V = pi (p + q - r)^2 (r^2 + 2 r (p + q) - 3 (p - q)^2) / (12 r) for |p - q| < r < p + q,
    the smaller sphere's volume for r <= |p - q|, and 0 for r >= p + q.
    """
    r = np.asarray(r, float)
    s = p + q
    m = (p - q) ** 2
    rr = np.maximum(r, 1e-300)
    v = math.pi * (s - r) ** 2 * (r * r + 2 * r * s - 3 * m) / (12 * rr)
    small = 4.0 / 3.0 * math.pi * np.minimum(p, q) ** 3
    return np.where(r >= s, 0.0, np.where(r <= np.abs(p - q), small, v))


def lens_volume_derivative(r: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """dV/dr of :func:`lens_volume` (negative inside the overlap range, zero outside).

    With u = p + q - r, s = p + q, m = (p - q)^2:
    dV/dr = pi/12 [ -2 u (r^2 + 2 r s - 3 m) / r + u^2 (r^2 + 3 m) / r^2 ].
    For equal radii this is -pi (s^2 - r^2) / 4.
    """
    s = p + q
    m = (p - q) ** 2
    u = s - r
    rr = np.maximum(r, 1e-300)
    dv = (
        math.pi
        / 12.0
        * (-2.0 * u * (r * r + 2 * r * s - 3 * m) / rr + u * u * (r * r + 3 * m) / (rr * rr))
    )
    return np.where((r < s) & (r > np.abs(p - q)), dv, 0.0)


def depletion_force(
    r: np.ndarray, ri: np.ndarray, rj: np.ndarray, a: float, pressure: float
) -> np.ndarray:
    """Asakura-Oosawa depletion force along the separation (negative = attractive).

    Each droplet excludes micelle centres from a sphere of radius R + a; U = -Pi V(r) with V the
    lens overlap of the two exclusion spheres, so F = -dU/dr = Pi dV/dr. For equal radii
    |F| = 3 phi_c kT (4 (R + a)^2 - r^2) / (16 a^3). Range: r < R_i + R_j + 2a.
    """
    return pressure * lens_volume_derivative(r, ri + a, rj + a)


def depletion_energy(
    r: np.ndarray, ri: np.ndarray, rj: np.ndarray, a: float, pressure: float
) -> np.ndarray:
    """U = -Pi V(r) (see :func:`depletion_force`)."""
    return -pressure * lens_volume(r, ri + a, rj + a)


def wall_repulsion_force(s: np.ndarray, radius: np.ndarray, inter: Interactions) -> np.ndarray:
    """Droplet-wall repulsion along the wall normal for centre-to-wall distance s < R.

    ``durian``: F = f0 (1/s - 1/R), with s clamped below at ``wall_clamp`` (original code).
    ``linear``: F = f0 (1 - s/R). Both vanish continuously at s = R with stiffness f0/R^2 resp.
    f0/R there (equal for R = 1).
    """
    f0 = inter.f0
    if inter.wall_law == "durian":
        sc = np.maximum(s, inter.wall_clamp)
        return np.where(s < radius, f0 * (1.0 / sc - 1.0 / radius), 0.0)
    return np.where(s < radius, f0 * (1.0 - s / radius), 0.0)


def wall_repulsion_energy(s: np.ndarray, radius: np.ndarray, inter: Interactions) -> np.ndarray:
    """Energy of :func:`wall_repulsion_force` (zero at s >= R)."""
    f0 = inter.f0
    if inter.wall_law == "durian":
        c = inter.wall_clamp
        sc = np.maximum(s, c)
        u = f0 * ((sc - radius) / radius - np.log(sc / radius))
        u = u + np.where(s < c, f0 * (1.0 / c - 1.0 / radius) * (c - s), 0.0)
        return np.where(s < radius, u, 0.0)
    return np.where(s < radius, 0.5 * f0 * (radius - s) ** 2 / radius, 0.0)


def wall_depletion_force(
    s: np.ndarray, radius: np.ndarray, a: float, pressure: float
) -> np.ndarray:
    """Depletion attraction toward a flat wall (negative = attractive).

    The droplet's exclusion sphere (radius p = R + a) overlaps the wall's excluded slab (the
    layer of thickness a next to the wall) in a spherical cap of height h = R + 2a - s, volume
    V = pi h^2 (3p - h) / 3; F = -Pi pi h (2p - h). At contact (s = R) this is 4 pi Pi a R,
    about twice the pair value 2 pi Pi a R (1 + a / 2R).
    """
    p = radius + a
    h = np.clip(radius + 2 * a - s, 0.0, 2 * p)
    return np.where(h > 0, -pressure * math.pi * h * (2 * p - h), 0.0)


def wall_depletion_energy(
    s: np.ndarray, radius: np.ndarray, a: float, pressure: float
) -> np.ndarray:
    """U = -Pi V_cap(s) (see :func:`wall_depletion_force`)."""
    p = radius + a
    h = np.clip(radius + 2 * a - s, 0.0, 2 * p)
    return -pressure * math.pi * h * h * (3 * p - h) / 3.0


# ---------------------------------------------------------------------------------------------
# Lifted to a batch
# ---------------------------------------------------------------------------------------------


def pair_kernel(
    d: np.ndarray, ri: np.ndarray, rj: np.ndarray, inter: Interactions, pressure: float
) -> tuple[np.ndarray, np.ndarray]:
    """Total pair force along the separation and the viscous-coupling weight of each pair.

    Returns:
        (f, wv): force magnitude (positive = repulsive) [P] and 1.0 where the pair is viscously
        coupled (d < visc_range (R_i + R_j)), else 0.0 [P].
    """
    rsum = ri + rj
    f = repulsion_force(d, rsum, inter.f0)
    if pressure > 0:
        f = f + depletion_force(d, ri, rj, inter.a, pressure)
    wv = (d < inter.visc_range * rsum).astype(float)
    return f, wv


def wall_kernel(
    s: np.ndarray, radius: np.ndarray, inter: Interactions, pressure: float
) -> tuple[np.ndarray, np.ndarray]:
    """Total wall force along the normal (positive = away from the wall) and coupling weight."""
    f = wall_repulsion_force(s, radius, inter)
    if pressure > 0 and inter.wall_attraction:
        f = f + wall_depletion_force(s, radius, inter.a, pressure)
    wv = (s < inter.visc_range * radius).astype(float)
    return f, wv


def interaction_range(r_max: float, inter: Interactions) -> float:
    """Largest centre distance at which two droplets of radius <= r_max interact [length]:
    contact 2R, depletion 2R + 2a, viscous coupling visc_range 2R."""
    return max(2 * r_max + 2 * inter.a, inter.visc_range * 2 * r_max)
