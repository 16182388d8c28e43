"""The backend contract: what every simulator provides, and what the model's engines add.

:class:`Backend` lists everything the callers of a simulator use (the trial runner and the
protocol, the packings, the sweeps, the interactive session, the renderer and the Gymnasium
layer); every backend's simulator satisfies it (``tests/test_backends.py`` checks each one
against this list). :class:`Engine` adds what the numerical-health checks and the linear
stability analysis read of the engines that step the reference model with a tableau (the numpy
and numba backends): the tableau, the thresholds, and the reference force evaluation.

This module imports only the state, the model and the data types of the engine's pieces, so any
module may type a simulator with it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from ..model.geometry import Walls
from ..model.params import Params
from ..model.tableaux import Tableau
from .neighbors import PairList
from .state import State, TrialResult
from .velocity import Coupling


@runtime_checkable
class Backend(Protocol):
    """What a backend's simulator provides.

    Attributes:
        params: the scene it was built for.
        backend: its registry name.
        drops_removed: whether the droplet axis of its states may shrink between calls (see
            :func:`cohesive_hopper.engine.state.drop_removed`); backends that keep their own bodies
            (pymunk) keep every droplet.
        dt: the step of ``advance`` when none is given (``params.dt``) [time].
        walls: the hopper's wall segments (drawing, arches).
        v_runaway: the speed above which a step has blown up [length / time].
        placement_fit: the placements' sequential test, compiled (``None``: run as Python).
    """

    params: Params
    backend: str
    drops_removed: bool
    dt: float
    walls: Walls
    v_runaway: float
    placement_fit: Callable[..., int] | None

    def init(self, seeds: Sequence[int]) -> State:
        """A new batch, one trial per seed, exit closed (see ``state.initial_state``)."""
        ...

    def advance(self, state: State, n_steps: int, dt: float | None = None) -> State:
        """Integrate every running trial by ``n_steps`` steps; exits and removals recorded."""
        ...

    def open_exit(self, state: State, which: np.ndarray) -> State:
        """:func:`cohesive_hopper.engine.protocol.open_exit`."""
        ...

    def update_protocol(self, state: State) -> State:
        """:func:`cohesive_hopper.engine.protocol.update` with this simulator's params."""
        ...

    def result(self, state: State, t: int, wall_time: float = 0.0) -> TrialResult:
        """:func:`cohesive_hopper.engine.protocol.result`."""
        ...

    def max_speed_in_hopper(self, state: State) -> np.ndarray:
        """Largest speed above the exit per trial [k]
        (:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper`)."""
        ...

    def band_profile(
        self, state: State, edges: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`cohesive_hopper.engine.state.band_profile` (count, area, vertical velocity)."""
        ...


@runtime_checkable
class Engine(Backend, Protocol):
    """A backend that steps the reference model with a Runge-Kutta tableau (numpy, numba).

    Attributes:
        tableau: the integrator's tableau. max_jump: the largest coordinate change of a sound
            step [length]. range, skin: the pair interaction range and the Verlet skin [length].
    """

    tableau: Tableau
    max_jump: float
    range: float
    skin: float

    def forces(
        self,
        pos: np.ndarray,
        radius: np.ndarray,
        alive: np.ndarray,
        floor: np.ndarray,
        g: np.ndarray,
        pairs: PairList,
    ) -> tuple[np.ndarray, Coupling]:
        """The reference conservative forces (flat [k * n, 2]) and viscous coupling."""
        ...

    def pair_list(self, state: State) -> PairList:
        """The reference Verlet list of ``state``."""
        ...
