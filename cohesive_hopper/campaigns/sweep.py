"""Parameter sweeps on any :class:`concurrent.futures.Executor`, written to a result store.

A sweep is a grid (parameter name -> list of values, names as accepted by
:meth:`Params.updated`) times ``trials`` trials per grid point. The seed of trial ``i`` of a point
is derived from the root seed and the trial's key (:func:`sweep_seed`: the point's canonical key and
``i``, through :class:`numpy.random.SeedSequence`), so each trial is reproducible on its own and a
sweep gives the same stored table whatever the executor, the order of the tasks or the batching.

Trials of one point are grouped into tasks of ``batch_size`` (a task shares one :class:`Params`
and is integrated as one batch by :func:`~cohesive_hopper.engine.runner.run_trials`), which keeps
the per-task overhead small. Each task's trials are written to the :class:`~.store.ResultStore` in
one transaction as soon as it finishes; re-running a sweep skips the stored trials.

How a sweep runs (backend, executor, root seed, batch size, workers, progress, store) is a
:class:`~cohesive_hopper.campaigns.run_config.RunConfig`. Executors:

* default: a local :class:`~concurrent.futures.ProcessPoolExecutor` on all cores;
* a Dask cluster: ``RunConfig(executor=distributed.Client(address).get_executor())`` (or
  ``RunConfig(scheduler=ADDRESS)``, ``--scheduler ADDRESS`` on the command line); install with
  ``pip install cohesive-hopper[sweep]``;
* on an HPC cluster with SLURM: start workers with dask-jobqueue,
  ``cluster = SLURMCluster(cores=..., memory=..., walltime=...); cluster.scale(jobs=...)``, then
  pass ``Client(cluster).get_executor()`` (see ``docs/sweeps.md``).
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import socket
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..engine.backends import make_simulator
from ..engine.protocol import check_runnable
from ..engine.runner import run_trials, trial_seed
from ..engine.state import TrialResult
from ..model.checks import InvalidTypeError, check_int, check_path, check_real
from ..model.params import Params
from .run_config import FIELDS, RunConfig, as_run_config, check_scheduler
from .store import CLAIM_LEASE, ResultStore, canonical_params_json, point_key


def _key_words(key: str) -> tuple[int, ...]:
    """The 128-bit hex point key as four 32-bit words (a SeedSequence spawn key)."""
    return tuple(int(key[i : i + 8], 16) for i in range(0, 32, 8))


def sweep_seed(root_seed: int, key: str, trial: int) -> int:
    """Seed of trial ``trial`` of the point with key ``key`` (see :func:`point_key`).

    ``trial_seed(root_seed, *words(key), trial)``: a SeedSequence with entropy ``root_seed`` and
    the spawn key (four 32-bit words of the point key, trial index). It depends on nothing else,
    so it is the same whatever runs the trial, in whatever order or batch.
    """
    check_int("trial", trial, 0, None)
    return trial_seed(root_seed, *_key_words(key), trial)


class SweepError(RuntimeError):
    """Some tasks of a sweep failed (e.g. a numerical instability); the others were stored."""


@dataclass(frozen=True)
class Point:
    """One grid point: swept values, full parameters and key."""

    values: dict[str, Any]
    params: Params
    key: str


@dataclass(frozen=True)
class Task:
    """A batch of trials of one point, run by one executor call (picklable)."""

    key: str
    values: dict[str, Any]
    params_json: str
    backend: str
    trials: tuple[int, ...]
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class SweepSummary:
    """What a call to :func:`run_sweep` did.

    Attributes:
        store: path of the result store.
        points: grid points.
        trials: trials the grid asks for (points x trials).
        skipped: trials found already stored.
        ran: trials run and stored by this call.
        clogged: clogged trials among those run.
        wall_time: seconds.
        timeouts: trials among those run that reached ``max_time`` (neither emptied nor
            clogged); they are stored, and reports count them beside P_c.
        by_others: trials stored by concurrent sweeps on the same store during this call.
    """

    store: str
    points: int
    trials: int
    skipped: int
    ran: int
    clogged: int
    wall_time: float
    timeouts: int = 0
    by_others: int = 0


Grid = Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]]


def expand_grid(base: Params, grid: Grid) -> list[Point]:
    """All points of ``grid``, validated.

    Args:
        base: parameters every point starts from.
        grid: a dict of parameter name -> list of values (the points are the product, in the
            order of the names), or an explicit list of points (dicts of name -> value).

    Raises:
        ValueError: empty grid, a name with no values, an unknown name or an invalid value
            (the message names it).
    """
    if isinstance(grid, Sequence) and not isinstance(grid, (str, bytes)):
        if len(grid) == 0:
            raise ValueError("grid must hold at least one point")
        return _points(base, [dict(v) for v in grid])
    if not isinstance(grid, Mapping) or len(grid) == 0:
        raise ValueError("grid must be a non-empty dict of parameter name -> list of values")
    names = list(grid)
    lists = []
    for name in names:
        vals = grid[name]
        if isinstance(vals, (str, bytes)) or not isinstance(vals, Iterable):
            raise ValueError(f"grid[{name!r}] must be a list of values, got {vals!r}")
        vals = list(vals)
        if not vals:
            raise ValueError(f"grid[{name!r}] is empty: give at least one value")
        lists.append(vals)
    return _points(base, [dict(zip(names, c, strict=True)) for c in itertools.product(*lists)])


def _points(base: Params, combos: list[dict[str, Any]]) -> list[Point]:
    points: list[Point] = []
    seen: set[str] = set()
    for values in combos:
        if not values:
            raise ValueError("a grid point must set at least one parameter")
        try:
            params = base.updated(values)
        except (TypeError, ValueError) as e:
            raise ValueError(f"grid point {values}: {e}") from None
        key = point_key(params)
        if key in seen:  # e.g. the same value listed twice
            continue
        seen.add(key)
        points.append(Point(values=values, params=params, key=key))
    return points


def make_tasks(
    points: Sequence[Point],
    trials: int,
    root_seed: int,
    backend: str,
    batch_size: int,
    skip: Callable[[Point], set[int]] | None = None,
) -> list[Task]:
    """Split the missing trials of every point into tasks of at most ``batch_size``.

    Tasks are interleaved across points (first batch of every point, then the second...), so a
    sweep stopped early has statistics on every point rather than all trials of a few.
    """
    per_point: list[list[Task]] = []
    for pt in points:
        have = skip(pt) if skip is not None else set()
        todo = [i for i in range(trials) if i not in have]
        pj = canonical_params_json(pt.params)
        tasks: list[Task] = []
        per_point.append(tasks)
        for s in range(0, len(todo), batch_size):
            idx = tuple(todo[s : s + batch_size])
            tasks.append(
                Task(
                    key=pt.key,
                    values=pt.values,
                    params_json=pj,
                    backend=backend,
                    trials=idx,
                    seeds=tuple(sweep_seed(root_seed, pt.key, i) for i in idx),
                )
            )
    rounds = itertools.zip_longest(*per_point)
    return [t for r in rounds for t in r if t is not None]


def run_task(task: Task) -> list[tuple[int, dict[str, Any]]]:
    """Run one task (in a worker): its trials as one batch. Returns (index, result dict)."""
    import json

    params = Params.from_dict(json.loads(task.params_json))
    res = run_trials(params, list(task.seeds), batch_size=len(task.seeds), backend=task.backend)
    return [(i, r.to_dict()) for i, r in zip(task.trials, res, strict=True)]


def dask_executor(address: str, timeout: float = 10.0) -> Executor:
    """A :class:`concurrent.futures.Executor` on the Dask scheduler at ``address``.

    Args:
        address: the scheduler, e.g. ``"tcp://host:8786"``.
        timeout: seconds to wait for the connection [s].

    Raises:
        ImportError: dask.distributed is not installed (hint: the ``sweep`` extra).
        ValueError: no scheduler answers at ``address`` within ``timeout`` (one line).
    """
    check_scheduler("scheduler", address)
    try:
        from distributed import Client
    except ImportError as e:  # pragma: no cover - optional dependency
        raise ImportError(
            "the Dask executor needs dask.distributed: pip install cohesive-hopper[sweep]"
        ) from e
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as e:
        why = " ".join(str(e).split())[:160] or type(e).__name__
        raise ValueError(
            f"scheduler: no Dask scheduler answers at {address!r} within {timeout:g} s ({why}); "
            f"start one (dask scheduler) or leave --scheduler out to use local processes"
        ) from None
    return client.get_executor()


def _worker_init(parent_pid: int) -> None:
    """Initializer of the default pool's workers: die with the parent.

    A worker orphaned by a SIGKILL of the sweep would otherwise run its task to the end and
    hold a core. On Linux the kernel kills it when the parent goes (``prctl(PR_SET_PDEATHSIG,
    SIGKILL)``); everywhere, a watchdog thread exits when the parent pid changes.
    """
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no libc prctl
            pass
    if os.getppid() != parent_pid:  # the parent died before the prctl took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def local_pool(workers: int) -> ProcessPoolExecutor:
    """The default executor: ``workers`` spawned processes that die with this one."""
    # spawn: workers start clean (no inherited threads or open database)
    return ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )


def _slots(ex: Executor) -> int:
    """How many tasks to keep submitted: twice the executor's workers (claims are taken at
    submission, so a concurrent sweep finds the rest unclaimed)."""
    n = getattr(ex, "_max_workers", None)
    client = getattr(ex, "_client", None)
    if client is not None:
        with contextlib.suppress(Exception):
            n = sum(client.nthreads().values())
    return max(2, 2 * int(n or os.cpu_count() or 1))


class _Progress:
    """Trials done, clogs so far and ETA: a tqdm bar if available, else nothing."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        self.clogs = 0
        if enabled and total:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="trial", desc="sweep", smoothing=0.1)
            except ImportError:  # pragma: no cover - tqdm is optional
                self.bar = None

    def update(self, n: int, clogs: int) -> None:
        self.clogs += clogs
        if self.bar is not None:
            self.bar.set_postfix(clogs=self.clogs, refresh=False)
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _owner() -> str:
    """A claim owner id unique to this call: host, pid and a random part."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:12]}"


def run_sweep(
    base: Params,
    grid: Grid,
    trials: int,
    store: str | os.PathLike[str] | None = None,
    run: RunConfig | None = None,
    *,
    lease: float = CLAIM_LEASE,
    poll: float = 1.0,
    **options: Any,
) -> SweepSummary:
    """Run ``trials`` trials at every point of ``grid`` and store them as they finish.

    Several sweeps may run on one store at once (processes, machines sharing the file system
    with working locks): each claims the trials it submits, so they split the work, and each
    returns once every trial of the grid is stored, by itself or by the others. A claim whose
    owner died expires after ``lease`` seconds and is taken over.

    Args:
        base: parameters every point starts from (e.g. :func:`presets.paper`).
        grid: parameter name -> values; names as in :meth:`Params.updated` (``"g_s"``,
            ``"interactions.phi_c"``...). The points are the product of the lists. Or an
            explicit list of points, each a dict of name -> value.
        trials: trials per point (>= 1).
        store: path (str or os.PathLike) of the SQLite result file
            (:class:`~.store.ResultStore`); its folder must be writable. Or ``run.store``.
        run: how to run (:class:`~.run_config.RunConfig`: backend, executor or scheduler,
            root seed, batch size, workers, progress, store, allow_version_mix).
        lease: seconds a claim lives without renewal [s] (renewed every ``lease / 4``).
        poll: seconds between looks at trials claimed by other sweeps [s].
        **options: instead of ``run``, its fields as keywords, as before it existed
            (``root_seed=0, batch_size=8, max_workers=2``...); without ``run`` the backend is
            ``"numpy"`` unless given (a RunConfig's default is ``"auto"``).

    Returns:
        A :class:`SweepSummary`.

    Raises:
        SweepError: after the sweep, if some tasks raised (their trials are not stored; every
            other task's are).
        ValueError: before any work, for an empty grid, an unknown parameter name or invalid
            value, ``trials`` < 1, a bad run option, an unwritable or missing output folder, a
            store file that is not a result store, a damaged store, a store of another code
            version, or an unreachable scheduler.
        TypeError: ``base`` is not a Params, ``store`` not a path, an argument of the wrong
            type or an unknown keyword.
        StoreWriteError: a write to the store failed (disk full...); stored trials are intact.
    """
    t_start = time.perf_counter()
    run = _run_of(run, store, options)
    store = check_path("store", run.store)
    trials = check_int("trials", trials, 1, None)
    lease = check_real("lease", lease, 0.0, None, lo_open=True)
    poll = check_real("poll", poll, 0.0, None, lo_open=True)
    if not isinstance(base, Params):
        raise InvalidTypeError(
            f"base must be a cohesive_hopper.Params (e.g. presets.paper(); a dict of sections "
            f"converts with Params.from_dict), got a {type(base).__name__}"
        )
    points = expand_grid(base, grid)
    backend = run.resolved_backend
    root_seed, batch_size, executor = run.root_seed, run.batch_size, run.executor

    make_simulator(points[0].params, backend)  # a missing dependency -> ImportError, before work
    for pt in points:
        check_runnable(pt.params)
    out = Path(store)
    owner = _owner()
    # the scheduler is reached before the store is opened: an unreachable one must not leave
    # a new, empty store file behind (the store is opened, and created, only after it)
    with _scheduler(run.scheduler) as dask_ex, ResultStore(out) as db:
        db.bind_root_seed(root_seed)
        db.check_versions(run.allow_version_mix)
        db.verify()  # a damaged row is refused now, not counted as stored

        failed_trials: dict[str, set[int]] = {}  # ours that raised: not retried in this call

        def skip(pt: Point) -> set[int]:
            return db.stored_trials(pt.key, backend) | failed_trials.get(pt.key, set())

        def missing() -> list[Task]:
            return make_tasks(points, trials, root_seed, backend, batch_size, skip=skip)

        tasks = missing()
        total = len(points) * trials
        todo = sum(len(t.trials) for t in tasks)
        ran = clogged = timeouts = n_tasks = 0
        failed: list[tuple[Task, BaseException]] = []
        progress = run.progress
        bar = _Progress(todo, progress is True)
        own = None
        try:
            if tasks:
                ex = executor if executor is not None else dask_ex
                if ex is None:
                    workers = run.max_workers or os.cpu_count() or 1
                    ex = own = local_pool(max(1, min(workers, len(tasks))))
                slots = _slots(ex)
                queue = deque(tasks)
                inflight: dict[Future, Task] = {}
                with db.heartbeat(owner, lease):
                    while True:
                        while queue and len(inflight) < slots:
                            t = queue.popleft()
                            mine = db.claim(t.key, t.backend, t.trials, owner, lease)
                            if mine:
                                if len(mine) < len(t.trials):
                                    seeds = dict(zip(t.trials, t.seeds, strict=True))
                                    t = replace(
                                        t, trials=tuple(mine), seeds=tuple(seeds[i] for i in mine)
                                    )
                                inflight[ex.submit(run_task, t)] = t
                                n_tasks += 1
                        if not inflight:
                            # the rest is stored, or claimed by other sweeps: wait for them
                            # (or for their claims to expire, then take those trials)
                            left = missing()
                            if not left:
                                break
                            time.sleep(poll)
                            queue.extend(left)
                            continue
                        done, _ = wait(inflight, timeout=poll, return_when=FIRST_COMPLETED)
                        for fut in done:
                            task = inflight.pop(fut)
                            try:
                                out_task = fut.result()
                            except Exception as e:  # keep storing the others; report at the end
                                failed.append((task, e))
                                failed_trials.setdefault(task.key, set()).update(task.trials)
                                continue
                            res = [(i, TrialResult.from_dict(d)) for i, d in out_task]
                            db.add(task.key, task.backend, task.values, task.params_json, res)
                            n_clog = sum(r.clogged for _, r in res)
                            ran += len(res)
                            clogged += n_clog
                            timeouts += sum(r.status == "timeout" for _, r in res)
                            bar.update(len(res), n_clog)
                            if callable(progress):
                                progress(ran, todo, clogged)
        finally:
            bar.close()
            if own is not None:
                _shutdown(own)
        by_others = total - (total - todo) - ran - sum(len(t.trials) for t, _ in failed)
    if failed:
        task, err = failed[0]
        raise SweepError(
            f"{len(failed)} of {n_tasks} tasks failed ({ran} trials stored in "
            f"{str(out)!r}; re-running retries the rest). First: point {task.values}, trials "
            f"{list(task.trials)}: {type(err).__name__}: {err}"
        ) from err
    return SweepSummary(
        store=str(out),
        points=len(points),
        trials=total,
        skipped=total - todo,
        ran=ran,
        clogged=clogged,
        wall_time=time.perf_counter() - t_start,
        timeouts=timeouts,
        by_others=max(0, by_others),
    )


def _run_of(run: RunConfig | None, store: Any, options: dict[str, Any]) -> RunConfig:
    """The RunConfig of a :func:`run_sweep` call: ``run``, or one made of the keywords
    ``options`` (with the backend ``"numpy"`` unless given, the default before RunConfig), and
    ``store`` set in it."""
    if run is not None:
        run = as_run_config(run)
    if options:
        unknown = [k for k in options if k not in FIELDS]
        if unknown:
            raise TypeError(f"run_sweep() got an unexpected keyword argument {unknown[0]!r}")
        if run is not None:
            raise ValueError(
                f"give the run options either as run=RunConfig(...) or as keywords, not both; "
                f"got run and {', '.join(options)}"
            )
        run = RunConfig(**{"backend": "numpy", **options})
    elif run is None:
        run = RunConfig(backend="numpy")
    if store is not None:
        if run.store is not None and str(run.store) != str(store):
            raise ValueError(
                f"store is given twice, {str(store)!r} and run.store {str(run.store)!r}: give one"
            )
        run = replace(run, store=store)
    return run


@contextlib.contextmanager
def _scheduler(address: str | None) -> Iterator[Executor | None]:
    """The executor on the Dask scheduler at ``address`` (None without one), shut down at
    the end of the block; an unreachable scheduler raises on entry (:func:`dask_executor`)."""
    if address is None:
        yield None
        return
    ex = dask_executor(address)
    try:
        yield ex
    finally:
        _shutdown(ex)


def _shutdown(ex: Executor) -> None:
    """Shut down an executor this module made (and the Dask client behind one)."""
    if isinstance(ex, ProcessPoolExecutor):
        ex.shutdown(wait=True, cancel_futures=True)
        return
    ex.shutdown(wait=True)
    client = getattr(ex, "_client", None)
    if client is not None:
        client.close()
