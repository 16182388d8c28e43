"""Gymnasium environments of the cohesive hopper (import name ``cohesive_hopper_envs``).

Importing this package registers the environments with Gymnasium:

* ``CohesiveHopper-v0``: the ``discharge`` task (empty the hopper fast, tilting costs);
* ``CohesiveHopperDose-v0``: the ``dose`` task (deliver a target number of droplets).

Both have ``max_episode_steps=200`` and a native vector entry point, so::

    import gymnasium as gym
    env = gym.make("cohesive_hopper_envs:CohesiveHopper-v0", render_mode="rgb_array")
    envs = gym.make_vec("cohesive_hopper_envs:CohesiveHopper-v0", num_envs=16)

work without importing the package first (Gymnasium imports the module named before the colon).
Gymnasium 1.x has no plugin entry points; this import is the registration.
"""

from __future__ import annotations

import gymnasium as gym

from . import scene, tasks
from .core import CoreState, HopperCore, default_backend
from .hopper_env import CohesiveHopperEnv, EnvState
from .scene import DEFAULT_SCENE, default_params
from .vector_env import CohesiveHopperVectorEnv, VectorEnvState

MAX_EPISODE_STEPS = 200

ENV_IDS = {
    "CohesiveHopper-v0": {"task": "discharge"},
    "CohesiveHopperDose-v0": {"task": "dose"},
}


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
    "scene",
    "tasks",
]
