"""Analysis of clogging data: fits of the paper's laws, error bars, cohesive lengths and paired
comparisons of numerical settings.

Pure functions on arrays; results are typed (:class:`FitResult`: value, stderr, covariance,
model). They never reach into a simulator: feed them the counts and sizes a sweep stored.
"""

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
from .paired import (
    Interval,
    OrderFit,
    PairedBinary,
    PairedReal,
    detectable_difference_independent,
    detectable_difference_paired,
    detectable_mean_difference,
    observed_order,
    paired_binary,
    paired_real,
    wilson,
)
from .stats import (
    MeanSem,
    binomial_stderr,
    clog_probability,
    mean_sem,
    poisson_error,
    wilson_interval,
)

__all__ = [
    "FitError",
    "FitResult",
    "Interval",
    "OrderFit",
    "PairedBinary",
    "PairedReal",
    "detectable_difference_independent",
    "detectable_difference_paired",
    "detectable_mean_difference",
    "observed_order",
    "paired_binary",
    "paired_real",
    "wilson",
    "MeanSem",
    "binomial_stderr",
    "clog_probability",
    "experiment_delta",
    "experiment_delta_from_ge",
    "fit_cohesion_constant",
    "fit_line_origin",
    "fit_master_pc",
    "fit_master_s",
    "fit_sigmoid",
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
