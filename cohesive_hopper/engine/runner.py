"""The trial runner: the whole protocol for a list of seeds, on any backend.

:func:`run_trials` runs trials ``batch_size`` at a time through :func:`run_batch`, which uses
only the backend contract (:class:`cohesive_hopper.engine.backends.base.Backend`: ``init`` and
``advance``) and the protocol's decisions (:mod:`cohesive_hopper.engine.protocol`). Each trial's
seed fixes its whole history (:func:`trial_seed`), so the results do not depend on the batch size,
the order or the executor that runs them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..model.checks import InvalidTypeError, check_int, check_seed
from ..model.params import Params
from .backends import make_simulator
from .protocol import check_runnable, run_batch_on, settled_piles
from .state import TrialResult

__all__ = ["run_batch", "run_batch_on", "run_trials", "settled_piles", "trial_seed"]


def _check_params(params: object) -> None:
    """Refuse anything but a :class:`Params` before any work: a dict of sections (e.g. read
    from JSON) would otherwise fail inside the backend with an AttributeError."""
    if not isinstance(params, Params):
        raise InvalidTypeError(
            f"params must be a cohesive_hopper.Params (e.g. presets.paper(); a dict of sections "
            f"converts with Params.from_dict), got a {type(params).__name__}"
        )


def run_batch(
    params: Params,
    seeds: Sequence[int],
    backend: str = "numpy",
    progress: Callable[[TrialResult], None] | None = None,
    drop: bool = True,
) -> list[TrialResult]:
    """Run the whole protocol for the trials ``seeds`` in one batch on the backend named
    ``backend`` (:func:`run_batch_on` with a new simulator)."""
    _check_params(params)
    return run_batch_on(make_simulator(params, backend), seeds, progress, drop)


def run_trials(
    params: Params,
    seeds: Sequence[int],
    batch_size: int = 8,
    backend: str = "numpy",
    progress: Callable[[TrialResult], None] | None = None,
    drop: bool = True,
) -> list[TrialResult]:
    """Run trials with the given seeds, ``batch_size`` at a time; same results for any batch size.

    Args:
        params: the scene, a :class:`Params` (a dict of sections converts with
            :meth:`Params.from_dict`).
        seeds: one seed per trial (see :func:`trial_seed`).
        batch_size: trials integrated together in one array.
        backend: engine backend name.
        progress: called with each :class:`TrialResult` as it finishes.
        drop: take removed droplets out of the arrays (:func:`drop_removed`); same results.
    """
    _check_params(params)
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    check_runnable(params)
    seeds = list(seeds)
    out: list[TrialResult] = []
    for s in range(0, len(seeds), batch_size):
        out.extend(run_batch(params, seeds[s : s + batch_size], backend, progress, drop))
    return out


def trial_seed(root: int, *key: int) -> int:
    """Seed of one trial derived from a root seed and the trial's integer key (e.g. its index).

    Uses :class:`numpy.random.SeedSequence` (entropy ``root``, spawn key ``key``), so each trial
    is reproducible on its own whatever runs it and in whatever order.
    """
    key = tuple(check_int("key", x, 0, None) for x in key)
    ss = np.random.SeedSequence(check_seed("root", root), spawn_key=key)
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
