"""Parameter sweeps on any :class:`concurrent.futures.Executor`, written to a result store.

A sweep is a grid (parameter name -> list of values, names as accepted by
:meth:`Params.updated`) times ``trials`` trials per grid point. The seed of trial ``i`` of a point
is derived from the root seed and the trial's key (:func:`sweep_seed`: the point's canonical key and
``i``, through :class:`numpy.random.SeedSequence`), so each trial is reproducible on its own and a
sweep gives the same stored table whatever the executor, the order of the tasks or the batching.

Trials of one point are grouped into tasks of ``batch_size`` (a task shares one :class:`Params`
and is integrated as one batch by :func:`~cohesive_hopper.runner.run_trials`), which keeps the
per-task overhead small. Each task's trials are written to the :class:`~.store.ResultStore` in
one transaction as soon as it finishes; re-running a sweep skips the stored trials.

Executors:

* default: a local :class:`~concurrent.futures.ProcessPoolExecutor` on all cores;
* a Dask cluster: ``distributed.Client(address).get_executor()`` (or ``scheduler=ADDRESS``,
  ``--scheduler ADDRESS`` on the command line); install with ``pip install cohesive-hopper[sweep]``;
* on an HPC cluster with SLURM: start workers with dask-jobqueue,
  ``cluster = SLURMCluster(cores=..., memory=..., walltime=...); cluster.scale(jobs=...)``, then
  pass ``Client(cluster).get_executor()`` (see the README).
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .backends import make_simulator, resolve_backend
from .params import Params
from .protocol import check_runnable
from .runner import run_trials, trial_seed
from .state import TrialResult
from .store import ResultStore, canonical_params_json, point_key


def _key_words(key: str) -> tuple[int, ...]:
    """The 128-bit hex point key as four 32-bit words (a SeedSequence spawn key)."""
    return tuple(int(key[i : i + 8], 16) for i in range(0, 32, 8))


def sweep_seed(root_seed: int, key: str, trial: int) -> int:
    """Seed of trial ``trial`` of the point with key ``key`` (see :func:`point_key`).

    ``trial_seed(root_seed, *words(key), trial)``: a SeedSequence with entropy ``root_seed`` and
    the spawn key (four 32-bit words of the point key, trial index). It depends on nothing else,
    so it is the same whatever runs the trial, in whatever order or batch.
    """
    if isinstance(trial, bool) or not isinstance(trial, int) or trial < 0:
        raise ValueError(f"trial must be an integer >= 0, got {trial!r}")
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
    """

    store: str
    points: int
    trials: int
    skipped: int
    ran: int
    clogged: int
    wall_time: float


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


def dask_executor(address: str) -> Executor:
    """A :class:`concurrent.futures.Executor` on the Dask scheduler at ``address``.

    Raises:
        ImportError: dask.distributed is not installed (hint: the ``sweep`` extra).
    """
    try:
        from distributed import Client
    except ImportError as e:  # pragma: no cover - optional dependency
        raise ImportError(
            "the Dask executor needs dask.distributed: pip install cohesive-hopper[sweep]"
        ) from e
    return Client(address).get_executor()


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


def run_sweep(
    base: Params,
    grid: Grid,
    trials: int,
    store: str | os.PathLike[str],
    root_seed: int = 0,
    executor: Executor | None = None,
    scheduler: str | None = None,
    batch_size: int = 8,
    backend: str = "numpy",
    max_workers: int | None = None,
    progress: bool | Callable[[int, int, int], None] = True,
) -> SweepSummary:
    """Run ``trials`` trials at every point of ``grid`` and store them as they finish.

    Args:
        base: parameters every point starts from (e.g. :func:`presets.paper`).
        grid: parameter name -> values; names as in :meth:`Params.updated` (``"g_s"``,
            ``"interactions.phi_c"``...). The points are the product of the lists. Or an
            explicit list of points, each a dict of name -> value.
        trials: trials per point (>= 1).
        store: SQLite result file (:class:`~.store.ResultStore`); its folder must be writable.
        root_seed: the root of every trial's seed (:func:`sweep_seed`); one store, one root.
        executor: any ``concurrent.futures.Executor``; default a process pool on all cores
            (``max_workers``), or the Dask scheduler at ``scheduler``. A given executor is not
            shut down.
        scheduler: address of a Dask scheduler (``tcp://host:8786``), instead of ``executor``.
        batch_size: trials per task, integrated together.
        backend: engine backend: ``"numpy"``, ``"numba"``, or ``"auto"`` (numba where
            installed). Stored rows are keyed by the resolved name.
        max_workers: processes of the default pool (default: all cores).
        progress: show a tqdm bar (trials done, clogs, ETA); or a callable
            ``progress(done, total, clogs)`` called after each task.

    Returns:
        A :class:`SweepSummary`.

    Raises:
        SweepError: after the sweep, if some tasks raised (their trials are not stored; every
            other task's are).
        ValueError: before any work, for an empty grid, an unknown parameter name or invalid
            value, ``trials`` < 1, a bad ``batch_size``, an unwritable or missing output folder,
            or a store file that is not a result store.
    """
    t_start = time.perf_counter()
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    if isinstance(root_seed, bool) or not isinstance(root_seed, int) or root_seed < 0:
        raise ValueError(f"root_seed must be an integer >= 0, got {root_seed!r}")
    if executor is not None and scheduler is not None:
        raise ValueError("give either executor or scheduler, not both")
    points = expand_grid(base, grid)
    backend = resolve_backend(backend)

    make_simulator(points[0].params, backend)  # unknown backend -> ValueError, before any work
    for pt in points:
        check_runnable(pt.params)
    out = Path(store)
    with ResultStore(out) as db:
        db.bind_root_seed(root_seed)
        tasks = make_tasks(
            points,
            trials,
            root_seed,
            backend,
            batch_size,
            skip=lambda pt: db.stored_trials(pt.key, backend),
        )
        total = len(points) * trials
        todo = sum(len(t.trials) for t in tasks)
        ran = clogged = 0
        failed: list[tuple[Task, BaseException]] = []
        bar = _Progress(todo, progress is True)
        own = None
        try:
            if tasks:
                ex = executor
                if ex is None and scheduler is not None:
                    ex = own = dask_executor(scheduler)
                elif ex is None:
                    workers = max_workers or os.cpu_count() or 1
                    workers = max(1, min(workers, len(tasks)))
                    # spawn: workers start clean (no inherited threads or open database)
                    ex = own = ProcessPoolExecutor(
                        workers, mp_context=multiprocessing.get_context("spawn")
                    )
                futures: dict[Future, Task] = {ex.submit(run_task, t): t for t in tasks}
                for fut in as_completed(futures):
                    task = futures[fut]
                    try:
                        out_task = fut.result()
                    except Exception as e:  # keep storing the others; report at the end
                        failed.append((task, e))
                        continue
                    done = [(i, TrialResult.from_dict(d)) for i, d in out_task]
                    db.add(task.key, task.backend, task.values, task.params_json, done)
                    n_clog = sum(r.clogged for _, r in done)
                    ran += len(done)
                    clogged += n_clog
                    bar.update(len(done), n_clog)
                    if callable(progress):
                        progress(ran, todo, clogged)
        finally:
            bar.close()
            if own is not None:
                _shutdown(own)
    if failed:
        task, err = failed[0]
        raise SweepError(
            f"{len(failed)} of {len(tasks)} tasks failed ({ran} trials stored in "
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
    )


def _shutdown(ex: Executor) -> None:
    """Shut down an executor this module made (and the Dask client behind one)."""
    if isinstance(ex, ProcessPoolExecutor):
        ex.shutdown(wait=True, cancel_futures=True)
        return
    ex.shutdown(wait=True)
    client = getattr(ex, "_client", None)
    if client is not None:
        client.close()
