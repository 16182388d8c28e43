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


def test_train_ppo_writes_a_curve_on_held_out_episodes(tmp_path) -> None:
    pytest.importorskip("stable_baselines3")
    train = load_example("train_ppo")
    args = ["--task", "dose", "--seeds", "3", "--total-steps", "1024", "--eval-every", "1024"]
    args += ["--eval-episodes", "2", "--n-envs", "2", "--n-steps", "256", "--out", str(tmp_path)]
    train.main(args)
    rec = json.loads((tmp_path / "dose_seed3.json").read_text())
    assert [p["timesteps"] for p in rec["curve"]] == [0, 1024]
    assert all(len(p["returns"]) == 2 for p in rec["curve"])
    assert not set(rec["train_reset_seeds"]) & set(rec["eval_reset_seeds"])
    # the held-out set is fixed: the same controller scores the same on every evaluation
    from cohesive_hopper_envs import baselines

    env = train.make_eval_env("dose", 2)
    first = train.evaluate_controller(baselines.constant(1.0), env)
    again = train.evaluate_controller(baselines.constant(1.0), env)
    assert first["returns"] == again["returns"]
    env.close()
