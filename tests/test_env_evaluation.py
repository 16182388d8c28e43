"""The evaluation helpers of the environment: intervals against scipy and by hand, the registered
id a run records, the same returns whatever the batch, stored runs that read back."""

from __future__ import annotations

import math

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import ENV_IDS, CohesiveHopperEnv, default_params, evaluation
from conftest import tiny_env
from scipy import stats


def test_ci95_is_the_t_interval() -> None:
    x = np.random.default_rng(1).normal(3.0, 2.0, 25)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert evaluation.ci95(x) == pytest.approx((hi - lo) / 2, rel=1e-12)
    assert math.isnan(evaluation.ci95([1.0]))


def test_paired_difference_is_the_t_interval_of_the_differences() -> None:
    rng = np.random.default_rng(2)
    b = rng.normal(0, 5, 60)  # a large spread shared by both: pairing removes it
    a = b + 0.3 + rng.normal(0, 0.1, 60)
    m, lo, hi = evaluation.paired_difference(a, b)
    d = a - b
    half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
    assert (m, lo, hi) == pytest.approx((d.mean(), d.mean() - half, d.mean() + half), rel=1e-9)
    assert lo > 0  # resolved although the unpaired intervals overlap widely
    assert evaluation.ci95(a) > m


def test_an_agents_cost_is_the_range_over_its_seeds() -> None:
    cost = evaluation._cost
    assert cost(["8 CPU min to train", "16 CPU min to train", "11 CPU min to train"]) == (
        "8-16 CPU min to train"
    )
    assert cost(["9 CPU min to train", "9 CPU min to train"]) == "9 CPU min to train"
    assert cost(["10 CPU min to train"]) == "10 CPU min to train"
    # units that differ, or costs that are no count, are not merged
    assert cost(["8 CPU min to train", "2 CPU h to train"]) == "8 CPU min to train"
    assert cost(["0.05 CPU s per decision", "0.06 CPU s per decision"]) == "0.05 CPU s per decision"
    assert cost([]) == ""


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_a_registered_env_records_its_id(env_id: str) -> None:
    env = gym.make(f"cohesive_hopper_envs:{env_id}", start_split="test")
    assert evaluation.env_record(env)["id"] == env_id
    # made directly with the same arguments: the same id
    kw = {k: v for k, v in ENV_IDS[env_id].items()}
    assert evaluation.registered_id(CohesiveHopperEnv(**kw).core) == env_id


def test_an_env_that_is_no_registered_id_records_none() -> None:
    assert evaluation.registered_id(CohesiveHopperEnv(task="feed", feed_rate=0.5).core) is None
    assert evaluation.registered_id(CohesiveHopperEnv(task="feed", sticky_actions=0.1).core) is None
    env = CohesiveHopperEnv(task="feed", params=default_params(n=12))
    assert evaluation.registered_id(env.core) is None


def test_evaluation_does_not_depend_on_the_batch() -> None:
    kw = tiny_env(packing_pool=3, test_pool=3, packing_cache=None, max_episode_steps=12)
    kw["step_time"] = 25.0  # a droplet or two out per step

    def policy(obs: np.ndarray) -> np.ndarray:
        # feedback on the deficit, so the returns depend on the episode's own history
        return np.clip(4.0 * obs[:, 5:6] - 0.5, -1, 1).astype(np.float32)

    one = evaluation.evaluate_policy(policy, "feed", episodes=5, batch=5, **kw)
    two = evaluation.evaluate_policy(policy, "feed", episodes=5, batch=2, **kw)
    assert one.starts == two.starts == [0, 1, 2, 3, 4]
    np.testing.assert_array_equal(one.returns, two.returns)
    assert len(set(one.returns.tolist())) > 1  # the packings differ (a mirror may tie)
    fresh = evaluation.evaluate_policy(policy, "feed", episodes=3, split="fresh", batch=2, **kw)
    again = evaluation.evaluate_policy(policy, "feed", episodes=3, split="fresh", batch=3, **kw)
    np.testing.assert_array_equal(fresh.returns, again.returns)


def test_a_stored_run_reads_back_and_keys_its_provenance(tmp_path) -> None:
    env = CohesiveHopperEnv(task="feed")
    prov = evaluation.provenance(env, training={"seed": 3})
    ev = evaluation.Evaluation(
        np.array([-1.5, -2.0]), np.array([200, 200]), np.array([40, 39]), np.zeros(2, bool), [0, 1]
    )
    run = evaluation.run_from(ev, "closed-loop", "PI", "feed", prov)
    back = evaluation.Run.load(run.save(tmp_path / "feed" / "pi.json"))
    assert back == run and back.mean == -1.75
    assert prov["env"]["id"] == "CohesiveHopperFeed-v1" and prov["training"] == {"seed": 3}
    for name in ("numpy", "numba", "gymnasium"):
        assert prov["versions"][name]
    # the key moves with the environment, not with what was trained on it
    other = evaluation.provenance(CohesiveHopperEnv(task="feed", sticky_actions=0.25))
    assert evaluation.provenance_key(other) != evaluation.provenance_key(prov)
    same = evaluation.provenance(env, training={"seed": 4})
    assert evaluation.provenance_key(same) == evaluation.provenance_key(prov)
