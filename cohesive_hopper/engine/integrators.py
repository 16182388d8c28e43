"""Explicit Runge-Kutta steps of dx/dt = v(x), with any tableau of the model.

The methods are data, their Butcher tableaux in :mod:`cohesive_hopper.model.tableaux`; here
:func:`rk_step` takes a fixed step with any tableau; :func:`embedded_step` an attempted step of an
embedded pair with its error control. The velocity field may use the last evaluated velocity as
a warm start (the ``lagged`` and ``jacobi`` solvers do), so the field is called as
``field(x, v_guess) -> v`` and stages are evaluated in order.

References:
    J. C. Butcher, Numerical Methods for Ordinary Differential Equations, Wiley (2016),
    doi:10.1002/9781119121534.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..model.tableaux import Tableau

Field = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _stages(
    x: np.ndarray, v_guess: np.ndarray, h: np.ndarray, field: Field, tab: Tableau
) -> list[np.ndarray]:
    """The stage velocities k_l = v(x + h sum_m a_lm k_m), in order, each warm-started from the
    previous one."""
    ks: list[np.ndarray] = []
    v = v_guess
    for row in tab.a:
        xs = x
        for coef, kk in zip(row, ks, strict=False):
            if coef != 0.0:
                xs = xs + (h * coef) * kk
        v = field(xs, v)
        ks.append(v)
    return ks


def _combine(ks: list[np.ndarray], weights: tuple[float, ...]) -> np.ndarray:
    """sum_l w_l k_l, summed in stage order."""
    out = ks[0] * weights[0]
    for coef, kk in zip(weights[1:], ks[1:], strict=True):
        out = out + coef * kk
    return out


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
    ks = _stages(x, v_guess, h, field, tab)
    return x + h * _combine(ks, tab.b), ks[-1]


def embedded_step(
    x: np.ndarray,
    v_guess: np.ndarray,
    dt: np.ndarray,
    field: Field,
    tab: Tableau,
    alive: np.ndarray,
    atol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One attempted step of an embedded pair with its error control.

    The error of the step is err = max over living droplets and both coordinates of
    |dt sum_l e_l k_l| / atol (a max norm, so a trial's error does not depend on the summation
    order or on other trials). The step is accepted when err <= 1; the next step is
    dt * clip(safety err^(-1/(q+1)), min_factor, max_factor) with q the embedded order and the
    constants of the tableau (Hairer, Norsett & Wanner, Solving ODEs I, section II.4,
    doi:10.1007/978-3-540-78862-1).

    Args:
        x: positions [k, n, 2].
        v_guess: warm start [k, n, 2].
        dt: attempted step per trial [k] (0 for trials that do not move).
        field: ``field(x, v_guess) -> v``.
        tab: an adaptive tableau.
        alive: droplets that count in the error norm [k, n].
        atol: absolute position tolerance per step [length].

    Returns:
        (x_new, v_last, accepted [k], dt_next [k]); x_new equals x and v_last equals v_guess
        where the step is rejected.
    """
    h = dt[:, None, None]
    ks = _stages(x, v_guess, h, field, tab)
    v = ks[-1]
    x_new = x + h * _combine(ks, tab.b)
    assert tab.e is not None
    ev = np.abs(h * _combine(ks, tab.e))
    err = np.where(alive[..., None], ev, 0.0).reshape(len(dt), -1).max(axis=1, initial=0.0) / atol
    finite = np.isfinite(err)
    accepted = finite & (err <= 1.0) & (dt > 0)
    safe = np.where(finite & (err > 0), err, 1.0)
    fac = np.where(
        err > 0,
        np.clip(tab.safety * safe ** (-tab.error_exponent), tab.min_factor, tab.max_factor),
        tab.max_factor,
    )
    fac = np.where(finite, fac, tab.min_factor)
    x_new = np.where(accepted[:, None, None], x_new, x)
    # a rejected attempt keeps the previous warm start (its velocities may be wild or non-finite)
    v = np.where(accepted[:, None, None], v, v_guess)
    return x_new, v, accepted, dt * fac
