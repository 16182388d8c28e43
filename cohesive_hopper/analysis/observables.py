"""Observables of single trials and piles, and the two-proportion test used to compare engines.

Pure functions on arrays (positions [n, 2], radii [n], exit times [s]).
"""

from __future__ import annotations

import math

import numpy as np


def discharge_rate(exit_times: np.ndarray, n: int, lo: float = 0.2, hi: float = 0.8) -> float:
    """Droplets per unit time between the lo*n-th and hi*n-th exits (the steady part of the
    flow) [1 / time]; NaN if the trial stopped (clogged) before the hi*n-th exit.

    Args:
        exit_times: sorted exit times of one trial [s].
        n: droplets in the trial.
        lo, hi: fractions of n bounding the steady window.
    """
    i1, i2 = int(round(lo * n)), int(round(hi * n))
    if len(exit_times) <= i2:
        return math.nan
    return (i2 - i1) / (exit_times[i2] - exit_times[i1])


def two_proportion_z(k1: int, n1: int, k2: int, n2: int) -> float:
    """Pooled two-proportion z of k1/n1 against k2/n2 (positive when k1/n1 is the larger).

    z = (p1 - p2) / sqrt(p (1 - p) (1/n1 + 1/n2)) with the pooled p = (k1 + k2) / (n1 + n2);
    0.0 when the pooled proportion is 0 or 1 (no evidence of a difference).
    """
    p = (k1 + k2) / (n1 + n2)
    if p in (0.0, 1.0):
        return 0.0
    return (k1 / n1 - k2 / n2) / math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))


def two_proportion_p(k1: int, n1: int, k2: int, n2: int) -> float:
    """Two-sided p-value of the pooled two-proportion z-test (:func:`two_proportion_z`) of
    k1/n1 against k2/n2; 1.0 when the pooled proportion is 0 or 1."""
    return math.erfc(abs(two_proportion_z(k1, n1, k2, n2)) / math.sqrt(2))


def cover_fraction(
    pos: np.ndarray, rad: np.ndarray, window: tuple[float, ...], m: int = 200
) -> float:
    """Area fraction of the rectangle ``window`` (x0, x1, y0, y1) covered by discs, counted on
    an m x m grid of points (positions [n, 2], radii [n])."""
    x0, x1, y0, y1 = window
    gx, gy = np.meshgrid(np.linspace(x0, x1, m), np.linspace(y0, y1, m))
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    d2 = ((pts[:, None, :] - pos[None]) ** 2).sum(-1)
    return float((d2 < rad[None] ** 2).any(1).mean())


def compression(pos: np.ndarray, rad: np.ndarray) -> float:
    """Mean (r / (R_i + R_j))^2 over overlapping pairs: the area factor that removes a soft
    pile's elastic compression (1 for a hard pile)."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    q = (d / (rad[:, None] + rad[None]))[np.triu_indices(len(rad), 1)]
    q = q[q < 1.0]
    return float(np.mean(q) ** 2) if q.size else 1.0
