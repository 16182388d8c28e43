"""The native vector environment: k sub-hoppers in one batched engine state."""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cohesive_hopper import Params
from cohesive_hopper.model.checks import check_seed

from .core import CoreState, HopperCore, check_env_kwargs, default_backend
from .hopper_env import (
    ENV_ARGUMENTS,
    RENDER_FPS,
    _check_size,
    action_space,
    check_actions,
    observation_space,
)
from .scene import default_params


@dataclasses.dataclass(frozen=True)
class VectorEnvState:
    """A snapshot of m sub-hoppers of a :class:`CohesiveHopperVectorEnv` (``get_state()``).

    Attributes:
        core: the sub-hoppers (:class:`~cohesive_hopper_envs.core.CoreState` of m: engine
            state, applied tilts, last commands, clog and avalanche bookkeeping).
        rngs: copies of the sub-hoppers' generators (sticky and noise draws, later trial
            seeds), m of them (None for one never seeded); set_state copies them again.
        elapsed: steps of each sub-hopper's episode [m] int64 (truncation at
            ``max_episode_steps``).
        autoreset: the sub-hopper ended its episode in the last step and resets on the next
            [m] bool.
    """

    core: CoreState
    rngs: tuple[np.random.Generator | None, ...]
    elapsed: np.ndarray
    autoreset: np.ndarray

    @property
    def k(self) -> int:
        """Number of sub-hoppers held (m)."""
        return self.core.k


#: the arguments of the vector env besides the core's (see check_env_kwargs)
VECTOR_ARGUMENTS = ("num_envs", "max_episode_steps", *ENV_ARGUMENTS)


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
    object arrays of tuples; ``trial_seed`` and ``start`` (the start in the split, -1 for a fresh
    packing) are carried by the sub-hoppers that reset.

    ``reset(options={"start": j})`` starts every sub-hopper from start j of the split (as
    ``SyncVectorEnv`` passes the same options to each env), ``{"start": [j_0, ..., j_{k-1}]}``
    sub-hopper i from j_i (see the single env's Starting State); autoresets draw their starts
    from the trial seeds again. ``sticky_actions`` and ``tilt_noise`` draw from each
    sub-hopper's own generator, so the vector env reproduces the single envs with them too.

    State: ``get_state()`` snapshots every sub-hopper, ``get_state(i)`` sub-hopper i (or a list
    of them), as a :class:`VectorEnvState`; ``set_state(s)`` restores all, and
    ``set_state(s, indices)`` writes the snapshot's sub-hoppers into ``indices`` one to one, or
    a snapshot of ONE sub-hopper into every one of ``indices`` (a planner rolls out many
    candidate action sequences from one state in one batched step). Sub-hoppers set from one
    snapshot get copies of the same generator, so they draw the same sticky and noise values.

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
        check_env_kwargs(core_kwargs, VECTOR_ARGUMENTS)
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
        self.core.rngs = self._rngs  # the sticky and noise draws (the same list, kept)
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
        """Reset every sub-hopper (``seed``: int s -> s + i, or one seed per sub-hopper;
        ``options``: ``None`` or ``{"start": j or [j_0, ..., j_{k-1}]}``)."""
        starts = self.core.reset_starts(options, self.num_envs)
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
        js = self.core.reset(idx, trials, starts)
        self._elapsed[:] = 0
        self._autoreset[:] = False
        self._ready = True
        infos = self.core.batch_info()
        infos["trial_seed"] = np.array(trials, np.int64)
        infos["_trial_seed"] = np.ones(self.num_envs, np.bool_)
        infos["start"], infos["_start"] = js, np.ones(self.num_envs, np.bool_)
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
        js = np.zeros(0, np.int64)
        if reset_idx.size:
            trials = self._trial_seeds(reset_idx)
            js = self.core.reset(reset_idx, trials)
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
            starts = np.zeros(self.num_envs, np.int64)
            starts[reset_idx] = js
            infos["start"], infos["_start"] = starts, resetting.copy()
        self._autoreset = terminated | truncated
        return self.core.observe(), rewards, terminated, truncated, infos

    # -- state ------------------------------------------------------------------------------
    def _indices(self, name: str, indices: int | Sequence[int] | None) -> np.ndarray:
        if indices is None:
            return np.arange(self.num_envs)
        if isinstance(indices, np.ndarray):
            vals = list(indices.reshape(-1))
        elif isinstance(indices, (list, tuple, range)):
            vals = list(indices)
        else:
            vals = [indices]
        k = self.num_envs
        for v in vals:
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name} must be sub-hopper numbers in [0, {k - 1}], got {v!r}")
            if not 0 <= int(v) < k:
                raise ValueError(f"{name} must be sub-hopper numbers in [0, {k - 1}], got {v!r}")
        if not vals:
            raise ValueError(f"{name} must name at least one sub-hopper")
        return np.array([int(v) for v in vals], np.int64)

    def get_state(self, index: int | Sequence[int] | None = None) -> VectorEnvState:
        """A snapshot of every sub-hopper (``index=None``), of sub-hopper ``index``, or of a
        list of them (in that order): copied, read-only, picklable.

        Raises:
            RuntimeError: before the first reset.
        """
        if not self._ready:
            raise RuntimeError("call reset() before get_state()")
        idx = self._indices("index", index)
        elapsed, autoreset = self._elapsed[idx], self._autoreset[idx]
        elapsed.flags.writeable = autoreset.flags.writeable = False
        return VectorEnvState(
            core=self.core.get_state(idx),
            rngs=tuple(copy.deepcopy(self._rngs[e]) for e in idx),
            elapsed=elapsed,
            autoreset=autoreset,
        )

    def set_state(self, state: VectorEnvState, indices: int | Sequence[int] | None = None) -> None:
        """Write the snapshot ``state`` into the sub-hoppers ``indices`` (``None``: all, the
        snapshot holding all): one to one when it holds as many, or its ONE sub-hopper into
        each of ``indices``. Those sub-hoppers then continue exactly as the snapshot's did; the
        others are untouched. The snapshot is copied in, never changed.

        Raises:
            TypeError: not a VectorEnvState. ValueError: another scene or backend, indices out
            of range or repeated, or sizes that do not fit.
        """
        if not isinstance(state, VectorEnvState):
            raise TypeError(
                f"state must be a VectorEnvState (from get_state()), got {type(state).__name__}"
            )
        idx = self._indices("indices", indices)
        m = state.k
        take = np.arange(m) if m == idx.size else np.zeros(idx.size, np.int64)
        self.core.set_state(state.core, idx)  # checks the scene and the sizes
        for t, e in zip(take, idx, strict=True):
            self._rngs[e] = copy.deepcopy(state.rngs[t])
        self._elapsed[idx] = state.elapsed[take]
        self._autoreset[idx] = state.autoreset[take]
        self._ready = True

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
