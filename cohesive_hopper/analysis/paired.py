"""Paired comparisons of two numerical settings run on the same seeds, and order by refinement.

Two settings run on the same seeds start from the same droplet radii and placement, so their
outcomes are pairs (a_i, b_i). A paired statistic works on the differences b_i - a_i; when the
pairs are correlated its variance is smaller than that of two independent samples of the same
size, and a smaller difference becomes detectable. When they are not (a chaotic flow that has
forgotten its start), the paired design gains nothing, and these functions show that too.

* binary outcomes (clogged or not): the discordant fraction (pairs whose outcome differs) with a
  Wilson interval; the difference of the two proportions with the Wald interval of matched pairs
  and McNemar's exact test (a binomial test on the discordant pairs);
* real outcomes (avalanche size s, discharge time): the mean difference and the mean absolute
  difference, each with a Student t interval;
* the smallest difference a two-sided test at level ``alpha`` detects with power ``power`` in the
  paired and in the independent design at the same number of trials (normal approximation);
* the order p of a method from errors at several steps, err ~ C h^p (least squares in log-log,
  and the local orders between successive refinements).

References: McNemar, Psychometrika 12, 153 (1947), doi:10.1007/BF02295996; Agresti, Categorical
Data Analysis, 3rd ed. (Wiley 2013), section 11.1 (matched-pairs proportions); Connor,
Biometrics 43, 207 (1987), doi:10.2307/2531961 (sample size of McNemar's test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from ..model.checks import check_int, check_real


@dataclass(frozen=True)
class Interval:
    """An estimate with a two-sided confidence interval.

    Attributes:
        value: the point estimate.
        lo: lower end of the interval.
        hi: upper end of the interval.
        level: confidence level of the interval (e.g. 0.95).
        n: number of pairs it is computed from.
    """

    value: float
    lo: float
    hi: float
    level: float
    n: int


@dataclass(frozen=True)
class PairedBinary:
    """Paired comparison of two binary outcomes (b against a) on the same n seeds.

    Attributes:
        n: pairs.
        n01: pairs with a = 0, b = 1.
        n10: pairs with a = 1, b = 0.
        discordant: fraction (n01 + n10) / n with its Wilson interval.
        difference: p_b - p_a = (n01 - n10) / n with its matched-pairs Wald interval.
        p_value: two-sided exact McNemar p-value (binomial test of n01 among n01 + n10 at 1/2;
            1 when no pair is discordant).
    """

    n: int
    n01: int
    n10: int
    discordant: Interval
    difference: Interval
    p_value: float


@dataclass(frozen=True)
class PairedReal:
    """Paired comparison of a real outcome (b against a) on the same n seeds.

    Attributes:
        n: pairs.
        difference: mean of d_i = b_i - a_i with its Student t interval (n - 1 dof).
        abs_difference: mean of |d_i| with its Student t interval.
        sd_difference: sample standard deviation of d_i (ddof = 1).
        sd_a: sample standard deviation of a (ddof = 1).
        sd_b: sample standard deviation of b (ddof = 1).
        correlation: Pearson correlation of a and b (NaN if either is constant).
    """

    n: int
    difference: Interval
    abs_difference: Interval
    sd_difference: float
    sd_a: float
    sd_b: float
    correlation: float


def _level(level: float) -> float:
    return check_real("level", level, 0.0, 1.0, lo_open=True, hi_open=True)


def _z(level: float) -> float:
    return float(stats.norm.ppf(0.5 + 0.5 * level))


def _pairs(a: np.ndarray, b: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(a, float).ravel()
    y = np.asarray(b, float).ravel()
    if x.shape != y.shape:
        raise ValueError(
            f"{name}: a and b must hold the same number of pairs, got {x.size} and {y.size}"
        )
    if x.size < 2:
        raise ValueError(f"{name}: need at least 2 pairs, got {x.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError(f"{name}: outcomes must be finite")
    return x, y


def wilson(k: int, n: int, level: float = 0.95) -> Interval:
    """Wilson score interval of a proportion k / n at confidence ``level``.

    (p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n), z the two-sided normal quantile.
    Wilson, J. Am. Stat. Assoc. 22, 209 (1927), doi:10.1080/01621459.1927.10502953.
    """
    n = check_int("n", n, 1)
    k = check_int("k", k, 0, n)
    z = _z(_level(level))
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return Interval(p, min(mid - half, p), max(mid + half, p), level, n)


def independent_difference(k1: int, n1: int, k2: int, n2: int, level: float = 0.95) -> Interval:
    """Difference p2 - p1 of two independent proportions (k1 / n1, k2 / n2) with Newcombe's
    hybrid score interval (his method 10): from the Wilson intervals (l_i, u_i) of each,

        p2 - p1 - sqrt((p2 - l2)^2 + (u1 - p1)^2),  p2 - p1 + sqrt((u2 - p2)^2 + (p1 - l1)^2).

    The interval of two settings whose outcomes on the same seeds are uncorrelated (as at full
    size, where the flow forgets its start), with each sample used whole. ``n`` of the result is
    n1 + n2; ``level`` is the result's.

    Newcombe, Stat. Med. 17, 873 (1998), "Interval estimation for the difference between
    independent proportions: comparison of eleven methods".
    """
    a = wilson(k1, n1, level)
    b = wilson(k2, n2, level)
    d = b.value - a.value
    lo = d - float(np.hypot(b.value - b.lo, a.hi - a.value))
    hi = d + float(np.hypot(b.hi - b.value, a.value - a.lo))
    return Interval(d, lo, hi, a.level, n1 + n2)


def paired_binary(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> PairedBinary:
    """Compare two binary outcomes on the same seeds (e.g. clogged under two numerics).

    The difference of the proportions, d = (n01 - n10) / n, has the matched-pairs variance
    var(d) = ((n01 + n10) / n - d^2) / n (Agresti 2013, Eq. 11.2); its Wald interval is
    d -+ z sqrt(var(d)), clipped to [-1, 1]. McNemar's exact test conditions on the discordant
    pairs: n01 ~ Binomial(n01 + n10, 1/2) under "no difference".

    Args:
        a: outcomes of the reference [n], 0/1 or bool.
        b: outcomes of the compared setting on the same seeds [n].
        level: confidence level of the intervals.

    Returns:
        A :class:`PairedBinary`.
    """
    level = _level(level)
    x, y = _pairs(a, b, "paired_binary")
    if not np.all(np.isin(x, (0.0, 1.0))) or not np.all(np.isin(y, (0.0, 1.0))):
        raise ValueError("paired_binary: outcomes must be 0/1 (or bool)")
    n = x.size
    n01 = int(np.sum((x == 0) & (y == 1)))
    n10 = int(np.sum((x == 1) & (y == 0)))
    d = (n01 - n10) / n
    var = max((n01 + n10) / n - d * d, 0.0) / n
    half = _z(level) * np.sqrt(var)
    diff = Interval(d, max(d - half, -1.0), min(d + half, 1.0), level, n)
    m = n01 + n10
    p_value = 1.0 if m == 0 else float(stats.binomtest(n01, m, 0.5).pvalue)
    return PairedBinary(n, n01, n10, wilson(m, n, level), diff, p_value)


def _t_interval(v: np.ndarray, level: float) -> Interval:
    n = v.size
    m = float(v.mean())
    se = float(v.std(ddof=1) / np.sqrt(n))
    half = float(stats.t.ppf(0.5 + 0.5 * level, n - 1)) * se
    return Interval(m, m - half, m + half, level, n)


def _nonnegative(iv: Interval) -> Interval:
    # a mean of absolute values is >= 0: the symmetric t interval is cut there
    return Interval(iv.value, max(iv.lo, 0.0), iv.hi, iv.level, iv.n)


def paired_real(a: np.ndarray, b: np.ndarray, level: float = 0.95) -> PairedReal:
    """Compare a real outcome on the same seeds (e.g. avalanche size s, discharge time).

    The mean difference and the mean absolute difference each get the Student t interval
    mean -+ t_{n-1} sd / sqrt(n) (for |d| an approximation that needs n of a few tens; its lower
    end is cut at 0).

    Args:
        a: outcomes of the reference [n].
        b: outcomes of the compared setting on the same seeds [n].
        level: confidence level of the intervals.

    Returns:
        A :class:`PairedReal`.
    """
    level = _level(level)
    x, y = _pairs(a, b, "paired_real")
    d = y - x
    sa, sb = float(x.std(ddof=1)), float(y.std(ddof=1))
    corr = float(np.corrcoef(x, y)[0, 1]) if sa > 0 and sb > 0 else float("nan")
    return PairedReal(
        n=x.size,
        difference=_t_interval(d, level),
        abs_difference=_nonnegative(_t_interval(np.abs(d), level)),
        sd_difference=float(d.std(ddof=1)),
        sd_a=sa,
        sd_b=sb,
        correlation=corr,
    )


def _z_sum(alpha: float, power: float) -> float:
    alpha = check_real("alpha", alpha, 0.0, 1.0, lo_open=True, hi_open=True)
    power = check_real("power", power, 0.0, 1.0, lo_open=True, hi_open=True)
    return float(stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power))


def detectable_difference_paired(
    n: int, discordant: float, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Smallest |p_b - p_a| the paired (McNemar) design detects with n pairs.

    Normal approximation with the variance under the alternative at small differences:
    var(d) ~ psi / n for a discordant fraction psi (Connor 1987), so
    delta = (z_{1 - alpha/2} + z_power) sqrt(psi / n).

    Args:
        n: pairs (>= 1).
        discordant: fraction of discordant pairs psi in [0, 1].
        alpha: two-sided level of the test.
        power: probability of detecting a difference of the returned size.

    Returns:
        The detectable difference of proportions.
    """
    n = check_int("n", n, 1)
    psi = check_real("discordant", discordant, 0.0, 1.0)
    return _z_sum(alpha, power) * float(np.sqrt(psi / n))


def detectable_difference_independent(
    n: int, p: float, alpha: float = 0.05, power: float = 0.8
) -> float:
    """Smallest |p_b - p_a| two independent samples of n trials each detect (two-proportion z).

    delta = (z_{1 - alpha/2} + z_power) sqrt(2 p (1 - p) / n), p the common proportion. Two
    settings whose outcomes on the same seeds are independent have discordant fraction
    2 p (1 - p), and the paired formula gives the same number: pairing pays only below that.

    Args:
        n: trials per setting (>= 1).
        p: the proportion (e.g. P_c of the reference) in [0, 1].
        alpha: two-sided level of the test.
        power: probability of detecting a difference of the returned size.
    """
    n = check_int("n", n, 1)
    p = check_real("p", p, 0.0, 1.0)
    return _z_sum(alpha, power) * float(np.sqrt(2 * p * (1 - p) / n))


def detectable_mean_difference(n: int, sd: float, alpha: float = 0.05, power: float = 0.8) -> float:
    """Smallest mean difference a z test detects from n samples of standard deviation ``sd``.

    delta = (z_{1 - alpha/2} + z_power) sd / sqrt(n). Paired design: sd = sd(b - a).
    Independent design with n trials each: sd = sqrt(sd_a^2 + sd_b^2).
    """
    n = check_int("n", n, 1)
    sd = check_real("sd", sd, 0.0)
    return _z_sum(alpha, power) * sd / float(np.sqrt(n))


@dataclass(frozen=True)
class OrderFit:
    """Observed order of convergence err ~ C h^p.

    Attributes:
        order: least-squares slope of log err against log h.
        stderr: its standard error (NaN with two points).
        constant: C = exp(intercept).
        local: local orders log(e_i / e_{i+1}) / log(h_i / h_{i+1}) between successive steps,
            in the order of increasing h [m - 1].
    """

    order: float
    stderr: float
    constant: float
    local: np.ndarray


def observed_order(h: np.ndarray, err: np.ndarray) -> OrderFit:
    """Order of convergence from errors at several step sizes (refinement study).

    Args:
        h: step sizes [m], positive and distinct (any order).
        err: errors at those steps [m], positive.

    Returns:
        An :class:`OrderFit`; for err = C h^p exactly, order = p and every local order = p.
    """
    h = np.asarray(h, float).ravel()
    e = np.asarray(err, float).ravel()
    if h.shape != e.shape or h.size < 2:
        raise ValueError(
            f"observed_order: need >= 2 (h, err) pairs of equal length, got {h.size} and {e.size}"
        )
    if not (np.all(np.isfinite(h)) and np.all(h > 0) and np.all(np.isfinite(e)) and np.all(e > 0)):
        raise ValueError("observed_order: h and err must be finite and > 0")
    if np.unique(h).size != h.size:
        raise ValueError("observed_order: step sizes h must be distinct")
    o = np.argsort(h)
    lh, le = np.log(h[o]), np.log(e[o])
    A = np.column_stack([lh, np.ones_like(lh)])
    coef, *_ = np.linalg.lstsq(A, le, rcond=None)
    if h.size > 2:
        resid = le - A @ coef
        s2 = float(resid @ resid) / (h.size - 2)
        stderr = float(np.sqrt(s2 / np.sum((lh - lh.mean()) ** 2)))
    else:
        stderr = float("nan")
    local = np.diff(le) / np.diff(lh)
    return OrderFit(float(coef[0]), stderr, float(np.exp(coef[1])), local)
