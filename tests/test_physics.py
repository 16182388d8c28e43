"""Analytic checks of the engine: free fall, rest on a wall, cohesive pair, F = -grad U."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import tiny
from scipy.optimize import brentq

from cohesive_hopper import Simulator
from cohesive_hopper.engine import forces, neighbors
from cohesive_hopper.model import cohesion


def single(sim, pos, floor=False, g=None):
    st = sim.init([0])
    n = st.n
    st = st.replace(pos=np.asarray(pos, float).reshape(1, n, 2), floor=np.array([floor]))
    if g is not None:
        st = st.replace(g=np.array([g], float))
    return st


@pytest.mark.parametrize("solver", ["exact", "lagged", "jacobi", "none"])
def test_isolated_droplet_falls_at_terminal_speed(solver):
    p = tiny(n=1, g_s=0.02, solver=solver, polydispersity=0.0).updated(radius=1.0)
    sim = Simulator(p)
    st = single(sim, [[0.3, 20.0]])
    st = sim.advance(st, 50)
    R = st.radius[0, 0]
    v_expected = p.gravity.g_s * R**3 / (p.interactions.c * R**2)
    np.testing.assert_allclose(st.vel[0, 0], [0.0, -v_expected], rtol=1e-12, atol=1e-15)
    t = 50 * p.dt
    assert st.pos[0, 0, 1] == pytest.approx(20.0 - v_expected * t, rel=1e-12)


@pytest.mark.parametrize("law", ["durian", "linear"])
def test_droplet_rests_on_floor_at_analytic_overlap(law):
    p = tiny(n=1, g_s=0.03, phi_c=2e-4, wall_law=law, solver="exact")
    sim = Simulator(p)
    st = single(sim, [[0.0, 1.0]], floor=True)
    R = st.radius[0, 0]
    inter = p.interactions

    def net(s):
        return (
            float(
                forces.wall_repulsion_force(np.array(s), R, inter)
                + forces.wall_depletion_force(np.array(s), R, inter.a, inter.osmotic_pressure)
            )
            - 0.03 * R**3
        )

    s_star = brentq(net, 0.5 * R, R, xtol=1e-15)
    for _ in range(40):
        st = sim.advance(st, 100)
    assert st.pos[0, 0, 1] == pytest.approx(s_star, abs=1e-9)
    assert abs(st.pos[0, 0, 0]) < 1e-12


def test_cohesive_free_pair_settles_at_force_balance():
    p = tiny(n=2, phi_c=2e-4, polydispersity=0.0, solver="exact")
    sim = Simulator(p)
    st = single(sim, [[-1.02, 20.0], [1.02, 20.0]], g=0.0)
    for _ in range(30):
        st = sim.advance(st, 100)
    r = np.linalg.norm(st.pos[0, 0] - st.pos[0, 1])
    assert r == pytest.approx(cohesion.equilibrium_distance(p.interactions), abs=1e-9)
    assert r < 2.0  # they overlap


def total_energy(x, radius, inter, walls, g, floor=True):
    """Brute-force O(N^2) energy of one trial: pairs, walls (closest points), gravity."""
    P = inter.osmotic_pressure
    n = len(radius)
    u = 0.0
    for a in range(n):
        for b in range(a + 1, n):
            r = np.linalg.norm(x[a] - x[b])
            rs = radius[a] + radius[b]
            u += float(forces.repulsion_energy(np.array(r), rs, inter.f0))
            u += float(forces.depletion_energy(np.array(r), radius[a], radius[b], inter.a, P))
    from cohesive_hopper.model.geometry import closest_points

    _, dist = closest_points(x, walls, floor=floor)
    for o in range(dist.shape[1]):
        u += float(np.sum(forces.wall_repulsion_energy(dist[:, o], radius, inter)))
        u += float(np.sum(forces.wall_depletion_energy(dist[:, o], radius, inter.a, P)))
    u += float(np.sum(g * radius**3 * x[:, 1]))
    return u


@pytest.mark.parametrize("law", ["durian", "linear"])
def test_engine_forces_are_minus_grad_of_total_energy(law):
    p = tiny(n=14, phi_c=2e-4, w_over_d=1.6, wall_law=law)
    sim = Simulator(p)
    st = sim.init([5])
    # a compressed configuration: droplets overlapping each other, the walls and the floor
    rng = np.random.default_rng(1)
    from cohesive_hopper.model.geometry import closest_points

    pts = []
    while len(pts) < st.n:
        c = rng.uniform([-4.0, 0.5], [4.0, 4.5])
        _, dist = closest_points(c[None], sim.walls, floor=True)
        if dist.min() > 0.7 and c[0] ** 2 < (1.6 + c[1]) ** 2:
            pts.append(c)
    st = st.replace(pos=np.array(pts)[None])
    x = st.pos[0].copy()
    pairs = neighbors.build(st.pos, st.alive, sim.range, sim.skin)
    F, _ = sim.forces(st.pos, st.radius, st.alive, st.floor, st.g, pairs)
    h = 1e-6
    num = np.zeros_like(x)
    for a in range(len(x)):
        for c in range(2):
            xp, xm = x.copy(), x.copy()
            xp[a, c] += h
            xm[a, c] -= h
            up = total_energy(xp, st.radius[0], p.interactions, sim.walls, p.gravity.g_s)
            um = total_energy(xm, st.radius[0], p.interactions, sim.walls, p.gravity.g_s)
            num[a, c] = -(up - um) / (2 * h)
    assert np.abs(F).max() > 10 * p.gravity.g_s  # real contacts are being tested
    np.testing.assert_allclose(F, num, atol=2e-7)


def test_attractive_walls_can_be_switched_off():
    on = tiny(n=1, phi_c=2e-4)
    off = on.updated(wall_attraction=False)
    for p, expect_pull in ((on, True), (off, False)):
        sim = Simulator(p)
        st = single(sim, [[0.0, 1.05]], floor=True, g=0.0)
        pairs = neighbors.build(st.pos, st.alive, sim.range, sim.skin)
        F, _ = sim.forces(st.pos, st.radius, st.alive, st.floor, st.g, pairs)
        assert (F[0, 1] < 0) == expect_pull
