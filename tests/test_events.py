"""The step's events (exits, removals, the jump check, the settle and clog tests): hand-computed
cases, arrays against numbers, the compiled twins against NumPy, and the backends agreeing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cohesive_hopper import make_simulator, presets, trial_seed
from cohesive_hopper.engine import events


def test_exit_crossing_and_time_by_hand():
    """A centre at y = 0.75 at t = 2 falls to y = -0.25 in a step of 0.5: it crosses y = 0 three
    quarters of the way through, at t = 2 + 0.75 * 0.5 = 2.375."""
    assert events.crosses_exit(False, True, True, 0.75, -0.25)
    assert events.exit_time(2.0, 0.75, -0.25, 0.5) == 2.375
    # counted once; not when removed, with the exit closed, or when not below y = 0
    assert not events.crosses_exit(True, True, True, 0.75, -0.25)
    assert not events.crosses_exit(False, False, True, 0.75, -0.25)
    assert not events.crosses_exit(False, True, False, 0.75, -0.25)
    assert not events.crosses_exit(False, True, True, 0.75, 0.0)
    # a centre already below the exit when its exit opens leaves at the start of the step
    assert events.exit_time(2.0, -0.1, -0.3, 0.5) == 2.0


def test_removal_jump_settle_and_clog_by_hand():
    assert events.removed(True, -10.5, 10.0) and not events.removed(True, -10.0, 10.0)
    assert not events.removed(False, -10.5, 10.0)
    assert events.coordinate_change(0.2, -0.6) == 0.6
    assert events.jumped(0.6, 0.5) and not events.jumped(0.5, 0.5)
    assert events.jumped(math.nan, 0.5)
    assert events.norm(3.0, -4.0) == 5.0
    assert events.in_hopper(True, 0.1) and not events.in_hopper(True, 0.0)
    assert events.settled(0.009, 0.01, 1.0) and not events.settled(0.01, 0.01, 1.0)
    assert events.clogged(0.9e-5, 0.01, 1e-3) and not events.clogged(1e-5, 0.01, 1e-3)
    assert events.settle_over(1.0, 0.01, 1.0, 5.0, 5.0) and not events.settle_over(
        1.0, 0.01, 1.0, 4.9, 5.0
    )


def test_record_exits_over_arrays_equals_the_elementwise_functions():
    rng = np.random.default_rng(4)
    k, n = 3, 50
    y0 = rng.uniform(-0.5, 1.0, (k, n))
    y1 = y0 - rng.uniform(0.0, 0.8, (k, n))
    exited = rng.random((k, n)) < 0.2
    alive = rng.random((k, n)) < 0.9
    times = np.where(exited, 1.0, np.nan)
    open_ = np.array([True, False, True])[:, None]
    t = np.array([3.0, 4.0, 5.0])[:, None]
    h = np.array([0.1, 0.2, 0.05])[:, None]
    new_exited, new_times = events.record_exits(exited, times, alive, open_, t, y0, y1, h)
    for a in range(k):
        for q in range(n):
            c = events.crosses_exit(exited[a, q], alive[a, q], open_[a, 0], y0[a, q], y1[a, q])
            assert new_exited[a, q] == (exited[a, q] or c)
            want = events.exit_time(t[a, 0], y0[a, q], y1[a, q], h[a, 0]) if c else times[a, q]
            assert new_times[a, q] == want or (np.isnan(want) and np.isnan(new_times[a, q]))
    assert new_exited.sum() > exited.sum()  # the case holds crossings
    assert not new_exited[1][~exited[1]].any()  # none where the exit is closed
    assert np.isnan(times[~exited]).all()  # the inputs are not changed


def test_compiled_events_equal_numpy():
    nb = pytest.importorskip("cohesive_hopper.engine.backends.numba_backend")
    twins = nb._EVENTS
    rng = np.random.default_rng(5)
    for _ in range(200):
        y0, y1, t, h = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0, 9), rng.uniform(0, 1)
        flags = tuple(bool(b) for b in rng.random(3) < 0.5)
        assert twins["crosses_exit"](*flags, y0, y1) == events.crosses_exit(*flags, y0, y1)
        if y0 != y1:
            assert twins["exit_time"](t, y0, y1, h) == events.exit_time(t, y0, y1, h)
        assert twins["coordinate_change"](y0, y1) == events.coordinate_change(y0, y1)
        assert twins["norm"](y0, y1) == events.norm(y0, y1)
        assert twins["removed"](flags[0], y1, 0.5) == events.removed(flags[0], y1, 0.5)
    assert math.isnan(twins["coordinate_change"](math.nan, 1.0))


@pytest.mark.parametrize("backend", ["numpy", "numba", "pymunk"])
def test_backends_record_exits_with_the_shared_interpolation(backend):
    """After a discharge every exited droplet's time lies in a step that took it from above the
    exit to below it: the time is t_step + h frac, so it lies within the run's time span."""
    if backend == "numba":
        pytest.importorskip("numba")
    if backend == "pymunk":
        pytest.importorskip("pymunk")
    p = presets.paper(n=20, w_over_d=3.0, phi_c=1e-4, g_s=0.3, g_max=1.0).updated(
        {"numerics.dt": 1.0}
    )
    sim = make_simulator(p, backend)
    s = sim.init([trial_seed(2, 0)])
    s = sim.advance(s, 600)
    s = sim.open_exit(s, np.ones(1, bool))
    t_open = float(s.time[0])
    s = sim.advance(s, 400)
    assert s.exited.sum() > 0
    times = s.exit_time[s.exited]
    assert ((times >= t_open) & (times <= s.time[0])).all()
    assert (~s.alive <= s.exited).all()  # every removed droplet had exited
