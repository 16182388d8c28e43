"""The explicit Runge-Kutta methods of dx/dt = v(x) as data: their Butcher tableaux, by name.

Each method is its Butcher tableau as class data (as in scipy's ``integrate/_ivp/rk.py``); one
function (:func:`cohesive_hopper.engine.integrators.rk_step`) takes a step with any of them. A new
explicit method is one :class:`Tableau` constant here, listed in :data:`REGISTRY`: the parameters
accept its name (``Numerics.integrator``), and the backends that step with tableaux (numpy, numba)
run it.

Orders and linear stability (amplification factor R(z) of dx/dt = lambda x, z = dt lambda; the
step is stable while |R(z)| <= 1; on the negative real axis that is dt |lambda| below):

========  =====  ======================================  ==============================
method    order  R(z)                                    real-axis limit dt |lambda|
========  =====  ======================================  ==============================
euler     1      1 + z                                   2
heun      2      1 + z + z^2/2                           2
rk4       4      1 + z + z^2/2 + z^3/6 + z^4/24          2.785293563
bs32      3      1 + z + z^2/2 + z^3/6                   2.512745327
ssprk3    3      1 + z + z^2/2 + z^3/6                   2.512745327
========  =====  ======================================  ==============================

The stiffest mode of a packing has lambda ~ f0 / (c R) times a geometric factor, so the limits
scale with t0; :mod:`cohesive_hopper.engine.stability` computes them from the Jacobian of the
velocity field. ``bs32`` (Bogacki & Shampine 1989, doi:10.1016/0893-9659(89)90079-7) is adaptive:
each trial's step follows the error estimate of its embedded second-order solution, so that the
largest local position error of a step stays below ``numerics.rtol * R``; near the stability
limit the error control, not the user, keeps the step stable.

References:
    J. C. Butcher, Numerical Methods for Ordinary Differential Equations, Wiley (2016),
    doi:10.1002/9781119121534.
"""

from __future__ import annotations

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
        e: for an embedded pair, weights of the error estimate (b minus the weights of the
            lower-order solution); ``None`` for fixed-step methods.
        error_order: order of the embedded (lower-order) solution; sets the step-size
            exponent 1 / (error_order + 1).
        safety, min_factor, max_factor: step-size control of the adaptive methods,
            h_new = h * clip(safety * err^(-1/(q+1)), min_factor, max_factor) (Hairer, Norsett
            & Wanner, Solving ODEs I, section II.4). Every backend reads them from here.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    stability_real: float
    e: tuple[float, ...] | None = None
    error_order: int = 0
    safety: float = 0.9
    min_factor: float = 0.2
    max_factor: float = 5.0

    @property
    def adaptive(self) -> bool:
        """True for an embedded pair with error control."""
        return self.e is not None

    @property
    def stages(self) -> int:
        """Number of stages s."""
        return len(self.b)

    @property
    def a_matrix(self) -> np.ndarray:
        """The stage coefficients as a padded lower-triangular array [s, s]."""
        s = self.stages
        a = np.zeros((s, s))
        for i, row in enumerate(self.a):
            a[i, : len(row)] = row
        return a

    @property
    def b_array(self) -> np.ndarray:
        """The weights as an array [s]."""
        return np.asarray(self.b, float)

    @property
    def e_array(self) -> np.ndarray:
        """The error weights as an array [s] (zeros for a fixed-step method)."""
        return np.asarray(self.e if self.e is not None else np.zeros(self.stages), float)

    @property
    def error_exponent(self) -> float:
        """1 / (q + 1) with q the embedded order: the exponent of the step-size control."""
        return 1.0 / (self.error_order + 1)

    def amplification(self, z: np.ndarray | complex) -> np.ndarray:
        """Linear amplification factor R(z) of one step of dx/dt = lambda x, z = dt lambda.

        Computed from the tableau as R(z) = 1 + z b^T (I - z A)^{-1} 1 (exact for explicit
        methods, where it is the polynomial sum_k z^k b^T A^(k-1) 1).
        """
        s = self.stages
        a = self.a_matrix
        b = self.b_array
        z = np.asarray(z, complex)
        out = np.ones_like(z)
        term = np.ones(s)
        zk = np.ones_like(z)
        for _ in range(s):
            zk = zk * z
            out = out + zk * (b @ term)
            term = a @ term
        return out


EULER = Tableau("euler", 1, ((),), (1.0,), 2.0)
HEUN = Tableau("heun", 2, ((), (1.0,)), (0.5, 0.5), 2.0)
RK4 = Tableau(
    "rk4",
    4,
    ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
    (1 / 6, 1 / 3, 1 / 3, 1 / 6),
    2.785293563405282,
)

# Bogacki-Shampine 3(2): third-order solution from three stages; the fourth stage is evaluated
# at the new point (FSAL form) and only enters the second-order error estimate.
BS32 = Tableau(
    "bs32",
    3,
    ((), (0.5,), (0.0, 0.75), (2 / 9, 1 / 3, 4 / 9)),
    (2 / 9, 1 / 3, 4 / 9, 0.0),
    2.5127453266183286,
    e=(2 / 9 - 7 / 24, 1 / 3 - 1 / 4, 4 / 9 - 1 / 3, -1 / 8),
    error_order=2,
)

# Shu-Osher's third-order strong-stability-preserving method (SSPRK(3,3)): a convex combination
# of forward-Euler steps, x1 = x + h v(x), x2 = 3/4 x + 1/4 (x1 + h v(x1)),
# x_new = 1/3 x + 2/3 (x2 + h v(x2)), whose Butcher form is below (C. W. Shu, S. Osher,
# J. Comput. Phys. 77, 439 (1988), doi:10.1016/0021-9991(88)90177-5; S. Gottlieb, C. W. Shu,
# E. Tadmor, SIAM Rev. 43, 89 (2001), doi:10.1137/S003614450036757X). Its R(z) is the
# third-order Taylor polynomial, as for every three-stage third-order method.
SSPRK3 = Tableau(
    "ssprk3",
    3,
    ((), (1.0,), (0.25, 0.25)),
    (1 / 6, 1 / 6, 2 / 3),
    2.5127453266183286,
)

REGISTRY: dict[str, Tableau] = {t.name: t for t in (EULER, HEUN, RK4, BS32, SSPRK3)}


def get(name: str) -> Tableau:
    """Tableau by name; ValueError lists the known names."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"integrator must be one of {', '.join(REGISTRY)}; got {name!r}") from None
