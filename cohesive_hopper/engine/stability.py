"""Linear stability of the time step on a settled packing: the measurement, and the theory
re-exported from :mod:`cohesive_hopper.engine.linear_stability` (the linearised velocity field, the
linear map of one step, the limit where its spectral radius reaches 1; see that module).

:func:`settle` makes a static packing to linearise about; :func:`is_stable` asks the engine
itself whether a slightly perturbed packing relaxes back at a given dt; :func:`measure_limit`
finds the largest stable dt by bisection: below the limit the packing relaxes, above it runs
away or chatters. Measured limits agree with :func:`theory_limit` within about 1 %
(``studies/numerics/atlas_stability.py``).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.params import Params
from .backends import make_simulator
from .diagnostics import NumericalInstabilityError
from .events import settled
from .linear_stability import (  # noqa: F401  (the theory, re-exported for users of this module)
    DENSE_MAX,
    Linearisation,
    estimate_limit,
    linearise,
    spectral_radius,
    step_matrix,
    theory_limit,
)
from .state import State


def settle(
    params: Params,
    seed: int,
    speed: float = 1e-7,
    backend: str = "numba",
    max_steps: int = 200_000,
    chunk: int = 500,
) -> State:
    """A packing of one trial settled on the closed floor until its fastest droplet moves
    slower than ``speed * g_s`` (a static packing: the state to linearise about)."""
    sim = make_simulator(params, backend)
    s = sim.init([seed])
    done = 0
    while done < max_steps:
        s = sim.advance(s, chunk)
        done += chunk
        if settled(sim.max_speed_in_hopper(s)[0], params.gravity.g_s, speed):
            return s
    raise RuntimeError(f"packing did not settle to {speed} g_s within {max_steps} steps")


def is_stable(
    params: Params,
    state: State,
    dt: float,
    steps: int = 300,
    eps: float = 1e-6,
    seed: int = 0,
    backend: str = "numba",
) -> bool:
    """Whether the engine, stepping a settled packing at ``dt`` [time], relaxes a small random
    displacement (size ``eps`` [length]) instead of amplifying it.

    Stable means the velocities at the end are below those after the first step: near a static
    packing every mode decays when the step is stable and the stiffest one grows geometrically
    when it is not (then saturates into chatter). The run is made of calls of 10 steps, below
    the engine's chatter window, so the measurement does not rely on the engine's detector.
    """
    sim = make_simulator(params, backend)
    rng = np.random.default_rng(seed)
    s = state.select([0])
    live = s.alive[0]
    d = rng.standard_normal(s.pos.shape) * live[None, :, None]
    s = s.replace(pos=s.pos + eps * d / np.max(np.abs(d)))
    s1 = sim.advance(s, 2, dt=dt)
    v1 = float(np.max(np.abs(s1.vel)))
    try:
        s2 = s1
        for _ in range(max(1, steps // 10)):
            s2 = sim.advance(s2, 10, dt=dt)
    except NumericalInstabilityError:  # a blow-up counts as unstable
        return False
    v2 = float(np.max(np.abs(s2.vel)))
    return bool(np.isfinite(v2) and v2 < v1)


def measure_limit(
    params: Params,
    state: State,
    lo: float,
    hi: float,
    steps: int = 300,
    iters: int = 12,
    backend: str = "numba",
) -> float:
    """Largest stable dt [time] of the engine on ``state`` by bisection in [lo, hi]."""
    if not is_stable(params, state, lo, steps, backend=backend):
        raise ValueError(f"lo = {lo} is not stable")
    if is_stable(params, state, hi, steps, backend=backend):
        raise ValueError(f"hi = {hi} is stable")
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        if is_stable(params, state, mid, steps, backend=backend):
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)
