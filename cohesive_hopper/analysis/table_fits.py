"""The paper's Supplemental Tables 1 and 2 as statistics of a model: chi2 of the cohesive lengths
(Table 2) at a micelle radius a and kT, the kT that Table 2 sets at each a, Table 2's own best
(a, kT) and its Birge ratio, and chi2 of Eq. 1's g0 and b (Table 1) from clog counts.

The paper gives the cohesion of its simulations only through phi_c and the 19 cohesive lengths of
Supplemental Table 2 (right, delta(phi_c, g_s) in units of d); it does not give a or kT.

* **Table 2.** delta = sqrt(F_c / (rho g_s pi R)) / 2 with F_c the reading of the pair force
  (:mod:`cohesive_hopper.model.cohesion`). The table prints three significant figures, so each
  entry carries a rounding error, uniform over +-half a unit of its last digit (standard
  deviation u / sqrt(3)); chi2_T2 = sum ((delta_model - delta_table) / sd)^2 over the 19 entries
  (:func:`table2_chi2`). At a given a the kT that minimises chi2_T2 (:func:`kT_from_table2`,
  Brent's method in log kT) is "kT set by Table 2"; :func:`table2_minimum` is the best (a, kT)
  of Table 2 alone, :func:`birge_ratio` the factor its errors need to reach the model.
* **Table 1.** Eq. 1 fitted to one phi_c's clog counts at Fig. 2's g_s by binomial maximum
  likelihood (:func:`cohesive_hopper.analysis.fit_sigmoid`), and
  chi2 = r^T (C_model + C_paper)^-1 r, r = (g0 - g0_paper, b - b_paper), with C_model the fit's
  covariance (g0 and b correlated) and C_paper the table's errors squared (:func:`table1_chi2`).
* **Both.** :func:`combined_minimum`: the minimum over a of chi2_T1 (known on a grid of a, from
  trials) + chi2_T2 (exact), kT set by Table 2.

Arrays and numbers in, typed results out; the campaign that runs the trials is
:mod:`cohesive_hopper.campaigns.calibrate`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..model import data
from ..model.checks import check_choice, check_real
from ..model.cohesion import READINGS, delta_over_d, kT_for_force
from ..model.params import Interactions
from .fits import FitError, fit_sigmoid
from .profile import ProfileEstimate, spline_minimum


# -- Table 2 ---------------------------------------------------------------------------------
def table2() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(phi_c, g_s, delta/d, rounding sd) of the 19 entries of Supplemental Table 2 (right).

    The entries print three significant figures: sd = 0.5 * 10^(floor(log10 delta) - 2) / sqrt(3).
    """
    t = data.load("table2_simulation")
    d = np.asarray(t["delta"], float)
    sd = 0.5 * 10.0 ** (np.floor(np.log10(d)) - 2) / math.sqrt(3.0)
    return np.asarray(t["phi_c"], float), np.asarray(t["g_s"], float), d, sd


def table2_chi2(
    a: float, kT: float, reading: str = "equilibrium", base: Interactions | None = None
) -> float:
    """chi2_T2 of (a, kT) against the 19 entries of Table 2 (see module doc)."""
    base = base or Interactions()
    phi, g, d, sd = table2()
    model = np.array(
        [
            delta_over_d(custom_interactions(base, a, kT, p), gs, reading=reading)
            for p, gs in zip(phi, g, strict=True)
        ]
    )
    return float(np.sum(((model - d) / sd) ** 2))


def custom_interactions(base: Interactions, a: float, kT: float, phi_c: float) -> Interactions:
    """``base`` with micelle radius ``a``, ``kT`` and ``phi_c``, calibration ``"custom"``."""
    return dataclasses.replace(base, a=a, kT=kT, phi_c=phi_c, calibration="custom")


def kT_from_table2(
    a: float, reading: str = "equilibrium", base: Interactions | None = None
) -> tuple[float, float]:
    """(kT, chi2_T2) with kT minimising chi2_T2 at micelle radius ``a`` [R].

    Brackets kT around the value that gives Table 2's F_c at phi_c = 1e-4, g_s = 0.01
    (delta/d = 1.04), then minimises in log kT with :func:`scipy.optimize.minimize_scalar`."""
    a = check_real("a", a, 0.0, 0.5, lo_open=True)
    check_choice("reading", reading, READINGS)
    base = base or Interactions()
    f_ref = 1.04**2 * 4.0 * (3.0 / (4.0 * math.pi)) * 0.01 * math.pi  # F_c = rho g pi R (2 delta)^2
    k0 = kT_for_force(custom_interactions(base, a, 1.0, 1e-4), a, f_ref, reading=reading)
    res = optimize.minimize_scalar(
        lambda lk: table2_chi2(a, math.exp(lk), reading, base),
        bounds=(math.log(k0) - 0.3, math.log(k0) + 0.3),
        method="bounded",
        options={"xatol": 1e-9},
    )
    return float(math.exp(res.x)), float(res.fun)


@functools.lru_cache(maxsize=8)
def table2_minimum(reading: str = "equilibrium") -> tuple[float, float, float, int]:
    """(a, kT, chi2_min, dof) of the best fit of Table 2 alone (dof = 19 - 2).

    Brent's method in log a over [0.005, 0.4] R of :func:`kT_from_table2`'s profile. A chi2_min
    above dof says the force law does not reproduce the table to its printed digits; the
    calibration then inflates the Table 2 errors by the Birge ratio sqrt(chi2_min / dof)."""
    check_choice("reading", reading, READINGS)
    res = optimize.minimize_scalar(
        lambda la: kT_from_table2(math.exp(la), reading)[1],
        bounds=(math.log(0.005), math.log(0.4)),
        method="bounded",
        options={"xatol": 1e-7},
    )
    a = float(math.exp(res.x))
    kT, chi2 = kT_from_table2(a, reading)
    return a, kT, chi2, 19 - 2


def birge_ratio(reading: str = "equilibrium") -> float:
    """max(1, sqrt(chi2_min / dof)) of Table 2 alone (see :func:`table2_minimum`)."""
    _, _, chi2, dof = table2_minimum(reading)
    return max(1.0, math.sqrt(chi2 / dof))


def table2_profile(
    a: float, reading: str = "equilibrium", base: Interactions | None = None
) -> float:
    """chi2_T2 at micelle radius ``a`` [R] with kT set by Table 2 (:func:`kT_from_table2`)."""
    return kT_from_table2(a, reading, base)[1]


# -- Table 1 ---------------------------------------------------------------------------------
def table1(scale: float = 1.0) -> dict[float, tuple[float, float, float, float]]:
    """phi_c -> (g0, g0_err, b, b_err) of Supplemental Table 1 (right), g values times ``scale``
    (phi_c keys unscaled)."""
    t = data.load("table1_simulation")
    return {
        float(p): (g0 * scale, ge * scale, b * scale, be * scale)
        for p, g0, ge, b, be in zip(
            t["phi_c"], t["g0"], t["g0_err"], t["b"], t["b_err"], strict=True
        )
    }


@dataclass(frozen=True)
class PhiFit:
    """Eq. 1 fitted at one phi_c and its distance to Table 1.

    Attributes:
        phi_c: cohesion (unscaled).
        g0, g0_err, b, b_err: fitted values and standard errors (NaN when the fit failed).
        chi2: r^T (C_model + C_paper)^-1 r (NaN when the fit failed).
        note: why a fit failed, else "".
    """

    phi_c: float
    g0: float
    g0_err: float
    b: float
    b_err: float
    chi2: float
    note: str = ""


def table1_chi2(
    g: np.ndarray, clogs: np.ndarray, trials: np.ndarray, paper: tuple[float, float, float, float]
) -> PhiFit:
    """Fit Eq. 1 to one phi_c's clog counts and compare with its Table 1 row ``paper``.

    Args:
        g: g_s of the points [m]; clogs, trials: counts per point [m].
        paper: (g0, g0_err, b, b_err) of the paper.
    """
    g0p, g0pe, bp, bpe = paper
    try:
        fit = fit_sigmoid(g, clogs, trials)
    except FitError as e:
        return PhiFit(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, str(e))
    r = fit.value - np.array([g0p, bp])
    cov = fit.covariance + np.diag([g0pe**2, bpe**2])
    chi2 = float(r @ np.linalg.solve(cov, r))
    (g0, g0e), (b, be) = fit["g0"], fit["b"]
    # near-separated counts: the fit converges but its errors are not a Gaussian approximation
    note = "b not determined (stderr > value): more trials near g0" if be > b else ""
    return PhiFit(math.nan, g0, g0e, b, be, chi2, note)


# -- both ------------------------------------------------------------------------------------
def combined_minimum(
    a: Sequence[float],
    chi2_t1: Sequence[float],
    t2_weight: float = 1.0,
    reading: str = "equilibrium",
    base: Interactions | None = None,
) -> ProfileEstimate:
    """Minimum over a of chi2(a) = chi2_T1(a) + t2_weight * chi2_T2(a), kT set by Table 2.

    Only chi2_T1 needs trials; it is known at the grid points ``a`` and interpolated between
    them by a not-a-knot cubic spline in u = log a (:class:`scipy.interpolate.CubicSpline`:
    exact for a polynomial of degree <= 3; with three points, the parabola through them).
    chi2_T2 is evaluated exactly wherever the search asks for it (:func:`table2_profile`).
    Table 2 is far sharper than Table 1 here (Delta chi2_T2 = 1 at about +-0.6 % in a), so a
    parabola through grid points of the total would not locate its minimum; this does.

    The search and the interval are :func:`~cohesive_hopper.analysis.profile.spline_minimum`'s
    (chi2_T1 the grid part, chi2_T2 the exact one); the spline's own uncertainty (the sampling
    error of chi2_T1) is not propagated. A minimum at a grid end is not bracketed.
    """
    return spline_minimum(a, chi2_t1, lambda x: t2_weight * table2_profile(x, reading, base))
