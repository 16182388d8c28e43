"""The interactive experiment without a window: protocol, phases, clog detection, fixed step."""

from __future__ import annotations

import copy
import functools
import math

import numpy as np
import pytest
from test_arches import wall_distances

from cohesive_hopper.analysis.arches import bond_gap
from cohesive_hopper.interactive.session import (
    CLEARED,
    CLOGGED,
    DISCHARGING,
    DONE,
    PHASE_NAMES,
    SETTLING,
    Session,
    default_params,
    phase_value,
)


def tiny_params(**over: object):
    """12 droplets, w/d = 3: a few milliseconds per step with the NumPy engine."""
    p = default_params("numpy", n=12, w_over_d=3.0, phi_c=1e-4)
    return p.updated(over) if over else p


def session(**kw: object) -> Session:
    kw.setdefault("params", tiny_params())
    kw.setdefault("backend", "numpy")
    kw.setdefault("seed", 1)
    return Session(**kw)


def run_open(
    w_over_d: float, phi_c: float, seed: int, g_max: float = 0.04, max_time: float = 3000.0
) -> Session:
    """12 droplets dropped into an open hopper at a 90 degree tilt (g_s = g_max), integrated
    until the session declares a clog or an empty hopper."""
    p = default_params("numpy", n=12, w_over_d=w_over_d, phi_c=phi_c).updated(g_max=g_max)
    s = Session(
        params=p, backend="numpy", seed=seed, tilt_deg=90.0, speed=1e6, budget=0.05, auto_open=False
    )
    s.open_exit()
    while s.phase == DISCHARGING and s.time < max_time:
        s.update(0.05)
    return s


@functools.cache
def clogged_session() -> Session:
    """A clogged session, built once per test run (the window's tests draw it too)."""
    # w/d = 1.75 with strong cohesion: this packing clogs after a few droplets
    return run_open(1.75, 2e-4, seed=1)


@pytest.fixture()
def clogged() -> Session:
    """A copy of the clogged session for each test (tests may step, pause or poke it)."""
    s = copy.deepcopy(clogged_session())
    assert s.phase == CLOGGED
    return s


def test_detected_clog_is_a_static_arch_across_the_exit(clogged: Session) -> None:
    s = clogged
    st = s.state
    speed = np.linalg.norm(st.vel[0], axis=1)[st.in_hopper[0]]
    assert speed.max() < s.stall_speed * s.g
    idx = s.arch.indices
    pos, rad = st.pos[0][idx], st.radius[0][idx]
    gap = bond_gap(s.params)
    # a bonded chain ...
    link = np.linalg.norm(pos[1:] - pos[:-1], axis=1)
    assert np.all(link < rad[1:] + rad[:-1] + gap)
    # ... from the left wall to the right wall
    dl, dr = wall_distances(pos, s.params.opening)
    assert dl[0] < rad[0] + gap and dr[-1] < rad[-1] + gap
    assert s.discharged < s.n
    assert (s.tally.trials, s.tally.clogs, s.tally.avalanches) == (1, 1, [s.discharged])
    assert dict(s.hud())["clog"].startswith("YES")
    # integration goes on after a clog (a steeper tilt could break it); this one holds
    out, t = s.discharged, s.time
    while s.time < t + 100:
        s.update(0.05)
    assert s.discharged == out and s.phase == CLOGGED


def test_removing_the_arch_breaks_the_clog_and_starts_a_new_avalanche(clogged: Session) -> None:
    s = clogged
    s.paused = False
    out, t0 = s.discharged, s.time
    arch = s.arch.indices
    # poke the arch out (as a needle would): the droplets it held fall through the exit
    alive = s.state.alive.copy()
    alive[0, arch] = False
    s.state = s.state.replace(alive=alive, pairs=None)
    s.update(0.05)
    assert s.phase == DISCHARGING and s.arch is None
    while s.phase == DISCHARGING and s.discharged < out + 2 and s.time < t0 + 2000:
        s.update(0.05)
    assert s.discharged >= out + 2
    assert s.avalanche == s.discharged - out  # counted from the clog
    assert s.tally.trials == 1  # the trial's outcome was its first clog


def test_wide_opening_without_cohesion_empties() -> None:
    s = run_open(5.0, 0.0, seed=1, g_max=0.2)  # without cohesion g_s only sets the pace
    assert s.phase == DONE
    assert s.discharged == 12 and s.arch is None
    assert (s.tally.trials, s.tally.clogs) == (1, 0)


def test_fixed_step_does_not_depend_on_the_frame_rate() -> None:
    # 0.1 s of wall time at 20 time units per second owes 2.0 / dt = 10 steps of dt = 0.2,
    # whether it comes as one frame or as ten
    a = session(speed=20.0, budget=10.0, auto_open=False)
    b = session(speed=20.0, budget=10.0, auto_open=False)
    assert a.dt == pytest.approx(0.2)
    assert a.update(0.1) == 10
    assert sum(b.update(0.01) for _ in range(10)) == 10
    assert a.time == pytest.approx(b.time) == pytest.approx(2.0)
    np.testing.assert_allclose(a.state.pos, b.state.pos, rtol=0, atol=1e-12)


def test_frame_budget_caps_the_steps_and_drops_the_backlog() -> None:
    s = session(speed=1e6, budget=1e-9, auto_open=False)  # one step per frame at most
    for _ in range(5):
        assert s.update(0.05) == 1
    assert s._acc <= s.dt + 1e-12  # no backlog carried over


def test_auto_backend_falls_back_to_numpy(monkeypatch) -> None:

    import importlib.util

    from cohesive_hopper.engine import backends

    real = importlib.util.find_spec
    monkeypatch.setattr(
        backends.importlib.util, "find_spec", lambda n, *a: None if n == "numba" else real(n, *a)
    )
    assert backends.resolve_backend("auto") == "numpy"
    assert backends.resolve_backend("numpy") == "numpy"
    assert default_params("numpy").droplets.n == 50  # interactive with the reference engine
    assert default_params("numba").droplets.n == 190  # the paper's


def test_session_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="tilt_deg"):
        session(tilt_deg=150.0)
    with pytest.raises(ValueError, match="speed"):
        session(speed=0.0)
    with pytest.raises(ValueError, match=r"stall_speed must lie in \(0, 1\)"):
        session(stall_speed=1.0)
    with pytest.raises(ValueError, match="seed"):
        session(seed=-1)
    with pytest.raises(TypeError, match="auto_open must be True or False"):
        session(auto_open="yes")
    with pytest.raises(ValueError, match="backend must be one of"):
        session(backend="gpu")
    s = session()
    with pytest.raises(ValueError, match="real_dt"):
        s.update(-1.0)


def test_phases_are_the_engines_while_they_mean_the_same() -> None:
    # settling and discharging are the engine's own phase values, so the state and the session
    # agree; the session's own phases (CLOGGED, CLEARED) take values the engine does not use
    s = session(auto_open=False)
    assert s.phase == SETTLING == s.state.phase[0]
    s.open_exit()
    assert s.phase == DISCHARGING == s.state.phase[0]
    assert len({SETTLING, DISCHARGING, DONE, CLOGGED, CLEARED}) == 5
    assert s.phase_name == "flowing" and dict(s.hud())["phase"] == "flowing"
    for value, name in PHASE_NAMES.items():
        assert phase_value(name) == phase_value(value) == value
    with pytest.raises(ValueError, match="phase must be one of settling, flowing"):
        phase_value("jammed")


def test_tilt_sets_gravity_and_clears_past_90() -> None:
    # g_s = g_max sin(theta) at once in the running state; past 90 degrees the chamber empties
    s = session(auto_open=False)
    g_max = s.params.gravity.g_max
    s.set_tilt(50.0)
    assert float(s.state.g[0]) == pytest.approx(g_max * math.sin(math.radians(50.0)))
    s.set_tilt(95.0)
    assert s.phase == CLEARED and not s.state.alive.any()
    assert s.update(0.05) == 0  # nothing left to integrate
    s.set_tilt(80.0)
    assert s.phase == SETTLING and s.trial == 1 and s.state.alive.all()
    s.set_tilt(500.0)  # clipped to the chamber's range
    assert s.tilt_deg == 120.0
