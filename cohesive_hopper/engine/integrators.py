"""Explicit Runge-Kutta steps of dx/dt = v(x): each method an object built from its tableau.

As in scipy's ``integrate/_ivp/rk.py``, a method is its Butcher tableau as class data
(:mod:`cohesive_hopper.model.tableaux`) and a base class, :class:`RungeKutta`, owns the step: the
stage loop, the update, the error estimate and step control of an embedded pair, and the
counters (:attr:`~RungeKutta.nfev`, :attr:`~RungeKutta.n_accepted`,
:attr:`~RungeKutta.n_rejected`). :data:`METHODS` finds a method by name; :func:`make_integrator`
builds one for any tableau, so a new explicit method is one tableau.

The step is made of the functions below; the NumPy reference runs them, and the compiled backend
(:mod:`cohesive_hopper.engine.backends.numba_backend`) runs the same stage loop as loops of its
own over one trial, with the tableau's coefficient arrays:

* :func:`stage_value`, :func:`combine`, :func:`advanced`, :func:`error_size` are the arithmetic of
  one coordinate of one droplet (elementwise: NumPy applies them to whole ``[k, n, 2]``
  arrays); :func:`step_control` is the error control of one trial (elementwise over trials);
* :func:`stages` (the stage loop) and :func:`attempt` (one attempted step: stages, update, error,
  control, accept or reject) are written on top of a few array operations,
  :func:`stage_points`, :func:`advanced_points`, :func:`error_norm`, :func:`choose` and
  :func:`per_point`, whose NumPy forms are here.

The velocity field may use the last evaluated velocity as a warm start (the ``lagged`` and
``jacobi`` solvers do), so stages are evaluated in order, each starting from the previous one.

References:
    J. C. Butcher, Numerical Methods for Ordinary Differential Equations, Wiley (2016),
    doi:10.1002/9781119121534.
    E. Hairer, S. P. Norsett, G. Wanner, Solving Ordinary Differential Equations I, Springer
    (1993), section II.4 (step-size control), doi:10.1007/978-3-540-78862-1.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ..model import tableaux
from ..model.tableaux import Tableau
from .ops import absolute, isfinite, maximum, minimum, where

Field = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: a velocity field as the stage loop calls it: ``field(ctx, x, v_guess, out) -> v``; the result
#: may be ``out`` filled in place (the compiled backend) or ``out`` assigned (NumPy)
StageField = Callable[[Any, np.ndarray, np.ndarray, np.ndarray], np.ndarray]

#: a method's numbers, as every backend's step reads them: the padded tableau ``a`` [s, s],
#: ``b`` [s], ``e`` [s] (zeros for a fixed-step method), ``adaptive``, and the error control:
#: the tolerance ``atol`` [length], ``safety``, ``exponent`` 1 / (q + 1), ``min_factor``,
#: ``max_factor``
Method = namedtuple("Method", "a b e adaptive atol safety exponent min_factor max_factor")


# ---------------------------------------------------------------------------------------------
# The arithmetic, elementwise (one coordinate of one droplet, or whole arrays)
# ---------------------------------------------------------------------------------------------


def stage_value(x: Any, k: Any, a_s: np.ndarray, h: Any, s: int) -> Any:
    """Stage point x + sum_{l < s} (h a_sl) k_l, in stage order, zero coefficients skipped.

    Args:
        x: a coordinate (or an array of them). k: the stage values, indexed by stage first
            (``k[l]`` matches ``x``). a_s: row s of the padded tableau. h: the step. s: stage.
    """
    xs = x
    for l in range(s):
        coef = a_s[l]
        if coef != 0.0:
            xs = xs + (h * coef) * k[l]
    return xs


def combine(k: Any, w: np.ndarray) -> Any:
    """sum_l w_l k_l, summed in stage order (``k`` indexed by stage first)."""
    out = k[0] * w[0]
    for l in range(1, w.shape[0]):
        out = out + w[l] * k[l]
    return out


def advanced(x: Any, k: Any, b: np.ndarray, h: Any) -> Any:
    """The step's new coordinate x + h sum_l b_l k_l."""
    return x + h * combine(k, b)


def error_size(k: Any, e: np.ndarray, h: Any) -> Any:
    """Size |h sum_l e_l k_l| of the embedded error estimate of a coordinate [length]."""
    return absolute(h * combine(k, e))


def step_control(
    err: Any, h: Any, safety: float, exponent: float, min_factor: float, max_factor: float
) -> tuple[Any, Any]:
    """Accept or reject an attempted step of an embedded pair, and the next step.

    The step is accepted when its error ``err`` (in units of the tolerance) is finite and <= 1
    and ``h`` > 0; the next step is h clip(safety err^(-exponent), min_factor, max_factor)
    (max_factor for a zero error, min_factor for a non-finite one; 0 where h = 0).

    Returns:
        (accepted, next step), elementwise over trials.
    """
    finite = isfinite(err)
    accepted = finite & (err <= 1.0) & (h > 0.0)
    safe = where(finite & (err > 0.0), err, 1.0)
    grow = minimum(maximum(safety * safe ** (-exponent), min_factor), max_factor)
    fac = where(finite, where(err > 0.0, grow, max_factor), min_factor)
    return accepted, where(h > 0.0, h * fac, 0.0)


# ---------------------------------------------------------------------------------------------
# The array operations of the step (NumPy forms; the compiled backend has loops of its own)
# ---------------------------------------------------------------------------------------------


def per_point(h: np.ndarray) -> np.ndarray:
    """A per-trial value [k] broadcast over the droplets and coordinates [k, 1, 1]."""
    return h[:, None, None]


def stage_points(
    x: np.ndarray, ks: np.ndarray, a_s: np.ndarray, h: np.ndarray, s: int, out: Any
) -> np.ndarray:
    """:func:`stage_value` of every coordinate (NumPy: a new array; ``out`` is unused)."""
    return stage_value(x, ks, a_s, h, s)


def advanced_points(
    x: np.ndarray, ks: np.ndarray, b: np.ndarray, h: np.ndarray, out: Any
) -> np.ndarray:
    """:func:`advanced` of every coordinate (NumPy: a new array; ``out`` is unused)."""
    return advanced(x, ks, b, h)


def error_norm(ks: np.ndarray, e: np.ndarray, h: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """Error of each trial's step [k]: the largest :func:`error_size` over its living droplets
    and both coordinates (a max norm, so a trial's error does not depend on summation order or
    on other trials; NaN propagates)."""
    size = np.where(alive[..., None], error_size(ks, e, h), 0.0)
    return size.reshape(alive.shape[0], -1).max(axis=1, initial=0.0)


def choose(accepted: np.ndarray, new: np.ndarray, old: np.ndarray) -> np.ndarray:
    """``new`` for the trials whose step is accepted, ``old`` for the others."""
    return np.where(accepted[:, None, None], new, old)


# ---------------------------------------------------------------------------------------------
# The step, on those operations
# ---------------------------------------------------------------------------------------------


def stages(
    x: Any, v: Any, h: Any, a: np.ndarray, field: StageField, ctx: Any, ks: Any, xs: Any
) -> Any:
    """The stage velocities k_s = v(x + h sum_{l < s} a_sl k_l), in order, into ``ks`` [s, ...].

    Stage s starts its velocity solve from stage s - 1's velocity, stage 0 from ``v``; ``xs``
    is room for a stage point. Returns the last stage's velocity (the next warm start)."""
    for s in range(a.shape[0]):
        xst = x if s == 0 else stage_points(x, ks, a[s], h, s, xs)
        v = field(ctx, xst, v, ks[s])
    return v


def attempt(
    x: Any,
    v: Any,
    h: Any,
    m: Any,
    field: StageField,
    ctx: Any,
    alive: Any,
    ks: Any,
    xs: Any,
    xn: Any,
) -> tuple[Any, Any, Any, Any]:
    """One attempted step of every trial of the batch.

    Args:
        x: positions. v: warm start (the last evaluated velocities). h: step of each trial (0:
            the trial does not move). m: the :data:`Method`. field, ctx: the velocity field
            ``field(ctx, x, v_guess, out)``. alive: droplets that count in the error norm.
        ks, xs, xn: room for the stage velocities, a stage point and the new positions.

    Returns:
        (new positions, last velocities, step taken, next step). A fixed-step method takes h;
        an adaptive one takes it only where :func:`step_control` accepts the step (else the
        trial stays where it was, with its warm start, and takes 0) and proposes the next.
    """
    hp = per_point(h)
    v_last = stages(x, v, hp, m.a, field, ctx, ks, xs)
    x_new = advanced_points(x, ks, m.b, hp, xn)
    if not m.adaptive:
        return x_new, v_last, h, h
    err = error_norm(ks, m.e, hp, alive) / m.atol
    ok, h_next = step_control(err, h, m.safety, m.exponent, m.min_factor, m.max_factor)
    # a rejected attempt keeps the previous warm start (its velocities may be wild or non-finite)
    return choose(ok, x_new, x), choose(ok, v_last, v), where(ok, h, 0.0), h_next


def _array_field(ctx: Field, x: np.ndarray, v_guess: np.ndarray, out: np.ndarray) -> np.ndarray:
    """A field ``f(x, v_guess) -> v`` as the stage loop calls it (the result stored in out)."""
    out[...] = ctx(x, v_guess)
    return out


# ---------------------------------------------------------------------------------------------
# The methods
# ---------------------------------------------------------------------------------------------


class RungeKutta:
    """An explicit Runge-Kutta method: its tableau (class data), its step and its counters.

    Args:
        atol: absolute position tolerance of one step [length] (adaptive methods; the engines
            pass ``numerics.rtol * R``).

    Attributes:
        tableau: the method's Butcher tableau.
        method: the numbers every backend's step reads (:data:`Method`).
        nfev: velocity-field evaluations (stages of attempted steps, summed over trials).
        n_accepted, n_rejected: attempted steps accepted and rejected (summed over trials).
    """

    tableau: ClassVar[Tableau]

    def __init__(self, atol: float = 1.0) -> None:
        tab = self.tableau
        self.method = Method(
            a=tab.a_matrix,
            b=tab.b_array,
            e=tab.e_array,
            adaptive=tab.adaptive,
            atol=float(atol),
            safety=tab.safety,
            exponent=tab.error_exponent,
            min_factor=tab.min_factor,
            max_factor=tab.max_factor,
        )
        self.nfev = 0
        self.n_accepted = 0
        self.n_rejected = 0

    @property
    def name(self) -> str:
        """The registry name of the method."""
        return self.tableau.name

    @property
    def order(self) -> int:
        """Order of accuracy."""
        return self.tableau.order

    @property
    def adaptive(self) -> bool:
        """True for an embedded pair with error control."""
        return self.tableau.adaptive

    @property
    def stages(self) -> int:
        """Number of stages."""
        return self.tableau.stages

    def count(self, attempted: int, accepted: int) -> None:
        """Add ``attempted`` steps, ``accepted`` of them accepted, to the counters (the
        compiled backend reports its kernel's counts here)."""
        self.nfev += self.stages * int(attempted)
        self.n_accepted += int(accepted)
        self.n_rejected += int(attempted) - int(accepted)

    def step(
        self,
        x: np.ndarray,
        v: np.ndarray,
        h: np.ndarray,
        field: Field,
        alive: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One attempted step of every trial of a batch (:func:`attempt`).

        Args:
            x: positions [k, n, 2]. v: warm start [k, n, 2]. h: step per trial [k] (0: the
                trial does not move). field: ``field(x, v_guess) -> v`` [k, n, 2].
            alive: droplets that count in the error norm [k, n] (default: all).

        Returns:
            (new positions, last velocities [k, n, 2], step taken [k], next step [k]).
        """
        h = np.asarray(h, float)
        if alive is None:
            alive = np.ones(x.shape[:2], bool)
        ks = np.empty((self.stages, *x.shape))
        out = attempt(x, v, h, self.method, _array_field, field, alive, ks, None, None)
        moved = h > 0
        self.count(np.count_nonzero(moved), np.count_nonzero(moved & (out[2] > 0)))
        return out


class Euler(RungeKutta):
    """Explicit Euler, order 1."""

    tableau = tableaux.EULER


class Heun(RungeKutta):
    """Heun's method (explicit trapezoid), order 2."""

    tableau = tableaux.HEUN


class RK4(RungeKutta):
    """The classical fourth-order Runge-Kutta method."""

    tableau = tableaux.RK4


class BS32(RungeKutta):
    """Bogacki-Shampine 3(2), adaptive (doi:10.1016/0893-9659(89)90079-7)."""

    tableau = tableaux.BS32


def method_class(tab: Tableau) -> type[RungeKutta]:
    """A :class:`RungeKutta` class whose tableau is ``tab`` (a method made of its tableau)."""
    return type(tab.name, (RungeKutta,), {"tableau": tab, "__doc__": f"The {tab.name} method."})


_NAMED = {m.tableau.name: m for m in (Euler, Heun, RK4, BS32)}
#: the methods by name, one per tableau of :data:`cohesive_hopper.model.tableaux.REGISTRY`: the
#: classes above, and for any other tableau of the registry a class made of it (a new method is
#: one tableau)
METHODS: dict[str, type[RungeKutta]] = {
    name: _NAMED[name] if name in _NAMED else method_class(tab)
    for name, tab in tableaux.REGISTRY.items()
}


def make_integrator(method: str | Tableau, atol: float = 1.0) -> RungeKutta:
    """The integrator of a method name, or of any tableau (a new class of it is made)."""
    tab = method if isinstance(method, Tableau) else tableaux.get(method)
    cls = METHODS.get(tab.name)
    if cls is None or cls.tableau is not tab:
        cls = method_class(tab)
    return cls(atol)


def rk_step(
    x: np.ndarray, v_guess: np.ndarray, dt: np.ndarray, field: Field, tab: Tableau
) -> tuple[np.ndarray, np.ndarray]:
    """One step with the tableau ``tab`` taken in full, without error control (for studies of
    order and stability): (new positions [k, n, 2], last stage's velocities)."""
    method = make_integrator(tab).method._replace(adaptive=False)
    ks = np.empty((tab.stages, *x.shape))
    dt = np.asarray(dt, float)
    x_new, v, _, _ = attempt(x, v_guess, dt, method, _array_field, field, None, ks, None, None)
    return x_new, v
