"""Shared fixtures: tiny scenes that run in seconds with the NumPy reference."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

from cohesive_hopper import presets  # noqa: E402
from cohesive_hopper.model.params import Params  # noqa: E402


def tiny(**over) -> Params:
    """A small fast scene: few droplets, strong gravity, explicit Euler at a large stable step."""
    base = dict(
        n=12, w_over_d=3.0, phi_c=0.0, g_s=0.03, dt=2.0, solver="jacobi", integrator="euler"
    )
    base.update(over)
    return presets.paper(**base)


def tiny_env(**kw) -> dict:
    """Keyword arguments of a tiny, fast environment: 10 droplets, short steps, settling cut
    short, the NumPy backend (API tests only)."""
    from cohesive_hopper_envs import default_params

    return {
        "params": default_params(n=10),
        "backend": "numpy",
        "step_time": 5.0,
        "settle_max_time": 60.0,
        **kw,
    }


def stored_trial(seed: int, clogged: bool, s: int, n: int):
    """A synthetic TrialResult of a hopper of n droplets that clogged after s droplets (or
    emptied: s = n), for filling result stores with outcomes drawn from a known law."""
    import numpy as np

    from cohesive_hopper import TrialResult

    return TrialResult(
        seed=seed,
        status="clogged" if clogged else "empty",
        clogged=clogged,
        avalanche=s,
        left=n - s,
        exit_times=np.arange(s, dtype=float),
        settle_time=1.0,
        discharge_time=2.0,
        settle_steps=10,
        discharge_steps=20,
    )


@pytest.fixture
def tiny_params() -> Params:
    return tiny()


@pytest.fixture
def dask_cluster():
    """A real Dask scheduler and one worker talking TCP on loopback (worker threads in this
    process); skipped without the ``distributed`` package."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        yield cluster
