"""The interactive hopper's settings: its scene, and the values its keys and sliders step through.

:func:`default_params` is the scene of a :class:`~cohesive_hopper.interactive.session.Session`
and of ``cohesive-hopper play``: the paper's settings with interactive numerics. Its defaults
are the program's (the command line's options default to them). The ``*_STEPS`` ladders are the
values the keys and sliders of the window step through (:func:`step_value`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..engine.backends import resolve_backend
from ..model import presets
from ..model.params import Interactions, Params

PHI_C_STEPS = (0.0, 2.5e-5, 5e-5, 7.5e-5, 1e-4, 1.5e-4, 2e-4, 3e-4, 4e-4)
W_OVER_D_STEPS = tuple(round(1.5 + 0.25 * i, 2) for i in range(27))  # 1.5 ... 8 (paper 1.75 ... 6)
N_STEPS = tuple(range(10, 410, 10))
SPEED_STEPS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000)
DEFAULT_N = {"numpy": 50}  # interactive with the NumPy reference; 190 (the paper's) otherwise
PAPER_N = 190


def default_params(
    backend: str = "numpy",
    n: int | None = None,
    w_over_d: float = 3.0,
    phi_c: float = Interactions.phi_c,
    dt: float = 2.0,
    solver: str = "jacobi",
    integrator: str = "rk4",
) -> Params:
    """The app's scene: the paper's settings with interactive numerics.

    Args:
        backend: engine backend (a name of :data:`cohesive_hopper.BACKEND_NAMES`, ``"auto"``
            resolved by :func:`cohesive_hopper.resolve_backend`); it sets the default droplet
            count (50 with ``"numpy"``, the paper's 190 with a compiled backend).
        n: droplets (default by backend).
        w_over_d: opening over diameter w/d.
        phi_c: cohesion strength (default: the model's, :class:`~cohesive_hopper.Interactions`).
        dt: time step [t0]. The default 2 t0 (20x the paper's 0.1 t0) stays below the RK4
            stability limit of a settled packing with the jacobi solve (5.8 t0 at N = 190,
            ``docs/speed.md``); ``dt=0.1, solver="lagged"`` gives the paper's numerics.
        solver: velocity solve (``"jacobi"``: 3 warm-started sweeps, within ~1e-4 of exact).
        integrator: time integrator (the paper's classical RK4).

    Returns:
        the Params (g_s is set by the tilt at run time).
    """
    if n is None:
        n = DEFAULT_N.get(resolve_backend(backend), PAPER_N)
    return presets.paper(n=n, w_over_d=w_over_d, phi_c=phi_c).updated(
        {"numerics.dt": dt, "solver": solver, "integrator": integrator}
    )


def nearest_index(values: Sequence[float], x: float) -> int:
    """Index of the entry of ``values`` nearest to ``x`` (the first one on a tie)."""
    return int(np.argmin(np.abs(np.asarray(values, float) - x)))


def step_value(values: Sequence[float], x: float, step: int) -> float:
    """The value ``step`` places from the one nearest to ``x`` in the sorted ``values``."""
    i = nearest_index(values, x)
    if step > 0 and values[i] > x:
        i -= 1  # values[i] is already above x: one step up lands on it
    if step < 0 and values[i] < x:
        i += 1
    return values[int(np.clip(i + step, 0, len(values) - 1))]
