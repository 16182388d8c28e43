"""Settled packings: the state a discharge starts from, made once per scene and drawn by seed.

Settling a packing (placement, fall onto the closed exit, relaxation to rest) is most of the
cost of a short episode: in the Gymnasium scene it is ~1,500 steps of the whole pile, several
hundred environment steps' worth of simulation. :func:`settle` settles a batch of trials in one
backend call per protocol check; :class:`PackingPool` keeps ``size`` settled packings of one
scene, made in blocks on first use (and, optionally, kept on disk), and hands out packing
``index(seed)`` for a seed, mirrored left-right for half of the seeds (the hopper is symmetric,
so a mirrored packing is as likely a settled state as the original). A pool of ``size`` packings
thus has ``2 * size`` distinct starts; which one a seed gets is a fixed function of the seed, so
the same seed gives the same start on any machine, in any batch, for any pool state.

Packing i of a pool is placed from the seed ``trial_seed(root, i)``. Pools of different roots
hold different packings: the training starts of the environment come from :data:`POOL_ROOT`,
its held-out evaluation starts from :data:`TEST_POOL_ROOT`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._version import MODEL_REVISION, __version__
from ..model.checks import check_int, check_real, check_seed
from . import events, protocol
from .contract import Backend
from .runner import trial_seed
from .state import State

#: the root seed of the default (training) pool: packing i is trial_seed(POOL_ROOT, i)
POOL_ROOT = 20_260_001
#: the root seed of the held-out (test) pool: packing i is trial_seed(TEST_POOL_ROOT, i)
TEST_POOL_ROOT = 20_260_002


def settle(
    sim: Backend, seeds: Sequence[int], g: float, max_time: float, chunk: int | None = None
) -> State:
    """Settled, opened packings of the trials ``seeds``, in seed order.

    Each trial is placed from its seed (``sim.init``), settles with the exit closed under
    gravity ``g`` until every droplet above the exit moves slower than
    ``protocol.settle_speed * g`` (checked every ``chunk`` steps, default
    ``protocol.check_every``, as in the trial protocol) or until ``max_time`` of simulated time;
    then its exit is opened. All trials are integrated together in one batch.

    Args:
        sim: a backend's simulator. seeds: one per trial. g: settling gravity [g units].
        max_time: cap on the settling time [time]. chunk: steps between checks.

    Returns:
        The batch, phase DISCHARGING, its trials in the order of ``seeds``.
    """
    pr = sim.params.protocol
    every = pr.check_every if chunk is None else chunk
    st = sim.init([int(s) for s in seeds])
    st = st.replace(g=np.full(st.k, float(g)))
    out: list[State | None] = [None] * st.k
    slot = np.arange(st.k)
    while st.k:
        st = sim.advance(st, every)
        v = protocol.max_speed_in_hopper(st)
        ok = events.settle_over(v, st.g, pr.settle_speed, st.time, max_time)
        if ok.any():
            for t in np.flatnonzero(ok):
                out[int(slot[t])] = protocol.open_exit(st.select([t]), np.ones(1, bool))
            keep = np.flatnonzero(~ok)
            st = st.select(keep)
            slot = slot[keep]
    return concat([o for o in out if o is not None])


def concat(parts: Sequence[State]) -> State:
    """One batch from several (trial axis concatenated; backend caches dropped)."""
    first = parts[0]
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(first):
        v = getattr(first, f.name)
        if isinstance(v, np.ndarray) and v.shape[:1] == (first.k,):
            kw[f.name] = np.concatenate([getattr(p, f.name) for p in parts])
        elif f.default is not dataclasses.MISSING:
            kw[f.name] = f.default
    return first.replace(**kw)


def mirrored(state: State) -> State:
    """The left-right mirror image (x -> -x) of every trial of ``state``."""
    flip = np.array([-1.0, 1.0])
    return state.replace(pos=state.pos * flip, vel=state.vel * flip, pairs=None)


def _index(seed: int, size: int) -> tuple[int, bool]:
    """(packing index, mirrored) of a seed: a fixed function of the seed alone.

    ``w = SeedSequence(seed).generate_state(2, uint64)``; the index is ``w[0] % size``, the
    packing is mirrored when ``w[1]`` is odd."""
    w = np.random.SeedSequence(check_seed("seed", seed)).generate_state(2, np.uint64)
    return int(w[0] % np.uint64(size)), bool(w[1] & np.uint64(1))


def start_index(seed: int, size: int) -> int:
    """The start ``2 * index + mirrored`` that seed ``seed`` draws from a pool of ``size``
    (:func:`_index`), in [0, 2 * size)."""
    i, m = _index(seed, size)
    return 2 * i + int(m)


class PackingPool:
    """``size`` settled packings of one scene, made in blocks on first use, drawn by seed.

    Args:
        sim: the simulator of the scene (any backend; packings of different backends differ at
            rounding level, so the backend is part of the disk key).
        g: settling gravity [g units]. max_time: cap on the settling time [time].
        size: packings in the pool (>= 1); ``2 * size`` distinct starts with the mirror images.
        block: packings settled together in one batch when a missing one is asked for.
        cache_dir: folder to keep the packings in across processes (``None``: memory only).
            Files are keyed by the scene, the backend, the settling, the root, the package
            version and the model revision (:data:`cohesive_hopper._version.MODEL_REVISION`),
            written atomically, and verified on load (a file of another shape, or whose
            packings were placed from other seeds, is ignored).
        root: root seed of the pool: packing i is placed from ``trial_seed(root, i)``
            (:data:`POOL_ROOT` for the training starts, :data:`TEST_POOL_ROOT` for the
            held-out ones).
    """

    def __init__(
        self,
        sim: Backend,
        g: float,
        max_time: float,
        size: int = 1024,
        block: int = 64,
        cache_dir: str | os.PathLike | None = None,
        root: int = POOL_ROOT,
    ) -> None:
        self.sim = sim
        self.root = check_seed("root", root)
        self.g = check_real("g", g, 0.0, None, lo_open=True)
        self.max_time = check_real("max_time", max_time, 0.0, None, lo_open=True)
        self.size = check_int("size", size, 1, 1_000_000)
        self.block = check_int("block", block, 1, 100_000)
        self._blocks: dict[int, State] = {}
        self.cache_dir = None if cache_dir is None else Path(cache_dir)
        # what made the packings: a change of model (MODEL_REVISION) makes other packings
        key = json.dumps(
            [
                sim.params.to_dict(),
                sim.backend,
                self.g,
                self.max_time,
                self.root,
                __version__,
                MODEL_REVISION,
            ],
            sort_keys=True,
        )
        self.key = hashlib.sha256(key.encode()).hexdigest()[:20]

    def _path(self, b: int) -> Path | None:
        return None if self.cache_dir is None else self.cache_dir / f"{self.key}-{b}.npz"

    def _seeds(self, b: int) -> list[int]:
        """The placement seeds of the packings of block ``b``."""
        lo = b * self.block
        return [trial_seed(self.root, i) for i in range(lo, min(lo + self.block, self.size))]

    def _load(self, b: int, seeds: list[int]) -> State | None:
        n_block = len(seeds)
        path = self._path(b)
        if path is None or not path.exists():
            return None
        try:
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            st = State(**arrays)
        except (OSError, ValueError, TypeError):
            return None
        n = self.sim.params.droplets.n
        ok = st.pos.shape == (n_block, n, 2) and all(a.shape[0] == n_block for a in arrays.values())
        ok = ok and np.array_equal(st.seed, np.asarray(seeds, np.int64))
        return st if ok and np.isfinite(st.pos).all() else None

    def _save(self, b: int, st: State) -> None:
        path = self._path(b)
        if path is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {
            f.name: getattr(st, f.name)
            for f in dataclasses.fields(st)
            if isinstance(getattr(st, f.name), np.ndarray)
        }
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, **arrays)
        os.replace(tmp, path)  # atomic: a reader sees the whole file or none

    def _get_block(self, b: int) -> State:
        hit = self._blocks.get(b)
        if hit is not None:
            return hit
        seeds = self._seeds(b)
        st = self._load(b, seeds)
        if st is None:
            st = settle(self.sim, seeds, self.g, self.max_time)
            self._save(b, st)
        self._blocks[b] = st
        return st

    def packing(self, index: int, mirror: bool = False) -> State:
        """Packing ``index`` of the pool (a batch of one), mirrored if asked."""
        index = check_int("index", index, 0, self.size - 1)
        st = self._get_block(index // self.block).select([index % self.block])
        return mirrored(st) if mirror else st

    @property
    def n_starts(self) -> int:
        """Distinct starts of the pool: ``2 * size`` (every packing and its mirror image)."""
        return 2 * self.size

    def start(self, j: int) -> State:
        """Start ``j`` of the pool (a batch of one): packing ``j // 2``, mirrored if ``j`` is
        odd, for ``0 <= j < 2 * size``."""
        j = check_int("start", j, 0, self.n_starts - 1)
        return self.packing(j // 2, bool(j % 2))

    def starts(self, starts: Sequence[int], seeds: Sequence[int]) -> State:
        """The starts ``starts`` (:meth:`start`) as one batch, in order, trial ``t`` carrying
        the seed ``seeds[t]``."""
        parts = [
            self.start(j).replace(seed=np.array([int(s)], np.int64))
            for j, s in zip(starts, seeds, strict=True)
        ]
        return concat(parts)

    def draw(self, seeds: Sequence[int]) -> State:
        """The starts of the trials ``seeds`` (one batch, in seed order): start
        :func:`start_index` ``(seed, size)`` for each."""
        return self.starts([start_index(s, self.size) for s in seeds], seeds)
