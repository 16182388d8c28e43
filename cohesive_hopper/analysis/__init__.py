"""Analysis of clogging data: fits of the paper's laws, error bars, cohesive lengths, arches.

Pure functions on arrays; results are typed (:class:`FitResult`: value, stderr, covariance,
model; :class:`Arch`). They never reach into a simulator: feed them the counts and sizes a sweep
stored, or the centres and radii of a packing (:mod:`~cohesive_hopper.analysis.arches`: bonds,
cohesive clusters and the clogging arch, shared by the renderer and the interactive program).
"""

from .arches import Arch, bond_gap, bonds, clusters, find_arch
from .fits import (
    FitError,
    FitResult,
    fit_line_origin,
    fit_master_pc,
    fit_master_s,
    fit_sigmoid,
    line_origin,
    master_pc,
    master_s,
    sigmoid,
    z_score,
)
from .lengths import (
    experiment_delta,
    experiment_delta_from_ge,
    fit_cohesion_constant,
    simulation_delta_over_d,
    simulation_w_over_delta,
)
from .stats import (
    MeanSem,
    binomial_stderr,
    clog_probability,
    mean_sem,
    poisson_error,
    wilson_interval,
)
from .survival import (
    Avalanches,
    avalanches,
    fit_geometric,
    fit_gompertz,
    geometric_gof,
    kaplan_meier,
    life_table,
    nelson_aalen,
    simulate_avalanches,
)

__all__ = [
    "Arch",
    "Avalanches",
    "avalanches",
    "fit_geometric",
    "fit_gompertz",
    "geometric_gof",
    "kaplan_meier",
    "life_table",
    "nelson_aalen",
    "simulate_avalanches",
    "FitError",
    "FitResult",
    "MeanSem",
    "binomial_stderr",
    "bond_gap",
    "bonds",
    "clog_probability",
    "clusters",
    "experiment_delta",
    "experiment_delta_from_ge",
    "fit_cohesion_constant",
    "fit_line_origin",
    "fit_master_pc",
    "fit_master_s",
    "fit_sigmoid",
    "find_arch",
    "line_origin",
    "master_pc",
    "master_s",
    "mean_sem",
    "poisson_error",
    "sigmoid",
    "simulation_delta_over_d",
    "simulation_w_over_delta",
    "wilson_interval",
    "z_score",
]
