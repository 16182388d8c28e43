"""The native vector environment: k sub-hoppers in one batched engine state."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cohesive_hopper import Params
from cohesive_hopper.model.checks import check_seed

from .core import HopperCore, default_backend
from .hopper_env import RENDER_FPS, _check_size, action_space, check_actions, observation_space
from .scene import default_params


class CohesiveHopperVectorEnv(VectorEnv):
    """``num_envs`` cohesive hoppers stepped together in ONE engine call per step.

    The sub-hoppers share one batched engine state (leading axis k = num_envs); each is exactly
    the single :class:`~cohesive_hopper_envs.hopper_env.CohesiveHopperEnv` (same arguments,
    same core), so with the same seeds and actions it reproduces the single environments'
    episodes. Seeding follows :class:`gymnasium.vector.SyncVectorEnv`: ``reset(seed=s)`` seeds
    sub-hopper i with ``s + i`` (or with ``seed[i]`` for a list), and each sub-hopper draws the
    trial seeds of its later episodes from its own generator.

    Autoreset (``metadata["autoreset_mode"] = AutoresetMode.NEXT_STEP``): the step after a
    sub-hopper terminates or truncates resets it; that step returns its first observation, reward
    0, terminated and truncated False and the reset info, and ignores its action.

    Infos are batched as Gymnasium's ``VectorEnv._add_info`` batches them in ``SyncVectorEnv``
    (:meth:`HopperCore.batch_info`): dicts of arrays with boolean masks ``"_key"`` (which
    sub-hoppers carry the key); the variable-length entries (``exit_times``, ``avalanches``) are
    object arrays of tuples; ``trial_seed`` is carried by the sub-hoppers that reset.

    Args:
        num_envs: number of sub-hoppers.
        max_episode_steps: truncation after this many steps (``None``: never); ``make_vec`` passes
            the registered value.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns a tuple of frames).
        task, params, backend, render_size, **core_kwargs: as the single environment.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        task: str = "discharge",
        params: Params | None = None,
        backend: str | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 360),
        **core_kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(
                f"render_mode must be None or 'rgb_array' for the vector env, got {render_mode!r}"
            )
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int)
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}"
            )
        self.core = HopperCore(
            num_envs,
            default_params() if params is None else params,
            default_backend() if backend is None else backend,
            task=task,
            **core_kwargs,
        )
        self.num_envs = self.core.num
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.render_size = _check_size(render_size)
        self.single_observation_space = observation_space(self.core)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._elapsed = np.zeros(self.num_envs, np.int64)
        self._autoreset = np.zeros(self.num_envs, bool)
        self._ready = False

    # -- seeding and reset ------------------------------------------------------------------
    def _trial_seeds(self, idx: np.ndarray) -> list[int]:
        out = []
        for e in idx:
            rng = self._rngs[e]
            if rng is None:
                rng, _ = seeding.np_random(None)
                self._rngs[e] = rng
            out.append(int(rng.integers(0, 2**62)))
        return out

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-hopper (``seed``: int s -> s + i, or one seed per sub-hopper)."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}"
                )
        seeds = [None if s is None else check_seed("seed", s) for s in seeds]
        for e, s in enumerate(seeds):
            if s is not None or self._rngs[e] is None:
                self._rngs[e], _ = seeding.np_random(s)
        idx = np.arange(self.num_envs)
        trials = self._trial_seeds(idx)
        self.core.reset(idx, trials)
        self._elapsed[:] = 0
        self._autoreset[:] = False
        self._ready = True
        infos = self.core.batch_info()
        infos["trial_seed"] = np.array(trials, np.int64)
        infos["_trial_seed"] = np.ones(self.num_envs, np.bool_)
        return self.core.observe(), infos

    # -- step -------------------------------------------------------------------------------
    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every running sub-hopper in one engine call; autoreset the finished ones."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = check_actions(actions, self.num_envs)
        resetting = self._autoreset.copy()
        active = ~resetting
        rewards, terminated, events = self.core.step(a, active)
        reset_idx = np.flatnonzero(resetting)
        trials: list[int] = []
        if reset_idx.size:
            trials = self._trial_seeds(reset_idx)
            self.core.reset(reset_idx, trials)
            self._elapsed[reset_idx] = 0
        self._elapsed[active] += 1
        truncated = np.zeros(self.num_envs, bool)
        if self.max_episode_steps is not None:
            truncated = active & (self._elapsed >= self.max_episode_steps)
        # the sub-hoppers reset in this step carry their reset info (inactive in the step,
        # they have no events), and the trial seed they started from
        infos = self.core.batch_info(events)
        if reset_idx.size:
            seeds = np.zeros(self.num_envs, np.int64)
            seeds[reset_idx] = trials
            infos["trial_seed"], infos["_trial_seed"] = seeds, resetting.copy()
        self._autoreset = terminated | truncated
        return self.core.observe(), rewards, terminated, truncated, infos

    # -- rendering --------------------------------------------------------------------------
    def render(self) -> tuple[np.ndarray, ...] | None:
        """A tuple of [H, W, 3] uint8 frames, one per sub-hopper (``rgb_array`` mode)."""
        if self.render_mode is None:
            return None
        if not self._ready:
            raise RuntimeError("call reset() before render()")
        from cohesive_hopper.render import rasterize

        w, h = self.render_size
        return tuple(rasterize(self.core.scene(e), w, h) for e in range(self.num_envs))
