"""Overdamped velocity solves of the Durian bubble model.

Force balance on droplet i (no inertia):

    sum_j [F_ij_cont - b (v_i - v_j)] + F_i_wall - b n_w v_i + F_i_grav - c R_i^2 v_i = 0,

i.e. the sparse symmetric positive-definite system, one per coordinate,

    (c R_i^2 + b n_i) v_i - b sum_{j in N(i)} v_j = F_i,        A = c diag(R^2) + b L,

where N(i) are the viscously coupled neighbours, n_i = |N(i)| plus the wall contacts (a wall is a
neighbour at rest) and F_i all conservative forces. Solvers, chosen by name when the engine is
built (:func:`make_solver`):

* ``exact``: conjugate gradients per trial, warm-started from the previous velocities, to the
  relative residual ``cg_tol`` (Hestenes & Stiefel 1952, doi:10.6028/jres.049.044).
* ``jacobi``: ``sweeps`` warm-started Jacobi sweeps v <- (F + b sum_j v_j) / D.
* ``lagged``: one Jacobi sweep per force evaluation from the velocities of the previous
  evaluation (RK stage), as in the original code of this model (Hong et al. 2017,
  doi:10.1103/PhysRevE.96.062605). Identical to ``jacobi`` with one sweep.
* ``none``: v = F / (c R^2) -- no viscous coupling. A *different model*, not an approximation
  of the others (it changes velocities in a packing by order 100 %).

A is strictly diagonally dominant (c R^2 > 0), so Jacobi converges and CG is well posed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class Coupling:
    """The viscous coupling of one force evaluation.

    Attributes:
        i, j: flat indices of the coupled pair candidates [P].
        w: coupling weight b (0 where the pair is not coupled) [P].
        diag: diagonal c R_i^2 + b n_i, flat [k * n].
        drag: c R_i^2, flat [k * n].
        k, n: batch shape.
    """

    i: np.ndarray
    j: np.ndarray
    w: np.ndarray
    diag: np.ndarray
    drag: np.ndarray
    k: int
    n: int

    def neighbour_sum(self, v: np.ndarray) -> np.ndarray:
        """sum_j b_ij v_j for flat velocities v [k * n, 2] -> [k * n, 2]."""
        m = self.k * self.n
        wi = self.w * 1.0
        out = np.empty_like(v)
        for c in (0, 1):
            out[:, c] = np.bincount(self.i, wi * v[self.j, c], minlength=m) + np.bincount(
                self.j, wi * v[self.i, c], minlength=m
            )  # (float even for an empty pair list: out is float)
        return out

    def apply(self, v: np.ndarray) -> np.ndarray:
        """A v for flat v [k * n, 2]."""
        return self.diag[:, None] * v - self.neighbour_sum(v)


Solver = Callable[[np.ndarray, Coupling, np.ndarray], tuple[np.ndarray, int]]

#: the largest number of conjugate-gradient iterations of one solve (every backend)
CG_MAX_ITER = 10_000


def solve_none(force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
    """v = F / (c R^2): the uncoupled model."""
    return force / cp.drag[:, None], 0


class _Jacobi:
    """``sweeps`` warm-started Jacobi sweeps (a module-level class, so solvers pickle)."""

    def __init__(self, sweeps: int) -> None:
        self.sweeps = sweeps

    def __call__(self, force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
        v = v0
        inv = 1.0 / cp.diag[:, None]
        for _ in range(self.sweeps):
            v = (force + cp.neighbour_sum(v)) * inv
        return v, self.sweeps


def make_jacobi(sweeps: int) -> Solver:
    """Solver doing ``sweeps`` Jacobi sweeps from the warm start v0 (picklable)."""
    return _Jacobi(sweeps)


def _cg_dot(a: np.ndarray, b: np.ndarray, k: int, n: int) -> np.ndarray:
    """Per-trial dot products of flat [k * n, 2] arrays -> [k]."""
    # sequential (not pairwise) sums: a trial's dot product then does not depend on the
    # length of the droplet axis, which shrinks as droplets leave (state.drop_removed)
    if n == 0:
        return np.zeros(k)
    return np.cumsum((a * b).reshape(k, 2 * n), axis=1)[:, -1]


class _CG:
    """Per-trial Jacobi-preconditioned conjugate gradients (module-level, so solvers pickle)."""

    def __init__(self, tol: float, max_iter: int) -> None:
        self.tol = tol
        self.max_iter = max_iter

    def __call__(self, force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
        k, n = cp.k, cp.n

        def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return _cg_dot(a, b, k, n)

        def per_trial(x: np.ndarray) -> np.ndarray:
            return np.repeat(x, n)[:, None]

        tol, max_iter = self.tol, self.max_iter
        v = v0.copy()
        r = force - cp.apply(v)
        # Jacobi preconditioner: the diagonal varies 7x between a free and a packed droplet
        minv = 1.0 / cp.diag[:, None]
        z = r * minv
        p = z.copy()
        rz = dot(r, z)
        target = (tol**2) * dot(force, force)
        active = dot(r, r) > target
        it = 0
        while active.any() and it < max_iter:
            ap = cp.apply(p)
            pap = dot(p, ap)
            alpha = np.where(active, rz / np.where(pap > 0, pap, 1.0), 0.0)
            v = v + per_trial(alpha) * p
            r = r - per_trial(alpha) * ap
            z = r * minv
            rz_new = dot(r, z)
            beta = np.where(active, rz_new / np.where(rz > 0, rz, 1.0), 0.0)
            p = np.where(per_trial(active), z + per_trial(beta) * p, p)
            rz = np.where(active, rz_new, rz)
            active = active & (dot(r, r) > target)
            it += 1
        return v, it


def make_cg(tol: float, max_iter: int = CG_MAX_ITER) -> Solver:
    """Per-trial conjugate gradients on A v = F, warm-started from v0 (picklable).

    Each trial has its own step lengths and stops on its own residual |r| <= tol |F| (2-norm over
    both coordinates of its droplets), so a trial's answer does not depend on its batch.
    """
    return _CG(tol, max_iter)


#: the three methods behind the solver names (the codes the compiled kernel takes)
CG, JACOBI, UNCOUPLED = 0, 1, 2


@dataclass(frozen=True)
class SolverKind:
    """What a solver name means, for every engine: the one map of the solver names.

    Attributes:
        name: the name (``Numerics.solver``).
        method: :data:`CG`, :data:`JACOBI` or :data:`UNCOUPLED`.
        fixed_sweeps: the Jacobi sweeps the name fixes (``lagged``: 1); ``None`` takes
            ``numerics.sweeps`` (``jacobi``) or has none (the other methods).
    """

    name: str
    method: int
    fixed_sweeps: int | None = None

    @property
    def coupled(self) -> bool:
        """Droplets are viscously coupled to their neighbours (all but ``none``; the pymunk
        backend's contact viscosity is on or off by this)."""
        return self.method != UNCOUPLED

    def sweeps(self, requested: int) -> int:
        """Jacobi sweeps per evaluation given ``numerics.sweeps`` (0 for the other methods)."""
        if self.method != JACOBI:
            return 0
        return self.fixed_sweeps if self.fixed_sweeps is not None else requested

    def build(self, sweeps: int, cg_tol: float) -> Solver:
        """The NumPy solver (``sweeps``: ``numerics.sweeps``; ``cg_tol``: the CG tolerance)."""
        if self.method == CG:
            return make_cg(cg_tol)
        if self.method == JACOBI:
            return make_jacobi(self.sweeps(sweeps))
        return solve_none


#: the solvers by name (what each name means; the engines build or encode it from here)
REGISTRY: dict[str, SolverKind] = {
    k.name: k
    for k in (
        SolverKind("exact", CG),
        SolverKind("lagged", JACOBI, fixed_sweeps=1),
        SolverKind("jacobi", JACOBI),
        SolverKind("none", UNCOUPLED),
    )
}
#: the solver names (``Numerics.solver``)
SOLVERS = tuple(REGISTRY)


def solver_kind(name: str) -> SolverKind:
    """The :class:`SolverKind` of a solver name; ValueError lists the names."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"solver must be one of {', '.join(SOLVERS)}; got {name!r}") from None


def make_solver(name: str, sweeps: int = 3, cg_tol: float = 1e-10) -> Solver:
    """Velocity solver by name: ``exact``, ``lagged``, ``jacobi`` (``sweeps``), ``none``."""
    return solver_kind(name).build(sweeps, cg_tol)
