"""Invalid parameters raise ValueError naming the parameter and its allowed range."""

from __future__ import annotations

import math

import pytest

from cohesive_hopper import presets
from cohesive_hopper.model.params import Droplets, Gravity, Interactions, Numerics, Params


@pytest.mark.parametrize(
    "change,name",
    [
        ({"radius": -1.0}, "radius"),
        ({"radius": 0.0}, "radius"),
        ({"numerics.dt": 0.0}, "dt"),
        ({"numerics.dt": -0.1}, "dt"),
        ({"polydispersity": 1.0}, "polydispersity"),
        ({"polydispersity": 1.5}, "polydispersity"),
        ({"w_over_d": 0.9}, "w_over_d"),
        ({"solver": "magic"}, "solver"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"phi_c": math.nan}, "phi_c"),
        ({"g_s": math.nan}, "g_s"),
        ({"f0": math.nan}, "f0"),
        ({"n": 0}, "n"),
        ({"g_s": 0.0}, "g_s"),
        ({"kT": math.inf}, "kT"),
    ],
)
def test_invalid_parameter_names_itself(change, name):
    with pytest.raises(ValueError) as exc:
        presets.paper().updated(change)
    msg = str(exc.value)
    assert name in msg
    assert any(ch in msg for ch in "[(>") or "one of" in msg  # states the allowed range / choices


def test_unknown_parameter_name():
    with pytest.raises(ValueError, match="unknown parameter 'phi'"):
        presets.paper(phi=1e-4)


def test_nan_in_every_float_field():
    for cls in (Droplets, Interactions, Gravity, Numerics):
        for f in cls.__dataclass_fields__.values():
            if f.type in ("float", float):
                with pytest.raises(ValueError, match=f.name.split("_")[0]):
                    cls(**{f.name: math.nan})


def test_paper_preset_matches_the_paper():
    p = presets.paper()
    assert p.droplets.n == 190
    assert p.droplets.polydispersity == 0.01
    assert p.interactions.f0 == 10 and p.interactions.b == 1 and p.interactions.c == 1
    assert p.hopper.wall_angle_deg == 45
    assert p.numerics.integrator == "rk4"
    assert p.numerics.dt == 0.1
    assert p.t0 == pytest.approx(0.1)
    assert p.dt == pytest.approx(0.01)
    # the paper's 1e-12 at g_s = 0.01
    assert p.protocol.clog_speed * p.gravity.g_s == pytest.approx(1e-12)


def test_round_trip_and_derived():
    p = presets.paper(w_over_d=4.0)
    assert Params.from_dict(p.to_dict()) == p
    assert p.opening == pytest.approx(8.0)
    g = Gravity.from_tilt(30.0, g_max=0.04)
    assert g.g_s == pytest.approx(0.02)
    assert g.tilt_deg == pytest.approx(30.0)


# -- strict types and canonical values (issue #15, item 4) -------------------------------------
@pytest.mark.parametrize(
    "change,name,exc",
    [
        ({"wall_attraction": "maybe"}, "wall_attraction", TypeError),
        ({"wall_attraction": "no"}, "wall_attraction", TypeError),
        ({"wall_attraction": 1}, "wall_attraction", TypeError),
        ({"numerics.dt": True}, "dt", TypeError),
        ({"phi_c": "1e-4"}, "phi_c", TypeError),
        ({"n": 8.0}, "n", TypeError),
        ({"sweeps": 2.5}, "sweeps", TypeError),
        ({"check_every": True}, "check_every", TypeError),
        ({"radius": 1e-8}, "radius", ValueError),
        ({"numerics.dt": 1e-320}, "dt", ValueError),
        ({"settle_dt": 1e-320}, "settle_dt", ValueError),
        ({"height": 1.0}, "height", ValueError),
        ({"g_s": 10**400}, "g_s", ValueError),
    ],
)
def test_strict_types_and_ranges(change, name, exc):
    with pytest.raises(exc) as e:
        presets.paper().updated(change)
    assert str(e.value).startswith(name) and "\n" not in str(e.value)


def test_numbers_spelled_differently_are_one_value():
    np = pytest.importorskip("numpy")
    from cohesive_hopper.campaigns.store import point_key

    p = presets.paper(n=8)
    spellings = [3, 3.0, np.float32(3.0), np.float64(3.0), np.int64(3)]
    keys = {point_key(p.updated(w_over_d=v)) for v in spellings}
    assert len(keys) == 1
    q = p.updated(w_over_d=np.float32(3.0), n=np.int64(8), wall_attraction=np.bool_(True))
    assert type(q.hopper.w_over_d) is float and type(q.droplets.n) is int
    assert type(q.interactions.wall_attraction) is bool
    assert q == p.updated(w_over_d=3)


def test_walls_must_hold_the_packing():
    p = presets.paper(n=16)
    assert p.updated(height=p.min_wall_height).hopper.height == p.min_wall_height
    with pytest.raises(ValueError, match="height must be >="):
        p.updated(height=0.99 * p.min_wall_height)


def test_max_time_must_outlast_the_first_check():
    """The criteria are checked every check_every steps, and the exit opens at a check at the
    earliest: a max_time at or before the first check (--set max_time=1e-300 once was accepted)
    can only store timeouts, so it is refused, naming the step that sets the interval."""
    p = presets.paper(n=16)  # 50 steps of 0.1 t0, t0 = 0.1: the first check at 0.5
    assert p.updated(max_time=0.51).protocol.max_time == 0.51
    for bad in (0.5, 0.1, 1e-300):
        with pytest.raises(ValueError, match=r"max_time must be > check_every \* dt \* t0 = 50"):
            p.updated(max_time=bad)
    # the interval follows every field it is made of: the step, the check count, t0
    with pytest.raises(ValueError, match=r"= 5, the time of the protocol's first check"):
        p.updated(max_time=4.0, dt=1.0)
    assert p.updated(max_time=4.0, check_every=5).protocol.max_time == 4.0
    with pytest.raises(ValueError, match=r"= 1, the time"):
        p.updated(max_time=0.9, f0=5.0)  # t0 = 0.2
    # settling sets the first interval when it has its own step (fast: 50 * 3.0 * 0.1 = 15)
    with pytest.raises(ValueError, match=r"check_every \* settle_dt \* t0 = 50 \* 3 \* 0.1 = 15,"):
        presets.fast(max_time=15.0)
    assert presets.fast(max_time=15.5).protocol.max_time == 15.5
    # bs32's steps adapt: it has no fixed interval, and no bound
    assert p.updated(integrator="bs32", max_time=1e-3).protocol.max_time == 1e-3
    # every preset, and the reduced scene of the campaigns, keep their max_time
    from cohesive_hopper.campaigns.campaign import QUICK_SCENE

    for name in presets.PRESETS:
        assert presets.get(name).updated(QUICK_SCENE).protocol.max_time == 5000.0
        assert presets.get(name).protocol.max_time == 1e6
