"""The native vector environment against single environments, and autoreset step by step."""

from __future__ import annotations

import cohesive_hopper_envs  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperVectorEnv
from conftest import tiny_env as tiny
from gymnasium.vector import AutoresetMode

ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"


def assert_info_row(vinfo: dict, i: int, info: dict) -> None:
    """Sub-env ``i`` of a vector info equals a single env's info, key by key, masks set."""
    for key, v in info.items():
        assert vinfo["_" + key][i], key
        got = vinfo[key][i]
        if isinstance(v, np.ndarray):
            assert got.dtype == v.dtype and np.array_equal(got, v), key
        else:  # batched scalars come back as NumPy scalars of the same kind
            assert got == v and np.asarray(got).dtype.kind == np.asarray(v).dtype.kind, key


def test_make_vec_uses_the_native_vector_env() -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, **tiny())
    assert isinstance(envs.unwrapped, CohesiveHopperVectorEnv)
    assert envs.unwrapped.max_episode_steps == 200
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.single_action_space == gym.spaces.Box(-1, 1, (1,), np.float32)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (2, *envs.single_observation_space.shape)
    assert envs.observation_space.contains(obs)
    assert info["_g_s"].all() and info["g_s"].shape == (2,)
    obs, rew, te, tr, info = envs.step(envs.action_space.sample())
    assert rew.dtype == np.float64 and te.dtype == bool and tr.dtype == bool
    assert info["exit_times"].dtype == object and info["_exit_times"].all()
    frames = CohesiveHopperVectorEnv(
        num_envs=2, render_mode="rgb_array", render_size=(64, 48), **tiny()
    )
    frames.reset(seed=0)
    out = frames.render()
    assert len(out) == 2 and out[0].shape == (48, 64, 3) and out[0].dtype == np.uint8


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"sticky_actions": 0.25},
        {"sticky_actions": 0.25, "tilt_noise": 2.0, "max_tilt_rate": 1.0},
    ],
    ids=["plain", "sticky", "sticky-noise-rate"],
)
def test_vector_env_reproduces_single_envs_with_autoreset(kw: dict) -> None:
    k, limit, steps = 3, 3, 8
    venv = CohesiveHopperVectorEnv(num_envs=k, max_episode_steps=limit, **tiny(**kw))
    singles = [gym.make(ENV_ID, max_episode_steps=limit, **tiny(**kw)) for _ in range(k)]
    vobs, vinfo = venv.reset(seed=40)
    for i, env in enumerate(singles):
        obs, info = env.reset(seed=40 + i)  # SyncVectorEnv's seeding: seed + i
        np.testing.assert_array_equal(vobs[i], obs)
        assert_info_row(vinfo, i, info)
    rng = np.random.default_rng(0)
    pending = np.zeros(k, bool)
    resets = 0
    for t in range(steps):
        actions = rng.uniform(-1, 1, (k, 1)).astype(np.float32)
        actions[0] = 1.0 if t % 2 else -1.0  # sign flips on one sub-env
        vobs, vrew, vte, vtr, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            if pending[i]:
                # NEXT_STEP: this step resets sub-env i; action ignored, reward 0, flags False
                obs, info = env.reset()
                rew, te, tr = 0.0, False, False
                resets += 1
            else:
                obs, rew, te, tr, info = env.step(actions[i])
            np.testing.assert_array_equal(vobs[i], obs)
            assert vrew[i] == rew and vte[i] == te and vtr[i] == tr
            assert_info_row(vinfo, i, info)
            pending[i] = te or tr
        # truncation exactly at the limit, then a reset on the next step
        if t == limit - 1:
            assert vtr.all()
        if t == limit:
            assert not vtr.any() and not vte.any() and (vrew == 0).all()
            assert vinfo["_trial_seed"].all()
    assert resets >= 2 * k
    if kw.get("sticky_actions"):  # the draws happened: some commands were repeated
        assert not np.array_equal(venv.core.command, actions[:, 0])


def test_vector_rejects_bad_actions_and_seeds() -> None:
    venv = CohesiveHopperVectorEnv(num_envs=2, **tiny())
    venv.reset(seed=1)
    with pytest.raises(ValueError, match="action"):
        venv.step(np.array([[0.0], [np.nan]]))
    with pytest.raises(ValueError, match="action"):
        venv.step(np.array([[0.0], [2.0]]))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="num_envs"):
        CohesiveHopperVectorEnv(num_envs=0, **tiny())
