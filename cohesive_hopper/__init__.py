"""cohesive-hopper: cohesive droplets clogging a tilted two-dimensional hopper.

An overdamped Durian bubble model with Asakura-Oosawa depletion cohesion, after Hoggarth, Illing,
Weeks and Dalnoki-Veress, "Clogging of cohesive particles in a two-dimensional hopper".

This module is the public API: it re-exports the names below. The package is layered, each layer a
subpackage that imports only the layers below it (``tests/test_architecture.py``):
:mod:`~cohesive_hopper.model` (what the world is), :mod:`~cohesive_hopper.engine` (how it moves),
:mod:`~cohesive_hopper.analysis` (arrays in, typed results out), :mod:`~cohesive_hopper.campaigns`
(many trials: store, sweeps, the paper's targets), :mod:`~cohesive_hopper.render` and
:mod:`~cohesive_hopper.interactive`; :mod:`~cohesive_hopper.cli` on top, which nothing imports.
``__version__`` comes from :mod:`cohesive_hopper._version`, the bottom of the package.
"""

from ._version import __version__
from .engine.backends import BACKEND_NAMES, BACKENDS, make_simulator, resolve_backend
from .engine.backends.base import Backend
from .engine.backends.numpy_backend import NumpySimulator
from .engine.diagnostics import NumericalInstabilityError
from .engine.runner import run_batch, run_trials, trial_seed
from .engine.state import State, TrialResult
from .model import presets
from .model.params import Droplets, Gravity, Hopper, Interactions, Numerics, Params, Protocol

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
    "presets",
    "trial_seed",
    "__version__",
]
