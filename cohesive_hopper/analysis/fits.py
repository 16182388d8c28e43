"""Fits of the paper's laws (Eqs. 1, 5 and 6), on arrays; results carry their errors.

* Eq. 1, the sigmoid P_c(g) = 1 / (1 + exp((g - g0) / b)): :func:`fit_sigmoid`, a binomial
  maximum-likelihood fit (logistic regression, Newton-Raphson) of the clog counts.
* Eq. 6, the master curve P_c = 1 - exp(-N / <s>) with Eq. 5, <s> = exp(C (x^alpha - 1)) - 1 and
  x = w/delta (or w/d): :func:`fit_master_pc`, a binomial maximum-likelihood fit of C.
* Eq. 5 alone on mean avalanche sizes with their standard errors: :func:`fit_master_s`,
  weighted least squares.
* g0 w^2 proportional to the cohesion: :func:`fit_line_origin`, y = k x by weighted least squares.

Standard errors come from the inverse Fisher information at the optimum (likelihood fits) or
the weighted normal equations (least squares); they are one standard deviation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar


class FitError(ValueError):
    """The data do not determine the fit (e.g. perfectly separated clog counts)."""


@dataclass(frozen=True)
class FitResult:
    """A fitted model.

    Attributes:
        model: name of the law (``"sigmoid"``, ``"master_pc"``, ``"master_s"``, ``"line_origin"``).
        names: parameter names, e.g. ("g0", "b").
        value: best-fit values [p].
        covariance: covariance matrix [p, p].
        n_obs: data points used.
        statistic: deviance (likelihood fits) or chi^2 (least squares) at the optimum.
        dof: n_obs - p.
        fixed: fixed constants of the model (e.g. N, alpha).
    """

    model: str
    names: tuple[str, ...]
    value: np.ndarray
    covariance: np.ndarray
    n_obs: int
    statistic: float
    dof: int
    fixed: dict[str, float] = field(default_factory=dict)

    @property
    def stderr(self) -> np.ndarray:
        """Standard errors sqrt(diag(covariance)) [p]."""
        return np.sqrt(np.diag(self.covariance))

    def __getitem__(self, name: str) -> tuple[float, float]:
        """(value, stderr) of parameter ``name``."""
        i = self.names.index(name)
        return float(self.value[i]), float(self.stderr[i])

    def predict(self, x: np.ndarray) -> np.ndarray:
        """The fitted law at ``x``."""
        f = _MODELS[self.model]
        return f(np.asarray(x, float), *self.value, **self.fixed)


# -- the laws -------------------------------------------------------------------------------
def sigmoid(g: np.ndarray, g0: float, b: float) -> np.ndarray:
    """Eq. 1: P_c(g) = 1 / (1 + exp((g - g0) / b))."""
    z = (np.asarray(g, float) - g0) / b
    return 0.5 * (1.0 - np.tanh(0.5 * z))  # = 1 / (1 + e^z), without overflow


def master_s(x: np.ndarray, C: float, alpha: float = 2.0) -> np.ndarray:
    """Eq. 5: <s> = exp(C (x^alpha - 1)) - 1 with x = w/d (or w/delta with cohesion)."""
    return np.expm1(C * (np.asarray(x, float) ** alpha - 1.0))


def master_pc(x: np.ndarray, C: float, N: float = 190.0, alpha: float = 2.0) -> np.ndarray:
    """Eq. 6 with Eq. 5: P_c = 1 - exp(-N / <s>(x)); P_c = 1 where <s> <= 0 (x <= 1)."""
    s = master_s(x, C, alpha)
    with np.errstate(divide="ignore", over="ignore"):
        return np.where(s > 0, -np.expm1(-N / np.where(s > 0, s, 1.0)), 1.0)


def line_origin(x: np.ndarray, k: float) -> np.ndarray:
    """y = k x."""
    return k * np.asarray(x, float)


_MODELS: dict[str, Callable[..., np.ndarray]] = {
    "sigmoid": sigmoid,
    "master_pc": master_pc,
    "master_s": master_s,
    "line_origin": line_origin,
}


def _arrays(*arrs: np.ndarray) -> list[np.ndarray]:
    out = [np.asarray(a, float).ravel() for a in arrs]
    if len({a.size for a in out}) != 1:
        raise ValueError(f"arrays must have equal lengths, got {[a.size for a in out]}")
    return out


def _check_counts(k: np.ndarray, n: np.ndarray) -> None:
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n) or not np.all(np.isfinite(k)):
        raise ValueError("need 0 <= clogs <= trials and trials >= 1 at every point")


# -- Eq. 1 ----------------------------------------------------------------------------------
def fit_sigmoid(g: np.ndarray, clogs: np.ndarray, trials: np.ndarray) -> FitResult:
    """Binomial maximum-likelihood fit of Eq. 1 to clog counts.

    P_c = expit(beta0 + beta1 g) with beta1 = -1/b, beta0 = g0/b (a logistic regression), solved
    by Newton-Raphson; the covariance of (g0, b) is the inverse Fisher information of
    (beta0, beta1) carried through the Jacobian of g0 = -beta0/beta1, b = -1/beta1.

    Args:
        g: effective gravity of each point [m].
        clogs: clogged trials per point [m].
        trials: trials per point [m].

    Returns:
        FitResult with names ("g0", "b"); statistic is the binomial deviance.

    Raises:
        FitError: fewer than two distinct g, or counts that do not determine a transition
            (all points at 0 or all at 1, or perfectly separated).
    """
    g, k, n = _arrays(g, clogs, trials)
    _check_counts(k, n)
    if np.unique(g).size < 2:
        raise FitError("the sigmoid fit needs at least two distinct g values")
    # centre and scale g so the Newton iteration is well conditioned
    gm, gs = float(np.mean(g)), float(np.std(g))
    x = (g - gm) / gs
    X = np.column_stack([np.ones_like(x), x])
    beta = np.zeros(2)
    p_emp = np.clip(k / n, 0.02, 0.98)
    # start from the linear fit of the empirical logits
    beta = np.linalg.lstsq(X, np.log(p_emp / (1 - p_emp)), rcond=None)[0]
    for _ in range(200):
        eta = X @ beta
        p = 0.5 * (1.0 + np.tanh(0.5 * eta))
        w = n * p * (1 - p)
        H = X.T @ (X * w[:, None])
        grad = X.T @ (k - n * p)
        try:
            step = np.linalg.solve(H, grad)
        except np.linalg.LinAlgError:
            raise FitError("sigmoid fit: singular information (data do not fix g0 and b)") from None
        beta = beta + step
        if np.max(np.abs(beta)) > 1e3:
            raise FitError(
                "sigmoid fit: clog counts are perfectly separated in g; the width b "
                "is not determined (more trials or g values near the transition)"
            )
        if np.max(np.abs(step)) < 1e-12 * (1 + np.max(np.abs(beta))):
            break
    else:
        raise FitError("sigmoid fit did not converge")
    eta = X @ beta
    p = 0.5 * (1.0 + np.tanh(0.5 * eta))
    w = n * p * (1 - p)
    cov_beta = np.linalg.inv(X.T @ (X * w[:, None]))
    b0, b1 = beta
    if b1 >= 0:
        raise FitError("sigmoid fit: P_c does not fall with g in these data (b would be < 0)")
    # back to g: eta = b0 + b1 (g - gm)/gs = (g0 - g)/b
    b = -gs / b1
    g0 = gm - b0 * gs / b1
    J = np.array(
        [
            [-gs / b1, b0 * gs / b1**2],  # d g0 / d(b0, b1)
            [0.0, gs / b1**2],
        ]
    )  # d b / d(b0, b1)
    cov = J @ cov_beta @ J.T
    return FitResult(
        model="sigmoid",
        names=("g0", "b"),
        value=np.array([g0, b]),
        covariance=cov,
        n_obs=g.size,
        statistic=binomial_deviance(k, n, p),
        dof=g.size - 2,
    )


def binomial_deviance(k: np.ndarray, n: np.ndarray, p: np.ndarray) -> float:
    """D = 2 sum [k ln(k / (n p)) + (n - k) ln((n - k) / (n (1 - p)))] of counts ``k`` of ``n``
    against probabilities ``p`` (shapes [m]): -2 ln of the binomial likelihood ratio of ``p``
    against the saturated model; approximately chi2 with m degrees of freedom for large n when
    ``p`` is the truth."""
    k, n, p = (np.asarray(v, float) for v in (k, n, p))
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = np.where(k > 0, k * np.log(k / (n * p)), 0.0)
        t2 = np.where(n - k > 0, (n - k) * np.log((n - k) / (n * (1 - p))), 0.0)
    return float(2.0 * np.sum(t1 + t2))


# -- Eq. 6 ----------------------------------------------------------------------------------
def _master_logs(x: np.ndarray, C: float, N: float, alpha: float):
    """log P_c, log(1 - P_c) and d eta / dC with eta = N / <s> (stable for all x > 1)."""
    u = x**alpha - 1.0
    with np.errstate(over="ignore", divide="ignore"):
        s = np.expm1(C * u)  # may overflow to inf: then eta = 0, P_c = 0
        eta = N / s
        log1m = -eta  # log(1 - P_c)
        logp = np.log(-np.expm1(-eta))  # log P_c
        # d eta/dC = -N u e^{Cu} / s^2 = -N u / (s (1 - e^{-Cu})), finite for s -> inf
        deta = -N * u / (s * -np.expm1(-C * u))
    return logp, log1m, eta, deta


def fit_master_pc(
    x: np.ndarray,
    clogs: np.ndarray,
    trials: np.ndarray,
    N: float = 190.0,
    alpha: float = 2.0,
    bounds: tuple[float, float] = (1e-4, 20.0),
) -> FitResult:
    """Binomial maximum-likelihood fit of C in Eq. 6: P_c = 1 - exp(-N / <s>(x)), Eq. 5.

    Args:
        x: w/delta (cohesive master curve) or w/d of each point [m]; points with x <= 1 carry no
            information on C (P_c = 1 there) and are ignored.
        clogs: clogged trials per point [m].
        trials: trials per point [m].
        N: droplets in the hopper (paper: 190).
        alpha: exponent of Eq. 5 (2 for arches in 2D).
        bounds: search interval for C.

    Returns:
        FitResult with names ("C",), covariance 1 / Fisher information,
        I(C) = sum n_i (dP_i/dC)^2 / (P_i (1 - P_i)); statistic is the deviance.
    """
    x, k, n = _arrays(x, clogs, trials)
    _check_counts(k, n)
    use = x > 1.0
    x, k, n = x[use], k[use], n[use]
    if x.size == 0:
        raise FitError("master-curve fit needs points with x = w/delta > 1")

    def nll(C: float) -> float:
        logp, log1m, _, _ = _master_logs(x, C, N, alpha)
        # 0 log 0 = 0: points with no clog (or no pass) add nothing from the impossible side
        with np.errstate(invalid="ignore"):
            ll = np.where(k > 0, k * logp, 0.0) + np.where(n - k > 0, (n - k) * log1m, 0.0)
        return -float(np.sum(ll))

    lo, hi = bounds
    grid = np.geomspace(lo, hi, 200)
    vals = np.array([nll(c) for c in grid])
    i = int(np.argmin(vals))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    res = minimize_scalar(nll, bounds=(a, b), method="bounded", options={"xatol": 1e-12})
    C = float(res.x)
    if not (lo * 1.001 < C < hi * 0.999):
        raise FitError(f"master-curve fit: C = {C:.3g} at the edge of the search range {bounds}")
    logp, log1m, eta, deta = _master_logs(x, C, N, alpha)
    p = np.exp(logp)
    # dP/dC = e^-eta d eta/dC, so (dP/dC)^2 / (P (1 - P)) = (d eta/dC)^2 / (e^eta - 1)
    with np.errstate(over="ignore"):
        info = float(np.sum(n * deta**2 / np.expm1(eta)))
    if not info > 0:
        raise FitError("master-curve fit: the data carry no information on C")
    return FitResult(
        model="master_pc",
        names=("C",),
        value=np.array([C]),
        covariance=np.array([[1.0 / info]]),
        n_obs=x.size,
        statistic=binomial_deviance(k, n, np.clip(p, 1e-300, 1 - 1e-16)),
        dof=x.size - 1,
        fixed={"N": float(N), "alpha": float(alpha)},
    )


# -- Eq. 5 ----------------------------------------------------------------------------------
def fit_master_s(
    x: np.ndarray,
    s_mean: np.ndarray,
    s_err: np.ndarray,
    alpha: float = 2.0,
    bounds: tuple[float, float] = (1e-4, 20.0),
) -> FitResult:
    """Weighted least-squares fit of C in Eq. 5, <s> = exp(C (x^alpha - 1)) - 1.

    Args:
        x: w/delta (or w/d) per point [m], > 1.
        s_mean: mean avalanche size per point [m].
        s_err: its standard error [m] (> 0), used as the absolute sigma.
        alpha: exponent (2 in 2D).

    Returns:
        FitResult ("C",) with variance 1 / sum((d<s>/dC)^2 / err^2) (errors taken as absolute);
        statistic is chi^2. Points of the plateau <s> ~ N (hoppers that emptied) follow Eq. 5
        no longer and should be left out by the caller.
    """
    x, y, e = _arrays(x, s_mean, s_err)
    if np.any(~(e > 0)):
        raise ValueError("s_err must be > 0 at every point")
    if np.any(x <= 1.0):
        raise ValueError("x must be > 1 at every point (Eq. 5 is 0 at x = 1)")
    u = x**alpha - 1.0

    def chi2(C: float) -> float:
        return float(np.sum(((np.expm1(C * u) - y) / e) ** 2))

    lo, hi = bounds
    grid = np.geomspace(lo, hi, 400)
    vals = np.array([chi2(c) for c in grid])
    i = int(np.argmin(vals))
    res = minimize_scalar(
        chi2,
        bounds=(grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]),
        method="bounded",
        options={"xatol": 1e-13},
    )
    C = float(res.x)
    if not (lo * 1.001 < C < hi * 0.999):
        raise FitError(f"<s> fit: C = {C:.3g} at the edge of the search range {bounds}")
    jac = u * np.exp(C * u)
    var = 1.0 / float(np.sum((jac / e) ** 2))
    return FitResult(
        model="master_s",
        names=("C",),
        value=np.array([C]),
        covariance=np.array([[var]]),
        n_obs=x.size,
        statistic=chi2(C),
        dof=x.size - 1,
        fixed={"alpha": float(alpha)},
    )


# -- g0 against cohesion ----------------------------------------------------------------------
def fit_line_origin(x: np.ndarray, y: np.ndarray, y_err: np.ndarray | None = None) -> FitResult:
    """y = k x through the origin (e.g. g0 w^2 against phi_c), weighted least squares.

    With ``y_err``: k = sum(x y / e^2) / sum(x^2 / e^2), var k = 1 / sum(x^2 / e^2) (errors
    absolute). Without: ordinary least squares, var k = s^2 / sum x^2 with the residual
    variance s^2 = chi^2 / (m - 1).
    """
    if y_err is None:
        x, y = _arrays(x, y)
        w = np.ones_like(x)
    else:
        x, y, e = _arrays(x, y, y_err)
        if np.any(~(e > 0)):
            raise ValueError("y_err must be > 0 at every point")
        w = 1.0 / e**2
    sxx = float(np.sum(w * x * x))
    if not sxx > 0:
        raise FitError("line fit needs a nonzero x")
    k = float(np.sum(w * x * y)) / sxx
    chi2 = float(np.sum(w * (y - k * x) ** 2))
    if y_err is None:
        if x.size < 2:
            raise FitError("an unweighted line fit needs at least two points")
        var = chi2 / (x.size - 1) / sxx
    else:
        var = 1.0 / sxx
    return FitResult(
        model="line_origin",
        names=("k",),
        value=np.array([k]),
        covariance=np.array([[var]]),
        n_obs=x.size,
        statistic=chi2,
        dof=x.size - 1,
    )


def z_score(value: float, err: float, ref: float, ref_err: float = 0.0) -> float:
    """Difference in combined standard errors, (value - ref) / sqrt(err^2 + ref_err^2)."""
    den = math.hypot(err, ref_err)
    return (value - ref) / den if den > 0 else float("nan")
