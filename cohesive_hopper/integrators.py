"""Explicit Runge-Kutta integrators of dx/dt = v(x), found by name.

Each method is its Butcher tableau as class data (as in scipy's ``integrate/_ivp/rk.py``); one
function (:func:`rk_step`) takes a step with any of them. The velocity field may use the last
evaluated velocity as a warm start (the ``lagged`` and ``jacobi`` solvers do), so the field is
called as ``field(x, v_guess) -> v`` and stages are evaluated in order.

Linear stability: for a relaxing mode dx/dt = -lambda x the step is stable for dt * lambda below
2 (Euler, Heun) and 2.785 (RK4) on the real axis; the stiffest mode of a packing has
lambda ~ f0 / (c R) times a geometric factor, so the limits scale with t0 (measured limits are in
``benchmarks/README.md``).

References:
    J. C. Butcher, Numerical Methods for Ordinary Differential Equations, Wiley (2016),
    doi:10.1002/9781119121534.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tableau:
    """Butcher tableau of an explicit Runge-Kutta method.

    Attributes:
        name: registry name.
        order: order of accuracy.
        a: stage coefficients (lower triangular), one tuple per stage.
        b: weights of the stages.
        stability_real: dt * lambda limit on the negative real axis.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    stability_real: float


EULER = Tableau("euler", 1, ((),), (1.0,), 2.0)
HEUN = Tableau("heun", 2, ((), (1.0,)), (0.5, 0.5), 2.0)
RK4 = Tableau(
    "rk4",
    4,
    ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    (1 / 6, 1 / 3, 1 / 3, 1 / 6),
    2.785293563405282,
)

REGISTRY: dict[str, Tableau] = {t.name: t for t in (EULER, HEUN, RK4)}


def get(name: str) -> Tableau:
    """Tableau by name; ValueError lists the known names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"integrator must be one of {', '.join(REGISTRY)}; got {name!r}") from None


Field = Callable[[np.ndarray, np.ndarray], np.ndarray]


def rk_step(
    x: np.ndarray, v_guess: np.ndarray, dt: np.ndarray, field: Field, tab: Tableau
) -> tuple[np.ndarray, np.ndarray]:
    """One explicit RK step.

    Args:
        x: positions [k, n, 2].
        v_guess: velocities of the last evaluation (warm start) [k, n, 2].
        dt: step per trial [k].
        field: ``field(x, v_guess) -> v``.
        tab: the method.

    Returns:
        (x_new, v_last): new positions and the last stage's velocities (next warm start).
    """
    h = dt[:, None, None]
    ks: list[np.ndarray] = []
    v = v_guess
    for row in tab.a:
        xs = x
        for coef, kk in zip(row, ks, strict=False):
            if coef != 0.0:
                xs = xs + (h * coef) * kk
        v = field(xs, v)
        ks.append(v)
    incr = ks[0] * tab.b[0]
    for coef, kk in zip(tab.b[1:], ks[1:], strict=True):
        incr = incr + coef * kk
    return x + h * incr, v
