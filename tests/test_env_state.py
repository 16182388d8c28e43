"""Sticky actions and tilt noise, and the state API (get_state / set_state) of both envs."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperEnv, CohesiveHopperVectorEnv, default_params
from conftest import tiny_env as tiny
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import data_equivalence

NOISY = {"sticky_actions": 0.4, "tilt_noise": 3.0, "max_tilt_rate": 2.0}


def actions(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 1)).astype(np.float32)


# -- sticky actions and tilt noise ---------------------------------------------------------------
def test_stochasticity_is_off_by_default_and_draws_nothing() -> None:
    env = CohesiveHopperEnv(**tiny())
    assert env.core.sticky_actions == 0.0 and env.core.tilt_noise == 0.0
    env.reset(seed=3)
    state = env.np_random.bit_generator.state
    for a in actions(5):
        env.step(a)
    assert env.np_random.bit_generator.state == state  # no draw at all


@pytest.mark.parametrize("kw", [{"sticky_actions": 0.5}, {"tilt_noise": 4.0}, NOISY])
def test_sticky_actions_and_noise_follow_the_documented_draws(kw: dict) -> None:
    env = CohesiveHopperEnv(**tiny(**kw))
    core = env.core
    p, sigma, rate = (
        kw.get("sticky_actions", 0.0),
        kw.get("tilt_noise", 0.0),
        kw.get("max_tilt_rate"),
    )
    _, info = env.reset(seed=11)
    rng, _ = seeding.np_random(11)  # the env's np_random, replayed
    assert int(rng.integers(0, 2**62)) == info["trial_seed"]
    prev, theta = 0.0, core.action_to_tilt(0.0)  # initial_tilt 0: the middle of the range
    repeated = 0
    for a in actions(25, 1):
        cmd = float(a[0])
        if p and rng.random() < p:
            cmd, repeated = prev, repeated + 1
        prev = cmd
        target = float(core.action_to_tilt(cmd))
        if rate is not None:
            d = rate * core.step_time
            target = theta + float(np.clip(target - theta, -d, d))
        if sigma:
            target = float(np.clip(target + sigma * rng.standard_normal(), 5.0, 90.0))
        theta = target
        *_, info = env.step(a)
        assert info["tilt_deg"] == theta
    if p:
        assert 3 <= repeated <= 20
    # the same seed gives the same episode
    a_env, b_env = CohesiveHopperEnv(**tiny(**kw)), CohesiveHopperEnv(**tiny(**kw))
    ra = [a_env.reset(seed=2)] + [a_env.step(a) for a in actions(8)]
    rb = [b_env.reset(seed=2)] + [b_env.step(a) for a in actions(8)]
    assert data_equivalence(ra, rb, exact=True)


# -- state API: single env -----------------------------------------------------------------------
def continue_single(env: CohesiveHopperEnv, acts: np.ndarray) -> list:
    return [env.step(a) for a in acts] + [env.reset()]


@pytest.mark.parametrize("kw", [{}, NOISY])
def test_single_env_continues_bit_for_bit_from_a_restored_state(kw: dict) -> None:
    env = CohesiveHopperEnv(**tiny(**kw))
    env.reset(seed=6)
    for a in actions(4):
        env.step(a)
    s = env.get_state()
    saved = copy.deepcopy(s)
    acts = actions(10, 2)
    ref = continue_single(env, acts)
    # the same env, after other steps and a reset, set back
    env.reset(seed=99)
    env.step(np.array([1.0], np.float32))
    env.set_state(s)
    assert data_equivalence(continue_single(env, acts), ref, exact=True)
    # a new env, from a pickled copy
    other = CohesiveHopperEnv(**tiny(**kw))
    other.set_state(pickle.loads(pickle.dumps(s)))
    assert data_equivalence(continue_single(other, acts), ref, exact=True)
    # the snapshot itself never changed, and cannot be written
    for f in dataclasses.fields(s.core.engine):  # (exit_time holds NaN: compared as equal)
        np.testing.assert_array_equal(
            getattr(s.core.engine, f.name), getattr(saved.core.engine, f.name)
        )
    assert data_equivalence(s.core.arrays, saved.core.arrays, exact=True)
    assert s.np_random.bit_generator.state == saved.np_random.bit_generator.state
    assert not s.core.engine.pos.flags.writeable and not s.core.tilt.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.terminated = True  # type: ignore[misc]


def test_set_state_refuses_other_states_and_scenes() -> None:
    env = CohesiveHopperEnv(**tiny())
    with pytest.raises(RuntimeError, match="reset"):
        env.get_state()
    env.reset(seed=0)
    with pytest.raises(TypeError, match="EnvState"):
        env.set_state({"pos": 1})
    other = CohesiveHopperEnv(**{**tiny(), "params": default_params(n=12)})
    other.reset(seed=0)
    with pytest.raises(ValueError, match="scene"):
        env.set_state(other.get_state())
    venv = CohesiveHopperVectorEnv(num_envs=2, **tiny())
    venv.reset(seed=0)
    with pytest.raises(TypeError, match="VectorEnvState"):
        venv.set_state(env.get_state())
    with pytest.raises(ValueError, match="indices"):
        venv.set_state(venv.get_state(), [0, 0])
    with pytest.raises(ValueError, match="indices"):
        venv.set_state(venv.get_state(1), [2])
    with pytest.raises(ValueError, match="sub-hoppers"):
        venv.set_state(venv.get_state(), [1])
    fresh = CohesiveHopperVectorEnv(num_envs=2, **tiny())
    with pytest.raises(ValueError, match="every sub-hopper"):
        fresh.set_state(venv.get_state(0), [1])
    fresh.set_state(venv.get_state())  # all of them: fine before a reset


def test_restored_terminated_flag_keeps_the_warning_once() -> None:
    env = CohesiveHopperEnv(**tiny())
    env.reset(seed=3)
    te = False
    while not te:
        *_, te, _, _ = env.step(np.array([1.0], np.float32))
    s = env.get_state()
    with pytest.warns(UserWarning, match="already returned terminated"):
        env.step(np.array([1.0], np.float32))
    env.set_state(s)
    assert env.get_state().terminated and not env.get_state().warned
    with pytest.warns(UserWarning, match="already returned terminated"):
        env.step(np.array([1.0], np.float32))


# -- state API: vector env -----------------------------------------------------------------------
def vrun(venv: CohesiveHopperVectorEnv, acts: np.ndarray) -> list:
    return [venv.step(a) for a in acts]


@pytest.mark.parametrize("kw", [{}, NOISY])
def test_vector_env_continues_bit_for_bit_from_a_restored_state(kw: dict) -> None:
    k = 3
    venv = CohesiveHopperVectorEnv(num_envs=k, max_episode_steps=5, **tiny(**kw))
    venv.reset(seed=20)
    for a in actions(3 * k).reshape(3, k, 1):
        venv.step(a)
    s = venv.get_state()
    assert s.elapsed.tolist() == [3, 3, 3]
    acts = actions(9 * k, 4).reshape(9, k, 1)  # crosses truncations and autoresets
    ref = vrun(venv, acts)
    assert any(r[3].any() for r in ref)
    venv.reset(seed=1)
    venv.set_state(pickle.loads(pickle.dumps(s)))
    assert data_equivalence(vrun(venv, acts), ref, exact=True)
    other = CohesiveHopperVectorEnv(num_envs=k, max_episode_steps=5, **tiny(**kw))
    other.set_state(s)
    assert data_equivalence(vrun(other, acts), ref, exact=True)


@pytest.mark.parametrize("kw", [{}, NOISY])
def test_one_sub_hopper_set_into_others_continues_as_it_would(kw: dict) -> None:
    k, i = 3, 1
    src = CohesiveHopperVectorEnv(num_envs=k, max_episode_steps=6, **tiny(**kw))
    src.reset(seed=30)
    for a in actions(2 * k).reshape(2, k, 1):
        src.step(a)
    s = src.get_state(i)
    assert s.k == 1
    acts = actions(8 * k, 5).reshape(8, k, 1)
    # the planner's use: the same candidate for sub-hopper i in src and in rows j, m of dst
    j, m = 0, 2
    dst = CohesiveHopperVectorEnv(num_envs=4, max_episode_steps=6, **tiny(**kw))
    dst.reset(seed=77)
    dst.step(actions(4, 9).reshape(4, 1))
    untouched = dst.get_state(1)
    dst.set_state(s, (j, m))
    np.testing.assert_array_equal(dst.get_state(1).core.engine.pos, untouched.core.engine.pos)
    for a in acts:
        da = np.zeros((4, 1), np.float32)
        da[[j, m]] = a[i]
        da[[1, 3]] = -a[i]  # the other sub-hoppers do something else
        out_s = src.step(a)
        out_d = dst.step(da)
        for row in (j, m):
            for t in range(4):  # obs, reward, terminated, truncated
                assert data_equivalence(out_d[t][row], out_s[t][i], exact=True), (row, t)
            for key, v in out_s[4].items():
                assert data_equivalence(out_d[4][key][row], v[i], exact=True), (row, key)
