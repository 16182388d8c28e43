"""The task registry: every task has its id, and a new task is one entry in ``tasks.TASKS``
(its settings included) that both environments take without another change."""

from __future__ import annotations

import cohesive_hopper_envs  # noqa: F401  (registers the environments)
import gymnasium as gym
import numpy as np
import pytest
from cohesive_hopper_envs import CohesiveHopperEnv, CohesiveHopperVectorEnv, task_id, tasks
from conftest import tiny_env


@pytest.mark.parametrize("name", sorted(tasks.TASKS))
def test_every_task_has_its_own_id(name: str) -> None:
    env = gym.make(task_id(name))
    assert env.unwrapped.core.task == name and env.spec.kwargs == {"task": name}
    env.close()


def test_a_task_without_an_id_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match="task must be one of discharge, dose, feed; got 'x'"):
        task_id("x")


def _hold(o: tasks.StepOutcome, c) -> np.ndarray:
    # reward: minus the droplets out beyond `allowance`, per droplet of the scene
    return -np.maximum(o.n_after - c["allowance"], 0) / o.n_total


def _check(cfg: dict, n: int) -> dict:
    cfg["allowance"] = int(cfg["allowance"])
    if not 0 <= cfg["allowance"] <= n:
        raise ValueError(f"allowance must be in [0, {n}], got {cfg['allowance']}")
    return cfg


HOLD = tasks.Task(
    name="hold",
    summary="let at most `allowance` droplets out",
    defaults={"allowance": 2},
    check=_check,
    reward=_hold,
    done=lambda o, c: np.zeros(np.shape(o.n_after), bool),
    target=lambda c, n, steps: np.full(np.shape(steps), float(c["allowance"])),
    reward_range=lambda c, n: (-1.0, 0.0),
)


@pytest.fixture()
def hold_task(monkeypatch):
    monkeypatch.setitem(tasks.TASKS, "hold", HOLD)
    monkeypatch.setattr(tasks, "TASK_SETTINGS", (*tasks.TASK_SETTINGS, "allowance"))
    return HOLD


def test_a_new_task_is_one_registry_entry(hold_task) -> None:
    kw = tiny_env(packing_pool=2, packing_cache=None, step_time=25.0)
    env = CohesiveHopperEnv(task="hold", allowance=1, **kw)
    obs, _ = env.reset(seed=0)
    assert env.core.task_settings == {"allowance": 1}
    assert obs[5] == pytest.approx((1 - 0) / 10)  # target - discharged, over N
    total = 0.0
    for _ in range(6):
        obs, r, term, trunc, info = env.step(np.ones(1, np.float32))
        assert r == pytest.approx(-max(info["n_discharged"] - 1, 0) / 10)
        assert not term
        total += r
    assert info["n_discharged"] > 1 and total < 0  # full tilt lets more than one out
    # the vector env takes it too, with the same rewards on the same seed
    venv = CohesiveHopperVectorEnv(num_envs=2, task="hold", allowance=1, **kw)
    venv.reset(seed=0)
    single = CohesiveHopperEnv(task="hold", allowance=1, **kw)
    single.reset(seed=0)
    for _ in range(3):
        _, rv, *_ = venv.step(np.ones((2, 1), np.float32))
        _, rs, *_ = single.step(np.ones(1, np.float32))
        assert rv[0] == rs
    # its setting is refused on the other tasks, and a bad value names it
    with pytest.raises(ValueError, match="allowance is not a setting of the 'feed' task"):
        CohesiveHopperEnv(task="feed", allowance=1, **kw)
    with pytest.raises(ValueError, match="allowance must be in"):
        CohesiveHopperEnv(task="hold", allowance=99, **kw)
    with pytest.raises(TypeError, match="unknown argument 'allowence'"):
        CohesiveHopperEnv(task="hold", allowence=1, **kw)
