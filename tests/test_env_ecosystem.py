"""The environment among Gymnasium's tools: vectorization modes, wrappers, pickling, warnings."""

from __future__ import annotations

import importlib.util
import pickle
import threading
import warnings

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperEnv
from cohesive_hopper_envs.hopper_env import ACTION_TOL
from conftest import tiny_env as tiny
from gymnasium.utils.env_checker import data_equivalence

ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"


def rollout(envs, actions: np.ndarray, seed: int) -> list:
    """(obs, info) of the reset and (obs, reward, terminated, truncated, info) of every step."""
    out = [envs.reset(seed=seed)]
    for a in actions:
        out.append(envs.step(a))
    return out


def test_all_three_vectorization_modes_give_identical_trajectories() -> None:
    k, steps = 3, 30
    rng = np.random.default_rng(5)
    # full tilt most of the time so the 10-droplet hoppers empty and autoreset within the run
    actions = np.where(rng.random((steps, k, 1)) < 0.8, 1.0, rng.uniform(-1, 1, (steps, k, 1)))
    actions = actions.astype(np.float32)
    runs = {}
    for mode in ("vector_entry_point", "sync", "async"):
        envs = gym.make_vec(
            ENV_ID, num_envs=k, vectorization_mode=mode, max_episode_steps=12, **tiny()
        )
        try:
            runs[mode] = rollout(envs, actions, seed=11)
        finally:
            envs.close()
    ref = runs["vector_entry_point"]
    resets = sum(int(np.sum(r[2]) + np.sum(r[3])) for r in ref[1:])
    assert resets >= 2  # the run crosses episode ends, so autoresets are compared too
    for mode in ("sync", "async"):
        for t, (a, b) in enumerate(zip(ref, runs[mode], strict=True)):
            assert data_equivalence(a, b, exact=True), (mode, t)


def test_async_close_returns_after_a_worker_error() -> None:
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async", **tiny())
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        envs.step(np.array([[0.0], [2.0]], np.float32))
    closer = threading.Thread(target=envs.close, daemon=True)
    closer.start()
    closer.join(timeout=60)
    assert not closer.is_alive(), "AsyncVectorEnv.close() hung after a worker error"


def test_infos_keep_their_type_and_shape_from_step_to_step() -> None:
    # the cause of make_vec("sync") failing: an ndarray info whose length changed between steps
    env = CohesiveHopperEnv(**tiny())
    _, info0 = env.reset(seed=2)
    kinds = {k: type(v) for k, v in info0.items() if k not in ("trial_seed", "start")}
    for _ in range(15):
        _, _, te, _, info = env.step(np.array([1.0], np.float32))
        assert {k: type(v) for k, v in info.items()} == kinds
        assert isinstance(info["exit_times"], tuple) and isinstance(info["avalanches"], tuple)
        if te:
            break


@pytest.mark.parametrize(("low", "high"), [(0.1, 0.7), (0.2, 0.3)])
def test_rescale_action_fed_its_bounds_is_accepted_and_clipped(low: float, high: float) -> None:
    from gymnasium.wrappers import RescaleAction

    lo, hi = np.float32(low), np.float32(high)
    env = RescaleAction(gym.make(ENV_ID, **tiny()), lo, hi)
    env.reset(seed=0)
    assert env.action(np.array([hi]))[0] > 1.0  # float32 rounding of the bound: the case tested
    *_, info = env.step(np.array([hi]))
    assert info["tilt_deg"] == 90.0  # clipped onto the box: exactly theta_max
    *_, info = env.step(np.array([lo]))
    assert info["tilt_deg"] == pytest.approx(5.0, abs=1e-4)


def test_actions_beyond_float32_rounding_are_refused() -> None:
    env = CohesiveHopperEnv(**tiny())
    env.reset(seed=0)
    *_, info = env.step(np.array([1.0 + 0.5 * ACTION_TOL]))  # within rounding: accepted
    assert info["tilt_deg"] == 90.0
    *_, info = env.step(np.array([-1.0 - 0.5 * ACTION_TOL]))
    assert info["tilt_deg"] == 5.0
    for a in (1.0 + 2 * ACTION_TOL, -1.0 - 2 * ACTION_TOL):
        with pytest.raises(ValueError, match="action"):
            env.step(np.array([a]))


@pytest.mark.parametrize("dumper", ["pickle", "cloudpickle"])
def test_env_pickles_mid_episode_and_continues_identically(dumper: str) -> None:
    mod = pytest.importorskip(dumper)
    env = gym.make(ENV_ID, **tiny())
    env.reset(seed=4)
    for _ in range(3):
        env.step(np.array([0.5], np.float32))
    copy = pickle.loads(mod.dumps(env))
    for a in (0.2, 1.0, -0.3, 1.0):
        step = np.array([a], np.float32)
        assert data_equivalence(env.step(step), copy.step(step), exact=True)
    # later episodes draw the same trial seeds from the copied generator
    assert data_equivalence(env.reset(), copy.reset(), exact=True)


def test_stepping_after_termination_warns_once_like_gymnasium() -> None:
    env = CohesiveHopperEnv(**tiny())
    env.reset(seed=3)
    for _ in range(100):
        *_, te, _, _ = env.step(np.array([1.0], np.float32))
        if te:
            break
    assert te
    with pytest.warns(UserWarning, match="already returned terminated = True"):
        env.step(np.array([1.0], np.float32))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any further warning fails the test
        env.step(np.array([1.0], np.float32))  # warned once per episode
        env.reset(seed=3)
        env.step(np.array([1.0], np.float32))  # a new episode: no warning


def test_record_episode_statistics_and_record_video(tmp_path) -> None:
    if importlib.util.find_spec("moviepy") is None:
        pytest.skip("RecordVideo needs moviepy: pip install cohesive-hopper[render]")
    from gymnasium.wrappers import RecordEpisodeStatistics, RecordVideo

    env = gym.make(ENV_ID, render_mode="rgb_array", render_size=(96, 64), **tiny())
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env = RecordEpisodeStatistics(env)
    env.reset(seed=0)
    ret, n = 0.0, 0
    while True:
        _, r, te, tr, info = env.step(np.array([1.0], np.float32))
        ret, n = ret + r, n + 1
        if te or tr:
            break
    env.close()
    assert info["episode"]["l"] == n and info["episode"]["r"] == pytest.approx(ret)
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


def test_baseline_evaluation_matches_a_plain_rollout() -> None:
    from cohesive_hopper_envs import CohesiveHopperVectorEnv, baselines, evaluation

    ctrl = baselines.constant(0.6)
    ev = evaluation.evaluate(
        CohesiveHopperVectorEnv(num_envs=2, max_episode_steps=15, **tiny()), ctrl, seed=8
    )
    for i in range(2):  # sub-env i is the single env reset with seed 8 + i
        env = gym.make(ENV_ID, max_episode_steps=15, **tiny())
        obs, _ = env.reset(seed=8 + i)
        ret, n = 0.0, 0
        while True:
            obs, r, te, tr, info = env.step(ctrl(obs[None])[0])
            ret, n = ret + r, n + 1
            if te or tr:
                break
        assert ev.returns[i] == pytest.approx(ret, rel=1e-12) and ev.lengths[i] == n
        assert ev.discharged[i] == info["n_discharged"] and ev.terminated[i] == te
