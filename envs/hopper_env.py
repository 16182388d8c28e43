"""The single Gymnasium environment: one tilted cohesive hopper (a :class:`HopperCore` of one)."""

from __future__ import annotations

import copy
import dataclasses
import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cohesive_hopper import Params
from cohesive_hopper.model.checks import _shown, check_seed

from .core import CoreState, HopperCore, check_env_kwargs, default_backend
from .scene import default_params

RENDER_MODES = ["human", "rgb_array"]
RENDER_FPS = 15


def observation_space(core: HopperCore) -> spaces.Space:
    """The observation space of one sub-hopper of ``core``."""
    if core.obs_type == "rgb":
        h, w = core.image_size
        return spaces.Box(0, 255, (h, w, 3), np.uint8)
    low, high = core.obs_low.astype(np.float32), core.obs_high.astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def action_space() -> spaces.Box:
    """The tilt command: Box(-1, 1, (1,), float32)."""
    return spaces.Box(-1.0, 1.0, (1,), np.float32)


#: actions this far outside [-1, 1] are float32 rounding (e.g. of RescaleAction) and are clipped
ACTION_TOL = 4 * float(np.finfo(np.float32).eps)


def _real_array(actions: Any, want: tuple[int, ...]) -> np.ndarray:
    """``actions`` as a float64 array if it holds real numbers only (ints or floats, not
    bools, complex numbers, strings or other objects), else a one-line ValueError."""
    if isinstance(actions, np.ndarray):
        raw = actions
    else:
        if isinstance(actions, (str, bytes, bool, np.bool_)):
            raise _not_real(actions, want)
        try:
            raw = np.asarray(actions)
        except (TypeError, ValueError):  # ragged sequences
            raise _not_real(actions, want) from None
    kind = raw.dtype.kind
    if kind == "O":  # Python objects: accepted only if every one is a real number
        items = raw.reshape(-1).tolist()
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items):
            raise _not_real(actions, want)
    elif kind not in "fiu":  # b (bool), c (complex), U / S (strings), V, M, m
        raise _not_real(actions, want)
    return np.asarray(raw, dtype=np.float64)


def _not_real(actions: Any, want: tuple[int, ...]) -> ValueError:
    return ValueError(
        f"action must be real numbers (a float array of shape {want} in [-1, 1]; not strings, "
        f"bools or complex numbers), got {_shown(actions)}"
    )


def check_actions(actions: Any, k: int | None) -> np.ndarray:
    """Validate tilt commands and return them as float64 [k] (or [1] for the single env).

    Values within ``ACTION_TOL`` (4 float32 epsilons, 4.8e-7) outside [-1, 1] are float32
    rounding of an in-range command (``RescaleAction(env, 0.1, 0.7)`` maps 0.7 to 1.0000001) and
    are clipped onto the box.

    Raises:
        ValueError: not real numbers (strings such as ``"0.5"``, bools, complex numbers, other
            objects), wrong shape, non-finite, or outside [-1, 1] by more than ``ACTION_TOL``.
    """
    want = (1,) if k is None else (k, 1)
    a = _real_array(actions, want)
    if k is None and a.shape == ():
        a = a.reshape(1)
    if k is not None and a.shape == (k,):
        a = a.reshape(k, 1)
    if a.shape != want:
        raise ValueError(f"action must have shape {want} (tilt in [-1, 1]), got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action must be finite (tilt in [-1, 1]), got {_shown(actions)}")
    if (a < -1.0 - ACTION_TOL).any() or (a > 1.0 + ACTION_TOL).any():
        raise ValueError(
            f"action must lie in the action space [-1, 1] (the tilt range), got {_shown(actions)}"
        )
    return np.clip(a, -1.0, 1.0).reshape(-1)


class CohesiveHopperEnv(gym.Env):
    """Tilt a quasi-2D hopper of cohesive droplets to control their discharge.

    ## Description

    A hopper (two 45 degree walls, opening w) holds N droplets that attract each other by
    depletion (Asakura-Oosawa), in the overdamped Durian bubble model of Hoggarth, Illing, Weeks
    and Dalnoki-Veress, "Clogging of cohesive particles in a two-dimensional hopper". Tilting the
    chamber by theta sets the in-plane gravity g_s = g_max sin(theta). Cohesion competes with
    gravity through the cohesive length delta = sqrt(F_c / (rho g_s pi R)): at small tilts
    w/delta is small and the outflow clogs; larger tilts break the cohesive arches and restart
    the flow. One step advances a fixed stretch ``step_time`` of simulated time in
    ``round(step_time / dt)`` steps of the scene's integrator, one ``Simulator.advance`` call:
    for the default scene, 71 explicit Euler steps of 3.5 t0 with 3 Jacobi sweeps of the viscous
    coupling, 24.85 time units.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the commanded tilt, mapped linearly onto
    [theta_min_deg, theta_max_deg] (default [5, 90] degrees, g_s from 0.0035 to 0.04). With
    ``max_tilt_rate`` (degrees per unit of simulated time) the applied tilt follows the command at
    most that fast (the chamber cannot jump between angles). An action within float32 rounding
    of the box (4.8e-7) is clipped onto it; one further outside, of the wrong shape,
    non-finite, or not real numbers (strings, bools, complex) raises ValueError. Stepping after
    ``terminated`` warns (once per episode, in Gymnasium's wording) and goes on simulating.

    Optional stochasticity, off by default (then nothing is drawn): ``sticky_actions`` = p
    repeats the previous applied command instead of the new one with probability p each step
    (ALE v5's ``repeat_action_probability``; the previous command of a new episode is
    ``initial_tilt``); ``tilt_noise`` = sigma adds N(0, sigma^2) degrees to the applied tilt
    each step (after the rate limit), clipped to the tilt range. Each step draws u ~ U[0, 1)
    for the sticky action, then z ~ N(0, 1) for the noise, from ``np_random`` (the generator
    ``reset(seed=...)`` seeds, which also draws the trial seeds), so a seed fixes the episode;
    since the draws advance ``np_random``, the starts of later episodes (after the first of a
    seed) differ from those of an env without stochasticity.

    ## Observation Space

    ``Box(low, high, (6 + 2 n_bands,), float32)``, every entry bounded:

    | index | observation | range |
    |---|---|---|
    | 0 | applied tilt, in action units | [-1, 1] |
    | 1 | fraction of droplets not yet discharged | [0, 1] |
    | 2 | droplets discharged during the last step / N | [0, 1] |
    | 3 | time since the last exit (or the opening) / (20 step_time), clipped | [0, 1] |
    | 4 | clog indicator: outflow stalled (see below) | {0, 1} |
    | 5 | (target - discharged) / N (target: N, M, or min(q t, N) for ``feed``) | [-1, 1] |
    | 6 .. 5+nb | area fraction of droplets in band b above the exit, clipped | [0, 1] |
    | 6+nb .. 5+2nb | mean downward speed in band b / g_max, clipped | [-1, 1] |

    Bands are ``band_height`` (2 R) thick, stacked from the exit (y = 0) upward, between the
    walls. The clog indicator is on when droplets remain and every droplet above the exit moves
    slower than ``clog_indicator_speed`` g_s (0.05 g_s; an isolated droplet falls at g_s).
    ``obs_type="rgb"`` gives instead ``Box(0, 255, (H, W, 3), uint8)`` frames of ``image_size``
    from the renderer (droplets coloured by speed, no text), with the applied tilt drawn as a
    gauge in the lower left corner: a side view of the chamber, a red needle at the tilt above
    a grey horizontal baseline (``cohesive_hopper.render.scene.tilt_gauge``), so a pixel agent
    sees the tilt (which ``max_tilt_rate`` makes part of the state). Rendered frames show it too.

    ## Rewards

    Selected by ``task`` (pure functions in :mod:`cohesive_hopper_envs.tasks`):

    * ``"discharge"``: r = dN/N - time_cost (1 + tilt_cost sin(theta)^2) per step: empty the
      hopper fast, but tilting costs; always-maximum tilt is not optimal.
    * ``"dose"``: r = (|M - N_before| - |M - N_after|) / M - time_cost: deliver M = dose_target
      droplets; a cohesive clog (small tilt) stops the flow.
    * ``"feed"``: r = -|N_out(t) - min(q t, N)| / N at step t: deliver droplets at the rate
      q = feed_rate per step (a feeder's set point); clogs are the disturbance that feedback
      clears. r in [-1, 0]; the episode never terminates.

    Bounds per step and per episode: ``cohesive_hopper_envs.tasks`` and docs/environment.md.

    ## Starting State

    A settled packing with the exit just opened, and the tilt at ``initial_tilt``. A packing is
    made by placing droplets with radii from the scene's polydispersity at random
    (non-overlapping) in the closed hopper from a placement seed, and settling them under
    g_s = g_max sin(theta_max) until every droplet above the exit is slower than 0.01 g_s (or
    for ``settle_max_time``); then the exit opens.

    ``start_split`` chooses where starts come from: ``"train"`` (default) a pool of
    ``packing_pool`` (512) packings, ``"test"`` a held-out pool of ``test_pool`` other
    packings that no seed of the train split reaches, ``"fresh"`` a new packing per reset. A
    pool of P packings has 2 P starts: start j is packing ``j // 2``, mirrored left-right if j
    is odd. A seed maps to a start as follows:

    1. ``reset(seed=s)`` seeds ``np_random`` (Gymnasium's ``seeding.np_random(s)``: a PCG64
       generator from ``SeedSequence(s)``); a reset without a seed goes on with the generator.
    2. The trial seed is ``t = np_random.integers(0, 2**62)`` (``info["trial_seed"]``).
    3. Pool splits: ``w = SeedSequence(t).generate_state(2, uint64)``; packing index
       ``i = w[0] % P``, mirrored if ``w[1]`` is odd; the start is ``j = 2 i + mirrored``
       (``info["start"]``; ``cohesive_hopper.engine.packings.start_index(t, P)``).
    4. Packing i of a split is placed from the seed ``trial_seed(root, i)``
       (``cohesive_hopper.engine.runner.trial_seed``) with root ``packings.POOL_ROOT`` (train) or
       ``packings.TEST_POOL_ROOT`` (test); ``"fresh"`` places from t itself (``info["start"]``
       is -1) and caches the last 256 settled packings per process by trial seed (a packing
       is a function of the seed, so a cache hit returns what settling would).

    ``reset(options={"start": j})`` starts from start j (0 <= j < 2 P) of the split instead of
    the seed's (still drawing the trial seed, so later episodes do not depend on it): the
    evaluation of a policy on every held-out start is ``start_split="test"`` and j = 0 .. 2P - 1.
    ``options`` takes no other key; the fresh split refuses ``"start"``.

    ## State

    ``env.unwrapped.get_state() -> EnvState`` copies everything the future depends on: the
    engine state (positions, velocities, exits, time, ...), the applied tilt and the last
    applied command, the clog and avalanche bookkeeping, ``np_random`` (sticky and noise draws,
    later trial seeds) and the terminated flag. ``env.unwrapped.set_state(state) -> None`` puts
    it back (into this env or another of the same scene and backend): the episode continues
    bit for bit as it did from the snapshot. A state pickles; its arrays are read-only copies
    and restoring copies them again, so later steps never change it and it can be set again
    and again. Wrappers keep their own state, which it does not hold: ``gymnasium.make``'s
    ``TimeLimit`` counts the episode's steps (``env._elapsed_steps``).

    ## Episode End

    *Terminated*: ``discharge``: every droplet discharged. ``dose``: the clog indicator is on with
    at least M droplets delivered, or the hopper is empty. ``feed``: never. *Truncated*: after
    ``max_episode_steps`` steps (200 when made through ``gymnasium.make``; TimeLimit).

    ## Info

    ``exit_times`` (float array, exit times of this step's discharges, from the opening),
    ``discharged`` (this step), ``n_discharged`` (total), ``avalanches`` (int array of avalanches
    completed in this step: droplets discharged between consecutive clogs, or until empty),
    ``clog_formed``, ``clog_cleared``, ``clogged``, ``emptied``, and ``g_s``, ``tilt_deg``,
    ``delta`` [R], ``delta_over_d``, ``w_over_delta``, ``time`` (since the opening). At reset
    also ``trial_seed`` and ``start`` (the start in the split, -1 for a fresh packing; see
    Starting State).

    ## Arguments

    ``task`` ("discharge"), ``params`` (a :class:`cohesive_hopper.Params`; default
    :func:`cohesive_hopper_envs.scene.default_params`), ``backend`` (None: "numba" if the engine
    offers it, else "numpy"), ``render_mode`` (None, "rgb_array", "human"), ``render_size``
    ((width, height) of frames, default (480, 360)), ``obs_type``, and the core's arguments
    (:class:`cohesive_hopper_envs.core.HopperCore`): ``step_time`` (25), ``theta_min_deg``,
    ``theta_max_deg``, ``max_tilt_rate``, ``initial_tilt``, ``dose_target``, ``time_cost``,
    ``tilt_cost``, ``clog_indicator_speed``, ``n_bands``, ``band_height``, ``image_size``,
    ``color_by``,
    ``settle_max_time``, ``packing_pool``, ``packing_cache``, ``start_split``, ``test_pool``,
    ``sticky_actions``, ``tilt_noise``. A scene parameter given as an argument (``n=16``,
    ``phi_c=...``) raises TypeError pointing to ``params=default_params(n=16)``; any other
    unknown argument raises TypeError listing the valid ones.

    ## Version History

    * v1: held-out starts (``start_split``), the ``feed`` task and its variants (sticky actions,
      twice the cohesion), optional ``sticky_actions`` and ``tilt_noise``, ``get_state`` /
      ``set_state``, the tilt gauge in ``rgb`` observations, strict inputs, ``reward_threshold``
      on the feed ids; ``clog_speed`` renamed ``clog_indicator_speed``. The train split's starts
      are v0's.
    * v0: initial version (``discharge``, ``dose``); its numerics moved from RK4 at 2 t0 to
      explicit Euler at 3.5 t0 and its starts to the packing pool without a version bump.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": RENDER_FPS}

    def __init__(
        self,
        task: str = "discharge",
        params: Params | None = None,
        backend: str | None = None,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (480, 360),
        **core_kwargs: Any,
    ) -> None:
        check_env_kwargs(core_kwargs, ENV_ARGUMENTS)
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {', '.join(RENDER_MODES)}; got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.render_size = _check_size(render_size)
        self.core = HopperCore(
            1,
            default_params() if params is None else params,
            default_backend() if backend is None else backend,
            task=task,
            **core_kwargs,
        )
        self.observation_space = observation_space(self.core)
        self.action_space = action_space()
        self._stochastic = bool(self.core.sticky_actions or self.core.tilt_noise)
        self._ready = False
        self._terminated = False  # the episode returned terminated = True
        self._warned = False  # stepping after it was warned about
        self._window: Any = None
        self._clock: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode from a settled packing drawn with ``np_random`` (see Starting
        State).

        Args:
            seed: seeds ``np_random``; ``None`` goes on with the current generator.
            options: ``None`` or ``{"start": j}``: start from start j of the split.

        Returns:
            (observation, info); the info also holds ``trial_seed`` and ``start`` (the start
            in the split, -1 for a fresh packing).
        """
        starts = self.core.reset_starts(options, 1)  # before any change: a refusal is clean
        if seed is not None:
            seed = check_seed("seed", seed)  # an int in [0, 2^63): not a bool, not a float
        super().reset(seed=seed)
        trial = int(self.np_random.integers(0, 2**62))
        js = self.core.reset([0], [trial], starts)
        self._ready = True
        self._terminated = self._warned = False
        if self.render_mode == "human":
            self.render()
        info = self.core.info(0)
        info["trial_seed"] = trial
        info["start"] = int(js[0])
        return self.core.observe()[0], info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply the tilt command and advance ``step_time`` of simulated time."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = check_actions(action, None)
        if self._terminated and not self._warned:
            # gymnasium's own wording (classic_control), once per episode; the physics goes on
            gym.logger.warn(
                "You are calling 'step()' even though this environment has already returned "
                "terminated = True. You should always call 'reset()' once you receive "
                "'terminated = True' -- any further steps are undefined behavior."
            )
            self._warned = True
        if self._stochastic:
            self.core.rngs = (self.np_random,)
        rewards, terms, events = self.core.step(a, np.ones(1, bool))
        term = bool(terms[0])
        self._terminated |= term
        if self.render_mode == "human":
            self.render()
        return self.core.observe()[0], float(rewards[0]), term, False, self.core.info(0, events)

    # -- state ------------------------------------------------------------------------------
    def get_state(self) -> EnvState:
        """A snapshot of the episode (see State): copied, read-only, picklable.

        Raises:
            RuntimeError: before the first reset.
        """
        if not self._ready:
            raise RuntimeError("call reset() before get_state()")
        return EnvState(
            core=self.core.get_state([0]),
            np_random=copy.deepcopy(self.np_random),
            np_random_seed=getattr(self, "_np_random_seed", None),
            terminated=self._terminated,
            warned=self._warned,
        )

    def set_state(self, state: EnvState) -> None:
        """Continue from the snapshot ``state`` (of an env of the same scene and backend):
        the next step gives what the step after :meth:`get_state` gave. The snapshot itself is
        not changed (it is copied in), so it can be set again.

        Raises:
            TypeError: not an EnvState. ValueError: another scene or backend.
        """
        if not isinstance(state, EnvState):
            raise TypeError(
                f"state must be an EnvState (from get_state()), got {type(state).__name__}"
            )
        if state.core.k != 1:
            raise ValueError(f"state must hold one hopper, got {state.core.k}")
        self.core.set_state(state.core, [0])
        self._np_random = copy.deepcopy(state.np_random)
        if hasattr(self, "_np_random_seed"):
            self._np_random_seed = state.np_random_seed
        self._terminated, self._warned = state.terminated, state.warned
        self._ready = True

    def render(self) -> np.ndarray | None:
        """``rgb_array``: an [H, W, 3] uint8 frame; ``human``: draw into a pygame window."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        if not self._ready:
            raise RuntimeError("call reset() before render()")
        scene = self.core.scene(0)
        w, h = self.render_size
        if self.render_mode == "rgb_array":
            from cohesive_hopper.render import rasterize

            return rasterize(scene, w, h)
        from cohesive_hopper.render.pygame_draw import draw, import_pygame

        pygame = import_pygame()
        if self._window is None:
            pygame.init()
            pygame.display.set_caption("cohesive hopper")
            self._window = pygame.display.set_mode((w, h))
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        draw(self._window, scene)
        pygame.display.flip()
        self._clock.tick(self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the pygame window, if one is open."""
        if self._window is not None:
            from cohesive_hopper.render.pygame_draw import import_pygame

            pygame = import_pygame()
            pygame.display.quit()
            self._window = None


@dataclasses.dataclass(frozen=True)
class EnvState:
    """A snapshot of a :class:`CohesiveHopperEnv` (``get_state()``), for ``set_state()``.

    Attributes:
        core: the hopper (:class:`~cohesive_hopper_envs.core.CoreState` of one sub-hopper:
            engine state, applied tilt, last command, clog and avalanche bookkeeping).
        np_random: a copy of the env's generator (sticky and noise draws, later trial seeds);
            set_state copies it again, so the snapshot's copy never advances.
        np_random_seed: the seed the generator was made from (Gymnasium's
            ``env.np_random_seed``), or None.
        terminated: the episode has returned terminated = True.
        warned: stepping after termination was warned about.
    """

    core: CoreState
    np_random: np.random.Generator
    np_random_seed: int | None
    terminated: bool
    warned: bool


#: the arguments of the single env besides the core's (see check_env_kwargs)
ENV_ARGUMENTS = ("task", "params", "backend", "render_mode", "render_size")


def _check_size(size: Any) -> tuple[int, int]:
    if (
        not isinstance(size, (tuple, list))
        or len(size) != 2
        or any(
            isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 4096
            for v in size
        )
    ):
        raise ValueError(
            f"render_size must be (width, height), integers in [8, 4096], got {size!r}"
        )
    return int(size[0]), int(size[1])
