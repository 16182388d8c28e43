"""Energies of the force laws, the laws lifted to a batch, and the interaction range.

The laws themselves (contact, depletion, walls, closest points) are written once, in
:mod:`cohesive_hopper.model.laws`; this module adds what the reference and the tests build on them,
in tiers as in JAX-MD's ``energy.py``:

* the energy of each law (for the force-energy tests, F = -dU/dr by central differences);
* the laws lifted to a whole batch over a pair list (:func:`pair_kernel`, :func:`wall_kernel`),
  used by the NumPy backend and by pymunk's batched forces;
* :func:`interaction_range`, the cutoff of the neighbour lists.

References: see :mod:`cohesive_hopper.model.laws`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..model import laws
from ..model.params import Interactions

#: the laws, re-exported under the names the tests and the cohesion module use
repulsion_force = laws.contact_force
lens_volume_derivative = laws.lens_volume_derivative
depletion_force = laws.depletion_force
wall_depletion_force = laws.wall_depletion_force

#: the wall repulsion law of each ``Interactions.wall_law``
WALL_REPULSION: dict[str, Callable[..., np.ndarray]] = {
    "durian": laws.wall_repulsion_durian,
    "linear": laws.wall_repulsion_linear,
}


# ---------------------------------------------------------------------------------------------
# Scalar kernels (arrays broadcast elementwise)
# ---------------------------------------------------------------------------------------------


def repulsion_energy(r: np.ndarray, rsum: np.ndarray, f0: float) -> np.ndarray:
    """U = f0 (R_i + R_j - r)^2 / (2 (R_i + R_j)) for r < R_i + R_j, else 0."""
    return np.where(r < rsum, 0.5 * f0 * (rsum - r) ** 2 / rsum, 0.0)


def hertz_energy(r: np.ndarray, rsum: np.ndarray, f0: float) -> np.ndarray:
    """U = (2/5) f0 (R_i + R_j) (1 - r / (R_i + R_j))^(5/2) for r < R_i + R_j, else 0 (the
    energy of :func:`~cohesive_hopper.model.laws.hertz_force`)."""
    o = np.maximum(1.0 - r / rsum, 0.0)
    return np.where(r < rsum, 0.4 * f0 * rsum * o**2.5, 0.0)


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


def depletion_energy(
    r: np.ndarray, ri: np.ndarray, rj: np.ndarray, a: float, pressure: float
) -> np.ndarray:
    """U = -Pi V(r) (see :func:`depletion_force`)."""
    return -pressure * lens_volume(r, ri + a, rj + a)


def wall_repulsion_force(s: np.ndarray, radius: np.ndarray, inter: Interactions) -> np.ndarray:
    """The wall repulsion of ``inter.wall_law`` (:data:`WALL_REPULSION`) [force]."""
    return WALL_REPULSION[inter.wall_law](s, radius, inter.f0, inter.wall_clamp)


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
    """The pair law lifted to a pair list: force along the separation and coupling weight.

    The contact repulsion is the law ``inter.contact_law`` (:func:`laws.contact_repulsion`).

    Args:
        d: centre distances [P]; ri, rj: radii of the pair members [P].

    Returns:
        (f, wv): force magnitude (positive = repulsive) [P] and 1.0 where the pair is viscously
        coupled (d < visc_range (R_i + R_j)), else 0.0 [P].
    """
    law = laws.CONTACT_LAW_CODES[inter.contact_law]
    f = laws.pair_force(d, ri, rj, inter.f0, inter.a, pressure, law)
    return f, laws.viscous_weight(d, ri + rj, inter.visc_range)


def wall_kernel(
    s: np.ndarray,
    radius: np.ndarray,
    inter: Interactions,
    pressure: float,
    repulsion: Callable[..., np.ndarray],
    attraction: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The wall law lifted to arrays: force along the normal (positive = away from the wall)
    and coupling weight, for centre-to-wall distances ``s`` (any shape, ``radius`` broadcast).

    ``repulsion`` (one of :data:`WALL_REPULSION`) and ``attraction`` (walls attract by
    depletion) are the choices the simulator made when it was built.
    """
    f = repulsion(s, radius, inter.f0, inter.wall_clamp)
    if attraction:
        f = f + laws.wall_depletion_force(s, radius, inter.a, pressure)
    return f, laws.wall_viscous_weight(s, radius, inter.visc_range)


def interaction_range(r_max: float, inter: Interactions) -> float:
    """Largest centre distance at which two droplets of radius <= r_max interact [length]:
    contact 2R, depletion 2R + 2a, viscous coupling visc_range 2R."""
    return max(2 * r_max + 2 * inter.a, inter.visc_range * 2 * r_max)
