"""Clog hazard per droplet and the avalanche-size law (the assumption behind Eq. 6).

A trial is a sequence of droplets leaving the hopper. Droplet k (k = 1 ... N, in order of exit)
is an *exposure*: the hopper either lets it out or clogs in front of it. A trial that clogged
after s droplets left has the event at exposure T = s + 1; a trial that emptied survived all N
exposures and is *censored* at T = N. The per-droplet clog hazard is

    h_k = P(clog at exposure k | the first k - 1 droplets left),

estimated, with R_k trials at risk at exposure k (T >= k) and d_k clogs there, by the life table
h_k = d_k / R_k, pooled over bins of droplets, or cumulatively by Nelson-Aalen
H(k) = sum_{j <= k} d_j / R_j and Kaplan-Meier S(k) = prod_{j <= k} (1 - d_j / R_j) (Kaplan &
Meier 1958, doi:10.1080/01621459.1958.10501452; the library ``lifelines``, Davidson-Pilon 2019,
doi:10.21105/joss.01317, with its confidence bands). The same hazard read against the droplets
left in the hopper is h at left = N - k + 1.

Eq. 6 of the paper, P_c(N) = 1 - exp(-N / <s>), follows from a *constant* hazard h: the
avalanche size is then geometric, P(s = j) = (1 - h)^j h, <s> = (1 - h) / h, and the hopper
empties with probability (1 - h)^N ~ exp(-N / <s>). :func:`geometric_gof` tests that law on the
sizes (Pearson chi-square on grouped cells, one degree of freedom taken by the fitted h, and a
parametric-bootstrap Kolmogorov-Smirnov test that refits h on every resample, so the fitted
parameter is accounted for exactly); :func:`fit_gompertz` fits the alternative of a hazard that
changes as the hopper empties, cloglog(h_k) = alpha + beta x_k with x_k = (k - 1) / N (a discrete
Gompertz law, as reported by Tao, Wilson & Weeks, PRE 104, 044909 (2021),
doi:10.1103/PhysRevE.104.044909, for soft frictionless particles), and its likelihood-ratio test
against beta = 0.

Everything here works on arrays (sizes, clog flags, N); ``lifelines`` is needed only by
:func:`nelson_aalen` and :func:`kaplan_meier` (extra ``survival``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from ..model.checks import check_int, check_real, check_seed


def _lifelines():
    try:
        import lifelines
    except ImportError as e:
        raise ImportError(
            "Kaplan-Meier and Nelson-Aalen estimates need lifelines: "
            "pip install cohesive-hopper[survival]"
        ) from e
    return lifelines


@dataclass(frozen=True)
class Avalanches:
    """Outcomes of the trials of one parameter point.

    Attributes:
        s: avalanche sizes, droplets out before the clog (N for an emptied hopper) [k].
        clogged: whether each trial clogged [k].
        n: droplets per trial N.
    """

    s: np.ndarray
    clogged: np.ndarray
    n: int

    @property
    def exposure(self) -> np.ndarray:
        """T per trial: s + 1 for a clog (the droplet it stopped), N for an emptied hopper [k]."""
        return np.where(self.clogged, self.s + 1, self.n)

    def at_risk(self) -> tuple[np.ndarray, np.ndarray]:
        """(R_k, d_k) for k = 1 ... N: trials at risk at exposure k and clogs there, each [N]."""
        T = self.exposure
        R = np.cumsum(np.bincount(T, minlength=self.n + 1)[::-1])[::-1][1 : self.n + 1]
        d = np.bincount(T[self.clogged], minlength=self.n + 1)[1 : self.n + 1]
        return R.astype(float), d.astype(float)


def avalanches(s: np.ndarray, clogged: np.ndarray, n: int) -> Avalanches:
    """Validated :class:`Avalanches`: 0 <= s < N for clogs, s = N for emptied hoppers."""
    n = check_int("n", n, 1, None)
    s = np.asarray(s)
    clogged = np.asarray(clogged, bool)
    if s.ndim != 1 or s.shape != clogged.shape or s.size == 0:
        raise ValueError(
            f"s and clogged must be 1-d arrays of the same non-zero length, got shapes "
            f"{s.shape} and {clogged.shape}"
        )
    if not np.all(s == np.round(s)):
        raise ValueError("s must hold whole numbers of droplets")
    s = s.astype(np.int64)
    if np.any(s[clogged] < 0) or np.any(s[clogged] >= n):
        raise ValueError(f"a clogged trial must have 0 <= s < n = {n}")
    if np.any(s[~clogged] != n):
        raise ValueError(f"a trial that did not clog must have emptied the hopper: s = n = {n}")
    return Avalanches(s=s, clogged=clogged, n=n)


# -- estimates of the hazard -----------------------------------------------------------------
@dataclass(frozen=True)
class LifeTable:
    """Per-droplet clog hazard pooled over bins of exposures.

    Attributes:
        lo, hi: first and last exposure k of each bin [b]; the droplets discharged before the
            exposure run from lo - 1 to hi - 1, the droplets left from N - lo + 1 to N - hi + 1.
        exposures: droplet exposures in the bin, sum of R_k [b].
        events: clogs in the bin, sum of d_k [b].
        hazard: events / exposures [b].
        hazard_lo, hazard_hi: exact (Garwood) Poisson confidence interval [b].
        level: confidence level of the interval.
    """

    lo: np.ndarray
    hi: np.ndarray
    exposures: np.ndarray
    events: np.ndarray
    hazard: np.ndarray
    hazard_lo: np.ndarray
    hazard_hi: np.ndarray
    level: float
    n: int

    @property
    def discharged_mid(self) -> np.ndarray:
        """Mid-bin droplets discharged before the exposure, (lo + hi) / 2 - 1 [b]."""
        return (self.lo + self.hi) / 2.0 - 1.0

    @property
    def left_mid(self) -> np.ndarray:
        """Mid-bin droplets left in the hopper at the exposure, N - discharged_mid [b]."""
        return self.n - self.discharged_mid


def life_table(av: Avalanches, width: int = 10, level: float = 0.95) -> LifeTable:
    """Life-table estimate of the per-droplet clog hazard in bins of ``width`` exposures.

    Bins with no droplet at risk are dropped. The interval treats the clogs in a bin as Poisson
    with mean h * exposures: [chi2(a/2, 2d) / 2, chi2(1 - a/2, 2d + 2) / 2] / exposures.
    """
    width = check_int("width", width, 1, av.n)
    level = check_real("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    R, d = av.at_risk()
    edges = np.arange(1, av.n + 2, width)
    if edges[-1] != av.n + 1:
        edges = np.append(edges, av.n + 1)
    lo, hi = edges[:-1], edges[1:] - 1
    X = np.add.reduceat(R, lo - 1)
    E = np.add.reduceat(d, lo - 1)
    keep = X > 0
    lo, hi, X, E = lo[keep], hi[keep], X[keep], E[keep]
    alpha = 1.0 - level
    qlo = np.where(E > 0, stats.chi2.ppf(alpha / 2, 2 * E) / 2, 0.0)
    qhi = stats.chi2.ppf(1 - alpha / 2, 2 * E + 2) / 2
    return LifeTable(lo, hi, X, E, E / X, qlo / X, qhi / X, level, av.n)


@dataclass(frozen=True)
class Cumulative:
    """A cumulative estimate on the exposures k = 1 ... k_max with its confidence band.

    Attributes:
        k: exposures [m]; droplets discharged before them are k - 1, left N - k + 1.
        value: the estimate at k (Nelson-Aalen H(k) or Kaplan-Meier S(k)) [m].
        lo, hi: confidence band [m].
        level: its level.
    """

    k: np.ndarray
    value: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    level: float


def _fitted(fitter, av: Avalanches, level: float, attr: str) -> Cumulative:
    T = av.exposure
    fitter.fit(T, event_observed=av.clogged, alpha=1.0 - level, timeline=np.arange(av.n + 1))
    est = getattr(fitter, attr).iloc[:, 0].to_numpy()
    ci = fitter.confidence_interval_.to_numpy()
    k = np.arange(av.n + 1)
    keep = k >= 1
    return Cumulative(k[keep], est[keep], ci[keep, 0], ci[keep, 1], level)


def nelson_aalen(av: Avalanches, level: float = 0.95) -> Cumulative:
    """Nelson-Aalen cumulative hazard H(k) = sum_{j <= k} d_j / R_j with ``lifelines``' band.

    For a constant hazard h, H(k) ~ k h (exactly k h for small h and many trials)."""
    level = check_real("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    ll = _lifelines()
    return _fitted(
        ll.NelsonAalenFitter(nelson_aalen_smoothing=False), av, level, "cumulative_hazard_"
    )


def kaplan_meier(av: Avalanches, level: float = 0.95) -> Cumulative:
    """Kaplan-Meier survival S(k) = prod_{j <= k} (1 - d_j / R_j): P(the first k droplets leave),
    with ``lifelines``' (exponential Greenwood) band. S(N) estimates 1 - P_c(N)."""
    level = check_real("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    ll = _lifelines()
    return _fitted(ll.KaplanMeierFitter(), av, level, "survival_function_")


# -- the geometric law and its alternative ----------------------------------------------------
@dataclass(frozen=True)
class GeometricFit:
    """Maximum-likelihood constant hazard.

    Attributes:
        h: per-droplet clog probability, clogs / exposures.
        h_err: its standard error from the Fisher information E / h^2 + (X - E) / (1 - h)^2.
        mean_s: the implied mean avalanche size of an infinite hopper, (1 - h) / h (Eq. 5's <s>).
        pc: the implied clog probability 1 - (1 - h)^N (Eq. 6).
        loglik: log-likelihood at the optimum.
    """

    h: float
    h_err: float
    mean_s: float
    pc: float
    loglik: float


def _binom_loglik(R: np.ndarray, d: np.ndarray, h: np.ndarray) -> float:
    h = np.clip(h, 1e-300, 1.0 - 1e-16)
    return float(np.sum(d * np.log(h) + (R - d) * np.log1p(-h)))


def fit_geometric(av: Avalanches) -> GeometricFit:
    """The constant-hazard (geometric avalanche) fit: h = clogs / droplet exposures."""
    T = av.exposure
    E = float(av.clogged.sum())
    X = float(T.sum())
    h = E / X
    if E == 0 or E == X:
        err = math.nan
    else:
        err = 1.0 / math.sqrt(E / h**2 + (X - E) / (1 - h) ** 2)
    R, d = av.at_risk()
    return GeometricFit(
        h=h,
        h_err=err,
        mean_s=(1 - h) / h if h > 0 else math.inf,
        pc=1.0 - (1.0 - h) ** av.n,
        loglik=_binom_loglik(R, d, np.full_like(R, h)),
    )


@dataclass(frozen=True)
class GompertzFit:
    """Discrete Gompertz hazard cloglog(h_k) = alpha + beta x_k, x_k = (k - 1) / N.

    beta > 0: the hazard rises as the hopper empties; exp(beta) is the factor on
    -log(1 - h) between a full hopper and an empty one.

    Attributes:
        alpha, beta: estimates; alpha_err, beta_err their standard errors (inverse Fisher).
        loglik: log-likelihood at the optimum.
        lr: likelihood-ratio statistic 2 (loglik - loglik_geometric) for beta = 0.
        p_value: chi2(1) tail probability of ``lr``.
    """

    alpha: float
    beta: float
    alpha_err: float
    beta_err: float
    loglik: float
    lr: float
    p_value: float

    def hazard(self, x: np.ndarray) -> np.ndarray:
        """h at the discharged fraction x = (k - 1) / N [-]."""
        return -np.expm1(-np.exp(self.alpha + self.beta * np.asarray(x, float)))


def fit_gompertz(av: Avalanches) -> GompertzFit:
    """Binomial maximum likelihood of the discrete Gompertz hazard (a cloglog regression of the
    life table), by :func:`scipy.optimize.minimize` (BFGS) from the geometric fit; standard
    errors from the analytic Fisher information sum_k R_k (dh/deta)^2 / (h (1 - h)) x x^T."""
    R, d = av.at_risk()
    x = np.arange(av.n) / av.n
    geo = fit_geometric(av)
    if not 0 < geo.h < 1:
        raise ValueError("the hazard needs at least one clog and one droplet out to fit")

    def negll(th: np.ndarray) -> float:
        eta = np.clip(th[0] + th[1] * x, -700, 50)
        return -_binom_loglik(R, d, -np.expm1(-np.exp(eta)))

    start = np.array([math.log(-math.log1p(-geo.h)), 0.0])
    res = optimize.minimize(negll, start, method="BFGS")
    res = optimize.minimize(
        negll, res.x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12}
    )
    a, b = (float(v) for v in res.x)
    eta = a + b * x
    h = -np.expm1(-np.exp(eta))
    dh = np.exp(eta - np.exp(eta))  # dh/deta = (1 - h) e^eta
    w = R * dh**2 / np.clip(h * (1 - h), 1e-300, None)
    Xd = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(Xd.T @ (w[:, None] * Xd))
    ll = -float(res.fun)
    lr = max(0.0, 2.0 * (ll - geo.loglik))
    return GompertzFit(
        alpha=a,
        beta=b,
        alpha_err=float(math.sqrt(cov[0, 0])),
        beta_err=float(math.sqrt(cov[1, 1])),
        loglik=ll,
        lr=lr,
        p_value=float(stats.chi2.sf(lr, 1)),
    )


@dataclass(frozen=True)
class GeometricTest:
    """Goodness of fit of the geometric avalanche law (censored at N).

    Attributes:
        fit: the constant-hazard fit.
        chi2, dof, chi2_p: Pearson chi-square on grouped cells (expected >= ``min_expected``
            each, the emptied hoppers one cell), dof = cells - 2 (the fitted h takes one).
        ks, ks_p: the Kolmogorov-Smirnov distance between the empirical and fitted distributions
            of T (the censored mass at N + 1) and its parametric-bootstrap p value, h refitted on
            every resample.
        cells: (lo, hi, observed, expected) per chi-square cell; the censored cell has lo = hi =
            N + 1.
        n_boot: bootstrap resamples.
    """

    fit: GeometricFit
    chi2: float
    dof: int
    chi2_p: float
    ks: float
    ks_p: float
    cells: list[tuple[int, int, int, float]]
    n_boot: int


def _geometric_cdf(h: np.ndarray, n: int) -> np.ndarray:
    """CDF of T on 1 ... N + 1 (N + 1 = censored) for hazards h [B] -> [B, N + 1]."""
    k = np.arange(1, n + 1)
    cdf = -np.expm1(k[None, :] * np.log1p(-np.asarray(h, float)[:, None]))
    return np.concatenate([cdf, np.ones((cdf.shape[0], 1))], axis=1)


def _ks(counts: np.ndarray, h: np.ndarray, n: int) -> np.ndarray:
    """KS distance of the histograms ``counts`` [B, N + 2] (index = T) against geometric(h)."""
    m = counts.sum(axis=1, keepdims=True)
    emp = np.cumsum(counts[:, 1:], axis=1) / m
    return np.max(np.abs(emp - _geometric_cdf(h, n)), axis=1)


def geometric_gof(
    av: Avalanches, min_expected: float = 5.0, n_boot: int = 999, seed: int = 0
) -> GeometricTest:
    """Test the geometric law of the avalanche sizes (see module doc).

    Args:
        av: the trials of one point.
        min_expected: smallest expected count of a chi-square cell.
        n_boot: parametric-bootstrap resamples of the KS test (0: no KS test).
        seed: seed of the resamples.

    Returns:
        A :class:`GeometricTest`.
    """
    min_expected = check_real("min_expected", min_expected, 0.0, None, lo_open=True)
    n_boot = check_int("n_boot", n_boot, 0, 10**6)
    seed = check_seed("seed", seed)
    fit = fit_geometric(av)
    n, m = av.n, av.s.size
    T = np.where(av.clogged, av.s + 1, n + 1)  # censored trials at N + 1
    obs = np.bincount(T, minlength=n + 2)[1:]
    k = np.arange(1, n + 1)
    probs = np.append(fit.h * (1 - fit.h) ** (k - 1), (1 - fit.h) ** n)
    exp = m * probs
    # greedy grouping from k = 1 up; the censored cell stays alone unless too small
    cells: list[tuple[int, int, int, float]] = []
    lo, o, e = 1, 0, 0.0
    for i in range(n):
        o += int(obs[i])
        e += float(exp[i])
        if e >= min_expected:
            cells.append((lo, i + 1, o, e))
            lo, o, e = i + 2, 0, 0.0
    if e > 0 or o > 0:  # remainder joins the last cell
        if cells:
            c = cells.pop()
            cells.append((c[0], n, c[2] + o, c[3] + e))
        else:
            cells.append((1, n, o, e))
    cen = (n + 1, n + 1, int(obs[n]), float(exp[n]))
    if cen[3] >= min_expected or not cells:
        cells.append(cen)
    else:
        c = cells.pop()
        cells.append((c[0], n + 1, c[2] + cen[2], c[3] + cen[3]))
    ob = np.array([c[2] for c in cells], float)
    ex = np.array([c[3] for c in cells], float)
    chi2 = float(np.sum((ob - ex) ** 2 / ex))
    dof = len(cells) - 2
    chi2_p = float(stats.chi2.sf(chi2, dof)) if dof > 0 else math.nan

    counts = np.bincount(T, minlength=n + 2)[None, :]
    ks = float(_ks(counts, np.array([fit.h]), n)[0])
    ks_p = math.nan
    if n_boot and 0 < fit.h < 1:
        rng = np.random.default_rng(seed)
        Tb = np.minimum(rng.geometric(fit.h, size=(n_boot, m)), n + 1)
        ev = Tb <= n
        hb = ev.sum(axis=1) / np.minimum(Tb, n).sum(axis=1)
        cb = np.zeros((n_boot, n + 2))
        np.add.at(cb, (np.repeat(np.arange(n_boot), m), Tb.ravel()), 1.0)
        good = (hb > 0) & (hb < 1)
        kb = _ks(cb[good], hb[good], n)
        ks_p = float((np.sum(kb >= ks - 1e-12) + 1) / (kb.size + 1))
    return GeometricTest(fit, chi2, dof, chi2_p, ks, ks_p, cells, n_boot)


def simulate_avalanches(hazard: np.ndarray, trials: int, rng: np.random.Generator) -> Avalanches:
    """Synthetic trials with the per-exposure hazard ``hazard`` [N] (for tests and power).

    Each trial draws a uniform u_k per exposure and clogs at the first k with u_k < h_k.
    """
    hazard = np.asarray(hazard, float)
    if hazard.ndim != 1 or np.any((hazard < 0) | (hazard > 1)):
        raise ValueError("hazard must be a 1-d array of probabilities in [0, 1]")
    trials = check_int("trials", trials, 1, None)
    n = hazard.size
    hit = rng.random((trials, n)) < hazard[None, :]
    any_hit = hit.any(axis=1)
    first = np.argmax(hit, axis=1)
    s = np.where(any_hit, first, n)
    return avalanches(s, any_hit, n)


# -- hoppers of different N: which coordinate the hazard follows -----------------------------
#: coordinates of an exposure k of a hopper of N droplets (see :func:`binned_hazard`)
COORDINATES = ("left", "fraction", "discharged")


def exposure_coordinate(coordinate: str, n: int) -> np.ndarray:
    """The coordinate of the exposures k = 1 ... N of a hopper of N droplets [N]:

    * ``"left"``: droplets in the hopper as droplet k leaves (or clogs), L = N - k + 1;
    * ``"fraction"``: that number over N, L / N, in (0, 1];
    * ``"discharged"``: droplets out before it, k - 1.
    """
    k = np.arange(1, check_int("n", n, 1, None) + 1)
    if coordinate == "left":
        return (n - k + 1).astype(float)
    if coordinate == "fraction":
        return (n - k + 1) / n
    if coordinate == "discharged":
        return (k - 1).astype(float)
    raise ValueError(f"coordinate must be one of {', '.join(COORDINATES)}; got {coordinate!r}")


@dataclass(frozen=True)
class BinnedHazard:
    """The per-droplet clog hazard of one or more hoppers, pooled in bins of a coordinate.

    With ``shared`` the bins pool the exposures of every hopper (one hazard per bin: the model
    in which the hazard depends on the coordinate alone); otherwise each hopper has its own
    hazard in each bin (the model in which it depends on the coordinate and on N).

    Attributes:
        coordinate: ``"left"``, ``"fraction"`` or ``"discharged"`` (:func:`exposure_coordinate`).
        edges: bin edges of the coordinate [b + 1]; bin j holds edges[j] <= x < edges[j + 1].
        n: droplets of each hopper, in the order given [m].
        exposures, events: droplet exposures and clogs per hopper and bin [m, b].
        hazard, hazard_lo, hazard_hi: events / exposures and its exact Poisson interval, pooled
            over the hoppers [b] (NaN where a bin has no exposure).
        loglik: binomial log-likelihood of every exposure under the model.
        params: hazards the model estimates (non-empty bins: b of them shared, or per hopper).
        shared: the model above.
        level: level of the intervals.
    """

    coordinate: str
    edges: np.ndarray
    n: np.ndarray
    exposures: np.ndarray
    events: np.ndarray
    hazard: np.ndarray
    hazard_lo: np.ndarray
    hazard_hi: np.ndarray
    loglik: float
    params: int
    shared: bool
    level: float

    @property
    def aic(self) -> float:
        """Akaike's information criterion 2 params - 2 loglik (lower is better)."""
        return 2.0 * self.params - 2.0 * self.loglik

    def per_hopper(self) -> np.ndarray:
        """events / exposures of each hopper in each bin [m, b] (NaN where none)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.exposures > 0, self.events / self.exposures, np.nan)


def binned_hazard(
    avs: Sequence[Avalanches],
    coordinate: str,
    edges: Sequence[float] | np.ndarray,
    shared: bool = True,
    level: float = 0.95,
) -> BinnedHazard:
    """Clog hazard of hoppers of different N in bins of one coordinate of the exposures.

    Every exposure k of a hopper (R_k trials at risk, d_k clogs: :meth:`Avalanches.at_risk`)
    falls in the bin of its coordinate x_k (:func:`exposure_coordinate`); exposures outside
    ``edges`` are left out of the estimates and of the likelihood. The likelihood is binomial
    over exposures, sum_k d_k log h + (R_k - d_k) log(1 - h), with the bin's maximum-likelihood
    hazard h = clogs / exposures, pooled over the hoppers (``shared``) or per hopper. Two models
    fitted to the same trials compare by :attr:`BinnedHazard.aic`; a shared model nests in its
    per-hopper twin (same edges), so twice their log-likelihood difference is a chi-square
    with the difference of ``params`` as degrees of freedom.

    Args:
        avs: the trials of each hopper (one :class:`Avalanches` per N).
        coordinate: ``"left"``, ``"fraction"`` or ``"discharged"``.
        edges: increasing bin edges of the coordinate [b + 1].
        shared: one hazard per bin for all hoppers (else one per hopper and bin).
        level: level of the exact Poisson intervals of the pooled hazards.
    """
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be a 1-d increasing array of at least 2 values")
    level = check_real("level", level, 0.0, 1.0, lo_open=True, hi_open=True)
    if not avs:
        raise ValueError("avs must hold the trials of at least one hopper")
    nb = edges.size - 1
    X = np.zeros((len(avs), nb))
    E = np.zeros((len(avs), nb))
    per: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for m, av in enumerate(avs):
        R, d = av.at_risk()
        b = np.searchsorted(edges, exposure_coordinate(coordinate, av.n), side="right") - 1
        inside = (b >= 0) & (b < nb)
        np.add.at(X[m], b[inside], R[inside])
        np.add.at(E[m], b[inside], d[inside])
        per.append((R[inside], d[inside], b[inside]))
    Xs, Es = X.sum(axis=0), E.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pooled = np.where(Xs > 0, Es / Xs, np.nan)
        own = np.where(X > 0, E / X, np.nan)
    ll = 0.0
    for m, (R, d, b) in enumerate(per):
        h = pooled[b] if shared else own[m, b]
        ll += _binom_loglik(R, d, np.nan_to_num(h))
    alpha = 1.0 - level
    qlo = np.where(Es > 0, stats.chi2.ppf(alpha / 2, 2 * Es) / 2, 0.0)
    qhi = stats.chi2.ppf(1 - alpha / 2, 2 * Es + 2) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(Xs > 0, qlo / Xs, np.nan)
        hi = np.where(Xs > 0, qhi / Xs, np.nan)
    params = int(np.sum(Xs > 0)) if shared else int(np.sum(X > 0))
    return BinnedHazard(
        coordinate=coordinate,
        edges=edges,
        n=np.array([av.n for av in avs]),
        exposures=X,
        events=E,
        hazard=pooled,
        hazard_lo=lo,
        hazard_hi=hi,
        loglik=float(ll),
        params=params,
        shared=shared,
        level=level,
    )
