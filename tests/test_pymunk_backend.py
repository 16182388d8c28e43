"""The pymunk backend against analytic values and against the NumPy reference, by statistics.

Hard contacts (pymunk) and soft Durian springs (reference) are different contact models, so the
comparisons below state the disagreement they expect and why: a hard cohesive pair rests at
contact (r = 2R - slop) where the soft pair overlaps (r* < 2R); a soft pile is compressed by its
own weight by ~F / f0 per contact, so its packing fraction is higher by about twice the mean
relative overlap of its contacts. Flow and clogging statistics must agree within their
statistical errors. Trajectories are compared only over short horizons (the flow is chaotic).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets, run_trials, trial_seed
from cohesive_hopper.analysis.observables import (
    compression,
    cover_fraction,
    discharge_rate,
    two_proportion_p,
)
from cohesive_hopper.engine.forces import (
    depletion_force,
    repulsion_force,
)
from cohesive_hopper.engine.runner import settled_piles as settled
from cohesive_hopper.model.cohesion import cohesion_force, equilibrium_distance

pytest.importorskip("pymunk")
from cohesive_hopper.engine.backends import pymunk as pb  # noqa: E402

MODES = ("callback", "batched")
SLOW = pytest.mark.skipif(
    not os.environ.get("COHESIVE_HOPPER_SLOW"),
    reason="long statistics run: set COHESIVE_HOPPER_SLOW=1 (numbers in docs/pymunk.md)",
)


def tiny(**kw):
    """A reduced scene both engines run fast: Euler with the lagged (one-pass) viscous solve,
    which is the pymunk backend's own scheme, at dt = 1 t0."""
    base = {"n": 30, "w_over_d": 3.0, "phi_c": 0.0, "g_s": 0.03}
    base.update(kw)
    return presets.paper(**base).updated({"numerics.dt": 1.0, "integrator": "euler"})


# ---------------------------------------------------------------------------------------------
# Force laws and single droplets
# ---------------------------------------------------------------------------------------------


def test_the_callbacks_use_the_reference_laws():
    """The callbacks call cohesive_hopper.model.laws (whose scalar and array evaluations agree, see
    test_laws.py), not a copy: the package has no force law of its own."""
    import inspect

    src = "".join(inspect.getsource(m) for m in (pb, pb.space, pb.forces, pb.simulator))
    assert "laws.depletion_force(" in src and "laws.wall_depletion_force(" in src
    assert "math.pi / 12" not in src and "def pair_depletion" not in src


@pytest.mark.parametrize("mode", MODES)
def test_free_droplet_falls_at_weight_over_drag(mode):
    """An isolated droplet: v = g R^3 / (c R^2), exactly, from the first step on."""
    p = presets.paper(n=1, w_over_d=3.0, phi_c=1e-4, g_s=0.02, c=2.0).updated({"numerics.dt": 1.0})
    sim = pb.PymunkSimulator(p, attraction=mode)
    st = sim.init([3])
    R = float(st.radius[0, 0])
    st = sim.set_positions(st, np.array([[[0.0, 12.0]]]))
    st = sim.advance(st, 40)
    v_expect = 0.02 * R**3 / (2.0 * R**2)
    assert st.vel[0, 0, 1] == pytest.approx(-v_expect, rel=1e-12)
    assert abs(st.vel[0, 0, 0]) < 1e-15
    # Euler: x moves by v dt per step, the first step from rest does not move
    assert st.pos[0, 0, 1] == pytest.approx(12.0 - v_expect * 39 * p.dt, rel=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_cohesive_pair_rests_at_contact_and_separates_above_pulloff(mode):
    """A free cohesive pair rests at contact, r = 2R - slop (hard disks), where the reference
    pair overlaps to r* = equilibrium_distance (~0.014 R deeper at phi_c = 2e-4). Pulled apart
    by +-F it stays bound for F = 0.97 F_pull and separates for F = 1.03 F_pull, with
    F_pull = |F_dep(2R)| the reference's ``pulloff`` F_c; the reference's ``equilibrium`` F_c,
    the depletion force at its overlap r*, is 14.8 % larger and is not the hard pair's
    threshold."""
    p = presets.paper(n=2, polydispersity=0.0, w_over_d=3, phi_c=2e-4, g_s=0.01).updated(
        {"numerics.dt": 1.0}
    )
    inter = p.interactions
    f_pull = cohesion_force(inter, reading="pulloff")
    f_eq = cohesion_force(inter, reading="equilibrium")
    r_star = equilibrium_distance(inter)
    assert f_eq / f_pull - 1 == pytest.approx(0.148, abs=0.002)
    # the reference's own pull-off threshold is also F_dep(2R): its net attraction
    # |F_dep(r)| - f_spring(r) is largest at contact
    r = np.union1d(np.linspace(r_star, 2 + 2 * inter.a, 2001), [2.0])
    net = -depletion_force(r, 1.0, 1.0, inter.a, inter.osmotic_pressure) - repulsion_force(
        r, 2.0, inter.f0
    )
    assert net.max() == pytest.approx(f_pull, rel=1e-12) and r[np.argmax(net)] == 2.0

    sim = pb.PymunkSimulator(p, attraction=mode)
    slop = sim.collision_slop
    st = sim.init([1]).replace(g=np.zeros(1))
    start = np.array([[[-1.0 - inter.a / 2, 6.0], [1.0 + inter.a / 2, 6.0]]])  # gap a
    st = sim.set_positions(st, start)
    st = sim.advance(st, 600)
    d = np.linalg.norm(st.pos[0, 0] - st.pos[0, 1])
    assert d == pytest.approx(2.0 - slop, abs=1e-6)
    assert d - r_star == pytest.approx(2.0 - slop - r_star, abs=1e-6) and d - r_star > 0.01
    assert np.abs(st.vel).max() < 1e-12
    touching = np.array([[[-1.0, 6.0], [1.0, 6.0]]])
    for frac, bound in ((0.97, True), (1.03, False)):
        st = sim.set_positions(st, touching)
        sim.set_external_force(1, np.array([[-frac * f_pull, 0.0], [frac * f_pull, 0.0]]))
        st2 = sim.advance(st, 1500)
        d = np.linalg.norm(st2.pos[0, 0] - st2.pos[0, 1])
        if bound:
            assert d < 2.0
        else:
            assert d > 2.0 + 2 * inter.a  # beyond the attraction range: separated for good
        st = st2
    sim.set_external_force(1, None)


def test_callback_and_batched_attraction_agree_over_a_short_horizon():
    """Same forces, two paths (sensor callbacks vs NumPy + pymunk.batch): positions agree over
    150 steps of a cohesive scene to the size of Chipmunk's position bias (the batched path
    evaluates forces at x + v dt, without the bias that separates fresh contacts)."""
    p = tiny(phi_c=2e-4)
    seeds = [trial_seed(5, 0), trial_seed(5, 1)]
    out = []
    for mode in MODES:
        sim = pb.PymunkSimulator(p, attraction=mode)
        st = sim.advance(sim.init(seeds), 150)
        out.append(st.pos)
    assert np.abs(out[0] - out[1]).max() < 1e-5  # measured ~1e-6
    ref = make_simulator(p, "numpy").init(seeds)
    assert np.abs(out[0] - ref.pos).max() > 0.1  # they did move


def test_batch_composition_does_not_change_a_trial():
    p = tiny(phi_c=1e-4)
    seeds = [trial_seed(9, i) for i in range(3)]
    sim = pb.PymunkSimulator(p, attraction="batched")
    st = sim.advance(sim.init(seeds), 120)
    sim1 = pb.PymunkSimulator(p, attraction="batched")
    st1 = sim1.advance(sim1.init(seeds[1:2]), 120)
    assert np.array_equal(st.pos[1], st1.pos[0])


def test_full_protocol_through_run_trials_is_batch_independent():
    """backend="pymunk-batched" through the engine's run_trials: every trial settles, opens and
    ends; the same seeds give the same results whatever the batch size."""
    p = tiny(n=6, w_over_d=4.0, fill_fraction=0.5, settle_speed=0.05, clog_speed=1e-6)
    seeds = [trial_seed(21, i) for i in range(2)]
    a = run_trials(p, seeds, batch_size=2, backend="pymunk-batched")
    b = pb.run_trials_pymunk(p, seeds, attraction="batched", batch_size=1)
    for x, y in zip(a, b, strict=True):
        assert x.seed == y.seed and x.status == y.status and x.status in ("empty", "clogged")
        assert np.array_equal(x.exit_times, y.exit_times)
        assert x.avalanche + x.left == 6 and x.settle_steps > 0
        assert np.all(np.diff(x.exit_times) >= 0) and np.all(x.exit_times >= 0)


def test_callback_backend_runs_the_protocol():
    """backend="pymunk" (sensor halos and callbacks) through make_simulator / run_trials."""
    p = tiny(n=6, w_over_d=4.0, fill_fraction=0.5, settle_speed=0.05, clog_speed=1e-6)
    (res,) = run_trials(p, [trial_seed(21, 0)], backend="pymunk")
    assert res.status in ("empty", "clogged") and res.avalanche + res.left == 6
    assert res.settle_steps > 0 and res.discharge_steps > 0
    assert make_simulator(p, "pymunk").backend == "pymunk"


def test_bad_input_is_rejected_before_work():
    p = tiny()
    with pytest.raises(ValueError, match="attraction"):
        pb.PymunkSimulator(p, attraction="springs")
    with pytest.raises(ValueError, match="iterations"):
        pb.PymunkSimulator(p, iterations=0)
    with pytest.raises(ValueError, match="seeds must be distinct"):
        pb.PymunkSimulator(p).init([1, 1])
    with pytest.raises(ValueError, match="backend must be one of"):
        make_simulator(p, "box2d")


# ---------------------------------------------------------------------------------------------
# Statistics against the reference
# ---------------------------------------------------------------------------------------------


def test_settled_packing_fraction_matches_the_reference():
    """Same seeds (same radii and initial placement), cohesionless, N = 30, 8 piles each.

    Packing fraction of an interior window of the pile (|x| < 2.5, 1.5 < y < 5.5: at least 2R
    from the walls and the floor, below the free surface), so the soft walls of the reference do
    not enter. The soft reference pile is compressed by its weight (mean relative overlap of its
    contacts ~0.6 % at g_s = 0.03, f0 = 10), which raises its packing fraction by ~1 % over a hard
    pile's. With that compression removed (disc areas scaled by the mean (r / (R_i + R_j))^2 of
    the pile's overlapping contacts) the two must agree within 3 standard errors of the
    difference; the compression itself must lie between 0.3 % and 3 %.
    """
    p = tiny()
    seeds = [trial_seed(11, i) for i in range(8)]
    window = (-2.5, 2.5, 1.5, 5.5)
    hard_piles = settled(pb.PymunkSimulator(p, attraction="batched"), seeds)
    soft_piles = settled(make_simulator(p, "numpy"), seeds)
    hard = np.array([cover_fraction(x, r, window) for x, r in hard_piles])
    soft = np.array([cover_fraction(x, r, window) for x, r in soft_piles])
    comp = np.array([compression(x, r) for x, r in soft_piles])
    assert all(compression(x, r) > 0.998 for x, r in hard_piles)  # hard: overlaps <= slop
    soft_hard = soft * comp
    se = math.hypot(hard.std(ddof=1), soft_hard.std(ddof=1)) / math.sqrt(len(seeds))
    assert abs(hard.mean() - soft_hard.mean()) < 3 * se, (hard.mean(), soft_hard.mean(), se)
    assert 0.003 < 1 / comp.mean() - 1 < 0.03


def test_two_proportion_test_against_a_known_value():
    # 17/24 vs 13/24: pooled p = 0.625, z = 1.1926, two-sided p = 0.2330
    assert two_proportion_p(17, 24, 13, 24) == pytest.approx(0.23304, abs=1e-4)
    assert two_proportion_p(24, 24, 0, 24) < 1e-9


@SLOW
@pytest.mark.parametrize("w_over_d", [3.0, 4.0, 5.0])
def test_discharge_rate_of_cohesionless_droplets_matches(w_over_d):
    """Discharge rate (droplets per unit time, 20 %-80 % of the exits) of N = 30 cohesionless
    droplets, 16 trials per engine, same seeds. Tolerance 7 %: three standard errors of the ratio
    at 16 trials (~2 % each) plus 1 % for the soft overlaps of the reference (~0.5 % of the
    diameter in the flow), which a hard droplet cannot have."""
    p = tiny(w_over_d=w_over_d, fill_fraction=0.5)
    seeds = [trial_seed(31, int(w_over_d * 10), i) for i in range(16)]
    rates = {}
    for be in ("numpy", "pymunk-batched"):
        out = run_trials(p, seeds, batch_size=8, backend=be)
        r = np.array([discharge_rate(x.exit_times, p.droplets.n) for x in out])
        rates[be] = r[np.isfinite(r)].mean()
    assert rates["pymunk-batched"] / rates["numpy"] == pytest.approx(1.0, abs=0.07)


@SLOW
@pytest.mark.parametrize(
    ("w_over_d", "phi_c", "key"), [(2.5, 2e-4, 0), (2.5, 1e-4, 0), (3.0, 2e-4, 1)]
)
def test_clog_probability_is_compatible_at_cohesive_points(w_over_d, phi_c, key):
    """P_c at g_s = 0.03, N = 30, 24 trials per engine, same seeds: the pooled two-proportion
    z-test must not reject equality at the 1 % level (two-sided p > 0.01).

    Expected disagreement (recorded: 17/24 vs 13/24, 13/24 vs 10/24, 2/24 vs 0/24): the hard
    droplets clog more by ~0.1-0.15 in P_c, because a soft arch under the load of the pile is
    compressed by several % of R and can slip where a rigid one holds; at 24 trials that is
    about one binomial standard error, so the test is not expected to reject."""
    p = tiny(w_over_d=w_over_d, phi_c=phi_c, fill_fraction=0.5, clog_speed=1e-8)
    seeds = [trial_seed(47, key, i) for i in range(24)]
    k = {}
    for be in ("numpy", "pymunk-batched"):
        k[be] = sum(r.clogged for r in run_trials(p, seeds, batch_size=8, backend=be))
    assert two_proportion_p(k["pymunk-batched"], 24, k["numpy"], 24) > 0.01, k


@pytest.mark.parametrize("mode", MODES)
def test_a_soft_contact_law_is_refused_naming_it(mode):
    p = presets.paper(n=4).updated(contact_law="hertz")
    with pytest.raises(ValueError, match="contact_law 'durian' only.*contact_law='hertz'"):
        pb.PymunkSimulator(p, attraction=mode)
