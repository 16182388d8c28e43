"""Named depletion calibrations: selectable, validated, recorded in every stored point."""

from __future__ import annotations

import pytest

from cohesive_hopper import presets
from cohesive_hopper.campaigns.store import canonical_params_json, point_key
from cohesive_hopper.model.cohesion import (
    CALIBRATIONS,
    cohesion_force,
    delta_over_d,
    kT_for_force,
    use_calibration,
)
from cohesive_hopper.model.params import DEFAULT_CALIBRATION, Params


def test_default_calibration_is_named_and_matches_the_defaults():
    p = presets.paper()
    cal = CALIBRATIONS[p.interactions.calibration]
    assert cal.name == DEFAULT_CALIBRATION
    assert (p.interactions.a, p.interactions.kT) == (cal.a, cal.kT)
    assert cal.reading == "equilibrium"


def test_named_calibration_refuses_other_a_or_kT():
    with pytest.raises(ValueError, match="calibration 'table2-diameter-equilibrium' fixes a"):
        presets.paper().updated({"interactions.a": 0.1})
    with pytest.raises(ValueError, match="calibration must be one of"):
        presets.paper().updated(calibration="nonsense")
    custom = presets.paper().updated({"interactions.a": 0.1, "kT": 2.0, "calibration": "custom"})
    assert custom.interactions.a == 0.1


def test_use_calibration_round_trip_and_keys():
    custom = presets.paper().updated({"interactions.a": 0.1, "kT": 2.0, "calibration": "custom"})
    back = use_calibration(custom, DEFAULT_CALIBRATION)
    assert back == presets.paper()
    with pytest.raises(ValueError, match="calibration must be one of"):
        use_calibration(custom, "nope")
    # the name is part of the stored parameters, so different calibrations never share a key
    assert '"calibration":"table2-diameter-equilibrium"' in canonical_params_json(back)
    assert point_key(back) != point_key(custom)
    assert Params.from_dict(back.to_dict()) == back


def test_custom_with_the_same_numbers_is_a_different_point():
    # the same a and kT under another name still gives another store key: a store never mixes
    # trials run under different calibration names
    p = presets.paper()
    q = p.updated(calibration="custom")
    assert point_key(p) != point_key(q)


@pytest.mark.parametrize("a", [0.02, 0.1, 0.2])
def test_kT_for_force_reproduces_the_force(a):
    inter = presets.paper().interactions
    target = cohesion_force(inter)
    kT = kT_for_force(inter, a, target)
    other = presets.paper().updated({"interactions.a": a, "kT": kT, "calibration": "custom"})
    assert cohesion_force(other.interactions) == pytest.approx(target, rel=1e-10)
    # same F_c -> same cohesive length, whatever the range
    assert delta_over_d(other.interactions, 0.01) == pytest.approx(
        delta_over_d(inter, 0.01), rel=1e-10
    )
    # at the default range it returns the default kT
    assert kT_for_force(inter, 0.046, target) == pytest.approx(0.42, rel=1e-9)
