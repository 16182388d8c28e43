"""Cohesive lengths delta for simulations and experiments, and the master-curve abscissa.

Simulation (paper): delta = sqrt(F_c / (rho g_s pi R)), rho = 3 / (4 pi), F_c the force to pull a
pair apart from equilibrium (:mod:`cohesive_hopper.model.cohesion` for the readings of F_c).
Experiment (paper, after Ono-dit-Biot et al. 2020): delta = sqrt(A / (delta_rho g sin(theta))),
with A = F_c / (pi R) the cohesive force per unit length, proportional to the micelle
concentration C_m.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import cohesion
from ..model.params import Params


def simulation_delta_over_d(params: Params, reading: str = "equilibrium") -> float:
    """delta / d of a scene (the unit of the paper's Supplemental Table 2, right)."""
    return cohesion.delta_over_d(
        params.interactions, params.gravity.g_s, params.droplets.radius, reading
    )


def simulation_w_over_delta(params: Params, reading: str = "equilibrium") -> float:
    """w / delta of a scene, both in the same unit: (w/d) / (delta/d); inf without cohesion."""
    if params.interactions.phi_c == 0:
        return math.inf
    return params.hopper.w_over_d / simulation_delta_over_d(params, reading)


def experiment_delta(
    A: np.ndarray | float,
    delta_rho: float,
    g: float = 9.81,
    tilt_rad: np.ndarray | float = math.pi / 2,
) -> np.ndarray:
    """delta = sqrt(A / (delta_rho g sin(theta))) [m], for A [N/m], delta_rho [kg/m^3], g [m/s^2].

    Vectorised over A and tilt angle theta [rad]."""
    s = np.sin(np.asarray(tilt_rad, float))
    if np.any(s <= 0) or not delta_rho > 0 or not g > 0:
        raise ValueError("need delta_rho > 0, g > 0 and 0 < theta < pi")
    return np.sqrt(np.asarray(A, float) / (delta_rho * g * s))


def experiment_delta_from_ge(
    A_over_drho: np.ndarray | float, g_e: np.ndarray | float
) -> np.ndarray:
    """delta = sqrt((A / delta_rho) / g_e) [m] with the effective gravity g_e = g sin(theta)."""
    ge = np.asarray(g_e, float)
    if np.any(ge <= 0):
        raise ValueError("g_e must be > 0")
    return np.sqrt(np.asarray(A_over_drho, float) / ge)


def fit_cohesion_constant(g_e: np.ndarray, delta: np.ndarray) -> tuple[float, float]:
    """A / delta_rho and its standard error from (g_e, delta) pairs of one concentration.

    Least squares of delta^2 g_e = A / delta_rho (each pair gives one estimate; their mean and
    standard error are returned). Used on the paper's Supplemental Table 2 (left).
    """
    ge, d = np.asarray(g_e, float), np.asarray(delta, float)
    est = d**2 * ge
    if est.size < 2:
        return float(est.mean()), float("nan")
    return float(est.mean()), float(est.std(ddof=1) / math.sqrt(est.size))
