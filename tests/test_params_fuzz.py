"""Property-based fuzz of Params: any change either builds valid, normalised Params or raises
ValueError / TypeError whose one-line message starts with the name of a field; never anything
else (no OverflowError, KeyError, ZeroDivisionError...)."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cohesive_hopper import Params, presets
from cohesive_hopper.campaigns.store import canonical_params_json, point_key

SECTIONS = {f.name: f.default_factory for f in fields(Params)}  # type: ignore[misc]
FIELDS = {f.name: (sec, f) for sec, cls in SECTIONS.items() for f in fields(cls())}
BASE = presets.paper(n=16)

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.floats(0.0, 1.0),
    st.integers(-(2**70), 2**70),
    st.integers(-3, 300),
    st.sampled_from([0, 1, 2, 3, 0.0, 1e-320, 1e-8, 0.5, 1.0, 3.0, 10**400]),
)
values = st.one_of(
    numbers,
    st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
    st.floats(-1e3, 1e3, width=32).map(np.float32),
    st.integers(-100, 100).map(np.int64),
    st.booleans(),
    st.none(),
    st.text(max_size=6),
    st.sampled_from(["1e-4", "maybe", "no", "rk4", "bs32", "jacobi", "durian", "linear"]),
    st.lists(st.floats(0, 1), max_size=2),
    st.just(1 + 2j),
)
changes = st.dictionaries(st.sampled_from(sorted(FIELDS)), values, min_size=1, max_size=4)


def _field_type(name: str) -> str:
    return str(FIELDS[name][1].type)


@settings(max_examples=400, deadline=None)
@given(change=changes)
def test_params_are_valid_or_refused_naming_a_field(change):
    try:
        p = BASE.updated(change)
    except (ValueError, TypeError) as e:
        msg = str(e)
        assert "\n" not in msg
        head = msg.split(" ", 1)[0]
        assert head in FIELDS, msg  # the message starts with a field name
        if isinstance(e, TypeError):  # a type error is about a value that was given
            assert head in change, (msg, change)
        return
    # accepted: normalised plain Python values that round-trip to the same key
    for name in change:
        sec, f = FIELDS[name]
        v = getattr(getattr(p, sec), name)
        t = _field_type(name)
        if v is None:
            assert "None" in t
        elif t.startswith("float"):
            assert type(v) is float and math.isfinite(v)
        elif t == "int":
            assert type(v) is int
        elif t == "bool":
            assert type(v) is bool
        else:
            assert type(v) is str
    q = Params.from_dict(p.to_dict())
    assert q == p and point_key(q) == point_key(p)
    assert canonical_params_json(q) == canonical_params_json(p)


@settings(max_examples=100, deadline=None)
@given(x=st.floats(1.1, 50.0))
def test_one_value_one_key_however_it_is_spelled(x):
    spellings = [x, np.float64(x)]
    if float(x).is_integer():
        spellings.append(int(x))
    keys = {point_key(BASE.updated(w_over_d=v)) for v in spellings}
    assert len(keys) == 1
