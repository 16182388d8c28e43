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
from typing import Any

import numpy as np

from .ops import where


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


# ---------------------------------------------------------------------------------------------
# The solvers' arithmetic, elementwise (one coordinate of one droplet, or whole arrays)
# ---------------------------------------------------------------------------------------------


def uncoupled_value(f: Any, drag: Any) -> Any:
    """v = F / (c R^2): the velocity of the uncoupled model."""
    return f / drag


def jacobi_value(f: Any, ns: Any, inv: Any) -> Any:
    """One Jacobi sweep v' = (F + sum_j b_ij v_j) / D (``ns`` the neighbour sum, ``inv`` 1 / D)."""
    return (f + ns) * inv


def product_value(d: Any, p: Any, ns: Any) -> Any:
    """(A p)_i = D_i p_i - sum_j b_ij p_j (``ns`` the neighbour sum of p)."""
    return d * p - ns


def residual_value(f: Any, d: Any, v: Any, ns: Any) -> Any:
    """r = F - A v."""
    return f - product_value(d, v, ns)


def descent_values(v: Any, r: Any, p: Any, ap: Any, alpha: Any, minv: Any) -> tuple[Any, Any, Any]:
    """A conjugate-gradient step of length alpha along p: (v + alpha p, r - alpha A p, and the
    new residual preconditioned, (r - alpha A p) / D)."""
    r = r - alpha * ap
    return v + alpha * p, r, r * minv


def direction_value(z: Any, p: Any, beta: Any) -> Any:
    """The next search direction z + beta p."""
    return z + beta * p


# ---------------------------------------------------------------------------------------------
# The array operations of the solves: NumPy forms over a batch's Coupling (flat [k * n, 2]).
# Each may write into the room it is given (the compiled forms do); these return new arrays.
# ---------------------------------------------------------------------------------------------


def inverse_diagonal(cp: Coupling, work: Any) -> np.ndarray:
    """1 / D [k * n, 1]."""
    return 1.0 / cp.diag[:, None]


def neighbour_sum(cp: Coupling, v: np.ndarray, work: Any) -> np.ndarray:
    """sum_j b_ij v_j (:meth:`Coupling.neighbour_sum`)."""
    return cp.neighbour_sum(v)


def sweep(force: np.ndarray, ns: np.ndarray, inv: np.ndarray, out: Any) -> np.ndarray:
    """:func:`jacobi_value` of every coordinate."""
    return jacobi_value(force, ns, inv)


def residual(cp: Coupling, force: np.ndarray, v: np.ndarray, out: Any, work: Any) -> np.ndarray:
    """F - A v."""
    return residual_value(force, cp.diag[:, None], v, cp.neighbour_sum(v))


def matvec(cp: Coupling, p: np.ndarray, out: Any, work: Any) -> np.ndarray:
    """A p."""
    return product_value(cp.diag[:, None], p, cp.neighbour_sum(p))


def precondition(r: np.ndarray, minv: np.ndarray, out: Any) -> np.ndarray:
    """r / D."""
    return r * minv


def copy_into(out: Any, x: np.ndarray) -> np.ndarray:
    """A copy of x."""
    return x.copy()


def dot(cp: Coupling, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-trial dot products of flat [k * n, 2] arrays -> [k]."""
    return _cg_dot(a, b, cp.k, cp.n)


def per_trial(cp: Coupling, x: np.ndarray) -> np.ndarray:
    """A per-trial value [k] over the trial's droplets [k * n, 1]."""
    return np.repeat(x, cp.n)[:, None]


def any_active(active: np.ndarray) -> bool:
    """Some trial has not converged yet."""
    return bool(active.any())


def descend(
    v: np.ndarray,
    r: np.ndarray,
    z: Any,
    p: np.ndarray,
    ap: np.ndarray,
    alpha: np.ndarray,
    minv: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`descent_values` of every coordinate: (v, r, z) after the step."""
    return descent_values(v, r, p, ap, alpha, minv)


def redirect(p: np.ndarray, z: np.ndarray, beta: np.ndarray, active: np.ndarray) -> np.ndarray:
    """The next direction :func:`direction_value` where the trial is active, else p."""
    return np.where(active, direction_value(z, p, beta), p)


def uncoupled(cp: Coupling, force: np.ndarray, out: Any) -> np.ndarray:
    """:func:`uncoupled_value` of every coordinate."""
    return uncoupled_value(force, cp.drag[:, None])


def _cg_dot(a: np.ndarray, b: np.ndarray, k: int, n: int) -> np.ndarray:
    """Per-trial dot products of flat [k * n, 2] arrays -> [k]."""
    # sequential (not pairwise) sums: a trial's dot product then does not depend on the
    # length of the droplet axis, which shrinks as droplets leave (state.drop_removed)
    if n == 0:
        return np.zeros(k)
    return np.cumsum((a * b).reshape(k, 2 * n), axis=1)[:, -1]


# ---------------------------------------------------------------------------------------------
# The solves, on those operations (the compiled backend's are loops: numba_backend/solvers.py)
# ---------------------------------------------------------------------------------------------


def jacobi(system: Any, force: Any, v: Any, sweeps: int, work: Any) -> Any:
    """``sweeps`` Jacobi sweeps v <- (F + sum_j b_ij v_j) / D from the warm start v; each sweep
    reads the last one's velocities. Returns the velocities of the last sweep."""
    inv = inverse_diagonal(system, work)
    src = v
    dst = scratch(system, work)
    for _ in range(sweeps):
        dst = sweep(force, neighbour_sum(system, src, work), inv, dst)
        src, dst = dst, src
    return src


def conjugate_gradients(
    system: Any, force: Any, v: Any, tol: float, max_iter: int, work: Any
) -> tuple[Any, int]:
    """Jacobi-preconditioned conjugate gradients on A v = F, warm-started from v, for each trial
    until its residual |r| <= tol |F| (2-norm over both coordinates of its droplets) or
    ``max_iter`` iterations (Hestenes & Stiefel 1952, doi:10.6028/jres.049.044).

    Each trial has its own step lengths and stops on its own residual, so a trial's answer does
    not depend on its batch. Returns (velocities, iterations)."""
    r, z, p, ap = cg_vectors(system, work)
    # Jacobi preconditioner: the diagonal varies 7x between a free and a packed droplet
    minv = inverse_diagonal(system, work)
    r = residual(system, force, v, r, work)
    z = precondition(r, minv, z)
    p = copy_into(p, z)
    rz = dot(system, r, z)
    target = (tol**2) * dot(system, force, force)
    active = dot(system, r, r) > target
    it = 0
    while any_active(active) and it < max_iter:
        ap = matvec(system, p, ap, work)
        pap = dot(system, p, ap)
        alpha = where(active, rz / where(pap > 0, pap, 1.0), 0.0)
        v, r, z = descend(v, r, z, p, ap, per_trial(system, alpha), minv)
        rz_new = dot(system, r, z)
        beta = where(active, rz_new / where(rz > 0, rz, 1.0), 0.0)
        p = redirect(p, z, per_trial(system, beta), per_trial(system, active))
        rz = where(active, rz_new, rz)
        active = active & (dot(system, r, r) > target)
        it += 1
    return v, it


def scratch(system: Any, work: Any) -> Any:
    """Room for the second buffer of the Jacobi sweeps (NumPy: none, each sweep is new)."""
    return None


def cg_vectors(system: Any, work: Any) -> tuple[Any, Any, Any, Any]:
    """Room for r, z, p and A p (NumPy: none, each is a new array)."""
    return None, None, None, None


def solve_none(force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
    """v = F / (c R^2): the uncoupled model."""
    return uncoupled(cp, force, None), 0


class _Jacobi:
    """``sweeps`` warm-started Jacobi sweeps (a module-level class, so solvers pickle)."""

    def __init__(self, sweeps: int) -> None:
        self.sweeps = sweeps

    def __call__(self, force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
        return jacobi(cp, force, v0, self.sweeps, None), self.sweeps


def make_jacobi(sweeps: int) -> Solver:
    """Solver doing ``sweeps`` Jacobi sweeps from the warm start v0 (picklable)."""
    return _Jacobi(sweeps)


class _CG:
    """Per-trial Jacobi-preconditioned conjugate gradients (module-level, so solvers pickle)."""

    def __init__(self, tol: float, max_iter: int) -> None:
        self.tol = tol
        self.max_iter = max_iter

    def __call__(self, force: np.ndarray, cp: Coupling, v0: np.ndarray) -> tuple[np.ndarray, int]:
        return conjugate_gradients(cp, force, v0, self.tol, self.max_iter, None)


def make_cg(tol: float, max_iter: int = CG_MAX_ITER) -> Solver:
    """Per-trial conjugate gradients on A v = F, warm-started from v0 (picklable; see
    :func:`conjugate_gradients`)."""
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
