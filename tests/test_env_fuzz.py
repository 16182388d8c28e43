"""Fuzzing the environment with random and extreme tilt sequences."""

from __future__ import annotations

import math

import cohesive_hopper_envs  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import default_params
from cohesive_hopper_envs.hopper_env import ACTION_TOL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"
ENVS = {
    rate: gym.make(
        ENV_ID,
        params=default_params(n=10),
        backend="numpy",
        step_time=5.0,
        settle_max_time=60.0,
        max_tilt_rate=rate,
    )
    for rate in (None, 2.0)
}

tilts = st.one_of(st.sampled_from([-1.0, 1.0, 0.0]), st.floats(-1.0, 1.0, width=32))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    actions=st.lists(tilts, min_size=1, max_size=6),
    flip=st.booleans(),
    rate=st.sampled_from([None, 2.0]),
    seed=st.integers(0, 2),
)
def test_random_and_extreme_actions_stay_finite(actions, flip, rate, seed) -> None:
    env = ENVS[rate]
    obs, _ = env.reset(seed=seed)
    if flip:  # full sign flip every step: the largest possible jumps of the tilt
        actions = [(-1.0) ** i for i in range(len(actions))]
    for a in actions:
        obs, r, te, tr, info = env.step(np.array([a], np.float32))
        assert np.isfinite(obs).all() and env.observation_space.contains(obs)
        assert math.isfinite(r)
        for key in ("g_s", "tilt_deg", "delta", "w_over_delta", "time"):
            assert math.isfinite(info[key]), key
        assert np.isfinite(np.asarray(info["exit_times"], float)).all()
        assert 0 < info["g_s"] <= 0.04
        if te or tr:
            break


bad = st.one_of(
    # beyond float32 rounding of the box (closer ones are clipped, see test_env_ecosystem.py)
    st.floats(allow_nan=False, allow_infinity=True).filter(lambda x: abs(x) > 1.0 + ACTION_TOL),
    st.just(float("nan")),
)


@settings(max_examples=15, deadline=None)
@given(a=bad)
def test_actions_outside_the_space_raise(a) -> None:
    env = ENVS[None]
    if not env.unwrapped._ready:
        env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([a]))
