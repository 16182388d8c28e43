"""The velocity solvers against a dense direct solve and each other."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import tiny

from cohesive_hopper import Simulator
from cohesive_hopper.engine import neighbors, velocity
from cohesive_hopper.engine.velocity import make_solver
from cohesive_hopper.model import params


@pytest.fixture(scope="module")
def packing():
    p = tiny(n=30, phi_c=1.5e-4, w_over_d=2.0, g_s=0.04, fill_fraction=0.5)
    sim = Simulator(p)
    st = sim.init([11, 12])
    st = sim.advance(st, 2500)
    pairs = neighbors.build(st.pos, st.alive, sim.range, sim.skin)
    F, cp = sim.forces(st.pos, st.radius, st.alive, st.floor, st.g, pairs)
    return F, cp


def test_the_model_names_exactly_the_solvers_the_engine_builds():
    """``Numerics.solver`` is checked against the model's names (params.SOLVERS); the engine
    builds each solver by name (velocity.REGISTRY): the two lists are one, in the same order."""
    assert params.SOLVERS == velocity.SOLVERS == tuple(velocity.REGISTRY)
    for name in params.SOLVERS:
        assert callable(make_solver(name))


def test_one_map_of_the_solver_names():
    """What each name means, read by every engine from velocity.REGISTRY: the method, the
    sweeps, and whether droplets are coupled (the pymunk backend's contact viscosity)."""
    kinds = {name: velocity.solver_kind(name) for name in params.SOLVERS}
    assert {n: k.method for n, k in kinds.items()} == {
        "exact": velocity.CG,
        "lagged": velocity.JACOBI,
        "jacobi": velocity.JACOBI,
        "none": velocity.UNCOUPLED,
    }
    assert [kinds[n].sweeps(5) for n in ("exact", "lagged", "jacobi", "none")] == [0, 1, 5, 0]
    assert [k.coupled for k in kinds.values()] == [True, True, True, False]
    with pytest.raises(ValueError, match="solver must be one of exact, lagged, jacobi, none"):
        velocity.solver_kind("gauss-seidel")


def dense_solve(F, cp):
    m = cp.k * cp.n
    A = np.diag(cp.diag.copy())
    np.add.at(A, (cp.i, cp.j), -cp.w)
    np.add.at(A, (cp.j, cp.i), -cp.w)
    assert np.all(np.linalg.eigvalsh(A) > 0)  # SPD
    return np.linalg.solve(A, F), m


def test_exact_matches_dense_solve(packing):
    F, cp = packing
    ref, _ = dense_solve(F, cp)
    assert (cp.w > 0).sum() > 60  # a coupled packing
    v, it = make_solver("exact", cg_tol=1e-12)(F, cp, np.zeros_like(F))
    assert it > 1
    scale = np.abs(ref).max()
    np.testing.assert_allclose(v, ref, atol=1e-10 * scale)
    res = np.linalg.norm(cp.apply(v) - F)
    assert res <= 1e-12 * np.linalg.norm(F) * 1.0001


def test_jacobi_converges_to_exact(packing):
    F, cp = packing
    ref, _ = dense_solve(F, cp)
    scale = np.abs(ref).max()
    errs = []
    for sweeps in (1, 3, 30, 3000):
        v, _ = make_solver("jacobi", sweeps=sweeps)(F, cp, np.zeros_like(F))
        errs.append(np.abs(v - ref).max() / scale)
    assert errs[0] > errs[1] > errs[2] > errs[3]
    assert errs[3] < 1e-9
    assert errs[0] > 1e-3  # one cold sweep is far from converged: the test can fail


def test_lagged_is_one_jacobi_sweep_and_none_is_uncoupled(packing):
    F, cp = packing
    v0 = np.random.default_rng(0).normal(size=F.shape) * 1e-3
    a, _ = make_solver("lagged")(F, cp, v0)
    b, _ = make_solver("jacobi", sweeps=1)(F, cp, v0)
    np.testing.assert_array_equal(a, b)
    c, _ = make_solver("none")(F, cp, v0)
    np.testing.assert_allclose(c, F / cp.drag[:, None])
    ref, _ = dense_solve(F, cp)
    # dropping the coupling is a different model: velocities differ at order one
    moving = np.abs(ref).max(axis=1) > 1e-3 * np.abs(ref).max()
    assert np.median(np.abs(c - ref).max(axis=1)[moving] / np.abs(ref).max(axis=1)[moving]) > 0.1


def test_warm_started_jacobi_tracks_exact_along_a_run():
    base = tiny(n=30, phi_c=1e-4, w_over_d=2.0, dt=0.5)
    ex = Simulator(base.updated(solver="exact", cg_tol=1e-12))
    ja = Simulator(base.updated(solver="jacobi", sweeps=3))
    s1 = ex.init([4])
    s2 = ja.init([4])
    s1, s2 = ex.advance(s1, 20), ja.advance(s2, 20)
    d = np.abs(s1.pos - s2.pos).max()
    assert d < 1e-3
