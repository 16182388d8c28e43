"""Analysis of clogging data: fits of the paper's laws, error bars, cohesive lengths, arches,
clog hazards, paired comparisons of numerical settings, chi2 profiles and the statistics of the
calibration against the paper's Supplemental Tables 1 and 2.

Pure functions on arrays; results are typed (:class:`FitResult`: value, stderr, covariance,
model; :class:`Arch`). They never reach into a simulator: feed them the counts and sizes a sweep
stored, or the centres and radii of a packing (:mod:`~cohesive_hopper.analysis.arches`: bonds,
cohesive clusters and the clogging arch, shared by the renderer and the interactive program).
:mod:`~cohesive_hopper.analysis.profile` finds the minimum of a chi2 profile
(:class:`ProfileEstimate`); :mod:`~cohesive_hopper.analysis.table_fits` holds chi2 of a model
against Supplemental Tables 1 and 2, the kT Table 2 sets, its own minimum and Birge ratio
(imported from the module: ``from cohesive_hopper.analysis import table_fits``).

May import: :mod:`cohesive_hopper.model` and :mod:`cohesive_hopper.engine` (it needs only the
model today); never campaigns, render, interactive or the command line, which build on it
(``tests/test_architecture.py``). lifelines and matplotlib are imported lazily, where used.
"""

from .arches import Arch, bond_gap, bonds, clusters, find_arch
from .fits import (
    FitError,
    FitResult,
    binomial_deviance,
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
from .paired import (
    Interval,
    OrderFit,
    PairedBinary,
    PairedReal,
    detectable_difference_independent,
    detectable_difference_paired,
    detectable_mean_difference,
    independent_difference,
    observed_order,
    paired_binary,
    paired_real,
    wilson,
)
from .profile import ProfileEstimate, profile_minimum, spline_minimum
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
    BinnedHazard,
    avalanches,
    binned_hazard,
    exposure_coordinate,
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
    "BinnedHazard",
    "avalanches",
    "binned_hazard",
    "exposure_coordinate",
    "fit_geometric",
    "fit_gompertz",
    "geometric_gof",
    "kaplan_meier",
    "life_table",
    "nelson_aalen",
    "simulate_avalanches",
    "FitError",
    "FitResult",
    "Interval",
    "OrderFit",
    "PairedBinary",
    "PairedReal",
    "ProfileEstimate",
    "detectable_difference_independent",
    "detectable_difference_paired",
    "detectable_mean_difference",
    "independent_difference",
    "observed_order",
    "paired_binary",
    "paired_real",
    "wilson",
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
    "binomial_deviance",
    "find_arch",
    "line_origin",
    "master_pc",
    "master_s",
    "mean_sem",
    "poisson_error",
    "profile_minimum",
    "sigmoid",
    "simulation_delta_over_d",
    "simulation_w_over_delta",
    "spline_minimum",
    "wilson_interval",
    "z_score",
]
