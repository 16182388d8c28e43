"""The RL examples at tiny sizes: CleanRL-style PPO, SB3 training with held-out evaluation."""

from __future__ import annotations

import importlib.util
import json
import pathlib

import numpy as np
import pytest

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def load_example(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_gae_against_the_explicit_sums() -> None:
    clean = load_example("cleanrl_ppo")
    rng = np.random.default_rng(0)
    t_len, k, gamma, lam = 7, 3, 0.9, 0.8
    r, v, nv = rng.normal(size=(t_len, k)), rng.normal(size=(t_len, k)), rng.normal(size=k)
    term = np.zeros((t_len, k), bool)
    trunc = np.zeros((t_len, k), bool)
    valid = np.ones((t_len, k), bool)
    term[2, 1] = True  # env 1 terminates at step 2; step 3 is its autoreset step
    valid[3, 1] = False
    trunc[4, 2] = True  # env 2 is truncated at step 4 and bootstraps from V(obs_5)
    valid[5, 2] = False
    adv = clean.gae(r, v, term, trunc, valid, nv, gamma, lam)
    vv = np.vstack([v, nv])
    for e in range(k):
        for t in range(t_len):
            if not valid[t, e]:
                assert adv[t, e] == 0.0
                continue
            want, f = 0.0, 1.0  # A_t = sum_l (gamma lam)^l delta_{t+l} within the episode
            for s in range(t, t_len):
                boot = 0.0 if term[s, e] else gamma * vv[s + 1, e]
                want += f * (r[s, e] + boot - v[s, e])
                if term[s, e] or trunc[s, e]:
                    break
                f *= gamma * lam
            assert adv[t, e] == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_cleanrl_example_runs_two_rollouts(tmp_path) -> None:
    pytest.importorskip("torch")
    clean = load_example("cleanrl_ppo")
    out = clean.main(
        ["--total-timesteps", "256", "--num-steps", "16", "--json", str(tmp_path / "c.json")]
    )
    assert out["steps"] == 256 and len(out["losses"]) == 2
    assert all(np.isfinite([x["policy"], x["value"]]).all() for x in out["losses"])
    assert json.loads((tmp_path / "c.json").read_text())["steps"] == 256


def test_train_agents_scores_on_test_starts_and_records_provenance(tmp_path) -> None:
    pytest.importorskip("stable_baselines3")
    from cohesive_hopper_envs import evaluation

    train = load_example("train_agents")
    args = ["--task", "feed", "--seeds", "3", "--total-steps", "512", "--eval-every", "512"]
    args += ["--curve-episodes", "2", "--episodes", "3", "--n-envs", "2", "--n-steps", "256"]
    # a tiny scene and small pools (the pools are settled on first use)
    args += ["--scene", "n=10", "--env-arg", "packing_pool=4", "--env-arg", "step_time=5.0"]
    args += ["--env-arg", "settle_max_time=60.0", "--env-arg", "packing_cache=false"]
    train.main([*args, "--out", str(tmp_path)])
    (path,) = (tmp_path / "feed").glob("*.json")
    run = evaluation.Run.load(path)
    # scored on test starts 0, 1, 2 after training on the train split; the curve on fresh starts
    assert run.kind == "agent" and run.split == "test" and run.starts == [0, 1, 2]
    assert run.provenance["training"]["start_split"] == "train"
    assert [p["timesteps"] for p in run.extra["curve"]] == [0, 512]
    prov = run.provenance
    # a 10-droplet scene with small pools is no registered id: it is recorded as none, with
    # the task and every argument beside it
    assert prov["env"]["id"] is None and prov["env"]["task"] == "feed"
    assert prov["env"]["arguments"]["start_split"] == "train"
    assert prov["versions"]["stable_baselines3"] and prov["versions"]["torch"]
    assert prov["versions"]["gymnasium"] and "numba" in prov["versions"]
    assert "commit" in prov["code"] and prov["env"]["params"]["droplets"]["n"] == 10
    assert prov["env"]["arguments"]["packing_pool"] == 4
    # the same policy on the same starts scores the same: the test set is fixed
    # feed returns lie in [-steps, 0]
    assert len(run.returns) == 3 and all(-200 <= r <= 0 for r in run.returns)


def test_cem_planner_plans_on_test_starts_and_beats_doing_nothing(tmp_path) -> None:
    from cohesive_hopper_envs import default_params, evaluation

    plan = load_example("plan_cem")
    args = ["--task", "feed", "--episodes", "2", "--samples", "6", "--iters", "2"]
    args += ["--elite", "2", "--horizon", "4", "--hold", "2", "--scene", "n=10"]
    args += ["--env-arg", "packing_pool=2", "--env-arg", "step_time=25.0"]
    args += ["--env-arg", "settle_max_time=60.0", "--env-arg", "packing_cache=false"]
    run = evaluation.Run.load(plan.main([*args, "--out", str(tmp_path)]))
    assert run.kind == "planner" and run.split == "test" and run.starts == [0, 1]
    assert run.extra["decisions"] == 100 and run.extra["sub_hopper_steps_per_decision"] == 48
    assert run.provenance["env"]["arguments"]["start_split"] == "test"
    # the lowest tilt all episode delivers almost nothing while the schedule asks 0.25 a step;
    # the planner, scored on the same starts, follows the schedule far better
    lowest = evaluation.evaluate_policy(
        lambda o: -np.ones((len(o), 1), np.float32),
        "feed",
        episodes=2,
        params=default_params(n=10),
        packing_pool=2,
        step_time=25.0,
        settle_max_time=60.0,
        packing_cache=None,
    )
    assert run.mean > lowest.returns.mean() + 5.0
    assert all(-200 <= r <= 0 for r in run.returns)


def test_baselines_tune_on_train_and_score_on_test_starts(tmp_path, capsys) -> None:
    from cohesive_hopper_envs import evaluation

    base = load_example("baselines")
    args = ["--task", "dose", "--episodes", "3", "--tune-episodes", "2", "--segments", "2"]
    args += ["--cem-iters", "1", "--cem-pop", "2", "--cem-elite", "1", "--scene", "n=10"]
    args += ["--env-arg", "packing_pool=3", "--env-arg", "step_time=25.0"]
    args += ["--env-arg", "settle_max_time=60.0", "--env-arg", "packing_cache=false"]
    base.main([*args, "--out", str(tmp_path)])
    runs = {r.extra["family"]: r for r in evaluation.load_runs(tmp_path / "dose")}
    assert set(runs) == {"constant tilt", "fixed schedule", "timed valve", "valve"}
    for r in runs.values():
        assert r.split == "test" and r.starts == [0, 1, 2] and r.extra["tuned_on"] == "train"
        assert r.provenance["env"]["arguments"]["start_split"] == "test"
    # the scored member of a family is the best of its tuning on the train starts
    for fam in ("timed valve", "valve"):
        tuning = runs[fam].extra["tuning"]
        best = max(tuning, key=lambda kv: kv[1])[0]
        assert runs[fam].extra["settings"] == best
    # a stored controller is rebuilt from its record: the same returns on the same starts
    again = base.Scorer("dose", "test", 3, None, **base_kw(tmp_path))
    ev = again(base.controller_of(runs["timed valve"]))
    assert ev.returns.tolist() == runs["timed valve"].returns
    assert "best closed-loop - best open-loop" in capsys.readouterr().out


def base_kw(tmp_path) -> dict:
    from cohesive_hopper_envs import default_params

    return {
        "params": default_params(n=10),
        "packing_pool": 3,
        "step_time": 25.0,
        "settle_max_time": 60.0,
        "packing_cache": None,
    }
