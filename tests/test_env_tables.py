"""The tables of docs/environment.md: rebuilt from the stored runs of studies/env/runs, they
equal the document; and the rebuild itself says what the runs say."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from cohesive_hopper_envs import evaluation

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "environment.md"
RUNS = ROOT / "studies" / "env" / "runs"
TABLES = ("baselines", "feedback", "agents", "variants")


def test_every_docs_table_equals_its_rebuild_from_the_stored_runs() -> None:
    spec = importlib.util.spec_from_file_location("env_tables", ROOT / "examples" / "env_tables.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    old, new = mod.rebuilt(DOC, RUNS)
    assert old == new, "run `python examples/env_tables.py` and commit docs/environment.md"
    # every table is in the document, between its markers, and not empty
    for name in TABLES:
        start = old.index(f"<!-- table: {name} -->\n")
        body = old[start : old.index("<!-- /table -->", start)].splitlines()[1:]
        assert len(body) > 2, name  # a header, its rule, and at least one row


def _run(kind: str, name: str, returns, task: str = "feed", **kw) -> evaluation.Run:
    returns = [float(x) for x in returns]
    return evaluation.Run(
        kind=kind,
        name=name,
        task=task,
        returns=returns,
        lengths=[200] * len(returns),
        starts=list(range(len(returns))),
        provenance={},
        **kw,
    )


def test_tables_name_the_best_controllers_and_the_paired_verdict() -> None:
    rng = np.random.default_rng(0)
    start = rng.normal(-5.0, 2.0, 200)  # what each start makes hard, shared by every controller
    runs = [
        _run("open-loop", "constant", start + rng.normal(0, 0.1, 200)),
        _run("open-loop", "schedule", start + 0.5 + rng.normal(0, 0.1, 200)),
        _run("closed-loop", "kick", start + 0.2 + rng.normal(0, 0.1, 200)),
        _run("closed-loop", "PI", start + 1.0 + rng.normal(0, 0.1, 200)),
        # the same controller again on another task: open loop ahead, by far less than the noise
        _run("open-loop", "constant", start, task="discharge"),
        _run("closed-loop", "kick", start + rng.normal(0, 3.0, 200), task="discharge"),
        _run("closed-loop", "PI", start - 0.3, variant="sticky"),
    ]
    t = evaluation.render_tables(runs)
    feed = next(r for r in t["feedback"].splitlines() if r.startswith("| feed |"))
    # best of each kind, and a paired difference near the constructed +0.5 that excludes 0
    assert "| schedule:" in feed and "| PI:" in feed and feed.endswith("| yes |")
    m = float(feed.split("|")[4].split("[")[0])
    assert m == pytest.approx(0.5, abs=0.03)
    dis = next(r for r in t["feedback"].splitlines() if r.startswith("| discharge |"))
    assert dis.endswith("| not resolved |")
    # the baselines table lists every default-variant controller, the variants table the rest
    assert t["baselines"].count("\n| feed |") == 4 and "sticky" not in t["baselines"]
    assert "| sticky | feed | PI |" in t["variants"]


def test_agents_are_compared_start_by_start_with_the_best_scripted() -> None:
    start = np.linspace(-6, -2, 200)
    runs = [_run("closed-loop", "PI", start)]
    for seed, off in enumerate((-0.2, -0.1, 0.0)):
        runs.append(
            _run("agent", f"PPO seed {seed}", start + off, extra={"group": "PPO", "seed": seed})
        )
    row = evaluation.render_tables(runs)["agents"].splitlines()[2]
    cells = [c.strip() for c in row.split("|")]
    assert cells[1:3] == ["feed", "PPO"] and "over 3 seeds" in cells[3]
    assert cells[4] == "-4.200, -4.100, -4.000"  # the mean of start is -4
    # mean over seeds minus PI on every start: exactly -0.1, no spread
    assert cells[6].startswith("-0.100 [-0.100, -0.100]")


def test_splice_replaces_only_marked_tables() -> None:
    doc = (
        "a\n<!-- table: x -->\nold\n<!-- /table -->\nb\n<!-- table: y -->\nkeep\n<!-- /table -->\n"
    )
    out = evaluation.splice(doc, {"x": "| new |"})
    assert out == doc.replace("old", "| new |")
    assert evaluation.splice(out, {"x": "| new |"}) == out  # idempotent


def test_stored_runs_describe_the_registered_environments_as_they_are_now() -> None:
    # a stored run is only as good as the env it ran on: its id must still be registered, with
    # the scene and the arguments it recorded (a change of either bumps the id, and the runs of
    # the old id then fail here until they are run again)
    import gymnasium as gym
    from cohesive_hopper_envs import ENV_IDS

    runs = evaluation.load_runs(RUNS)
    assert runs, f"no stored runs in {RUNS}"
    current: dict[str, dict] = {}
    for r in runs:
        env = r.provenance["env"]
        assert env["id"] in ENV_IDS, (r.task, r.name, env["id"])
        if env["id"] not in current:
            e = gym.make(f"cohesive_hopper_envs:{env['id']}", start_split="test")
            current[env["id"]] = evaluation.env_record(e)
            e.close()
        now = current[env["id"]]
        assert env["params"] == now["params"], (env["id"], r.name)
        # what only says how an episode is run (the batch, the cache, the split of the starts:
        # an agent's run records its training env, its score is on r.split) is not compared
        skip = (*evaluation.NOT_IDENTITY, "max_episode_steps")
        args = {k: v for k, v in env["arguments"].items() if k not in skip}
        assert args == {k: now["arguments"][k] for k in args}, (env["id"], r.name)
        assert r.split == "test" and r.starts == list(range(len(r.returns)))


def test_reward_thresholds_are_the_best_scripted_controllers_rounded_down() -> None:
    import math

    from cohesive_hopper_envs import ENV_IDS, REWARD_THRESHOLDS

    runs = evaluation.load_runs(RUNS)
    for env_id in ENV_IDS:
        closed = [
            r
            for r in runs
            if r.provenance["env"]["id"] == env_id and r.kind == "closed-loop" and r.split == "test"
        ]
        threshold = REWARD_THRESHOLDS[env_id]
        if threshold is None:
            continue
        best = max(r.mean for r in closed)
        assert threshold == math.floor(best * 10) / 10, (env_id, best)
