"""Each force law is written once (cohesive_hopper.model.laws): its three evaluations agree.

The NumPy reference evaluates a law on whole arrays, the pymunk callbacks on Python floats one
pair at a time, and the compiled backend compiles the same source for scalars. All three must
give the same numbers, bit for bit, everywhere in the law's domain, including the edges (contact,
the end of the depletion range, the durian wall clamp).
"""

from __future__ import annotations

import numpy as np
import pytest

from cohesive_hopper.model import laws

RNG = np.random.default_rng(7)
N = 400

# (law, argument arrays): distances spread over the whole range of each law, edges included
R1 = 1.0 + 0.03 * RNG.standard_normal(N)
R2 = 1.0 + 0.03 * RNG.standard_normal(N)
RPAIR = np.concatenate([RNG.uniform(0.5, 2.5, N - 4), [2.0, 2.092, 1e-320, 0.0]])
S = np.concatenate([RNG.uniform(0.0, 1.3, N - 3), [1.0, 0.005, 1.092]])
CASES = {
    "contact_force": (RPAIR, R1 + R2, 10.0),
    "hertz_force": (RPAIR, R1 + R2, 10.0),
    "contact_repulsion": (RPAIR, R1 + R2, 10.0, laws.HERTZ),
    "lens_volume_derivative": (RPAIR, R1 + 0.046, R2 + 0.046),
    "depletion_force": (RPAIR, R1, R2, 0.046, 300.0),
    "pair_force": (RPAIR, R1, R2, 10.0, 0.046, 300.0),
    "viscous_weight": (RPAIR, R1 + R2, 1.1),
    "wall_repulsion_durian": (S, R1, 10.0, 0.01),
    "wall_repulsion_linear": (S, R1, 10.0, 0.01),
    "wall_depletion_force": (S, R1, 0.046, 300.0),
    "wall_viscous_weight": (S, R1, 1.1),
}


def _scalar_args(args, i):
    return [a[i] if isinstance(a, np.ndarray) else a for a in args]


@pytest.mark.parametrize("name", sorted(CASES))
def test_array_evaluation_equals_scalar_evaluation(name):
    law = getattr(laws, name)
    args = CASES[name]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lifted = law(*args)
        one = np.array([float(law(*_scalar_args(args, i))) for i in range(N)])
    np.testing.assert_array_equal(lifted, one)
    assert np.isfinite(lifted).all()


@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_evaluation_equals_numpy(name):
    nb = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    compiled = nb._LAWS[name]
    args = CASES[name]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lifted = getattr(laws, name)(*args)
    got = np.array([compiled(*_scalar_args(args, i)) for i in range(N)])
    np.testing.assert_array_equal(lifted, got)


def test_segment_offset_three_ways():
    px, py = RNG.uniform(-5, 5, N), RNG.uniform(-5, 5, N)
    seg = (-1.0, -2.0, 3.0, 1.5)
    sx, sy, d2 = laws.segment_offset(px, py, *seg)
    # brute force: the closest of many points along the segment
    t = np.linspace(0.0, 1.0, 4001)
    qx = seg[0] + t * (seg[2] - seg[0])
    qy = seg[1] + t * (seg[3] - seg[1])
    brute = np.min((px[:, None] - qx) ** 2 + (py[:, None] - qy) ** 2, axis=1)
    # the sampled closest point is within half a sample spacing of the true one
    spacing = np.hypot(seg[2] - seg[0], seg[3] - seg[1]) / (t.size - 1)
    assert np.all(d2 <= brute + 1e-12)
    assert np.all(np.sqrt(brute) - np.sqrt(d2) <= 0.5 * spacing)
    np.testing.assert_allclose(sx * sx + sy * sy, d2, rtol=1e-15)
    for i in range(0, N, 37):
        one = laws.segment_offset(float(px[i]), float(py[i]), *seg)
        assert tuple(float(v) for v in one) == (sx[i], sy[i], d2[i])
    nb = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    for i in range(0, N, 37):
        assert nb._segment_offset(px[i], py[i], *seg) == (sx[i], sy[i], d2[i])


def test_compiled_elementwise_operations_propagate_nan_like_numpy():
    nb = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    nan = float("nan")
    for x, y in [(nan, 1.0), (1.0, nan), (2.0, 1.0), (1.0, 2.0)]:
        for ours, theirs in [(nb._maximum, np.maximum), (nb._minimum, np.minimum)]:
            a, b = ours(x, y), float(theirs(x, y))
            assert (a == b) or (a != a and b != b)


def test_each_law_is_exactly_zero_beyond_its_stated_range():
    """The compiled kernel skips a law beyond its range: the law must be exactly zero there."""
    ri, rj, a, P = R1, R2, 0.046, 300.0
    edge = laws.pair_range(ri, rj, a)
    for r in (edge, np.nextafter(edge, np.inf), edge + 0.3):
        assert np.all(laws.pair_force(r, ri, rj, 10.0, a, P) == 0.0)
    inside = np.nextafter(edge, 0.0)
    assert np.all(laws.pair_force(inside, ri, rj, 10.0, a, P) < 0.0)  # depletion reaches it
    wedge = laws.wall_depletion_range(R1, a)
    for s in (wedge, np.nextafter(wedge, np.inf)):
        assert np.all(laws.wall_depletion_force(s, R1, a, P) == 0.0)
    assert np.all(laws.wall_depletion_force(np.nextafter(wedge, 0.0), R1, a, P) < 0.0)
    for law in (laws.wall_repulsion_durian, laws.wall_repulsion_linear):
        assert np.all(law(R1, R1, 10.0, 0.01) == 0.0)


def test_pair_force_of_each_contact_law_three_ways():
    """The pair force with each contact law's code: arrays, floats and compiled agree, bit
    for bit, and the contact part is that law."""
    nb = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    for name, code in laws.CONTACT_LAW_CODES.items():
        args = (RPAIR, R1, R2, 10.0, 0.046, 300.0, code)
        lifted = laws.pair_force(*args)
        one = np.array([float(laws.pair_force(*_scalar_args(args, i))) for i in range(N)])
        compiled = np.array([nb._LAWS["pair_force"](*_scalar_args(args, i)) for i in range(N)])
        np.testing.assert_array_equal(lifted, one)
        np.testing.assert_array_equal(lifted, compiled)
        law = laws.hertz_force if name == "hertz" else laws.contact_force
        contact = laws.pair_force(RPAIR, R1, R2, 10.0, 0.046, 0.0, code)
        np.testing.assert_array_equal(contact, law(RPAIR, R1 + R2, 10.0))
