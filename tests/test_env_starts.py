"""Held-out starts: the train and test splits' packing pools, fresh packings, picking a start."""

from __future__ import annotations

import hashlib

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperEnv, CohesiveHopperVectorEnv
from cohesive_hopper_envs import core as core_mod
from conftest import tiny_env
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import data_equivalence

from cohesive_hopper.engine.packings import POOL_ROOT, TEST_POOL_ROOT, start_index
from cohesive_hopper.engine.runner import trial_seed

ENV_ID = "cohesive_hopper_envs:CohesiveHopper-v1"
TRAIN, TEST = 4, 3  # pool sizes: 8 train starts, 6 test starts


def tiny(**kw) -> dict:
    return tiny_env(packing_pool=TRAIN, test_pool=TEST, packing_cache=None, **kw)


def fingerprint(pos: np.ndarray) -> str:
    """SHA-256 of positions [n, 2] rounded to 1e-9 R (-0.0 made 0.0)."""
    return hashlib.sha256((np.round(pos, 9) + 0.0).tobytes()).hexdigest()


def pool_fingerprints(env: CohesiveHopperEnv) -> list[str]:
    """Fingerprints of every start of the env's split, in start order (mirrors included)."""
    pool = env.core.pool()
    return [fingerprint(pool.start(j).pos[0]) for j in range(pool.n_starts)]


@pytest.fixture(scope="module")
def envs() -> dict[str, CohesiveHopperEnv]:
    return {
        split: CohesiveHopperEnv(start_split=split, **tiny()) for split in core_mod.START_SPLITS
    }


def test_train_and_test_pools_are_disjoint_and_seeds_stay_in_their_split(envs) -> None:
    train, test = pool_fingerprints(envs["train"]), pool_fingerprints(envs["test"])
    assert len(train) == 2 * TRAIN and len(test) == 2 * TEST
    # every start is distinct (enumerable for evaluation), and no start is in both splits
    assert len(set(train)) == len(train) and len(set(test)) == len(test)
    assert not set(train) & set(test)
    # a pool's packings are placed from trial_seed(root, i): the train root is today's
    assert envs["train"].core.pool().root == POOL_ROOT
    assert envs["test"].core.pool().root == TEST_POOL_ROOT
    seeds = envs["test"].core.pool().packing(2).seed
    assert seeds.tolist() == [trial_seed(TEST_POOL_ROOT, 2)]
    # resets of either split land only on starts of that split, the start the info names
    for split, fps in (("train", train), ("test", test)):
        env = envs[split]
        seen = set()
        for s in range(300):
            _, info = env.reset(seed=s)
            fp = fingerprint(env.core.state.pos[0])
            assert fp == fps[info["start"]], (split, s)
            seen.add(info["start"])
        assert seen == set(range(len(fps)))  # the seeds reach every start of the split


def test_the_seed_to_start_map_is_the_documented_one(envs) -> None:
    env = envs["test"]
    for s in (0, 7, 123):
        _, info = env.reset(seed=s)
        rng, _ = seeding.np_random(s)
        trial = int(rng.integers(0, 2**62))
        assert info["trial_seed"] == trial
        w = np.random.SeedSequence(trial).generate_state(2, np.uint64)
        j = 2 * int(w[0] % np.uint64(TEST)) + int(w[1] & np.uint64(1))
        assert info["start"] == j == start_index(trial, TEST)
        placed = env.core.pool().packing(j // 2)
        assert placed.seed.tolist() == [trial_seed(TEST_POOL_ROOT, j // 2)]
        flip = -1.0 if j % 2 else 1.0
        np.testing.assert_array_equal(env.core.state.pos[0], placed.pos[0] * [flip, 1.0])


def test_start_option_enumerates_the_split(envs) -> None:
    env = envs["test"]
    fps = pool_fingerprints(env)
    for j in range(2 * TEST):
        obs, info = env.reset(seed=j, options={"start": j})
        assert info["start"] == j and fingerprint(env.core.state.pos[0]) == fps[j]
        assert env.observation_space.contains(obs)
    # odd starts are the mirror images of the even ones
    env.reset(options={"start": 2})
    even = env.core.state.pos[0].copy()
    env.reset(options={"start": 3})
    np.testing.assert_array_equal(env.core.state.pos[0], even * [-1.0, 1.0])
    # the trial seed is still drawn, so later episodes do not depend on the option
    a = CohesiveHopperEnv(start_split="test", **tiny())
    b = CohesiveHopperEnv(start_split="test", **tiny())
    _, ia = a.reset(seed=5, options={"start": 1})
    _, ib = b.reset(seed=5)
    assert ia["trial_seed"] == ib["trial_seed"]
    assert data_equivalence(a.reset(), b.reset(), exact=True)
    # options=None and {} are the seed's own start; {"start": None} too
    starts = {env.reset(seed=9, options=o)[1]["start"] for o in (None, {}, {"start": None})}
    assert len(starts) == 1


def test_refused_options_change_nothing(envs) -> None:
    env = envs["train"]
    env.reset(seed=1)
    before = env.np_random.bit_generator.state
    pos = env.core.state.pos.copy()
    for bad in ("x", {"bogus": 1}, {"start": 2 * TRAIN}):
        with pytest.raises((TypeError, ValueError)):
            env.reset(seed=2, options=bad)
    assert env.np_random.bit_generator.state == before
    np.testing.assert_array_equal(env.core.state.pos, pos)


def test_fresh_starts_settle_a_new_packing_from_the_trial_seed(envs) -> None:
    env = envs["fresh"]
    pools = set(pool_fingerprints(envs["train"])) | set(pool_fingerprints(envs["test"]))
    for s in range(3):
        _, info = env.reset(seed=s)
        assert info["start"] == -1
        assert fingerprint(env.core.state.pos[0]) not in pools
        direct = core_mod.settled_packing(
            env.core.params,
            "numpy",
            env.core.g_settle,
            env.core.settle_max_time,
            info["trial_seed"],
        )
        np.testing.assert_array_equal(env.core.state.pos, direct.pos)
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": 0})
    # packing_pool=None is the fresh split's start too
    old = CohesiveHopperEnv(**tiny_env(packing_pool=None))
    _, info = old.reset(seed=2)
    _, again = env.reset(seed=2)
    assert info["trial_seed"] == again["trial_seed"]
    np.testing.assert_array_equal(old.core.state.pos, env.core.state.pos)


def test_train_split_is_the_default_and_unchanged() -> None:
    a = CohesiveHopperEnv(**tiny_env(packing_pool=TRAIN, packing_cache=None))
    b = CohesiveHopperEnv(start_split="train", **tiny())
    for s in (0, 3):
        assert data_equivalence(a.reset(seed=s), b.reset(seed=s), exact=True)
    # a packing of the train pool is the settled packing of trial_seed(POOL_ROOT, i)
    from cohesive_hopper.engine.packings import settle

    pool = a.core.pool()
    direct = settle(a.core.sim, [trial_seed(POOL_ROOT, 1)], a.core.g_settle, a.core.settle_max_time)
    np.testing.assert_array_equal(pool.packing(1).pos, direct.pos)


def test_vector_env_starts_match_single_envs() -> None:
    k = 3
    venv = CohesiveHopperVectorEnv(num_envs=k, start_split="test", **tiny())
    obs, info = venv.reset(seed=4, options={"start": [5, 0, 2]})
    assert info["start"].tolist() == [5, 0, 2] and info["_start"].all()
    for i, j in enumerate((5, 0, 2)):
        single = CohesiveHopperEnv(start_split="test", **tiny())
        o, inf = single.reset(seed=4 + i, options={"start": j})
        np.testing.assert_array_equal(obs[i], o)
        assert inf["trial_seed"] == info["trial_seed"][i]
    # one int starts every sub-hopper there, as SyncVectorEnv passes the options to each env
    _, info = venv.reset(seed=0, options={"start": 3})
    assert info["start"].tolist() == [3, 3, 3]
    sync = gym.make_vec(ENV_ID, num_envs=k, vectorization_mode="sync", start_split="test", **tiny())
    assert data_equivalence(
        sync.reset(seed=0, options={"start": 3}), venv.reset(seed=0, options={"start": 3}), True
    )
    with pytest.raises(ValueError, match="start"):
        venv.reset(options={"start": [1, 2]})


def test_pool_disk_cache_is_keyed_by_root(tmp_path) -> None:
    kw = tiny_env(packing_pool=2, test_pool=2, packing_cache=str(tmp_path))
    core_mod._pool.cache_clear()
    train = CohesiveHopperEnv(start_split="train", **kw)
    test = CohesiveHopperEnv(start_split="test", **kw)
    train.reset(seed=0, options={"start": 0})
    test.reset(seed=0, options={"start": 0})
    keys = {p.name.split("-")[0] for p in tmp_path.iterdir()}
    assert keys == {train.core.pool().key, test.core.pool().key} and len(keys) == 2
    # a new process (pools rebuilt) reads each split's own packings back
    fps = (fingerprint(train.core.state.pos[0]), fingerprint(test.core.state.pos[0]))
    core_mod._pool.cache_clear()
    again = CohesiveHopperEnv(start_split="test", **kw)
    again.reset(options={"start": 0})
    assert fingerprint(again.core.state.pos[0]) == fps[1] != fps[0]


def test_default_cache_folder_moves_with_the_environment_variable(tmp_path, monkeypatch) -> None:
    # packing_cache=True (the default) is $COHESIVE_HOPPER_CACHE itself, else
    # ~/.cache/cohesive_hopper; the pool's files go there
    kw = tiny_env(packing_pool=2)
    kw.pop("packing_cache", None)
    folder = tmp_path / "hopper-cache"
    monkeypatch.setenv("COHESIVE_HOPPER_CACHE", str(folder))
    core_mod._pool.cache_clear()
    env = CohesiveHopperEnv(**kw)
    assert env.core.packing_cache == str(folder)
    env.reset(seed=0)
    assert {p.name.split("-")[0] for p in folder.iterdir()} == {env.core.pool().key}
    monkeypatch.delenv("COHESIVE_HOPPER_CACHE")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    env = CohesiveHopperEnv(**kw)
    assert env.core.packing_cache == str(tmp_path / "home" / ".cache" / "cohesive_hopper")
