"""Cohesion strength F_c of a droplet pair and the cohesive length delta.

The paper defines, for its simulations, delta = sqrt(F_c / (rho g_s pi R)) with rho = 3 / (4 pi)
and F_c "the force needed to pull apart two particles from the equilibrium position". Two readings
of F_c are offered:

* ``"equilibrium"`` (default): the depletion force at the equilibrium overlap of a free pair, where
  the Durian spring balances the attraction, f0 (1 - r/2R) = |F_dep(r)|;
* ``"pulloff"``: the largest net attraction met while pulling the pair apart from equilibrium,
  which is the depletion force at contact r = 2R (the spring is zero there and F_dep falls with r).

delta comes out in units of R. The paper's Supplemental Table 2 (right) lists delta in units of the
diameter d = 2R: with the default a = 0.046, kT = 0.42 the equilibrium reading reproduces it
within 1 % as ``delta(...) / 2`` (see :func:`delta_over_d`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from .forces import depletion_force, repulsion_force
from .params import Interactions

RHO = 3.0 / (4.0 * math.pi)  # droplet density: a unit sphere has unit mass
READINGS = ("equilibrium", "pulloff")


def equilibrium_distance(inter: Interactions, radius: float = 1.0) -> float:
    """Centre distance r* < 2R of a free equal pair where repulsion balances depletion [length].

    Returns 2R when there is no attraction."""
    pressure = inter.osmotic_pressure
    if pressure == 0:
        return 2.0 * radius

    def net(r: float) -> float:
        return float(
            repulsion_force(r, 2 * radius, inter.f0)
            + depletion_force(r, radius, radius, inter.a, pressure)
        )

    lo = 2 * radius * 1e-3
    if net(lo) < 0:
        raise ValueError("depletion overwhelms the contact spring: no equilibrium overlap")
    return brentq(net, lo, 2 * radius, xtol=1e-15, rtol=1e-15, maxiter=500)


def cohesion_force(inter: Interactions, radius: float = 1.0, reading: str = "equilibrium") -> float:
    """F_c of an equal pair of radius ``radius`` [force] under ``reading`` (see module doc)."""
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}; got {reading!r}")
    pressure = inter.osmotic_pressure
    r = equilibrium_distance(inter, radius) if reading == "equilibrium" else 2.0 * radius
    return float(-depletion_force(np.float64(r), radius, radius, inter.a, pressure))


def delta(
    inter: Interactions, g_s: float, radius: float = 1.0, reading: str = "equilibrium"
) -> float:
    """Cohesive length delta = sqrt(F_c / (rho g_s pi R)) in units of R (length)."""
    if not g_s > 0:
        raise ValueError(f"g_s must be > 0, got {g_s!r}")
    return math.sqrt(cohesion_force(inter, radius, reading) / (RHO * g_s * math.pi * radius))


def delta_over_d(
    inter: Interactions, g_s: float, radius: float = 1.0, reading: str = "equilibrium"
) -> float:
    """delta in units of the diameter d = 2R: the unit of the paper's tabulated delta."""
    return delta(inter, g_s, radius, reading) / (2.0 * radius)


def w_over_delta(
    w_over_d: float,
    inter: Interactions,
    g_s: float,
    radius: float = 1.0,
    reading: str = "equilibrium",
) -> float:
    """w / delta with both in the same unit: (w/d) / (delta/d)."""
    return w_over_d / delta_over_d(inter, g_s, radius, reading)


def experiment_delta(A: float, delta_rho: float, g: float, tilt_rad: float) -> float:
    """Experimental cohesive length delta = sqrt(A / (delta_rho g sin(theta))) (SI units)."""
    return math.sqrt(A / (delta_rho * g * math.sin(tilt_rad)))
