"""The compiler of the shared sources of the compiled backend: the scalar forms of the elementwise
operations, the laws and the events compiled from their one definition
(:mod:`cohesive_hopper.model.laws`, :mod:`cohesive_hopper.engine.events`), and the per-trial
pair lists of a :class:`~cohesive_hopper.State`.
"""

from __future__ import annotations

import dataclasses
import math
import types

import numpy as np

from ....model import geometry, laws
from ... import events

try:  # optional dependency: the backend registry turns this into an install hint
    import numba
except ImportError as exc:  # pragma: no cover - exercised only without numba
    raise ImportError("the 'numba' backend needs numba: pip install cohesive-hopper[fast]") from exc


#: below this many droplets the pair list is built by the O(N^2) scan (cheaper than cells)
_CELL_MIN = 64

# division by zero gives inf, as in NumPy (the laws mask such lanes with np.where)
njit = numba.njit(cache=True, nogil=True, error_model="numpy")
pnjit = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)
# inlined where it is called, in numba's IR: the helpers called once or more per engine step. An
# ordinary call passes each array as a reference-counted struct, a fixed cost per call: inlining
# them took 7.6 % off an env step (40 droplets, one thread, bit for bit the same results)
inline_njit = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")


# scalar forms of the elementwise operations of the laws and the events (NaN propagates as in
# NumPy), inlined in numba's IR: called as ordinary functions from the step's events in the
# compiled Euler loop, they cost about 3 % of a 190-droplet step (paired runs, one thread)
@inline_njit
def _where(c, x, y):  # pragma: no cover - compiled
    return x if c else y


@inline_njit
def _maximum(x, y):  # pragma: no cover - compiled
    return x if (x > y or x != x) else y


@inline_njit
def _minimum(x, y):  # pragma: no cover - compiled
    return x if (x < y or x != x) else y


@inline_njit
def _absolute(x):  # pragma: no cover - compiled
    return abs(x)


@inline_njit
def _logical_not(x):  # pragma: no cover - compiled
    return not x


#: the scalar forms of the elementwise operations of the shared sources (engine.ops)
_SCALAR_OPS = {
    "where": _where,
    "maximum": _maximum,
    "minimum": _minimum,
    "absolute": _absolute,
    "logical_not": _logical_not,
    "sqrt": math.sqrt,
    "isfinite": math.isfinite,
}


def _compile_module(module: types.ModuleType, jit=njit) -> dict[str, object]:
    """Every function defined in ``module``, compiled from its one definition.

    The functions call one another (``pair_force`` calls ``contact_force``...), so each is
    compiled as a copy of itself whose globals are those of the module with every one of its
    functions replaced by its compiled twin, and the elementwise operations by their scalar
    forms: the source text is the module's, unchanged.
    """
    ns = dict(vars(module))
    ns.update(_SCALAR_OPS)
    out: dict[str, object] = {}
    for name, f in vars(module).items():
        if isinstance(f, types.FunctionType) and f.__module__ == module.__name__:
            g = types.FunctionType(f.__code__, ns, name, f.__defaults__, f.__closure__)
            g.__qualname__ = f.__qualname__
            ns[name] = out[name] = jit(g)
    return out


_LAWS = _compile_module(laws)
_EVENTS = _compile_module(events, inline_njit)
#: the placements' sequential test (random sequential addition, jittered rows), compiled from
#: its one definition: the same positions as run by Python, about 40 times faster
_fit_attempts = njit(geometry.fit_attempts)
_pair_force = _LAWS["pair_force"]
_pair_range = _LAWS["pair_range"]
_wall_depletion_range = _LAWS["wall_depletion_range"]
_viscous_weight = _LAWS["viscous_weight"]
_wall_durian = _LAWS["wall_repulsion_durian"]
_wall_linear = _LAWS["wall_repulsion_linear"]
_wall_depletion = _LAWS["wall_depletion_force"]
_wall_viscous_weight = _LAWS["wall_viscous_weight"]
_segment_offset = _LAWS["segment_offset"]
_norm = _EVENTS["norm"]
_in_hopper = _EVENTS["in_hopper"]
_crosses_exit = _EVENTS["crosses_exit"]
_exit_time = _EVENTS["exit_time"]
_removed = _EVENTS["removed"]
_coordinate_change = _EVENTS["coordinate_change"]


@dataclasses.dataclass(frozen=True)
class TrialPairs:
    """Per-trial Verlet lists of the compiled backend (lives in ``State.pairs``).

    Attributes:
        i, j: droplet indices within the trial, i < j, sorted by (i, j) [k, cap].
        count: pairs of each trial [k] (-1: build on the next step).
        ref_pos: positions at each trial's last build [k, n, 2].
    """

    i: np.ndarray
    j: np.ndarray
    count: np.ndarray
    ref_pos: np.ndarray


# ---------------------------------------------------------------------------------------------
# Compiled kernels (one trial at a time; arrays are that trial's [n, ...] slices)
# ---------------------------------------------------------------------------------------------


@njit
def _dot(x, y):  # pragma: no cover - compiled
    """sum(x * y) over a trial's [n, 2] arrays, left to right in (droplet, coordinate) order, as
    the reference's ``np.cumsum`` (sequential, so zero entries of removed droplets, or their
    absence, do not change it)."""
    res = 0.0
    for q in range(x.shape[0]):
        res += x[q, 0] * y[q, 0]
        res += x[q, 1] * y[q, 1]
    return res
