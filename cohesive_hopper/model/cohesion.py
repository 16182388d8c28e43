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

Calibrations (a, kT and the reading of F_c) are named choices in :data:`CALIBRATIONS`; the name
is a field of :class:`~cohesive_hopper.model.params.Interactions` (``interactions.calibration``), so
it is stored with every trial and stores of different calibrations get different point keys.
:func:`use_calibration` selects one by name; any other (a, kT) is ``"custom"``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq

from .calibrations import CALIBRATIONS, DEFAULT_CALIBRATION, Calibration  # noqa: F401
from .laws import contact_force as repulsion_force
from .laws import depletion_force
from .params import Interactions, Params

RHO = 3.0 / (4.0 * math.pi)  # droplet density: a unit sphere has unit mass
READINGS = ("equilibrium", "pulloff")


def calibration_of(inter: Interactions) -> Calibration | None:
    """The named calibration of ``inter``, or None for ``"custom"``."""
    return CALIBRATIONS.get(inter.calibration)


def use_calibration(params: Params, name: str) -> Params:
    """``params`` with the calibration ``name`` (a, kT and the name) in place of its own."""
    if name not in CALIBRATIONS:
        raise ValueError(
            f"calibration must be one of {', '.join(CALIBRATIONS)}; got {name!r} "
            "(for other a, kT set interactions.calibration='custom')"
        )
    cal = CALIBRATIONS[name]
    return params.updated({"interactions.a": cal.a, "kT": cal.kT, "calibration": name})


def _reading(inter: Interactions, reading: str | None) -> str:
    if reading is None:
        cal = calibration_of(inter)
        return cal.reading if cal is not None else "equilibrium"
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}; got {reading!r}")
    return reading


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


def cohesion_force(inter: Interactions, radius: float = 1.0, reading: str | None = None) -> float:
    """F_c of an equal pair of radius ``radius`` [force] under ``reading`` (see module doc).

    ``reading`` None takes the reading of ``inter``'s calibration (``"equilibrium"`` for
    ``"custom"``)."""
    reading = _reading(inter, reading)
    pressure = inter.osmotic_pressure
    r = equilibrium_distance(inter, radius) if reading == "equilibrium" else 2.0 * radius
    return float(-depletion_force(np.float64(r), radius, radius, inter.a, pressure))


def delta(
    inter: Interactions, g_s: float, radius: float = 1.0, reading: str | None = None
) -> float:
    """Cohesive length delta = sqrt(F_c / (rho g_s pi R)) in units of R (length)."""
    if not g_s > 0:
        raise ValueError(f"g_s must be > 0, got {g_s!r}")
    return math.sqrt(cohesion_force(inter, radius, reading) / (RHO * g_s * math.pi * radius))


def delta_over_d(
    inter: Interactions, g_s: float, radius: float = 1.0, reading: str | None = None
) -> float:
    """delta in units of the diameter d = 2R: the unit of the paper's tabulated delta."""
    return delta(inter, g_s, radius, reading) / (2.0 * radius)


def kT_for_force(
    inter: Interactions, a: float, force: float, radius: float = 1.0, reading: str = "equilibrium"
) -> float:
    """kT that gives the pair force F_c = ``force`` at micelle radius ``a`` [force * length].

    Everything else (phi_c, f0) from ``inter``. F_c grows monotonically with kT (the osmotic
    pressure Pi = phi_c kT / (4/3 pi a^3) is linear in kT), so the root is bracketed and found
    by Brent's method. Used to compare depletion ranges at the same bond strength.

    Raises:
        ValueError: phi_c = 0 (no attraction to tune), or ``force`` not reachable before the
            attraction overwhelms the contact spring.
    """
    if not inter.phi_c > 0:
        raise ValueError(f"phi_c must be > 0 to set kT by the force, got {inter.phi_c!r}")
    if not force > 0:
        raise ValueError(f"force must be > 0, got {force!r}")

    def fc(kt: float) -> float:
        trial = dataclasses.replace(inter, a=a, kT=kt, calibration="custom")
        return cohesion_force(trial, radius, reading) - force

    hi = 1e-6
    while fc(hi) < 0:
        hi *= 2.0
        if hi > 1e6:
            raise ValueError(f"no kT up to 1e6 gives F_c = {force!r} at a = {a!r}")
    return brentq(fc, 0.0, hi, xtol=1e-14, rtol=1e-13, maxiter=500)
