"""Linear stability of the time step on a settled packing: the theory.

Near a static packing x* the overdamped field is linear in the displacement dx = x - x*:
the conservative forces change by -H dx (H = -dF/dx, the Hessian of the energy, found here by
central differences of the forces), and the velocity solve turns forces into velocities:

* ``exact``:  v = A^-1 F, so dv = J dx with J = -A^-1 H (A = c diag(R^2) + b L, the viscous
  matrix; its change with x multiplies v ~ 0 and drops out);
* ``none``:   J = -H / (c R^2);
* ``lagged`` / ``jacobi``: each evaluation does ``sweeps`` Jacobi sweeps
  v <- D^-1 (F + N v) from the previous evaluation's v (D the diagonal of A, N its neighbour part),
  so the velocity is part of the state: the step is a linear map of (dx, dv).

For ``exact`` and ``none`` the eigenvalues lambda of J are real and negative (J is similar to
the symmetric -A^-1/2 H A^-1/2), and a method with amplification R(z) is stable while
|R(dt lambda)| <= 1 for all of them: dt_max = x_R / |lambda|_max with x_R the method's real-axis
limit (:attr:`cohesive_hopper.model.tableaux.Tableau.stability_real`). For every solver,
:func:`step_matrix` builds the linear map of one whole step (stages, warm starts and sweeps
included) and :func:`theory_limit` finds the largest dt with spectral radius <= 1; for ``exact``
and ``none`` the two agree.

The measured limits (the engine itself, by bisection) are in
:mod:`cohesive_hopper.engine.stability`. This module needs only a simulator's reference force
evaluation (``sim.forces``), so the instability errors of every backend can quote the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import tableaux
from .contract import Engine
from .state import State
from .velocity import CG, UNCOUPLED, solver_kind


@dataclass(frozen=True)
class Linearisation:
    """The linear model of a settled packing of one trial (living droplets only).

    Attributes:
        H: stiffness (Hessian of the energy) [2m, 2m], coordinates ordered (x0, y0, x1, y1, ...).
        D: diagonal of the viscous matrix, c R^2 + b n_i [m].
        N: neighbour part of the viscous matrix (b for coupled pairs) [m, m].
        drag: c R^2 [m].
    """

    H: np.ndarray
    D: np.ndarray
    N: np.ndarray
    drag: np.ndarray

    def jacobian(self, solver: str) -> np.ndarray:
        """dv/dx [2m, 2m] of the converged velocity solve (``exact``) or ``none``."""
        if not solver_kind(solver).coupled:
            return -self.H / np.repeat(self.drag, 2)[:, None]
        A = np.kron(np.diag(self.D) - self.N, np.eye(2))
        return -np.linalg.solve(A, self.H)

    def eigenvalues(self, solver: str) -> np.ndarray:
        """Eigenvalues of :meth:`jacobian` (real parts; they are real up to rounding)."""
        return np.sort(np.linalg.eigvals(self.jacobian(solver)).real)


def linearise(sim: Engine, state: State, eps: float = 1e-7) -> Linearisation:
    """Stiffness and viscous matrices of trial 0 of ``state`` at its positions.

    H = -dF/dx by central differences of :meth:`Simulator.forces` (step ``eps`` [length]).
    """
    s = state.select([0])
    live = np.flatnonzero(s.alive[0])
    m = live.size
    pairs = sim.pair_list(s)

    def force(pos: np.ndarray) -> np.ndarray:
        F, _ = sim.forces(pos, s.radius, s.alive, s.floor, s.g, pairs)
        return F[live].reshape(-1)

    H = np.empty((2 * m, 2 * m))
    for col in range(2 * m):
        d = np.zeros_like(s.pos)
        d[0, live[col // 2], col % 2] = eps
        H[:, col] = -(force(s.pos + d) - force(s.pos - d)) / (2 * eps)
    H = 0.5 * (H + H.T)  # symmetric up to the differencing error
    _, cp = sim.forces(s.pos, s.radius, s.alive, s.floor, s.g, pairs)
    index = -np.ones(s.n, np.int64)
    index[live] = np.arange(m)
    N = np.zeros((m, m))
    for a, b, w in zip(cp.i, cp.j, cp.w, strict=True):
        if w != 0.0:
            N[index[a], index[b]] += w
            N[index[b], index[a]] += w
    return Linearisation(H=H, D=cp.diag[live].copy(), N=N, drag=cp.drag[live].copy())


def step_matrix(
    lin: Linearisation, integrator: str, solver: str, dt: float, sweeps: int = 3
) -> np.ndarray:
    """The linear map of one step on (dx, dv) [4m, 4m] (dv: the warm start carried along).

    Built from the tableau exactly as the engine steps: stage s evaluates at
    x + dt sum_l a_sl k_l, its velocity solve starts from the previous stage's velocity, and
    the step returns x + dt sum_l b_l k_l with the last stage's velocity.
    """
    tab = tableaux.get(integrator)
    n2 = lin.H.shape[0]
    X = np.hstack([np.eye(n2), np.zeros((n2, n2))])
    V = np.hstack([np.zeros((n2, n2)), np.eye(n2)])
    Dinv = 1.0 / np.repeat(lin.D, 2)[:, None]
    N2 = np.kron(lin.N, np.eye(2))
    kind = solver_kind(solver)
    J = lin.jacobian("exact") if kind.method == CG else None
    ks: list[np.ndarray] = []
    v = V
    for row in tab.a:
        xs = X.copy()
        for coef, kk in zip(row, ks, strict=False):
            xs = xs + dt * coef * kk
        if kind.method == CG:
            v = J @ xs
        elif kind.method == UNCOUPLED:
            v = -lin.H @ xs / np.repeat(lin.drag, 2)[:, None]
        else:
            f = -lin.H @ xs
            for _ in range(kind.sweeps(sweeps)):
                v = Dinv * (f + N2 @ v)
        ks.append(v)
    xn = X + dt * sum(coef * kk for coef, kk in zip(tab.b, ks, strict=True))
    return np.vstack([xn, v])


DENSE_MAX = 100  # above this size the spectral radius comes from ARPACK (matrix-vector only)


def spectral_radius(M: np.ndarray) -> float:
    """Largest |eigenvalue| of M (dense LAPACK for small M, ARPACK for large)."""
    if M.shape[0] <= DENSE_MAX:
        return float(np.max(np.abs(np.linalg.eigvals(M))))
    from scipy.sparse.linalg import eigs

    ev = eigs(M, k=1, which="LM", return_eigenvectors=False, tol=1e-10, maxiter=20_000)
    return float(np.max(np.abs(ev)))


def _softest_uncoupled(lin: Linearisation) -> float:
    """Largest physical growth rate mu >= 0 of the uncoupled model (a negative-stiffness mode,
    e.g. a pair in the falling tail of the depletion attraction, grows as exp(mu t) whatever
    dt); the coupled growth rates are smaller."""
    d = 1.0 / np.sqrt(np.repeat(lin.drag, 2))
    Hs = d[:, None] * lin.H * d[None, :]
    if Hs.shape[0] <= DENSE_MAX:
        low = float(np.min(np.linalg.eigvalsh(Hs)))
    else:
        from scipy.sparse.linalg import eigsh

        low = float(np.min(eigsh(Hs, k=1, which="SA", return_eigenvectors=False)))
    return max(0.0, -low)


def _stiffest_uncoupled(lin: Linearisation) -> float:
    """|lambda|_max of J = -H / (c R^2), from the symmetric D^-1/2 H D^-1/2."""
    d = 1.0 / np.sqrt(np.repeat(lin.drag, 2))
    Hs = d[:, None] * lin.H * d[None, :]
    if Hs.shape[0] <= DENSE_MAX:
        return float(np.max(np.abs(np.linalg.eigvalsh(Hs))))
    from scipy.sparse.linalg import eigsh

    return float(np.max(np.abs(eigsh(Hs, k=1, which="LM", return_eigenvectors=False))))


def theory_limit(
    lin: Linearisation,
    integrator: str,
    solver: str,
    sweeps: int = 3,
    dt_hi: float | None = None,
    tol: float = 1e-6,
) -> float:
    """Largest dt [time] with spectral radius of :func:`step_matrix` <= (1 + tol) exp(mu dt).

    mu >= 0 allows the physical growth of negative-stiffness modes (zero on a settled
    packing), which no dt can remove. Scans dt upward geometrically from a safely stable value
    and bisects the first crossing.
    """
    # the uncoupled model is the stiffest: its limit is a safe lower start for every solver
    guess = tableaux.get(integrator).stability_real / _stiffest_uncoupled(lin)
    lo = 0.5 * guess
    hi = dt_hi if dt_hi is not None else 40.0 * guess

    mu = _softest_uncoupled(lin)

    def stable(dt: float) -> bool:
        rho = spectral_radius(step_matrix(lin, integrator, solver, dt, sweeps))
        return rho <= (1.0 + tol) * math.exp(mu * dt)

    if not stable(lo):
        raise RuntimeError("no stable dt found near zero")
    h = lo
    while h < hi:
        nxt = h * 1.1
        if not stable(nxt):
            lo, hi = h, nxt
            break
        h = nxt
    else:
        return math.inf
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


def estimate_limit(sim: Engine, state: State, trial: int = 0, relax_steps: int = 200) -> float:
    """Linear stability limit of dt [time] for ``sim``'s integrator and solver on the packing
    of trial ``trial`` of ``state`` (used in the engine's instability errors).

    A chattering packing oscillates about its rest state, so it is first relaxed by
    ``relax_steps`` steps of dt = 1 / |lambda|_max of the uncoupled model (stable for every
    method and solver: the uncoupled model is the stiffest and every real-axis limit is >= 2),
    then linearised.
    """
    num = sim.params.numerics
    s = state.select([trial])
    lin = linearise(sim, s)
    h_safe = 1.0 / _stiffest_uncoupled(lin)
    for _ in range(relax_steps // 10):
        s = sim.advance(s, 10, dt=h_safe)
    lin = linearise(sim, s)
    return theory_limit(lin, num.integrator, num.solver, num.sweeps)
