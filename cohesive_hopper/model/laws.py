"""The force laws of the model, each written once.

Every function here is a plain function of distances and radii built only from arithmetic and
the elementwise operations :func:`where`, :func:`maximum`, :func:`minimum`, :func:`absolute` and
:func:`sqrt` (NumPy's ufuncs, which also take Python floats). So one text serves three callers:

* the NumPy reference evaluates them on whole pair lists at once (arrays broadcast elementwise);
* the compiled backend compiles these same functions for scalars
  (:mod:`cohesive_hopper.engine.backends.numba_backend.compiler` compiles them with
  ``numba.njit``, with the elementwise operations bound to their scalar forms, which give the same
  values: NaN propagates as in NumPy);
* the pymunk cross-check calls them from its collision callbacks, one pair at a time.

``tests/test_laws.py`` checks that the three evaluations agree and that each force is minus the
derivative of its energy (:mod:`cohesive_hopper.engine.forces`).

Conventions: a force along the separation is positive when repulsive; ``r`` is a centre
distance, ``s`` a centre-to-wall distance [length]; radii [length]; ``f0`` the spring constant
[force]; ``a`` the micelle radius [length]; ``pressure`` the osmotic pressure Pi [force /
length^2].

References:
    D. J. Durian, Phys. Rev. Lett. 75, 4780 (1995), doi:10.1103/PhysRevLett.75.4780 (bubble model).
    H. Hertz, J. reine angew. Math. 92, 156 (1882), doi:10.1515/crll.1882.92.156; C. S. O'Hern,
    L. E. Silbert, A. J. Liu, S. R. Nagel, Phys. Rev. E 68, 011306 (2003),
    doi:10.1103/PhysRevE.68.011306 (the soft-sphere family, alpha = 2 and 5/2).
    S. Asakura, F. Oosawa, J. Chem. Phys. 22, 1255 (1954), doi:10.1063/1.1740347 (depletion).
    J. C. Crocker et al., Phys. Rev. Lett. 82, 4352 (1999), doi:10.1103/PhysRevLett.82.4352
    (overlap-volume free energy, valid for overlapping spheres).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

Real = Any  # a float, or an array of floats broadcast elementwise

#: the wall laws by name (``Interactions.wall_law``); the code is what the compiled kernel takes
WALL_LAW_CODES = {"durian": 0, "linear": 1}
#: the contact laws by name (``Interactions.contact_law``), each a member of the soft-sphere
#: family F = f0 (1 - r / (R_i + R_j))^(alpha - 1); the code is what :func:`pair_force` takes
CONTACT_LAW_CODES = {"durian": 0, "hertz": 1}
#: the code of the Hertz law (a constant of the compiled kernel)
HERTZ = CONTACT_LAW_CODES["hertz"]

# the elementwise operations the laws are written with (the compiled backend rebinds these
# names to scalar functions of the same values)
where = np.where
maximum = np.maximum
minimum = np.minimum
absolute = np.abs
sqrt = np.sqrt


def contact_force(r: Real, rsum: Real, f0: float) -> Real:
    """Durian contact repulsion along the separation [force].

    F = f0 (1 - r / (R_i + R_j)) for r < R_i + R_j, else 0; in vector form
    F_ij = f0 (1/r - 1/(R_i + R_j)) (r_i - r_j). Continuous at contact.
    """
    return where(r < rsum, f0 * (1.0 - r / rsum), 0.0)


def hertz_force(r: Real, rsum: Real, f0: float) -> Real:
    """Hertzian contact repulsion along the separation [force].

    F = f0 (1 - r / (R_i + R_j))^(3/2) for r < R_i + R_j, else 0: the alpha = 5/2 member of the
    soft-sphere family U = f0 (R_i + R_j) / alpha (1 - r / (R_i + R_j))^alpha, whose alpha = 2
    member is the Durian force (:func:`contact_force`). Continuous at contact, where its
    stiffness is zero (it grows as the overlap to the 1/2).
    """
    o = maximum(1.0 - r / rsum, 0.0)
    return where(r < rsum, f0 * (o * sqrt(o)), 0.0)


def lens_volume_derivative(r: Real, p: Real, q: Real) -> Real:
    """dV/dr of the lens overlap V(r) of two spheres of radii p, q at centre distance r.

    With u = p + q - r, s = p + q, m = (p - q)^2:
    dV/dr = pi/12 [-2 u (r^2 + 2 r s - 3 m) / r + u^2 (r^2 + 3 m) / r^2]
          = pi/12 u [u (r^2 + 3 m) - 2 r (r^2 + 2 r s - 3 m)] / r^2     for |p - q| < r < p + q,
    else 0 (evaluated in the second form: one division). For equal radii this is
    -pi (s^2 - r^2) / 4.
    """
    s = p + q
    m = (p - q) * (p - q)
    u = s - r
    rr = maximum(r, 1e-300)
    dv = (
        math.pi
        / 12.0
        * (u * (u * (r * r + 3 * m) - 2.0 * rr * (r * r + 2 * r * s - 3 * m)) / (rr * rr))
    )
    return where((r < s) & (r > absolute(p - q)), dv, 0.0)


def depletion_force(r: Real, ri: Real, rj: Real, a: float, pressure: float) -> Real:
    """Asakura-Oosawa depletion force along the separation (negative = attractive) [force].

    Each droplet excludes micelle centres from a sphere of radius R + a; U = -Pi V(r) with V the
    lens overlap of the two exclusion spheres, so F = -dU/dr = Pi dV/dr. For equal radii
    |F| = 3 phi_c kT (4 (R + a)^2 - r^2) / (16 a^3). Range: r < R_i + R_j + 2a.
    """
    return pressure * lens_volume_derivative(r, ri + a, rj + a)


def contact_repulsion(r: Real, rsum: Real, f0: float, law: int) -> Real:
    """The contact law of code ``law`` (:data:`CONTACT_LAW_CODES`) along the separation [force].

    ``law`` is one number for every pair, the choice the simulator made when it was built.
    """
    if law == HERTZ:
        return hertz_force(r, rsum, f0)
    return contact_force(r, rsum, f0)


def pair_force(
    r: Real, ri: Real, rj: Real, f0: float, a: float, pressure: float, law: int = 0
) -> Real:
    """Total pair force along the separation: contact repulsion (the contact law of code
    ``law``, :func:`contact_repulsion`) plus depletion [force]."""
    f = contact_repulsion(r, ri + rj, f0, law)
    if pressure > 0:
        f = f + depletion_force(r, ri, rj, a, pressure)
    return f


def pair_range(ri: Real, rj: Real, a: float) -> Real:
    """Centre distance at and beyond which :func:`pair_force` is exactly zero [length]:
    (R_i + a) + (R_j + a), the reach of the exclusion spheres (>= R_i + R_j, the contact)."""
    return (ri + a) + (rj + a)


def viscous_weight(r: Real, rsum: Real, visc_range: float) -> Real:
    """1.0 where two droplets are viscously coupled (r < visc_range (R_i + R_j)), else 0.0."""
    return where(r < visc_range * rsum, 1.0, 0.0)


def wall_repulsion_durian(s: Real, radius: Real, f0: float, clamp: float) -> Real:
    """Wall repulsion of the original code along the wall normal [force]:
    F = f0 (1/s - 1/R) for s < R, with s clamped below at ``clamp``. Stiffness f0 / R^2 at
    contact."""
    sc = maximum(s, clamp)
    return where(s < radius, f0 * (1.0 / sc - 1.0 / radius), 0.0)


def wall_repulsion_linear(s: Real, radius: Real, f0: float, clamp: float) -> Real:
    """Linear wall spring along the wall normal [force]: F = f0 (1 - s/R) for s < R
    (``clamp`` unused, for a common signature). Stiffness f0 / R at contact."""
    return where(s < radius, f0 * (1.0 - s / radius), 0.0)


def wall_depletion_range(radius: Real, a: float) -> Real:
    """Wall distance at and beyond which :func:`wall_depletion_force` is exactly zero: R + 2a
    (the wall repulsion vanishes beyond R)."""
    return radius + 2 * a


def wall_depletion_force(s: Real, radius: Real, a: float, pressure: float) -> Real:
    """Depletion attraction toward a flat wall (negative = attractive) [force].

    The droplet's exclusion sphere (radius p = R + a) overlaps the wall's excluded slab (the
    layer of thickness a next to the wall) in a spherical cap of height h = R + 2a - s, volume
    V = pi h^2 (3p - h) / 3; F = -Pi pi h (2p - h). At contact (s = R) this is 4 pi Pi a R,
    about twice the pair value 2 pi Pi a R (1 + a / 2R).
    """
    p = radius + a
    h = minimum(maximum(radius + 2 * a - s, 0.0), 2 * p)
    return where(h > 0, -pressure * math.pi * h * (2 * p - h), 0.0)


def wall_viscous_weight(s: Real, radius: Real, visc_range: float) -> Real:
    """1.0 where a droplet is viscously coupled to a wall (s < visc_range R), else 0.0."""
    return where(s < visc_range * radius, 1.0, 0.0)


def segment_offset(
    px: Real, py: Real, ax: float, ay: float, bx: float, by: float
) -> tuple[Real, Real, Real]:
    """Offset of the point (px, py) from its closest point on the segment a -> b.

    Returns:
        (sx, sy, d2): the point minus its closest point on the segment, and the squared length.
    """
    abx = bx - ax
    aby = by - ay
    apx = px - ax
    apy = py - ay
    t = minimum(maximum((apx * abx + apy * aby) / (abx * abx + aby * aby), 0.0), 1.0)
    sx = apx - t * abx
    sy = apy - t * aby
    return sx, sy, sx * sx + sy * sy
