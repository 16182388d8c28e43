"""Minima of chi2 profiles over a parameter on a log grid, with their one-sigma intervals.

:func:`profile_minimum` fits a parabola in log x through the lowest grid points of a profile;
:func:`spline_minimum` adds a part known only on the grid (a cubic spline through it) to a part
known exactly everywhere, and searches their sum. Both return a :class:`ProfileEstimate`, which
says whether the minimum is bracketed by the grid. The calibration of the depletion parameters
(:mod:`cohesive_hopper.analysis.table_fits`, :mod:`cohesive_hopper.campaigns.calibrate`) profiles
over the micelle radius a and a factor on F_c.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize


@dataclass(frozen=True)
class ProfileEstimate:
    """The minimum of a chi2 profile over log x (a or a factor on F_c).

    Attributes:
        value: estimate of x (the grid point of lowest chi2 when not bracketed).
        err_lo, err_hi: one-sigma interval of x from Delta chi2 = 1 on the parabola (NaN when
            not bracketed).
        chi2_min: chi2 at the estimate.
        bracketed: whether the minimum lies inside the grid (with a positive curvature).
        note: what limits the estimate.
    """

    value: float
    err_lo: float
    err_hi: float
    chi2_min: float
    bracketed: bool
    note: str = ""


def profile_minimum(x: Sequence[float], chi2: Sequence[float]) -> ProfileEstimate:
    """Minimum of chi2 against log x by a parabola through the lowest point and its neighbours.

    chi2(u) = A (u - u0)^2 + c with u = log x, fitted by least squares
    (:func:`scipy.optimize.curve_fit`) to the grid minimum and up to two neighbours on each
    side (three points are fitted exactly); the estimate is
    exp(u0), its interval exp(u0 -+ 1 / sqrt(A)). A minimum at an end of the grid, or a curvature
    A <= 0, is not bracketed: the grid point is returned with a note.
    """
    xs = np.asarray(x, float)
    cs = np.asarray(chi2, float)
    ok = np.isfinite(cs)
    if ok.sum() == 0:
        return ProfileEstimate(math.nan, math.nan, math.nan, math.nan, False, "no finite chi2")
    order = np.argsort(xs[ok])
    xs, cs = xs[ok][order], cs[ok][order]
    i = int(np.argmin(cs))
    if xs.size < 3 or i == 0 or i == xs.size - 1:
        side = "lower" if i == 0 else "upper"
        note = "fewer than 3 grid points" if xs.size < 3 else f"minimum at the {side} grid edge"
        return ProfileEstimate(float(xs[i]), math.nan, math.nan, float(cs[i]), False, note)
    lo, hi = max(0, i - 2), min(xs.size, i + 3)
    u = np.log(xs[lo:hi])
    c = cs[lo:hi]

    def par(uu: np.ndarray, A: float, u0: float, c0: float) -> np.ndarray:
        return A * (uu - u0) ** 2 + c0

    j = i - lo
    curv = (c[j - 1] + c[j + 1] - 2 * c[j]) / ((u[j + 1] - u[j - 1]) ** 2 / 2)
    with warnings.catch_warnings():
        # three points fit a parabola exactly; its covariance is not used
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        (A, u0, c0), _ = optimize.curve_fit(
            par, u, c, p0=(max(1e-6, curv), u[j], c[j]), maxfev=10000
        )
    if not A > 0:
        return ProfileEstimate(
            float(xs[i]), math.nan, math.nan, float(cs[i]), False, "no curvature"
        )
    s = 1.0 / math.sqrt(A)
    x0 = math.exp(u0)
    return ProfileEstimate(x0, x0 - math.exp(u0 - s), math.exp(u0 + s) - x0, float(c0), True)


def spline_minimum(
    x: Sequence[float], chi2_grid: Sequence[float], exact: Callable[[float], float]
) -> ProfileEstimate:
    """Minimum over x of chi2(x) = spline(x) + exact(x): one part known on a grid, one exactly.

    The grid part, ``chi2_grid`` at the points ``x`` (non-finite values dropped), is
    interpolated between them by a not-a-knot cubic spline in u = log x
    (:class:`scipy.interpolate.CubicSpline`: exact for a polynomial of degree <= 3; with three
    points, the parabola through them); ``exact(x)`` is evaluated wherever the search asks for
    it. Where the exact part is far sharper than the grid's spacing, a parabola through grid
    points of the total would not locate its minimum; this does.

    The minimum is searched over the grid's span by :func:`scipy.optimize.minimize_scalar`
    (bounded), started from the best of 64 log-spaced probes; the one-sigma interval is where
    chi2 rises by 1 (:func:`scipy.optimize.brentq`). The spline's own uncertainty (the
    sampling error of the grid part) is not propagated. A minimum at a grid end is not
    bracketed; with fewer than 3 grid points the best total among them is returned, not
    bracketed.
    """
    from scipy.interpolate import CubicSpline

    xs = np.asarray(x, float)
    cs = np.asarray(chi2_grid, float)
    ok = np.isfinite(cs)
    xs, cs = xs[ok], cs[ok]
    order = np.argsort(xs)
    xs, cs = xs[order], cs[order]
    if xs.size == 0:
        return ProfileEstimate(math.nan, math.nan, math.nan, math.nan, False, "no finite chi2")
    if xs.size < 3:
        tot = [c + exact(float(xi)) for xi, c in zip(xs, cs, strict=True)]
        i = int(np.argmin(tot))
        return ProfileEstimate(
            float(xs[i]), math.nan, math.nan, float(tot[i]), False, "fewer than 3 grid points"
        )
    u = np.log(xs)
    spline = CubicSpline(u, cs)

    @functools.lru_cache(maxsize=512)
    def total(uu: float) -> float:
        return float(spline(uu)) + exact(math.exp(uu))

    probes = np.linspace(u[0], u[-1], 64)
    vals = [total(float(p)) for p in probes]
    k = int(np.argmin(vals))
    lo, hi = probes[max(0, k - 1)], probes[min(probes.size - 1, k + 1)]
    res = optimize.minimize_scalar(
        lambda uu: total(float(uu)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-7}
    )
    u0, c0 = float(res.x), float(res.fun)
    x0 = math.exp(u0)
    edge = 1e-6 * (u[-1] - u[0])
    if u0 - u[0] < edge or u[-1] - u0 < edge:
        side = "lower" if u0 - u[0] < edge else "upper"
        return ProfileEstimate(
            x0, math.nan, math.nan, c0, False, f"minimum at the {side} grid edge"
        )

    def bound(end: float) -> float:
        if total(end) < c0 + 1.0:
            return math.nan
        return optimize.brentq(lambda uu: total(float(uu)) - c0 - 1.0, u0, end, xtol=1e-9)

    ul, uh = bound(float(u[0])), bound(float(u[-1]))
    note = "" if np.isfinite(ul) and np.isfinite(uh) else "Delta chi2 = 1 not reached in the grid"
    return ProfileEstimate(x0, x0 - math.exp(ul), math.exp(uh) - x0, c0, True, note)
