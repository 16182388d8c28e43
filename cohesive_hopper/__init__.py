"""cohesive-hopper: cohesive droplets clogging a tilted two-dimensional hopper.

An overdamped Durian bubble model with Asakura-Oosawa depletion cohesion, after Hoggarth, Illing,
Weeks and Dalnoki-Veress, "Clogging of cohesive particles in a two-dimensional hopper".
"""

from .backends import BACKEND_NAMES, make_simulator, resolve_backend
from .engine import (
    NumericalInstabilityError,
    Simulator,
    State,
    TrialResult,
    run_batch,
    run_trials,
    trial_seed,
)
from .params import Droplets, Gravity, Hopper, Interactions, Numerics, Params, Protocol

__version__ = "0.1.0"

__all__ = [
    "Droplets",
    "Gravity",
    "Hopper",
    "Interactions",
    "Numerics",
    "NumericalInstabilityError",
    "Params",
    "Protocol",
    "Simulator",
    "State",
    "TrialResult",
    "BACKEND_NAMES",
    "make_simulator",
    "resolve_backend",
    "run_batch",
    "run_trials",
    "trial_seed",
    "__version__",
]
