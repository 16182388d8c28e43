"""Linear stability of the time step on a settled packing: measurement (and the theory,
re-exported from :mod:`cohesive_hopper.linear_stability`).

Near a static packing x* the overdamped field is linear in the displacement dx = x - x*:
the conservative forces change by -H dx (H = -dF/dx, the Hessian of the energy, found here by
central differences of the forces), and the velocity solve turns forces into velocities:

* ``exact``:  v = A^-1 F, so dv = J dx with J = -A^-1 H (A = c diag(R^2) + b L, the viscous
  matrix; its change with x multiplies v ~ 0 and drops out);
* ``none``:   J = -H / (c R^2);
* ``lagged`` / ``jacobi``: each evaluation does ``sweeps`` Jacobi sweeps
  v <- D^-1 (F + N v) from the previous evaluation's v (D the diagonal of A, N its neighbour part),
  so the velocity is part of the state: the step is a linear map of (dx, dv).

For ``exact`` and ``none`` the eigenvalues lambda of J are real and negative (J is similar to
the symmetric -A^-1/2 H A^-1/2), and a method with amplification R(z) is stable while
|R(dt lambda)| <= 1 for all of them: dt_max = x_R / |lambda|_max with x_R the method's real-axis
limit (:attr:`cohesive_hopper.integrators.Tableau.stability_real`). For every solver,
:func:`step_matrix` builds the linear map of one whole step (stages, warm starts and sweeps
included) and :func:`theory_limit` finds the largest dt with spectral radius <= 1; for ``exact``
and ``none`` the two agree.

:func:`measure_limit` finds the largest stable dt of the engine itself by bisection: a settled
packing, slightly perturbed, relaxes back below the limit and runs away (or chatters) above.
"""

from __future__ import annotations

import math

import numpy as np

from .backends import make_simulator
from .diagnostics import NumericalInstabilityError
from .linear_stability import (  # noqa: F401  (the theory, re-exported for users of this module)
    DENSE_MAX,
    Linearisation,
    estimate_limit,
    linearise,
    spectral_radius,
    step_matrix,
    theory_limit,
)
from .params import Params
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
        if sim.max_speed_in_hopper(s)[0] < speed * params.gravity.g_s:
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
