"""The state of a batch of trials and the result of one trial.

The state carries a leading trial axis: positions are ``[k, n, 2]`` for k independent trials of
n droplets each. It is immutable: a backend's ``advance`` returns a new one. Every backend starts
from :func:`initial_state` and hands back the same :class:`State`, so the protocol
(:mod:`cohesive_hopper.engine.protocol`) and the trial runner (:mod:`cohesive_hopper.engine.runner`)
work with any of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model import geometry
from ..model.checks import check_seed
from ..model.params import Params
from . import events

#: phases of a trial: settling with the exit closed, discharging, finished
SETTLING, DISCHARGING, DONE = 0, 1, 2


@dataclass(frozen=True)
class State:
    """Batched simulation state (immutable; a backend's ``advance`` returns a new one).

    Attributes:
        pos: droplet centres [k, n, 2] [length].
        vel: velocities of the last evaluation [k, n, 2] [length / time].
        radius: radii [k, n] [length].
        alive: droplet still in the system (not removed below the channel) [k, n].
        exited: centre has crossed below the exit (counted once) [k, n].
        exit_time: time of that crossing, NaN if none [k, n] [time].
        time: simulated time of each trial [k] [time].
        g: current effective gravity of each trial [k].
        floor: exit closed by the temporary floor [k].
        phase: SETTLING, DISCHARGING or DONE [k].
        steps: steps taken [k]; settle_steps, settle_time: at the opening [k].
        seed: the seed of each trial [k].
        status: "" while running, then "empty", "clogged" or "timeout" [k].
        pairs: the backend's neighbour list of the batch (internal; each backend keeps its
            own kind and rebuilds it when it is missing or of another kind).
        step_size: the next step of each trial for an adaptive integrator [k] [time]; ``None``
            until the first adaptive step (then ``params.dt`` is the first step).
        chatter: consecutive ``advance`` calls in which each trial showed the
            signature of chatter [k] (internal; ``None`` before the first call).
    """

    pos: np.ndarray
    vel: np.ndarray
    radius: np.ndarray
    alive: np.ndarray
    exited: np.ndarray
    exit_time: np.ndarray
    time: np.ndarray
    g: np.ndarray
    floor: np.ndarray
    phase: np.ndarray
    steps: np.ndarray
    settle_steps: np.ndarray
    settle_time: np.ndarray
    seed: np.ndarray
    status: np.ndarray
    pairs: Any = field(default=None, repr=False)
    step_size: np.ndarray | None = None
    chatter: np.ndarray | None = None

    @property
    def k(self) -> int:
        """Number of trials in the batch."""
        return self.pos.shape[0]

    @property
    def n(self) -> int:
        """Droplets per trial."""
        return self.pos.shape[1]

    @property
    def n_exited(self) -> np.ndarray:
        """Droplets discharged so far [k]."""
        return self.exited.sum(axis=1)

    @property
    def in_hopper(self) -> np.ndarray:
        """Droplets alive and above the exit [k, n]."""
        return events.in_hopper(self.alive, self.pos[..., 1])

    def select(self, idx: np.ndarray | Sequence[int]) -> State:
        """Sub-batch of the trials ``idx`` (their pair list is rebuilt on the next step)."""
        idx = np.asarray(idx)
        kw = {
            f.name: getattr(self, f.name)[idx]
            for f in dataclasses.fields(self)
            if f.name != "pairs" and getattr(self, f.name) is not None
        }
        return State(**kw, pairs=None)

    def replace(self, **kw: Any) -> State:
        """Copy with fields replaced (e.g. ``state.replace(g=new_g)`` to tilt).

        As :func:`dataclasses.replace` (a shallow copy: arrays are shared, not copied), without
        its per-field ``__init__`` (State has no ``__post_init__``), which the stepping loops
        of the backends and the environment call every step."""
        unknown = kw.keys() - _STATE_FIELDS
        if unknown:
            raise TypeError(f"State has no field(s) {', '.join(sorted(unknown))}")
        new = object.__new__(State)
        new.__dict__.update(self.__dict__)
        new.__dict__.update(kw)
        return new


_STATE_FIELDS = frozenset(f.name for f in dataclasses.fields(State))


def band_profile(state: State, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The living droplets of every trial in horizontal bands: band b holds those with
    ``edges[b] <= y < edges[b + 1]`` (edges increasing, [nb + 1] [length]).

    Returns:
        (count, area, vy): droplets [k, nb], their summed area pi R^2 [k, nb] [length^2] and
        summed vertical velocity [k, nb] [length / time], summed in droplet order.
    """
    k = state.k
    nb = len(edges) - 1
    band = np.searchsorted(edges, state.pos[..., 1], side="right") - 1
    m = state.alive & (band >= 0) & (band < nb)
    cell = (np.arange(k)[:, None] * nb + band)[m]
    count = np.bincount(cell, minlength=k * nb).reshape(k, nb)
    area = np.bincount(cell, (np.pi * state.radius**2)[m], k * nb).reshape(k, nb)
    vy = np.bincount(cell, state.vel[..., 1][m], k * nb).reshape(k, nb)
    return count, area, vy


@dataclass(frozen=True)
class TrialResult:
    """Outcome of one trial.

    Attributes:
        seed: the trial's seed.
        status: "empty" (all discharged), "clogged", or "timeout".
        clogged: status == "clogged".
        avalanche: droplets discharged before the clog (s); n if the hopper emptied.
        left: droplets not discharged.
        exit_times: exit time of every discharged droplet, sorted, measured from the opening
            [time].
        settle_time, discharge_time: simulated time of the two phases [time].
        settle_steps, discharge_steps: steps of the two phases.
        wall_time: seconds of computing (the batch's wall time shared equally).
    """

    seed: int
    status: str
    clogged: bool
    avalanche: int
    left: int
    exit_times: np.ndarray
    settle_time: float
    discharge_time: float
    settle_steps: int
    discharge_steps: int
    wall_time: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        d = dataclasses.asdict(self)
        d["exit_times"] = [float(x) for x in self.exit_times]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialResult:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["exit_times"] = np.asarray(d["exit_times"], float)
        return cls(**d)


def initial_state(
    params: Params, seeds: Sequence[int], fit: Callable[..., int] | None = None
) -> State:
    """A new batch at rest with the exit closed: radii and random non-overlapping placement from
    each trial's own ``numpy.random.default_rng(seed)`` (every backend starts from this).

    ``fit`` is the placements' sequential test compiled (:func:`geometry.fit_attempts`; the
    numba backend passes its twin): the same positions, faster. ``None`` runs it as Python."""
    seeds = [check_seed("seeds", s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must hold at least one seed")
    k, n = len(seeds), params.droplets.n
    pos = np.empty((k, n, 2))
    rad = np.empty((k, n))
    for t, s in enumerate(seeds):
        rng = np.random.default_rng(s)
        rad[t] = geometry.draw_radii(params, rng)
        pos[t] = geometry.place_droplets(params, rad[t], rng, fit=fit)
    return at_rest(pos, rad, params.gravity.g_s, seeds)


def at_rest(pos: np.ndarray, radius: np.ndarray, g: float, seeds: Sequence[int]) -> State:
    """A batch at rest with the exit closed, from given positions [k, n, 2] and radii [k, n]
    (the placement of :func:`initial_state`, or a caller's own, e.g. a lattice) under gravity
    ``g``, one seed per trial."""
    k, n = radius.shape
    return State(
        pos=np.asarray(pos, float),
        vel=np.zeros((k, n, 2)),
        radius=np.asarray(radius, float),
        alive=np.ones((k, n), bool),
        exited=np.zeros((k, n), bool),
        exit_time=np.full((k, n), np.nan),
        time=np.zeros(k),
        g=np.full(k, float(g)),
        floor=np.ones(k, bool),
        phase=np.zeros(k, np.int8),
        steps=np.zeros(k, np.int64),
        settle_steps=np.zeros(k, np.int64),
        settle_time=np.zeros(k),
        seed=np.asarray([check_seed("seeds", x) for x in seeds], np.int64),
        status=np.full(k, "", dtype="<U8"),
    )


def drop_removed(state: State) -> tuple[State, list[np.ndarray]]:
    """Take the droplets removed below the channel out of the batch's arrays.

    Each trial keeps its droplets in their order, those still in the system first; the droplet
    axis shrinks to the largest number left in any trial (in the other trials the extra slots
    hold removed droplets, masked as before). Every droplet taken out has been discharged, so
    ``n - n_exited`` (droplets left) and the empty criterion ``n_exited == n`` keep their
    meaning; what the arrays no longer hold is the exit time of each droplet taken out, which is
    returned per trial. Pairs are relabelled in the same order, every per-droplet sum runs over
    the same terms in the same order, and the sums over the droplet axis (the conjugate-gradient
    dot products) are sequential, so the trajectories are unchanged bit for bit.

    Returns:
        (state, gone): the shrunk state (its pair list is rebuilt on the next step) and, for each
        trial, the absolute exit times of the droplets taken out [time].
    """
    left = state.alive.sum(axis=1)
    keep = int(left.max(initial=0))
    order = np.argsort(~state.alive, axis=1, kind="stable")  # alive first, each in its order
    kept, out = order[:, :keep], order[:, keep:]
    if not np.take_along_axis(state.exited, out, axis=1).all():  # pragma: no cover - invariant
        raise AssertionError("a droplet removed from the system was never discharged")
    gone = [state.exit_time[t, out[t]] for t in range(state.k)]

    def take(a: np.ndarray) -> np.ndarray:
        idx = kept if a.ndim == 2 else kept[..., None]
        return np.take_along_axis(a, idx, axis=1)

    new = dataclasses.replace(
        state,
        pos=take(state.pos),
        vel=take(state.vel),
        radius=take(state.radius),
        alive=take(state.alive),
        exited=take(state.exited),
        exit_time=take(state.exit_time),
        pairs=None,
    )
    return new, gone
