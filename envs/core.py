"""Batched sub-hoppers: the physics, observations and events shared by the single and the vector
environment.

:class:`HopperCore` holds k sub-hoppers in one engine :class:`~cohesive_hopper.State` (leading
axis k) and advances all of them in ONE :meth:`Simulator.advance` call per environment step. The
single environment is a core of k = 1; the vector environment a core of k = num_envs. Because the
engine evolves every trial of a batch exactly as if it were alone, a sub-hopper's episode does not
depend on how many others share the batch.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cohesive_hopper import Backend, Params, State, make_simulator, resolve_backend
from cohesive_hopper.engine.events import clogged, settle_over
from cohesive_hopper.engine.packings import (
    POOL_ROOT,
    TEST_POOL_ROOT,
    PackingPool,
    concat,
    start_index,
)
from cohesive_hopper.model.checks import _shown, check_choice, check_int, check_real
from cohesive_hopper.model.cohesion import RHO, cohesion_force
from cohesive_hopper.model.params import _SECTIONS, g_from_tilt
from cohesive_hopper.render import build_scene, rasterize

from . import tasks

SETTLING, DISCHARGING, DONE = 0, 1, 2
OBS_TYPES = ("state", "rgb")
N_FIXED_OBS = 6
#: where episodes start: the training pool, the held-out pool, or a new packing per reset
START_SPLITS = ("train", "test", "fresh")
#: the root seed of each split's packing pool (packing i is trial_seed(root, i))
SPLIT_ROOTS = {"train": POOL_ROOT, "test": TEST_POOL_ROOT}
#: the keys ``reset(options=...)`` accepts
RESET_OPTIONS = ("start",)


def default_backend() -> str:
    """The backend ``"auto"`` resolves to: ``"numba"`` where numba imports, else ``"numpy"``."""
    return resolve_backend("auto")


#: settled packings kept per process (least recently used dropped first)
SETTLE_CACHE_SIZE = 256


@functools.lru_cache(maxsize=8)
def _simulator(params: Params, backend: str) -> Backend:
    """One simulator per (scene, backend) for settling (building one compiles nothing new)."""
    return make_simulator(params, backend)


@functools.lru_cache(maxsize=SETTLE_CACHE_SIZE)
def settled_packing(
    params: Params, backend: str, g_settle: float, settle_max_time: float, seed: int
) -> State:
    """The settled, opened packing of trial ``seed`` (one trial; cached, least recently used
    dropped first).

    A settled packing is a deterministic function of (scene, backend, settle gravity, time
    limit, seed), so a reset with a seed seen before costs nothing and returns the same packing.
    The trial is placed at random from its seed and settles with the exit closed under
    ``g_settle`` until every droplet above the exit moves slower than
    ``protocol.settle_speed * g_settle`` (checked every ``protocol.check_every`` steps, as in the
    engine's protocol) or for at most ``settle_max_time`` [time]; then the exit is opened.
    The returned State is shared: callers copy before changing it (``_concat`` does).
    """
    sim = _simulator(params, backend)
    pr = params.protocol
    st = sim.init([seed])
    st = st.replace(g=np.full(st.k, g_settle))
    while True:
        st = sim.advance(st, pr.check_every)
        v = sim.max_speed_in_hopper(st)
        if settle_over(v[0], st.g[0], pr.settle_speed, st.time[0], settle_max_time):
            return sim.open_exit(st, np.ones(1, bool))


@functools.lru_cache(maxsize=8)
def _pool(
    params: Params,
    backend: str,
    g: float,
    max_time: float,
    size: int,
    cache: str | None,
    root: int = POOL_ROOT,
) -> PackingPool:
    """One packing pool per scene and root in a process (shared by every env of that scene)."""
    return PackingPool(
        _simulator(params, backend), g, max_time, size=size, cache_dir=cache, root=root
    )


def check_cache_dir(path: str) -> None:
    """Make sure the folder ``path`` exists (creating it) and can be written, else a
    ValueError naming ``packing_cache``."""
    shown = repr(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"packing_cache must be a folder, but {shown} is a file")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValueError(
            f"packing_cache: cannot create the folder {shown} ({why}); pass another folder, "
            "or packing_cache=None to keep the packings in memory"
        ) from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ValueError(
            f"packing_cache: cannot write in the folder {shown} ({why}); pass another folder, "
            "or packing_cache=None to keep the packings in memory"
        ) from None


def core_arguments() -> tuple[str, ...]:
    """The keyword arguments of :class:`HopperCore` an environment passes on (all but
    ``num``, ``params`` and ``backend``), with the settings of every task
    (:data:`cohesive_hopper_envs.tasks.TASK_SETTINGS`)."""
    names = [
        n
        for n, p in inspect.signature(HopperCore.__init__).parameters.items()
        if n not in ("self", "num", "params", "backend") and p.kind is not p.VAR_KEYWORD
    ]
    return tuple(dict.fromkeys((*names, *tasks.TASK_SETTINGS)))


def check_env_kwargs(kwargs: Mapping[str, Any], own: Sequence[str]) -> None:
    """Refuse keyword arguments that neither the environment (``own``) nor the core takes,
    with one line: a scene parameter (a :class:`~cohesive_hopper.Params` field, short or
    dotted) is pointed to ``params=``, anything else gets the list of valid arguments.

    Raises:
        TypeError: for the first unknown argument.
    """
    valid = tuple(dict.fromkeys((*own, *core_arguments())))
    scene = Params.field_names()
    for key, value in kwargs.items():
        if key in valid:
            continue
        dotted = "." in key and key.split(".", 1)[0] in _SECTIONS
        if key in scene or dotted:
            shown = repr(value)
            if len(shown) > 40 or "\n" in shown:
                shown = "..."
            call = f"{key}={shown}" if key.isidentifier() else f"**{{{key!r}: {shown}}}"
            raise TypeError(
                f"{key} is a scene parameter: pass "
                f"params=cohesive_hopper_envs.default_params({call})"
            )
        raise TypeError(
            f"unknown argument {key!r}; valid arguments: {', '.join(sorted(valid))} "
            "(scene parameters go in params=cohesive_hopper_envs.default_params(...))"
        )


def _splice(big: State, idx: np.ndarray, small: State) -> State:
    """``big`` with its trials ``idx`` replaced by the trials of ``small`` (in order)."""
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(big):
        v = getattr(big, f.name)
        if isinstance(v, np.ndarray) and v.shape[:1] == (big.k,):
            a = v.copy()
            a[idx] = getattr(small, f.name)
            kw[f.name] = a
        elif f.default is not dataclasses.MISSING:
            kw[f.name] = f.default  # batch caches (the pair list) are rebuilt on demand
    return big.replace(**kw)


@dataclasses.dataclass(frozen=True)
class Events:
    """What happened in one environment step, per sub-hopper [k].

    Attributes:
        exit_times: per sub-hopper, the exit times of the step's discharged droplets, sorted
            [time, from the opening].
        avalanches: per sub-hopper, the avalanche that ended in the step (droplets out since
            the previous clog, or since the opening), as a tuple of zero or one size.
        clog_formed, clog_cleared: bool [k], the clog indicator switched on / off.
        emptied: bool [k], the last droplet left in the step.
    """

    exit_times: list[tuple[float, ...]]
    avalanches: list[tuple[int, ...]]
    clog_formed: np.ndarray
    clog_cleared: np.ndarray
    emptied: np.ndarray


@dataclasses.dataclass(frozen=True)
class CoreState:
    """A snapshot of m sub-hoppers of a :class:`HopperCore` (:meth:`HopperCore.get_state`):
    everything their future depends on, except the generators, which the environments add.

    Its arrays are copies, marked read-only, so later steps cannot alter it; restoring copies
    them again. It pickles.

    Attributes:
        engine: the engine :class:`~cohesive_hopper.State` of the m sub-hoppers (pos [m, n, 2],
            vel, exited, exit_time, time, ...), without the backend's pair list (rebuilt on
            the next step, which changes no result).
        arrays: the env's bookkeeping, each [m]: ``tilt`` (applied tilt [deg]), ``command``
            (last applied command, action units: what a sticky action repeats),
            ``last_exit`` (time of the last exit or the opening [time]), ``clogged`` (clog
            indicator), ``aval_start`` (droplets out when the running avalanche began),
            ``last_out`` (droplets out in the last step), ``start`` (the episode's start in its
            split, -1 for a fresh packing).
        scene: (params, backend) of the core the snapshot came from; only a core of the same
            scene and backend takes it.
    """

    engine: State
    arrays: dict[str, np.ndarray]
    scene: tuple[Params, str]

    @property
    def k(self) -> int:
        """Number of sub-hoppers held (m)."""
        return self.engine.k

    @property
    def tilt(self) -> np.ndarray:
        """Applied tilt [m] [deg]."""
        return self.arrays["tilt"]


class HopperCore:
    """k sub-hoppers stepped together, with the environment's action map, observation and events.

    Args:
        num: number of sub-hoppers k.
        params: the scene (:func:`cohesive_hopper_envs.scene.default_params`).
        backend: engine backend name (``make_simulator(params, backend)``).
        task: a name in :data:`cohesive_hopper_envs.tasks.TASKS` (``"discharge"``, ``"dose"``,
            ``"feed"``).
        step_time: simulated time per environment step [time]; rounded to whole engine steps.
        theta_min_deg, theta_max_deg: tilt range the action [-1, 1] maps onto [deg], in (0, 90].
        max_tilt_rate: largest tilt change per unit of simulated time [deg / time]; ``None``
            lets the tilt jump to the commanded angle.
        initial_tilt: tilt at the start of an episode, in action units [-1, 1].
        task settings: ``time_cost``, ``tilt_cost`` (``discharge``), ``dose_target`` (``dose``:
            droplets to deliver, in [1, N - 1], default N / 2), ``feed_rate`` (``feed``: droplets
            per step); ``None`` takes the task's default (:data:`cohesive_hopper_envs.tasks.TASKS`),
            and a setting of another task is refused. The settings of a task added to
            ``TASKS`` without a named argument here are passed as further keywords.
        clog_indicator_speed: the clog indicator is on when droplets remain and every droplet
            above the exit moves slower than ``clog_indicator_speed * g_s`` [-] (a stalled,
            static packing).
        settle_max_time: settling stops after this much simulated time even if the settle
            criterion is not met [time].
        n_bands, band_height: the near-exit description uses ``n_bands`` horizontal bands of
            height ``band_height`` [R] stacked above the exit.
        obs_type: ``"state"`` (float32 vector) or ``"rgb"`` (uint8 image of ``image_size``).
        image_size: (height, width) of image observations [pixels].
        color_by: droplet colouring of frames (``"speed"``, ``"cluster"``, ``"plain"``).
        packing_pool: episodes of the ``"train"`` split start from a pool of this many settled
            packings of the scene (:class:`cohesive_hopper.engine.packings.PackingPool`: made in
            blocks on first use, drawn by the episode's seed, mirrored for half of the seeds,
            so ``2 * packing_pool`` distinct starts); ``None`` settles a fresh random packing
            for every seed (the protocol's own start, about 1,500 engine steps per reset).
        packing_cache: folder that keeps the pools' packings across processes (vector-env
            workers, later runs); ``True`` is ``$COHESIVE_HOPPER_CACHE`` or
            ``~/.cache/cohesive_hopper``, ``None`` keeps them in memory only. When a pool is
            used, the folder is created and checked for writing here (ValueError otherwise).
        start_split: where episodes start. ``"train"``: the training pool (``packing_pool``
            packings, root :data:`cohesive_hopper.engine.packings.POOL_ROOT`). ``"test"``: a
            held-out pool of ``test_pool`` other packings (root
            :data:`~cohesive_hopper.engine.packings.TEST_POOL_ROOT`), which no seed of the train
            split reaches. ``"fresh"``: a new packing placed and settled from each episode's trial
            seed, never from a pool (as ``packing_pool=None``).
        test_pool: packings in the test split's pool, >= 1; ``None`` is ``packing_pool``.
        sticky_actions: probability in [0, 1) that a sub-hopper repeats its previous applied
            command instead of the new one, drawn each step (as ALE v5's
            ``repeat_action_probability``, 0.25 there); 0 draws nothing.
        tilt_noise: standard deviation of Gaussian noise added to the applied tilt each step
            [deg], after the rate limit, the tilt then clipped to [theta_min_deg,
            theta_max_deg]; 0 draws nothing. The noisy tilt is the applied tilt (observed, and
            the start of the next step's rate limit).
    """

    def __init__(
        self,
        num: int,
        params: Params,
        backend: str,
        task: str = "discharge",
        step_time: float = 25.0,
        theta_min_deg: float = 5.0,
        theta_max_deg: float = 90.0,
        max_tilt_rate: float | None = None,
        initial_tilt: float = 0.0,
        dose_target: int | None = None,
        time_cost: float | None = None,
        tilt_cost: float | None = None,
        feed_rate: float | None = None,
        clog_indicator_speed: float = 0.05,
        settle_max_time: float = 20_000.0,
        n_bands: int = 3,
        band_height: float = 2.0,
        obs_type: str = "state",
        image_size: tuple[int, int] = (72, 96),
        color_by: str = "speed",
        packing_pool: int | None = 512,
        packing_cache: str | os.PathLike | bool | None = True,
        start_split: str = "train",
        test_pool: int | None = None,
        sticky_actions: float = 0.0,
        tilt_noise: float = 0.0,
        **task_settings: Any,
    ) -> None:
        # every argument as given (for the provenance of stored runs: :meth:`arguments`)
        self._given = {
            k: v for k, v in locals().items() if k not in ("self", "params", "task_settings")
        }
        # the settings of tasks defined after these named ones (tasks.TASKS) come as keywords
        check_env_kwargs(task_settings, ())
        self._given.update(task_settings)
        self.num = check_int("num_envs", num, 1, 100_000)
        if not isinstance(params, Params):
            raise ValueError(f"params must be a cohesive_hopper.Params, got {type(params)!r}")
        self.task_spec = tasks.get(task)
        check_choice("obs_type", obs_type, OBS_TYPES)
        check_choice("color_by", color_by, ("speed", "cluster", "plain"))
        self.params = params
        self.task = task
        self.obs_type = obs_type
        self.color_by = color_by
        self.theta_min = check_real("theta_min_deg", theta_min_deg, 0.0, 90.0, lo_open=True)
        self.theta_max = check_real("theta_max_deg", theta_max_deg, 0.0, 90.0, lo_open=True)
        if not self.theta_max > self.theta_min:
            raise ValueError(
                f"theta_max_deg must exceed theta_min_deg = {self.theta_min}, got {theta_max_deg!r}"
            )
        dt = params.dt
        st = check_real("step_time", step_time, dt, 1e6)
        self.n_sub = max(1, int(round(st / dt)))
        self.step_time = self.n_sub * dt
        self.max_tilt_rate = (
            None
            if max_tilt_rate is None
            else check_real("max_tilt_rate", max_tilt_rate, 0.0, 1e6, lo_open=True)
        )
        self.initial_tilt = check_real("initial_tilt", initial_tilt, -1.0, 1.0)
        n = params.droplets.n
        if n < 2:
            raise ValueError(f"the scene needs n >= 2 droplets, got {n}")
        given = {"dose_target": dose_target, "time_cost": time_cost, "tilt_cost": tilt_cost}
        given["feed_rate"] = feed_rate
        given.update(task_settings)
        self.task_settings = self.task_spec.settings(given, n)
        self.clog_indicator_speed = check_real(
            "clog_indicator_speed", clog_indicator_speed, 0.0, 1.0, lo_open=True
        )
        self.settle_max_time = check_real(
            "settle_max_time", settle_max_time, 0.0, 1e9, lo_open=True
        )
        self.n_bands = check_int("n_bands", n_bands, 1, 32)
        self.band_height = check_real("band_height", band_height, 0.1, 100.0)
        if (
            not isinstance(image_size, (tuple, list))
            or len(image_size) != 2
            or any(
                isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 1024
                for v in image_size
            )
        ):
            raise ValueError(
                f"image_size must be (height, width), integers in [8, 1024], got {image_size!r}"
            )
        self.image_size = (int(image_size[0]), int(image_size[1]))

        self.packing_pool = (
            None if packing_pool is None else check_int("packing_pool", packing_pool, 1, 10**6)
        )
        if packing_cache is True:
            packing_cache = os.environ.get("COHESIVE_HOPPER_CACHE") or os.path.join(
                os.path.expanduser("~"), ".cache", "cohesive_hopper"
            )
        elif packing_cache is False:
            packing_cache = None
        elif packing_cache is not None and not isinstance(packing_cache, (str, os.PathLike)):
            raise TypeError(f"packing_cache must be a folder, True or None, got {packing_cache!r}")
        self.packing_cache = None if packing_cache is None else os.fspath(packing_cache)
        self.start_split = check_choice("start_split", start_split, START_SPLITS)
        self.test_pool = None if test_pool is None else check_int("test_pool", test_pool, 1, 10**6)
        if start_split == "train":
            size = self.packing_pool
        elif start_split == "fresh":
            size = None
        else:
            size = self.packing_pool if self.test_pool is None else self.test_pool
            if size is None:
                raise ValueError(
                    "test_pool: start_split='test' draws from a pool, and packing_pool is None; "
                    "pass test_pool=<number of packings>"
                )
        #: packings in the pool of the split (None: fresh packings), and the pool's root seed
        self.pool_size: int | None = size
        self.pool_root: int | None = None if size is None else SPLIT_ROOTS[start_split]
        if size is not None and self.packing_cache is not None:
            check_cache_dir(self.packing_cache)
        self.sticky_actions = check_real("sticky_actions", sticky_actions, 0.0, 1.0, hi_open=True)
        self.tilt_noise = check_real("tilt_noise", tilt_noise, 0.0, 90.0)
        #: the generators of the sticky and noise draws, one per sub-hopper (set by the env)
        self.rngs: Sequence[np.random.Generator | None] = ()
        self.backend = backend
        self.sim = make_simulator(params, backend)
        self.g_max = params.gravity.g_max
        self.g_settle = g_from_tilt(self.theta_max, self.g_max)
        # F_c does not depend on g_s; delta(g_s) = sqrt(F_c / (rho g_s pi R)) follows per step
        self.f_c = cohesion_force(params.interactions, params.droplets.radius)
        al = math.radians(params.hopper.wall_angle_deg)
        self._cot = 1.0 / math.tan(al)
        # band b spans edges[b] <= y < edges[b + 1]; its area within the hopper
        self._band_edges = np.arange(self.n_bands + 1) * self.band_height
        lo, hi = self._band_edges[:-1], self._band_edges[1:]
        self._band_area = params.opening * (hi - lo) + self._cot * (hi**2 - lo**2)
        self.time_ref = 20.0 * self.step_time
        # the range of each observation entry (see state_obs and the observation space)
        self.obs_low = np.array(
            [-1, 0, 0, 0, 0, -1] + [0] * self.n_bands + [-1] * self.n_bands, float
        )
        self.obs_high = np.ones(N_FIXED_OBS + 2 * self.n_bands)

        k = self.num
        self.state: State | None = None
        self.tilt = np.full(k, self.action_to_tilt(self.initial_tilt))
        self.last_exit = np.zeros(k)
        self.clogged = np.zeros(k, bool)
        self.aval_start = np.zeros(k, np.int64)
        self.last_out = np.zeros(k, np.int64)
        self.steps = np.zeros(k, np.int64)  # steps of each sub-hopper's episode
        self.command = np.full(k, self.initial_tilt)  # the last applied command (sticky)
        self.start = np.full(k, -1, np.int64)  # the start of the episode in its split

    def arguments(self) -> dict[str, Any]:
        """The core's arguments as given (JSON-ready: paths as strings), the scene aside."""
        out = {}
        for k, v in self._given.items():
            if isinstance(v, os.PathLike):
                v = os.fspath(v)
            elif isinstance(v, tuple):
                v = list(v)
            out[k] = v
        return out

    # -- action map -------------------------------------------------------------------------
    def action_to_tilt(self, a: np.ndarray | float) -> np.ndarray:
        """theta = theta_min + (a + 1) / 2 (theta_max - theta_min) [deg] for a in [-1, 1]."""
        return self.theta_min + 0.5 * (np.asarray(a, float) + 1.0) * (
            self.theta_max - self.theta_min
        )

    def tilt_to_action(self, theta: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`action_to_tilt`."""
        return (
            2.0 * (np.asarray(theta, float) - self.theta_min) / (self.theta_max - self.theta_min)
            - 1.0
        )

    def g_of(self, theta: np.ndarray) -> np.ndarray:
        """g_s = g_max sin(theta) [k] (:func:`cohesive_hopper.model.params.g_from_tilt`)."""
        return g_from_tilt(np.asarray(theta, float), self.g_max)

    # -- reset ----------------------------------------------------------------------------
    def pool(self) -> PackingPool | None:
        """The packing pool of the split (shared per process), ``None`` for fresh packings."""
        if self.pool_size is None:
            return None
        return _pool(
            self.params,
            self.backend,
            self.g_settle,
            self.settle_max_time,
            self.pool_size,
            self.packing_cache,
            self.pool_root,
        )

    @property
    def n_starts(self) -> int | None:
        """Distinct starts of the split: ``2 * pool size`` (``None`` for fresh packings)."""
        return None if self.pool_size is None else 2 * self.pool_size

    def start_indices(
        self, seeds: Sequence[int], starts: Sequence[int | None] | None = None
    ) -> np.ndarray:
        """The start of each trial seed in the split [len(seeds)] int64: ``starts[t]`` where
        given, else the seed's own (:func:`cohesive_hopper.engine.packings.start_index`); -1 for
        fresh packings."""
        if self.pool_size is None:
            return np.full(len(seeds), -1, np.int64)
        size = self.pool_size
        given = [None] * len(seeds) if starts is None else list(starts)
        return np.array(
            [start_index(s, size) if j is None else j for s, j in zip(seeds, given, strict=True)],
            np.int64,
        )

    def settle(self, seeds: Sequence[int], starts: Sequence[int] | None = None) -> State:
        """Settled, opened packings of the trials ``seeds`` as one batch: drawn from the
        split's packing pool (start ``starts[t]``, or the seed's own), or for fresh packings
        settled from each seed's own random placement (:func:`settled_packing`; each is
        cached per seed)."""
        pool = self.pool()
        if pool is not None:
            return pool.starts(self.start_indices(seeds, starts).tolist(), seeds)
        return concat(
            [
                settled_packing(
                    self.params, self.backend, self.g_settle, self.settle_max_time, int(s)
                )
                for s in seeds
            ]
        )

    def reset_starts(self, options: Any, k: int) -> list[int | None] | None:
        """The starts asked for by ``reset(options=...)`` for ``k`` sub-hoppers, validated.

        ``options`` is ``None`` or a dict whose only key is ``"start"``: an int j (every
        sub-hopper starts from j), a sequence of ``k`` ints (one each), or ``None`` (the seeds'
        own starts). Start j of a pool is packing ``j // 2``, mirrored if j is odd.

        Returns:
            ``None`` (the seeds' own starts) or one start per sub-hopper.

        Raises:
            TypeError: options not a dict. ValueError: an unknown key, a start out of
            [0, 2 * pool size), or a start asked of fresh packings.
        """
        if options is None:
            return None
        if not isinstance(options, Mapping):
            raise TypeError(
                f"options must be a dict or None, got {_shown(options)}; "
                f"valid keys: {', '.join(RESET_OPTIONS)}"
            )
        for key in options:
            if key not in RESET_OPTIONS:
                raise ValueError(
                    f"unknown reset option {_shown(key)} in options; "
                    f"valid keys: {', '.join(RESET_OPTIONS)}"
                )
        j = options.get("start")
        if j is None:
            return None
        if self.n_starts is None:
            why = (
                "start_split='fresh'"
                if self.start_split == "fresh"
                else f"start_split={self.start_split!r} with packing_pool=None"
            )
            raise ValueError(
                f"options['start'] picks a start of a packing pool, and {why} settles a fresh "
                "packing per reset (no starts to pick)"
            )
        if isinstance(j, (list, tuple, np.ndarray)):
            js = list(np.asarray(j, object).reshape(-1)) if isinstance(j, np.ndarray) else list(j)
            if len(js) != k:
                what = "one int" if k == 1 else f"one int or {k} ints (one per sub-hopper)"
                raise ValueError(f"options['start'] must be {what}, got {len(js)} of them")
        else:
            js = [j] * k
        n = self.n_starts
        out: list[int | None] = []
        for v in js:
            if v is None:
                out.append(None)
                continue
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
            if not ok or not 0 <= int(v) < n:
                raise ValueError(
                    f"options['start'] must be an integer in [0, {n - 1}] (the {n} starts of "
                    f"the {self.start_split} split: packing j // 2, mirrored if j is odd), "
                    f"got {_shown(v)}"
                )
            out.append(int(v))
        return out

    def reset(
        self,
        idx: Sequence[int],
        seeds: Sequence[int],
        starts: Sequence[int | None] | None = None,
    ) -> np.ndarray:
        """Start new episodes in the sub-hoppers ``idx`` from the trial seeds ``seeds``
        (from the starts ``starts`` of the split where given, see :meth:`settle`).

        Returns:
            the start of each in the split [len(idx)] int64 (-1 for fresh packings).
        """
        idx = np.asarray(idx, np.int64)
        js = self.start_indices(seeds, starts)
        fresh = self.settle(seeds, js if self.pool_size is not None else None)
        if self.state is None:
            if not np.array_equal(np.sort(idx), np.arange(self.num)):
                raise ValueError("the first reset must start every sub-hopper")
            order = np.argsort(idx)
            self.state = fresh.select(order) if self.num > 1 else fresh
            # keep the pair list-free batch; the engine rebuilds it on the next advance
        else:
            self.state = _splice(self.state, idx, fresh)
        theta0 = self.action_to_tilt(self.initial_tilt)
        self.tilt[idx] = theta0
        self.state = self.state.replace(
            g=np.where(np.isin(np.arange(self.num), idx), self.g_of(self.tilt), self.state.g)
        )
        self.last_exit[idx] = self.state.settle_time[idx]
        self.clogged[idx] = False
        self.aval_start[idx] = 0
        self.last_out[idx] = 0
        self.steps[idx] = 0
        self.command[idx] = self.initial_tilt
        self.start[idx] = js
        return js

    # -- step -----------------------------------------------------------------------------
    def step(
        self, actions: np.ndarray, active: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, Events]:
        """Advance the ``active`` sub-hoppers by one environment step in one engine call.

        Everything after the engine call is whole-batch array work: events, rewards and
        terminations of all k sub-hoppers at once.

        Args:
            actions: commanded tilts in action units [k] (validated by the caller).
            active: bool [k]; inactive sub-hoppers are frozen (phase DONE for the engine).

        Returns:
            (rewards [k] float64, terminated [k] bool, events of the step); entries of inactive
            sub-hoppers are 0, False and no events.
        """
        st = self.state
        assert st is not None
        k = self.num
        if self.sticky_actions:
            actions = self._sticky(actions, active)
        target = self.action_to_tilt(actions)
        if self.max_tilt_rate is not None:
            dmax = self.max_tilt_rate * self.step_time
            target = self.tilt + np.clip(target - self.tilt, -dmax, dmax)
        if self.tilt_noise:
            target = self._noisy(target, active)
        self.tilt = np.where(active, target, self.tilt)
        g = self.g_of(self.tilt)
        n_before = st.n_exited
        prev_exited = st.exited
        st = st.replace(g=g, phase=np.where(active, DISCHARGING, DONE).astype(np.int8))
        st = self.sim.advance(st, self.n_sub)
        self.state = st
        n_after = st.n_exited
        vmax = self.sim.max_speed_in_hopper(st)
        n = st.n
        clog_now = active & (n_after < n) & clogged(vmax, g, self.clog_indicator_speed)

        # exits of the step, sorted, as times from the opening
        new = st.exited & ~prev_exited
        counts = new.sum(axis=1)
        times = np.sort(np.where(new, st.exit_time, np.inf), axis=1)
        got = counts > 0
        exit_times: list[tuple[float, ...]] = [()] * k
        if got.any():
            rows = np.flatnonzero(got)
            self.last_exit[rows] = times[rows, counts[rows] - 1]
            for e in rows.tolist():
                exit_times[e] = tuple((times[e, : counts[e]] - st.settle_time[e]).tolist())

        # clog indicator transitions and avalanches (droplets out between two clogs)
        was = self.clogged
        formed = clog_now & ~was
        cleared = active & was & ~clog_now
        emptied = active & (n_after >= n) & (n_before < n)
        size = np.where(formed, n_after, n) - self.aval_start
        ended = formed | (emptied & ~was)
        avalanches = [(int(size[e]),) if ended[e] else () for e in range(k)]
        self.aval_start = np.where(formed, n_after, self.aval_start)
        self.clogged = np.where(active, clog_now, was)
        self.last_out = np.where(active, n_after - n_before, self.last_out)

        self.steps = np.where(active, self.steps + 1, self.steps)
        outcome = tasks.StepOutcome(n_before, n_after, n, g / self.g_max, clog_now, self.steps)
        rewards = np.where(active, self.task_spec.reward(outcome, self.task_settings), 0.0)
        terms = active & self.task_spec.done(outcome, self.task_settings)
        events = Events(
            exit_times=exit_times,
            avalanches=avalanches,
            clog_formed=formed,
            clog_cleared=cleared,
            emptied=emptied,
        )
        return rewards, terms, events

    def _generators(self, active: np.ndarray) -> list[tuple[int, np.random.Generator]]:
        """(sub-hopper, generator) of the active sub-hoppers, in order."""
        rngs = self.rngs
        if len(rngs) != self.num or any(rngs[e] is None for e in np.flatnonzero(active)):
            raise RuntimeError("sticky_actions and tilt_noise need the env's generators")
        return [(int(e), rngs[e]) for e in np.flatnonzero(active)]  # type: ignore[misc]

    def _sticky(self, actions: np.ndarray, active: np.ndarray) -> np.ndarray:
        """The commands applied this step [k]: each active sub-hopper draws u ~ U[0, 1) from
        its generator and keeps its previous applied command if u < sticky_actions."""
        applied = np.array(actions, np.float64, copy=True)
        for e, rng in self._generators(active):
            if rng.random() < self.sticky_actions:
                applied[e] = self.command[e]
        self.command = np.where(active, applied, self.command)
        return applied

    def _noisy(self, tilt: np.ndarray, active: np.ndarray) -> np.ndarray:
        """``tilt`` [k] plus tilt_noise * z, z ~ N(0, 1) drawn by each active sub-hopper's
        generator (after its sticky draw), clipped to the tilt range [deg]."""
        z = np.zeros(self.num)
        for e, rng in self._generators(active):
            z[e] = rng.standard_normal()
        return np.clip(tilt + self.tilt_noise * z, self.theta_min, self.theta_max)

    # -- state ------------------------------------------------------------------------------
    #: the per-sub-hopper arrays [k] a step reads besides the engine state (see CoreState)
    BOOKKEEPING = (
        "tilt",
        "command",
        "last_exit",
        "clogged",
        "aval_start",
        "last_out",
        "start",
        "steps",
    )

    def get_state(self, idx: Sequence[int]) -> CoreState:
        """A snapshot of the sub-hoppers ``idx`` (copied; read-only arrays), see
        :class:`CoreState`."""
        st = self.state
        if st is None:
            raise RuntimeError("call reset() before get_state()")
        idx = np.asarray(idx, np.int64)
        eng = st.select(idx)  # fancy indexing: every array is a copy; no pair list
        for f in dataclasses.fields(eng):
            v = getattr(eng, f.name)
            if isinstance(v, np.ndarray):
                v.flags.writeable = False
        arrays = {}
        for name in self.BOOKKEEPING:
            a = getattr(self, name)[idx]
            a.flags.writeable = False
            arrays[name] = a
        return CoreState(engine=eng, arrays=arrays, scene=(self.params, self.backend))

    def set_state(self, state: CoreState, idx: Sequence[int]) -> None:
        """Write the snapshot ``state`` into the sub-hoppers ``idx``: its sub-hoppers one to
        one (``state.k == len(idx)``), or its single sub-hopper into every one of ``idx``.
        Before the first reset, ``idx`` must cover every sub-hopper.

        Raises:
            TypeError: not a CoreState. ValueError: another scene or backend, or sizes that do
            not fit.
        """
        if not isinstance(state, CoreState):
            raise TypeError(f"state must be a CoreState, got {type(state).__name__}")
        if state.scene != (self.params, self.backend):
            raise ValueError(
                "state: the snapshot is of another scene or backend "
                f"(backend {state.scene[1]!r}, this env's {self.backend!r})"
            )
        idx = np.asarray(idx, np.int64).reshape(-1)
        bad = idx.size == 0 or len(np.unique(idx)) != idx.size
        if bad or idx.min() < 0 or idx.max() >= self.num:
            raise ValueError(
                f"indices must be distinct sub-hoppers in [0, {self.num - 1}], got {idx.tolist()}"
            )
        m = state.k
        if m == idx.size:
            take = np.arange(m)
        elif m == 1:
            take = np.zeros(idx.size, np.int64)
        else:
            raise ValueError(
                f"state holds {m} sub-hoppers: set it into {m} indices, or take one sub-hopper's "
                f"state to set it into many; got {idx.size} indices"
            )
        small = state.engine.select(take)  # copies: the snapshot stays untouched
        if self.state is None:
            if not np.array_equal(np.sort(idx), np.arange(self.num)):
                raise ValueError(
                    "indices: before the first reset, set_state must set every sub-hopper"
                )
            self.state = small.select(np.argsort(idx))
        else:
            self.state = _splice(self.state, idx, small)
        for name in self.BOOKKEEPING:
            getattr(self, name)[idx] = state.arrays[name][take]

    # -- observation and info ---------------------------------------------------------------
    def targets(self) -> np.ndarray:
        """The droplets each sub-hopper's task asks for by now [k] (N for ``discharge``, the
        dose for ``dose``, the schedule min(feed_rate steps, N) for ``feed``)."""
        return self.task_spec.target(self.task_settings, self.params.droplets.n, self.steps)

    def state_obs(self) -> np.ndarray:
        """Float32 observations [k, 6 + 2 n_bands] (see the environment's docstring)."""
        st = self.state
        assert st is not None
        k, n, nb = self.num, st.n, self.n_bands
        n_ex = st.n_exited
        obs = np.empty((k, N_FIXED_OBS + 2 * nb), np.float64)
        obs[:, 0] = self.tilt_to_action(self.tilt)
        obs[:, 1] = 1.0 - n_ex / n
        obs[:, 2] = self.last_out / n
        obs[:, 3] = (st.time - self.last_exit) / self.time_ref
        obs[:, 4] = self.clogged
        obs[:, 5] = (self.targets() - n_ex) / n
        # band b holds the living droplets with edges[b] <= y < edges[b + 1]
        cnt, area, vy = self.sim.band_profile(st, self._band_edges)
        obs[:, N_FIXED_OBS : N_FIXED_OBS + nb] = area / self._band_area
        obs[:, N_FIXED_OBS + nb :] = -vy / np.maximum(cnt, 1) / self.g_max
        # every entry onto its range (the observation space's bounds), in one pass
        np.minimum(np.maximum(obs, self.obs_low, out=obs), self.obs_high, out=obs)
        return obs.astype(np.float32)

    def image_obs(self) -> np.ndarray:
        """uint8 images [k, H, W, 3] of every sub-hopper (no text overlay)."""
        h, w = self.image_size
        return np.stack([rasterize(self.scene(e, overlay=False), w, h) for e in range(self.num)])

    def observe(self) -> np.ndarray:
        """Observations of every sub-hopper (fresh arrays)."""
        return self.state_obs() if self.obs_type == "state" else self.image_obs()

    def physics_arrays(self) -> dict[str, np.ndarray]:
        """Physical quantities of every sub-hopper [k]: g_s, tilt, delta (in R and d), w/delta,
        time since the opening, droplets discharged, clog indicator."""
        st = self.state
        assert st is not None
        g = st.g.astype(float)
        r = self.params.droplets.radius
        delta = np.sqrt(self.f_c / (RHO * g * math.pi * r)) if self.f_c > 0 else np.zeros(self.num)
        delta_d = delta / (2.0 * r)
        with np.errstate(divide="ignore"):
            wd = np.where(delta_d > 0, self.params.hopper.w_over_d / delta_d, math.inf)
        return {
            "g_s": g,
            "tilt_deg": self.tilt.astype(float),
            "delta": delta,
            "delta_over_d": delta_d,
            "w_over_delta": wd,
            "time": st.time - st.settle_time,
            "n_discharged": st.exited.sum(axis=1).astype(np.int64),
            "clogged": self.clogged.astype(np.bool_),
        }

    def physics_info(self, e: int) -> dict[str, Any]:
        """:meth:`physics_arrays` of sub-hopper ``e`` as Python scalars."""
        return {key: v[e].item() for key, v in self.physics_arrays().items()}

    def batch_info(self, events: Events | None = None) -> dict[str, Any]:
        """The info of every sub-hopper, batched as Gymnasium's vector envs batch infos
        (``VectorEnv._add_info``): per key an array [k] and a mask ``"_key"``; the
        variable-length ``exit_times`` [time, from the opening] and ``avalanches`` [droplets]
        as object arrays of tuples. ``events`` (of :meth:`step`) default to none."""
        k = self.num
        arrays: dict[str, np.ndarray] = self.physics_arrays()
        no = np.zeros(k, np.bool_)
        arrays["discharged"] = self.last_out.astype(np.int64)
        ex = np.empty(k, object)
        av = np.empty(k, object)
        ex[:] = [()] * k if events is None else events.exit_times
        av[:] = [()] * k if events is None else events.avalanches
        arrays["exit_times"] = ex
        arrays["avalanches"] = av
        for key in ("clog_formed", "clog_cleared", "emptied"):
            arrays[key] = no.copy() if events is None else getattr(events, key).astype(np.bool_)
        out: dict[str, Any] = {}
        every = np.ones(k, np.bool_)
        for key, v in arrays.items():
            out[key], out[f"_{key}"] = v, every.copy()
        return out

    def info(self, e: int, events: Events | None = None) -> dict[str, Any]:
        """The info dict of sub-hopper ``e`` (events of the step and physical quantities).

        Every value has the same type at every step, so vector wrappers batch it: scalars
        (Python int, float, bool) become arrays [k]; the variable-length event lists
        ``exit_times`` [time, from the opening] and ``avalanches`` [droplets] are tuples, which
        Gymnasium's ``VectorEnv._add_info`` stores as objects (an ndarray whose length changed
        between steps would not batch).
        """
        d = self.physics_info(e)
        d["discharged"] = int(self.last_out[e])
        d["exit_times"] = () if events is None else events.exit_times[e]
        d["avalanches"] = () if events is None else events.avalanches[e]
        for key in ("clog_formed", "clog_cleared", "emptied"):
            d[key] = False if events is None else bool(getattr(events, key)[e])
        return d

    # -- rendering --------------------------------------------------------------------------
    def scene(
        self, e: int, overlay: bool = True, extra: Sequence[str] = (), gauge: bool = True
    ) -> Any:
        """The renderer's scene of sub-hopper ``e``, with an overlay of tilt, g_s and counts,
        and (``gauge``) the tilt gauge: a side view of the chamber at the applied tilt, drawn
        in the lower left corner (:func:`cohesive_hopper.render.scene.tilt_gauge`), so that
        image observations carry the tilt."""
        st = self.state
        assert st is not None
        lines = None
        if overlay:
            pi = self.physics_info(e)
            lines = [
                f"t = {pi['time']:.0f}  task = {self.task}",
                f"tilt = {pi['tilt_deg']:.1f} deg  g_s = {pi['g_s']:.4f}",
                f"out = {pi['n_discharged']}/{st.n}  target = {self.targets()[e]:.4g}",
                f"w/delta = {pi['w_over_delta']:.2f}" + ("  CLOG" if pi["clogged"] else ""),
                *extra,
            ]
        else:
            lines = []
        return build_scene(
            self.sim,
            st,
            trial=e,
            color_by=self.color_by,
            overlay_lines=lines,
            gauge_tilt=float(self.tilt[e]) if gauge else None,
        )
