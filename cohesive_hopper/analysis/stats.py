"""Error bars of the observables: clogging probability and mean avalanche size.

The paper (Figs. 2, 3) draws the error of P_c "for a Poisson process" with N = 100 trials per
point, and the error of <s> as the standard error of the mean. Offered here: that Poisson error,
the binomial standard error, and the Wilson score interval (which stays inside [0, 1] and is not
zero at P_c = 0 or 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _counts(clogs: np.ndarray | int, trials: np.ndarray | int) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(clogs, float)
    n = np.asarray(trials, float)
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
        raise ValueError("need 0 <= clogs <= trials and trials >= 1")
    return k, n


def clog_probability(clogs: np.ndarray | int, trials: np.ndarray | int) -> np.ndarray:
    """P_c = clogs / trials (per point)."""
    k, n = _counts(clogs, trials)
    return k / n


def poisson_error(clogs: np.ndarray | int, trials: np.ndarray | int) -> np.ndarray:
    """Poisson error of P_c, sqrt(clogs) / trials (the paper's error bars)."""
    k, n = _counts(clogs, trials)
    return np.sqrt(k) / n


def binomial_stderr(clogs: np.ndarray | int, trials: np.ndarray | int) -> np.ndarray:
    """Binomial standard error sqrt(P_c (1 - P_c) / trials)."""
    k, n = _counts(clogs, trials)
    p = k / n
    return np.sqrt(p * (1.0 - p) / n)


def wilson_interval(
    clogs: np.ndarray | int, trials: np.ndarray | int, z: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval (lo, hi) of P_c at ``z`` standard deviations (z = 1: ~68 %).

    lo, hi = (p + z^2 / 2n -+ z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n).
    Wilson, J. Am. Stat. Assoc. 22, 209 (1927), doi:10.1080/01621459.1927.10502953.
    """
    if not z > 0:
        raise ValueError(f"z must be > 0, got {z!r}")
    k, n = _counts(clogs, trials)
    p = k / n
    den = 1.0 + z**2 / n
    mid = (p + z**2 / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / den
    # the interval always holds p; keep it so against rounding at p = 0 or 1
    return np.minimum(mid - half, p), np.maximum(mid + half, p)


@dataclass(frozen=True)
class MeanSem:
    """Mean with its standard error over ``n`` samples."""

    mean: float
    sem: float
    n: int


def mean_sem(values: np.ndarray) -> MeanSem:
    """Mean and standard error of the mean, std(ddof=1) / sqrt(n) (NaN sem for n = 1).

    Args:
        values: samples [n], e.g. the avalanche sizes s of the trials of one point.
    """
    x = np.asarray(values, float).ravel()
    if x.size == 0:
        raise ValueError("values must hold at least one sample")
    sem = float(np.std(x, ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan")
    return MeanSem(mean=float(x.mean()), sem=sem, n=int(x.size))
