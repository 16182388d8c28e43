"""Gymnasium environments of the cohesive hopper (import name ``cohesive_hopper_envs``).

Importing this package registers the environments with Gymnasium (:data:`ENV_IDS`):

* ``CohesiveHopper-v1``: the ``discharge`` task (empty the hopper fast, tilting costs);
* ``CohesiveHopperDose-v1``: the ``dose`` task (deliver a target number of droplets);
* ``CohesiveHopperFeed-v1``: the ``feed`` task (deliver droplets at a prescribed rate: clogs
  are the disturbance, feedback pays);
* ``CohesiveHopperFeedSticky-v1``: ``feed`` with ALE v5's sticky actions (the previous command
  repeated with probability 0.25);
* ``CohesiveHopperFeedHard-v1``: ``feed`` with twice the cohesion (phi_c = 2e-4): clogs form at
  higher tilts and hold longer.

All have ``max_episode_steps=200`` and a native vector entry point, so::

    import gymnasium as gym
    env = gym.make("cohesive_hopper_envs:CohesiveHopperFeed-v1", render_mode="rgb_array")
    envs = gym.make_vec("cohesive_hopper_envs:CohesiveHopperFeed-v1", num_envs=16)

work without importing the package first (Gymnasium imports the module named before the colon).
Gymnasium 1.x has no plugin entry points; this import is the registration. Episodes start from
the *train* split by default; evaluate with ``start_split="test"`` (see the environment's
docstring). The ``v0`` ids are no longer registered: ``gym.make`` of one raises Gymnasium's
``DeprecatedEnv`` naming the ``v1`` id (version history: ``docs/environment.md``).
"""

from __future__ import annotations

import gymnasium as gym

from . import scene, tasks
from .core import CoreState, HopperCore, default_backend
from .hopper_env import CohesiveHopperEnv, EnvState
from .scene import DEFAULT_SCENE, default_params
from .vector_env import CohesiveHopperVectorEnv, VectorEnvState

MAX_EPISODE_STEPS = 200

#: every registered id: its arguments, and the return at which it counts as solved (None where
#: no threshold means something)
ENV_IDS: dict[str, dict] = {
    "CohesiveHopper-v1": {"task": "discharge"},
    "CohesiveHopperDose-v1": {"task": "dose"},
    "CohesiveHopperFeed-v1": {"task": "feed"},
    "CohesiveHopperFeedSticky-v1": {"task": "feed", "sticky_actions": 0.25},
    "CohesiveHopperFeedHard-v1": {"task": "feed", "params": default_params(phi_c=2e-4)},
}
#: reward thresholds (``gymnasium.EnvSpec.reward_threshold``): on the feed ids, the mean return on
#: the first 200 test starts of the best scripted closed-loop controller of that id (the PI
#: feeder tuned on train starts), rounded down to 0.1; none where the best controller is open
#: loop or barely beats it (docs/environment.md, Baselines; tests/test_env_tables.py)
REWARD_THRESHOLDS: dict[str, float | None] = {
    "CohesiveHopper-v1": None,
    "CohesiveHopperDose-v1": None,
    "CohesiveHopperFeed-v1": -1.9,
    "CohesiveHopperFeedSticky-v1": -2.0,
    "CohesiveHopperFeedHard-v1": -3.2,
}


def task_id(task: str) -> str:
    """The id to ``gymnasium.make`` for ``task``'s own environment (the first id of
    :data:`ENV_IDS` that sets the task and nothing else), as ``"cohesive_hopper_envs:<id>"``.

    Raises:
        ValueError: for a task with no id of its own, listing the tasks that have one.
    """
    for env_id, kw in ENV_IDS.items():
        if kw == {"task": task}:
            return f"cohesive_hopper_envs:{env_id}"
    own = sorted({kw["task"] for kw in ENV_IDS.values() if len(kw) == 1})
    raise ValueError(f"task must be one of {', '.join(own)}; got {task!r}")


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="cohesive_hopper_envs.hopper_env:CohesiveHopperEnv",
            vector_entry_point="cohesive_hopper_envs.vector_env:CohesiveHopperVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            reward_threshold=REWARD_THRESHOLDS[env_id],
            kwargs=dict(kwargs),
        )


register_envs()

__all__ = [
    "DEFAULT_SCENE",
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "CohesiveHopperEnv",
    "CohesiveHopperVectorEnv",
    "CoreState",
    "EnvState",
    "HopperCore",
    "VectorEnvState",
    "default_backend",
    "default_params",
    "register_envs",
    "task_id",
    "scene",
    "tasks",
]
