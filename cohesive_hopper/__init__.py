"""cohesive-hopper: cohesive droplets clogging a tilted two-dimensional hopper.

An overdamped Durian bubble model with Asakura-Oosawa depletion cohesion, after Hoggarth, Illing,
Weeks and Dalnoki-Veress, "Clogging of cohesive particles in a two-dimensional hopper".
"""

from ._version import __version__
from .backends import BACKEND_NAMES, BACKENDS, make_simulator, resolve_backend
from .backends.base import Backend
from .backends.numpy_backend import NumpySimulator
from .diagnostics import NumericalInstabilityError
from .params import Droplets, Gravity, Hopper, Interactions, Numerics, Params, Protocol
from .runner import run_batch, run_trials, trial_seed
from .state import State, TrialResult

#: the reference engine (the ``"numpy"`` backend)
Simulator = NumpySimulator


__all__ = [
    "BACKENDS",
    "BACKEND_NAMES",
    "Backend",
    "Droplets",
    "Gravity",
    "Hopper",
    "Interactions",
    "Numerics",
    "NumericalInstabilityError",
    "NumpySimulator",
    "Params",
    "Protocol",
    "Simulator",
    "State",
    "TrialResult",
    "make_simulator",
    "resolve_backend",
    "run_batch",
    "run_trials",
    "trial_seed",
    "__version__",
]
