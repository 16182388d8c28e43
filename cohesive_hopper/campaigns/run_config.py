"""How a campaign runs its trials, as opposed to what it runs: :class:`RunConfig`.

A sweep (:func:`~cohesive_hopper.campaigns.sweep.run_sweep`), a reproduction target
(:func:`~cohesive_hopper.campaigns.reproduce.reproduce`,
:func:`~cohesive_hopper.campaigns.pcn.reproduce_pcn`) and the calibration
(:func:`~cohesive_hopper.campaigns.calibrate.calibrate`) each say *what* to run (a grid, a
target's points, the candidates) and take the rest, the engine backend, the executor, the seeds,
the batching, the store, as one :class:`RunConfig`. None of these settings changes a trial's
result except the backend and the root seed (which key the stored rows): the same config on a
process pool or a Dask cluster, in batches of 1 or 8, gives the same store.

The command line builds one from its executor options (``--backend``, ``--scheduler``,
``--workers``, ``--batch``, ``--seed``, ``--no-progress``, ``--allow-version-mix``, and
``--store`` for ``sweep``), with the options' names in its messages (:data:`CLI_NAMES`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from dataclasses import InitVar, dataclass
from typing import Any

from ..engine.backends import BACKEND_NAMES, resolve_backend
from ..model.checks import (
    InvalidTypeError,
    check_bool,
    check_choice,
    check_int,
    check_path,
    check_seed,
)

#: the most trials in one task, and the most processes of the local pool
MAX_BATCH = 100_000
MAX_WORKERS = 4096
#: the fields' names in the messages of a config the command line builds (the others are named
#: as the fields): its options
CLI_NAMES: Mapping[str, str] = {
    "root_seed": "--seed",
    "batch_size": "--batch",
    "max_workers": "--workers",
}

Progress = bool | Callable[[int, int, int], None]


def check_scheduler(name: str, address: Any) -> str:
    """A Dask scheduler address: a non-empty string (``tcp://host:8786``), else a ValueError."""
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"{name} must be an address like tcp://host:8786, got {address!r}")
    return address


@dataclass(frozen=True)
class RunConfig:
    """How a campaign runs its trials (validated when made; one line naming the field).

    Attributes:
        backend: engine backend, a name of :data:`cohesive_hopper.BACKEND_NAMES`; ``"auto"``
            is numba where installed, else numpy (:attr:`resolved_backend`, resolved when the
            campaign runs). Stored rows are keyed by the resolved name.
        executor: any :class:`concurrent.futures.Executor` to run the tasks on; it is not shut
            down. None: the Dask scheduler at ``scheduler``, or else a local process pool of
            ``max_workers`` processes that die with this one.
        scheduler: address of a Dask scheduler (``"tcp://host:8786"``), instead of
            ``executor``; reached before the store is opened, so an unreachable one leaves no
            new store file.
        root_seed: the root of every trial's seed
            (:func:`~cohesive_hopper.campaigns.sweep.sweep_seed`), in [0, 2^63); a store holds
            the trials of one root.
        batch_size: trials per task, integrated together as one batch, in [1, 100000].
        max_workers: processes of the local pool, in [1, 4096] (None: all cores).
        progress: show a tqdm bar (trials done, clogs, ETA); or a callable
            ``progress(done, total, clogs)`` called after each task; False: nothing.
        store: the SQLite result file (:class:`~cohesive_hopper.campaigns.store.ResultStore`).
            None: the campaign's own (``OUT/results.sqlite`` for a reproduction target,
            ``OUT/calibration.sqlite`` for the calibration); a sweep needs one.
        allow_version_mix: add trials to a store holding trials of another code version or
            model revision
            (:meth:`~cohesive_hopper.campaigns.store.ResultStore.check_versions`); refused by
            default, since a resume would mix their results.
        names: (init only) the name a message gives a field, where it is not the field's own,
            e.g. :data:`CLI_NAMES` (``--workers`` for ``max_workers``).

    Raises:
        ValueError, TypeError: a field out of range or of the wrong type, or both an executor
            and a scheduler (one line naming it).
    """

    backend: str = "auto"
    executor: Executor | None = None
    scheduler: str | None = None
    root_seed: int = 0
    batch_size: int = 8
    max_workers: int | None = None
    progress: Progress = True
    store: str | os.PathLike[str] | None = None
    allow_version_mix: bool = False
    names: InitVar[Mapping[str, str] | None] = None

    def __post_init__(self, names: Mapping[str, str] | None) -> None:
        def name(field: str) -> str:
            return (names or {}).get(field, field)

        def put(field: str, value: Any) -> None:
            object.__setattr__(self, field, value)

        check_choice(name("backend"), self.backend, BACKEND_NAMES)
        if self.executor is not None and not isinstance(self.executor, Executor):
            raise InvalidTypeError(
                f"{name('executor')} must be a concurrent.futures.Executor, got a "
                f"{type(self.executor).__name__}"
            )
        if self.scheduler is not None:
            check_scheduler(name("scheduler"), self.scheduler)
            if self.executor is not None:
                raise ValueError("give either executor or scheduler, not both")
        put("root_seed", check_seed(name("root_seed"), self.root_seed))
        put("batch_size", check_int(name("batch_size"), self.batch_size, 1, MAX_BATCH))
        if self.max_workers is not None:
            put("max_workers", check_int(name("max_workers"), self.max_workers, 1, MAX_WORKERS))
        if not isinstance(self.progress, bool) and not callable(self.progress):
            raise InvalidTypeError(
                f"{name('progress')} must be True, False or a callable progress(done, total, "
                f"clogs), got a {type(self.progress).__name__}"
            )
        if self.store is not None:
            check_path(name("store"), self.store)
        put("allow_version_mix", check_bool(name("allow_version_mix"), self.allow_version_mix))

    @property
    def resolved_backend(self) -> str:
        """The concrete backend: ``"auto"`` resolved (:func:`cohesive_hopper.resolve_backend`)."""
        return resolve_backend(self.backend)

    def with_default_store(self, path: str | os.PathLike[str]) -> RunConfig:
        """This config with ``store`` set to ``path`` unless it names a store already."""
        return self if self.store is not None else dataclasses.replace(self, store=path)


def as_run_config(run: Any) -> RunConfig:
    """``run`` itself, or the defaults for None; anything else is a TypeError naming ``run``."""
    if run is None:
        return RunConfig()
    if not isinstance(run, RunConfig):
        raise InvalidTypeError(
            f"run must be a cohesive_hopper.campaigns.run_config.RunConfig (or None), got a "
            f"{type(run).__name__}"
        )
    return run


#: the fields of a RunConfig, which :func:`~cohesive_hopper.campaigns.sweep.run_sweep` also
#: takes as keywords
FIELDS = tuple(f.name for f in dataclasses.fields(RunConfig))
