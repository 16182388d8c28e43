"""The interactive hopper: tilt the chamber and tune the cohesion live (``cohesive-hopper play``).

The program runs the real model (the engine of :func:`cohesive_hopper.make_simulator`) in real
time and follows the experiment of Hoggarth et al.: droplets fill the hopper with the exit closed,
settle, the exit opens, they discharge until the hopper empties or an arch clogs it, and rotating
the chamber past 90 degrees clears it for the next trial.

Physics controlled from the keyboard, the mouse or the sliders:

* tilt theta in [0, 120] degrees sets the effective gravity g_s = g_max sin(theta) (in the
  experiment the tilt of the chamber sets the in-plane buoyancy); it is written into the running
  state with ``state.replace(g=...)``, so it acts at once;
* cohesion phi_c: :class:`~cohesive_hopper.params.Params` are frozen, so a change rebuilds the
  simulator from the new parameters and carries the state (positions, velocities, exits, time)
  over; only the pair list is rebuilt, because the interaction range 2a is part of it;
* opening w and droplet count N change the scene itself: the hopper is rebuilt and refilled.

The heads-up display shows the cohesive length delta = sqrt(F_c / (rho g_s pi R)) in units of the
diameter d (:func:`cohesive_hopper.cohesion.delta_over_d`) and w / delta, the control parameter of
the paper's master curve, at the current g_s and phi_c.

Time stepping follows the fixed-step pattern of interactive physics programs: each frame adds
``real seconds x speed`` of simulated time owed to an accumulator, and the physics takes as many
fixed steps of dt as are owed, at most as many as fit in the frame's compute budget. The frame
rate therefore never depends on the physics, and the physics never depends on the frame rate
(only on how far it gets per second of wall time, which the display reports).

Clogs are declared, for interactivity, when every droplet above the exit moves slower than
``clog_speed x g_s`` (default 1e-3: an isolated droplet falls at g_s) *and* an arch spans the
exit: a chain of droplets in contact (for phi_c > 0: within each other's depletion range 2a)
joining the left wall to the right wall (:func:`find_arch`). The paper's criterion (1e-12 at
g_s = 0.01) is the one of :func:`cohesive_hopper.run_trials`; here the flow keeps being
integrated after a clog, so a steeper tilt can still break the arch.

pygame is imported lazily: without it :class:`Session` and :func:`find_arch` work, and
:class:`HopperApp` raises ImportError with the hint ``pip install cohesive-hopper[render]``.
Drawing goes through the shared renderer (:mod:`cohesive_hopper.render`): the app only adds its
panel (HUD, sliders, tilt gauge).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from . import geometry, presets
from .backends import make_simulator, resolve_backend
from .backends.base import Backend
from .cohesion import delta_over_d
from .diagnostics import NumericalInstabilityError
from .params import Params, g_from_tilt
from .runner import trial_seed

INSTALL_HINT = (
    "the interactive hopper needs pygame (pygame-ce); install it with "
    "`pip install cohesive-hopper[render]`"
)

TILT_MAX = 120.0  # [deg]: past 90 the chamber is cleared, as in the experiment
CLEAR_TILT = 90.0  # [deg]
PHI_C_STEPS = (0.0, 2.5e-5, 5e-5, 7.5e-5, 1e-4, 1.5e-4, 2e-4, 3e-4, 4e-4)
W_OVER_D_STEPS = tuple(round(1.5 + 0.25 * i, 2) for i in range(27))  # 1.5 ... 8 (paper 1.75 ... 6)
N_STEPS = tuple(range(10, 410, 10))
SPEED_STEPS = (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000)
MIN_BUDGET, MAX_BUDGET = 0.002, 0.04  # [s] physics per frame when the window adapts it
MAX_FRAME_DT = 0.1  # [s]: a stalled frame (window drag, start-up) does not owe more than this
DEFAULT_N = {"numpy": 50}  # interactive with the NumPy reference; 190 (the paper's) otherwise
PAPER_N = 190

PHASES = ("settling", "flowing", "clogged", "empty", "cleared")

# the key list (shown by the help overlay and in the README)
KEYS: tuple[tuple[str, str], ...] = (
    ("Up / Down", "tilt +1 / -1 deg (Shift: 5 deg)"),
    ("Right / Left", "tilt +0.2 / -0.2 deg (Shift: 1 deg)"),
    ("mouse drag", "in the hopper view: up or right tilts up"),
    ("C / Shift+C", "cohesion phi_c up / down (carries the state over)"),
    ("W / Shift+W", "opening w/d +0.25 / -0.25 (rebuilds and refills)"),
    ("N / Shift+N", "droplets N up / down in steps of 10 (rebuilds and refills)"),
    ("+ / -", "simulation speed x2 / /2 (simulated time per second)"),
    ("Space", "pause / resume"),
    ("S", "single physics step (pauses)"),
    ("O", "open the exit now (skip settling)"),
    ("F", "refill: next trial"),
    ("R", "reset with a new seed (clears the tally)"),
    ("tilt > 90 deg", "clears the hopper; back below 90 refills"),
    ("K", "colour by speed / cluster / plain"),
    ("P", "screenshot (PNG)"),
    ("G", "start / stop recording (GIF, or numbered PNGs without Pillow)"),
    ("H", "help on / off"),
    ("Esc / Q", "quit"),
)


def import_pygame() -> Any:
    """Import pygame or raise ImportError carrying the install hint."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # keep stdout to the CLI
    try:
        import pygame
    except ImportError as exc:
        raise ImportError(INSTALL_HINT) from exc
    return pygame


# ---------------------------------------------------------------------------------------------
# scene set-up
# ---------------------------------------------------------------------------------------------


def default_params(
    backend: str = "numpy",
    n: int | None = None,
    w_over_d: float = 3.0,
    phi_c: float = 1e-4,
    dt: float = 2.0,
    solver: str = "jacobi",
    integrator: str = "rk4",
) -> Params:
    """The app's scene: the paper's settings with interactive numerics.

    Args:
        backend: engine backend; it sets the default droplet count (50 with ``"numpy"``,
            the paper's 190 with a compiled backend).
        n: droplets (default by backend).
        w_over_d: opening over diameter w/d.
        phi_c: cohesion strength.
        dt: time step [t0]. The default 2 t0 (20x the paper's 0.1 t0) stays below the RK4
            stability limit of a settled packing with the jacobi solve (5.8 t0 at N = 190,
            ``docs/speed.md``); ``dt=0.1, solver="lagged"`` gives the paper's numerics.
        solver: velocity solve (``"jacobi"``: 3 warm-started sweeps, within ~1e-4 of exact).
        integrator: time integrator (the paper's classical RK4).

    Returns:
        the Params (g_s is set by the tilt at run time).
    """
    if n is None:
        n = DEFAULT_N.get(backend, PAPER_N)
    return presets.paper(n=n, w_over_d=w_over_d, phi_c=phi_c).updated(
        {"numerics.dt": dt, "solver": solver, "integrator": integrator}
    )


# ---------------------------------------------------------------------------------------------
# clog arch detection
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Arch:
    """A clogging arch: a chain of touching droplets from the left wall to the right wall.

    Attributes:
        indices: droplet indices of the arch in the trial, ordered from the left wall to the
            right wall [a].
        cluster: indices of the whole cohesive cluster holding the arch [c] (c >= a).
        mask: bool mask [n] of the arch droplets (what the renderer highlights).
        cluster_mask: bool mask [n] of the cluster.
    """

    indices: np.ndarray
    cluster: np.ndarray
    mask: np.ndarray
    cluster_mask: np.ndarray

    @property
    def size(self) -> int:
        """Droplets in the arch."""
        return len(self.indices)


def bond_gap(params: Params) -> float:
    """Largest surface gap [R] at which two droplets (or a droplet and a wall) count as bonded.

    With cohesion it is the depletion range 2a (the micelle-excluded layers overlap, so the pair
    attracts); without cohesion, a contact tolerance of 2 % of R (a static packing under gravity
    is compressed, so real contacts overlap; the tolerance only admits round-off)."""
    inter = params.interactions
    if inter.phi_c > 0 and inter.kT > 0:
        return 2.0 * inter.a
    return 0.02 * params.droplets.radius


def find_arch(
    pos: np.ndarray,
    radius: np.ndarray,
    mask: np.ndarray,
    walls: geometry.Walls,
    gap: float,
    height_weight: float = 1.0,
    y_min: float = -1.0,
) -> Arch | None:
    """The lowest arch of bonded droplets spanning the hopper from wall to wall, if any.

    Droplets i, j are bonded when |r_i - r_j| < R_i + R_j + gap; droplet i touches a wall
    object (left or right: slanted wall, exit corner and channel wall) when its centre is closer
    than R_i + gap to it. An arch is a path through the bond graph from a droplet touching the
    left wall to one touching the right wall; a spanning path is what blocks a 2D hopper. Among
    all of them the one of least cost is returned, with cost
    sum over bonds of (|r_i - r_j| + height_weight * mean height above the lowest droplet), so the
    arch found is short and low: the one right above the exit. The path is found by Dijkstra's
    algorithm (Numer. Math. 1, 269 (1959), doi:10.1007/BF01386390) on the bond graph with two
    virtual wall nodes.

    Args:
        pos: centres [n, 2] [R].
        radius: radii [n] [R].
        mask: droplets to consider [n] (alive, not yet discharged).
        walls: the hopper walls (the floor object is ignored).
        gap: bond gap (see :func:`bond_gap`) [R].
        height_weight: weight of height against length in the path cost [-].
        y_min: droplets with centres below this are ignored [R] (y = 0 is the exit).

    Returns:
        the :class:`Arch`, or None if no bonded path joins the walls.
    """
    pos = np.asarray(pos, float)
    radius = np.asarray(radius, float)
    n = len(pos)
    sel = np.flatnonzero(np.asarray(mask, bool) & (pos[:, 1] > y_min))
    m = len(sel)
    if m == 0:
        return None
    p, r = pos[sel], radius[sel]
    _, dist = geometry.closest_points(p, walls)  # [m, 3]
    left = dist[:, geometry.LEFT] < r + gap
    right = dist[:, geometry.RIGHT] < r + gap
    if not (left.any() and right.any()):
        return None
    if m > 1:
        pairs = cKDTree(p).query_pairs(2.0 * float(r.max()) + gap, output_type="ndarray")
    else:
        pairs = np.zeros((0, 2), np.int64)
    if len(pairs):
        d = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
        keep = d < r[pairs[:, 0]] + r[pairs[:, 1]] + gap
        pairs, d = pairs[keep], d[keep]
    else:
        d = np.zeros(0)
    h = p[:, 1] - p[:, 1].min() + 1.0  # > 0: csgraph reads zero weights as missing edges
    wb = d + height_weight * 0.5 * (h[pairs[:, 0]] + h[pairs[:, 1]])
    src, snk = m, m + 1
    li, ri = np.flatnonzero(left), np.flatnonzero(right)
    rows = np.concatenate([pairs[:, 0], np.full(len(li), src), ri])
    cols = np.concatenate([pairs[:, 1], li, np.full(len(ri), snk)])
    wts = np.concatenate([wb, height_weight * 0.5 * h[li], height_weight * 0.5 * h[ri]])
    graph = coo_matrix((wts, (rows, cols)), shape=(m + 2, m + 2)).tocsr()
    cost, pred = dijkstra(graph, directed=False, indices=src, return_predecessors=True)
    if not np.isfinite(cost[snk]):
        return None
    path = []
    node = pred[snk]
    while node != src:
        path.append(int(node))
        node = pred[node]
    path.reverse()  # left wall -> right wall
    bonds = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    _, label = connected_components(bonds, directed=False)
    members = np.flatnonzero(label == label[path[0]])
    arch = sel[np.asarray(path, np.int64)]
    cluster = sel[members]
    amask = np.zeros(n, bool)
    amask[arch] = True
    cmask = np.zeros(n, bool)
    cmask[cluster] = True
    return Arch(indices=arch, cluster=cluster, mask=amask, cluster_mask=cmask)


# ---------------------------------------------------------------------------------------------
# the experiment, without a window
# ---------------------------------------------------------------------------------------------


class RateMeter:
    """Frames and simulated time per second over a sliding window of wall time."""

    def __init__(self, window: float = 1.0) -> None:
        self.window = window
        self._t = 0.0
        self._hist: deque[tuple[float, float]] = deque()

    def add(self, real_dt: float, sim_dt: float) -> None:
        """Record one frame of ``real_dt`` wall seconds that advanced ``sim_dt`` of time."""
        self._t += real_dt
        self._hist.append((self._t, sim_dt))
        while len(self._hist) > 2 and self._hist[0][0] < self._t - self.window:
            self._hist.popleft()

    def rates(self) -> tuple[float, float]:
        """(frames per second, simulated time per second) over the window (0 before 2 frames)."""
        if len(self._hist) < 2:
            return 0.0, 0.0
        span = self._hist[-1][0] - self._hist[0][0]
        if span <= 0:
            return 0.0, 0.0
        frames = len(self._hist) - 1
        sim = sum(s for _, s in list(self._hist)[1:])
        return frames / span, sim / span


@dataclass
class Tally:
    """Outcomes of finished trials at fixed (phi_c, w/d, N): clog count and avalanche sizes."""

    trials: int = 0
    clogs: int = 0
    avalanches: list[int] = dataclasses.field(default_factory=list)

    def add(self, clogged: bool, avalanche: int) -> None:
        """Record one trial."""
        self.trials += 1
        self.clogs += int(clogged)
        self.avalanches.append(int(avalanche))


def _nearest(values: Sequence[float], x: float) -> int:
    return int(np.argmin(np.abs(np.asarray(values, float) - x)))


def _step_value(values: Sequence[float], x: float, step: int) -> float:
    """The value ``step`` places from the one nearest to ``x`` in the sorted ``values``."""
    i = _nearest(values, x)
    if step > 0 and values[i] > x:
        i -= 1  # values[i] is already above x: one step up lands on it
    if step < 0 and values[i] < x:
        i += 1
    return values[int(np.clip(i + step, 0, len(values) - 1))]


class Session:
    """The interactive experiment: a simulator, its state of one trial, the tilt and the clock.

    A session is the app without a window (the window only turns events into calls of these
    methods and draws), so it can be driven and tested without pygame.

    Args:
        params: the scene (default :func:`default_params` for the backend).
        backend: ``"auto"`` (numba if available, else numpy), or a backend name.
        seed: root seed; trial i of a root draws its packing from ``trial_seed(root, i)``.
        tilt_deg: initial tilt [deg] (default 30: g_s = 0.02 with g_max = 0.04).
        speed: target simulated time per wall second [time / s].
        budget: wall seconds of physics per frame at most [s].
        auto_open: open the exit as soon as the packing has settled (speed below
            ``protocol.settle_speed x g_s``).
        clog_speed: clog threshold in units of g_s (see module doc).
        warm_up: take one throw-away step at start, so a compiled backend compiles before the
            first frame.
    """

    def __init__(
        self,
        params: Params | None = None,
        backend: str = "auto",
        seed: int = 0,
        tilt_deg: float = 30.0,
        speed: float = 500.0,
        budget: float = 0.018,
        auto_open: bool = True,
        clog_speed: float = 1e-3,
        warm_up: bool = True,
    ) -> None:
        if params is not None and not isinstance(params, Params):
            raise ValueError(f"params must be a Params, got {type(params).__name__}")
        if not 0.0 <= tilt_deg <= TILT_MAX:
            raise ValueError(f"tilt_deg must lie in [0, {TILT_MAX:g}], got {tilt_deg!r}")
        if not speed > 0:
            raise ValueError(f"speed must be > 0 (simulated time per second), got {speed!r}")
        if not budget > 0:
            raise ValueError(f"budget must be > 0 seconds, got {budget!r}")
        if not 0 < clog_speed < 1:
            raise ValueError(f"clog_speed must lie in (0, 1), got {clog_speed!r}")
        self.backend = resolve_backend(backend)
        if params is None:
            params = default_params(self.backend)
        self.params = params
        self.sim: Backend = make_simulator(params, self.backend)
        self.speed = float(speed)
        self.budget = float(budget)
        self.auto_open = auto_open
        self.clog_speed = float(clog_speed)
        self._roots = np.random.default_rng(seed)
        self.root = int(seed)
        self.trial = 0
        self.tilt_deg = float(tilt_deg)
        self._tilt_below = min(self.tilt_deg, CLEAR_TILT)
        self.paused = False
        self.message = ""
        self.tally = Tally()
        self.meter = RateMeter()
        self.sim_time = 0.0  # simulated time integrated over the session
        self.frames = 0
        self._acc = 0.0
        self._step_cost = 1e-3  # wall seconds per step, running estimate
        self._delta_cache: dict[tuple[float, float], float] = {}
        self._new_packing()
        if warm_up:
            # results discarded: the first call compiles a compiled backend, the second one
            # times a step for the frame budget
            self.sim.advance(self.state, 1)
            t0 = time.perf_counter()
            self.sim.advance(self.state, 2)
            self._step_cost = max(1e-6, min(0.5 * (time.perf_counter() - t0), 1e-2))
        if self.tilt_deg > CLEAR_TILT:
            self.clear()

    # -- derived quantities ------------------------------------------------------------------
    @property
    def g(self) -> float:
        """Effective gravity g_s = g_max sin(theta) of the current tilt."""
        return max(0.0, g_from_tilt(self.tilt_deg, self.params.gravity.g_max))

    @property
    def phi_c(self) -> float:
        """Current cohesion strength."""
        return self.params.interactions.phi_c

    @property
    def w_over_d(self) -> float:
        """Current opening over diameter."""
        return self.params.hopper.w_over_d

    @property
    def n(self) -> int:
        """Droplets per trial."""
        return self.params.droplets.n

    @property
    def dt(self) -> float:
        """The fixed physics step [time]."""
        return self.sim.dt

    @property
    def time(self) -> float:
        """Simulated time of the current trial."""
        return float(self.state.time[0])

    @property
    def discharged(self) -> int:
        """Droplets discharged in the current trial."""
        return int(self.state.n_exited[0])

    @property
    def avalanche(self) -> int:
        """Droplets discharged since the exit opened or the last clog broke."""
        return self.discharged - self._avalanche_start

    @property
    def in_hopper(self) -> int:
        """Droplets above the exit."""
        return int(self.state.in_hopper[0].sum())

    @property
    def clogged(self) -> bool:
        """A clog is detected (flow stopped, arch spanning the exit)."""
        return self.phase == "clogged"

    def delta_over_d(self) -> float:
        """Cohesive length delta / d at the current g_s and phi_c (inf at g_s = 0)."""
        g = self.g
        if g <= 0:
            return math.inf
        key = (self.phi_c, g)
        if key not in self._delta_cache:
            if len(self._delta_cache) > 256:
                self._delta_cache.clear()
            self._delta_cache[key] = delta_over_d(self.params.interactions, g)
        return self._delta_cache[key]

    def w_over_delta(self) -> float:
        """w / delta (inf without cohesion, 0 at g_s = 0)."""
        d = self.delta_over_d()
        return self.w_over_d / d if d > 0 else math.inf

    def max_speed(self) -> float:
        """Fastest droplet above the exit."""
        return float(self.sim.max_speed_in_hopper(self.state)[0])

    # -- building --------------------------------------------------------------------------
    def _new_packing(self) -> None:
        seed = trial_seed(self.root, self.trial)
        state = self.sim.init([seed])
        self.state = state.replace(g=np.full(1, self.g))
        self.phase = "settling"
        self._avalanche_start = 0
        self._clog_exits = 0
        self._recorded = False
        self._counted = True  # a trial whose phi_c changed midway is not tallied
        self.arch: Arch | None = None
        self._arch_time = -1.0
        self._acc = 0.0

    def _rebuild(self, params: Params) -> None:
        self.params = params
        self.sim = make_simulator(params, self.backend)

    def set_tilt(self, deg: float) -> None:
        """Tilt the chamber to ``deg`` (clipped to [0, 120]): g_s = g_max sin(theta) at once.

        Crossing 90 degrees upward clears the hopper; coming back below 90 refills it."""
        deg = float(np.clip(deg, 0.0, TILT_MAX))
        was = self.tilt_deg
        self.tilt_deg = deg
        if deg <= CLEAR_TILT:
            self._tilt_below = deg
        self.state = self.state.replace(g=np.full(1, self.g))
        if deg > CLEAR_TILT and self.phase != "cleared":
            self.clear()
        elif deg <= CLEAR_TILT < was and self.phase == "cleared":
            self.refill()

    def tilt_by(self, ddeg: float) -> None:
        """Tilt by ``ddeg`` degrees."""
        self.set_tilt(self.tilt_deg + ddeg)

    def set_phi_c(self, phi_c: float) -> None:
        """Change the cohesion on the fly: new simulator, same state (pair list rebuilt)."""
        if phi_c == self.phi_c:
            return
        self._rebuild(self.params.updated(phi_c=float(phi_c)))
        self.state = self.state.replace(pairs=None)
        self.tally = Tally()
        self._counted = False
        self.arch = None
        self._arch_time = -1.0

    def set_w_over_d(self, w_over_d: float) -> None:
        """Change the opening: rebuild the hopper and refill it (next trial)."""
        if w_over_d == self.w_over_d:
            return
        self._rebuild(self.params.updated(w_over_d=float(w_over_d)))
        self.tally = Tally()
        self.refill()

    def set_n(self, n: int) -> None:
        """Change the droplet count: refill with ``n`` droplets (next trial)."""
        if int(n) == self.n:
            return
        self._rebuild(self.params.updated(n=int(n)))
        self.tally = Tally()
        self.refill()

    def set_speed(self, speed: float) -> None:
        """Target simulated time per wall second."""
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.speed = float(speed)

    def step_phi_c(self, step: int) -> None:
        """Move phi_c ``step`` places along :data:`PHI_C_STEPS`."""
        self.set_phi_c(_step_value(PHI_C_STEPS, self.phi_c, step))

    def step_w_over_d(self, step: int) -> None:
        """Move w/d ``step`` places along :data:`W_OVER_D_STEPS`."""
        self.set_w_over_d(_step_value(W_OVER_D_STEPS, self.w_over_d, step))

    def step_n(self, step: int) -> None:
        """Move N ``step`` places along :data:`N_STEPS`."""
        self.set_n(int(_step_value(N_STEPS, self.n, step)))

    def step_speed(self, step: int) -> None:
        """Move the speed ``step`` places along :data:`SPEED_STEPS`."""
        self.set_speed(_step_value(SPEED_STEPS, self.speed, step))

    # -- the protocol ------------------------------------------------------------------------
    def toggle_pause(self) -> None:
        """Pause or resume the physics (drawing goes on)."""
        self.paused = not self.paused
        self._acc = 0.0

    def single_step(self) -> None:
        """Pause and take exactly one physics step."""
        self.paused = True
        self._acc = 0.0
        if self.state.alive.any():
            self._advance(1)

    def open_exit(self) -> None:
        """Remove the floor now (if still settling) and start the discharge."""
        if self.phase == "settling":
            self.state = self.sim.open_exit(self.state, np.ones(1, bool))
            self.phase = "flowing"
            self._avalanche_start = 0

    def refill(self) -> None:
        """Next trial: a new random packing, exit closed. Above 90 degrees the tilt goes back to
        its last value below 90, as the chamber is rotated back."""
        self.trial += 1
        if self.tilt_deg > CLEAR_TILT:
            self.tilt_deg = self._tilt_below
        self._new_packing()

    def reset(self) -> None:
        """A new root seed: new packing, trial count and tally start over."""
        self.root = int(self._roots.integers(0, 2**31 - 1))
        self.trial = 0
        self.tally = Tally()
        if self.tilt_deg > CLEAR_TILT:
            self.tilt_deg = self._tilt_below
        self._new_packing()

    def clear(self) -> None:
        """Empty the chamber (what rotating past 90 degrees does): every droplet is removed."""
        self.state = self.state.replace(
            alive=np.zeros_like(self.state.alive), vel=np.zeros_like(self.state.vel), pairs=None
        )
        self.phase = "cleared"
        self.arch = None

    def _record(self, clogged: bool, avalanche: int) -> None:
        if not self._recorded and self._counted:
            self.tally.add(clogged, avalanche)
        self._recorded = True

    def _advance(self, n_steps: int) -> int:
        t0 = time.perf_counter()
        try:
            new = self.sim.advance(self.state, n_steps)
        except NumericalInstabilityError as exc:
            self.paused = True
            self.message = f"paused: {exc}"
            return 0
        cost = (time.perf_counter() - t0) / n_steps
        self._step_cost = 0.7 * self._step_cost + 0.3 * cost
        self.state = new
        self.sim_time += n_steps * self.dt
        self._check()
        return n_steps

    def _find_arch(self) -> Arch | None:
        st = self.state
        return find_arch(
            st.pos[0],
            st.radius[0],
            st.alive[0] & ~st.exited[0],
            self.sim.walls,
            bond_gap(self.params),
        )

    def _check(self) -> None:
        """Phase changes after steps: open when settled, detect clogs, breaks and emptying."""
        g = self.g
        if self.phase == "settling":
            if (
                self.auto_open
                and g > 0
                and (self.max_speed() < self.params.protocol.settle_speed * g)
            ):
                self.open_exit()
            return
        if self.phase not in ("flowing", "clogged"):
            return
        if self.in_hopper == 0:
            self.phase = "empty"
            self.arch = None
            self._record(False, self.n)
            return
        slow = g > 0 and self.max_speed() < self.clog_speed * g
        if self.phase == "flowing" and slow:
            self.arch = self._find_arch()
            self._arch_time = self.time
            if self.arch is not None:
                self.phase = "clogged"
                self._clog_exits = self.discharged
                self._record(True, self.avalanche)
        elif self.phase == "clogged" and self.time != self._arch_time:
            self.arch = self._find_arch()
            self._arch_time = self.time
            if self.arch is None or self.discharged > self._clog_exits:
                # the arch broke (steeper tilt, weaker cohesion): a new avalanche starts
                self.phase = "flowing"
                self._avalanche_start = self._clog_exits
                self.arch = None

    def update(self, real_dt: float) -> int:
        """Advance the clock by ``real_dt`` wall seconds and take the fixed steps owed.

        Returns:
            the number of physics steps taken.
        """
        if not real_dt >= 0:
            raise ValueError(f"real_dt must be >= 0 seconds, got {real_dt!r}")
        self.frames += 1
        taken = 0
        if not self.paused and self.state.alive.any():
            dt = self.dt
            self._acc += min(real_dt, MAX_FRAME_DT) * self.speed
            owed = int(self._acc / dt + 1e-9)
            cap = max(1, int(self.budget / self._step_cost))
            todo = min(owed, cap)
            if todo > 0:
                taken = self._advance(todo)
                self._acc -= todo * dt
            if owed > cap:
                # cannot keep up: drop the backlog instead of growing it (the frame rate stays)
                self._acc = min(self._acc, cap * dt)
        elif not self.state.alive.any():
            self._acc = 0.0
        self.meter.add(real_dt, taken * self.dt)
        return taken

    # -- display data ------------------------------------------------------------------------
    def hud(self) -> list[tuple[str, str]]:
        """The heads-up display as (label, value) rows."""
        fps, sps = self.meter.rates()
        d = self.delta_over_d()
        wd = self.w_over_delta()
        if self.clogged and self.arch is not None:
            clog = f"YES: arch of {self.arch.size}"
        else:
            clog = "no"
        rows = [
            ("backend", f"{self.backend}  N = {self.n}"),
            ("tilt", f"{self.tilt_deg:.1f} deg"),
            ("g_s", f"{self.g:.4f}  (g_max {self.params.gravity.g_max:g})"),
            ("phi_c", f"{self.phi_c:.3g}"),
            ("w/d", f"{self.w_over_d:.2f}"),
            ("delta/d", "inf" if math.isinf(d) else f"{d:.3f}"),
            ("w/delta", "inf" if math.isinf(wd) else f"{wd:.2f}"),
            ("phase", self.phase + ("  (paused)" if self.paused else "")),
            ("discharged", f"{self.discharged} / {self.n}"),
            ("avalanche", f"{self.avalanche}"),
            ("clog", clog),
            ("trials", f"{self.tally.clogs} clogged / {self.tally.trials}"),
            ("time", f"{self.time:.0f}  (dt {self.dt:g})"),
            ("frames/s", f"{fps:.0f}"),
            ("sim time/s", f"{sps:.0f}  (target {self.speed:g})"),
        ]
        return rows


# ---------------------------------------------------------------------------------------------
# the window
# ---------------------------------------------------------------------------------------------


@dataclass
class Slider:
    """A horizontal slider over a sorted list of values, or over [lo, hi] if ``values`` is None.

    ``live`` sliders apply while dragged; the others on release (a rebuild per pixel would stall
    the program)."""

    label: str
    get: Callable[[], float]
    set: Callable[[float], None]
    fmt: Callable[[float], str]
    values: Sequence[float] | None = None
    lo: float = 0.0
    hi: float = 1.0
    live: bool = False
    rect: Any = None  # pygame.Rect of the track
    preview: float | None = None

    def fraction(self, v: float) -> float:
        """Knob position in [0, 1] of the value ``v``."""
        if self.values is not None:
            return _nearest(self.values, v) / max(1, len(self.values) - 1)
        return (v - self.lo) / (self.hi - self.lo)

    def value_at(self, x: float) -> float:
        """Value under pixel column ``x``."""
        f = float(np.clip((x - self.rect.x) / max(1, self.rect.w), 0.0, 1.0))
        if self.values is not None:
            return self.values[int(round(f * (len(self.values) - 1)))]
        return self.lo + f * (self.hi - self.lo)


class Recorder:
    """Frames of a recording, kept in memory and written on stop as a GIF (Pillow) or as
    numbered PNGs (without Pillow).

    Args:
        every: keep one frame in ``every``.
        scale: resize factor of the kept frames.
        max_frames: stop keeping frames beyond this (a minute at 15 frames per second).
    """

    def __init__(self, every: int = 2, scale: float = 0.5, max_frames: int = 900) -> None:
        self.every = every
        self.scale = scale
        self.max_frames = max_frames
        self.frames: list[np.ndarray] = []
        self.active = False
        self._count = 0

    def start(self) -> None:
        """Begin a recording."""
        self.frames = []
        self.active = True
        self._count = 0

    def offer(self, pygame: Any, surface: Any) -> None:
        """Keep this frame if it is the ``every``-th one."""
        if not self.active or len(self.frames) >= self.max_frames:
            return
        if self._count % self.every == 0:
            w, h = surface.get_size()
            small = pygame.transform.smoothscale(
                surface, (max(1, int(w * self.scale)), max(1, int(h * self.scale)))
            )
            self.frames.append(pygame.surfarray.array3d(small).swapaxes(0, 1).copy())
        self._count += 1

    def stop(self, path: Path, fps: float, pygame: Any) -> Path | None:
        """Write the frames: ``path`` with suffix .gif, or a folder of PNGs without Pillow.

        Returns:
            what was written, or None if no frame was kept.
        """
        self.active = False
        if not self.frames:
            return None
        duration = int(round(1000.0 * self.every / max(fps, 1.0)))
        try:
            from PIL import Image
        except ImportError:
            folder = path.with_suffix("")
            folder.mkdir(parents=True, exist_ok=True)
            for i, fr in enumerate(self.frames):
                pygame.image.save(
                    pygame.surfarray.make_surface(fr.swapaxes(0, 1)),
                    str(folder / f"frame_{i:05d}.png"),
                )
            self.frames = []
            return folder
        gif = path.with_suffix(".gif")
        gif.parent.mkdir(parents=True, exist_ok=True)
        imgs = [Image.fromarray(fr) for fr in self.frames]
        imgs[0].save(gif, save_all=True, append_images=imgs[1:], duration=max(duration, 20), loop=0)
        self.frames = []
        return gif


PANEL_WIDTH = 330
HUD_TOP, HUD_ROW, GAUGE_HEIGHT, SLIDER_ROW = 34, 19, 62, 54  # panel layout [pixels]
BG_PANEL = (236, 236, 232)
FG_TEXT = (25, 25, 25)
FG_DIM = (105, 105, 105)
FG_ALERT = (200, 30, 30)
CLUSTER_TINT = (240, 190, 40)  # the droplets holding on to a clogging arch (paper Fig. 1c)
COLOR_MODES = ("speed", "cluster", "plain")


class HopperApp:
    """The pygame window around a :class:`Session`: events, drawing, screenshots, recording.

    Args:
        session: the experiment (default: a new :class:`Session` from ``session_kw``).
        size: window size (width, height) [pixels]; the right ``PANEL_WIDTH`` pixels hold the
            HUD and the sliders.
        fps: frame-rate cap of :meth:`run`.
        min_fps: frame rate to hold: each frame's physics budget becomes 1 / min_fps minus the
            drawing time (kept within [2, 40] ms); None keeps the session's fixed budget.
        out_dir: folder for screenshots and recordings.
        color_by: initial droplet colouring (``"speed"``, ``"cluster"``, ``"plain"``).
        **session_kw: passed to :class:`Session` when ``session`` is None.

    Raises:
        ImportError: pygame is missing (with the install hint).
    """

    def __init__(
        self,
        session: Session | None = None,
        size: tuple[int, int] = (1180, 740),
        fps: float = 60.0,
        min_fps: float | None = 40.0,
        out_dir: str | Path = ".",
        color_by: str = "speed",
        **session_kw: Any,
    ) -> None:
        pg = import_pygame()
        from .render.pygame_draw import draw
        from .render.scene import build_scene

        if color_by not in COLOR_MODES:
            raise ValueError(f"color_by must be one of {', '.join(COLOR_MODES)}; got {color_by!r}")
        width, height = (int(v) for v in size)
        if width < PANEL_WIDTH + 200 or height < 700:
            raise ValueError(f"size must be at least ({PANEL_WIDTH + 200}, 700), got {size!r}")
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps!r}")
        self.pg = pg
        self._draw_scene = draw
        self._build_scene = build_scene
        self.session = session if session is not None else Session(**session_kw)
        pg.display.init()
        pg.font.init()
        self.screen = pg.display.set_mode((width, height))
        pg.display.set_caption("cohesive-hopper")
        pg.key.set_repeat(250, 30)
        self.font = pg.font.Font(None, 21)
        self.font_small = pg.font.Font(None, 18)
        self.scene_rect = pg.Rect(0, 0, width - PANEL_WIDTH, height)
        self.panel_rect = pg.Rect(width - PANEL_WIDTH, 0, PANEL_WIDTH, height)
        self.fps = float(fps)
        if min_fps is not None and not 0 < min_fps <= 500:
            raise ValueError(f"min_fps must lie in (0, 500] or be None, got {min_fps!r}")
        self.min_fps = min_fps
        self._draw_cost = 0.005  # [s] running estimate of drawing one frame
        self.out_dir = Path(out_dir)
        self.color_by = color_by
        self.show_help = False
        self.running = True
        self.recorder = Recorder()
        self.clock = pg.time.Clock()
        self._drag_tilt = False
        self._slider: Slider | None = None
        self._shots = 0
        self.last_saved: Path | None = None
        self.sliders = self._make_sliders()

    # -- layout ------------------------------------------------------------------------------
    def _make_sliders(self) -> list[Slider]:
        s = self.session
        sliders = [
            Slider(
                "tilt [deg]",
                lambda: s.tilt_deg,
                s.set_tilt,
                lambda v: f"{v:.1f}",
                lo=0.0,
                hi=TILT_MAX,
                live=True,
            ),
            Slider("phi_c", lambda: s.phi_c, s.set_phi_c, lambda v: f"{v:.3g}", values=PHI_C_STEPS),
            Slider(
                "w/d",
                lambda: s.w_over_d,
                s.set_w_over_d,
                lambda v: f"{v:.2f}",
                values=W_OVER_D_STEPS,
            ),
            Slider(
                "droplets N",
                lambda: s.n,
                lambda v: s.set_n(int(v)),
                lambda v: f"{int(v)}",
                values=N_STEPS,
            ),
            Slider(
                "speed [time/s]",
                lambda: s.speed,
                s.set_speed,
                lambda v: f"{v:g}",
                values=SPEED_STEPS,
                live=True,
            ),
        ]
        x0 = self.panel_rect.x + 16
        y0 = HUD_TOP + HUD_ROW * len(self.session.hud()) + GAUGE_HEIGHT
        for i, sl in enumerate(sliders):
            sl.rect = self.pg.Rect(x0, y0 + SLIDER_ROW * i + 24, PANEL_WIDTH - 32, 10)
        return sliders

    # -- events ------------------------------------------------------------------------------
    def handle(self, ev: Any) -> None:
        """Act on one pygame event."""
        pg = self.pg
        if ev.type == pg.QUIT:
            self.running = False
        elif ev.type == pg.KEYDOWN:
            self._key(ev.key, getattr(ev, "mod", 0))
        elif ev.type == pg.MOUSEBUTTONDOWN and ev.button == 1:
            for sl in self.sliders:
                if sl.rect.inflate(10, 18).collidepoint(ev.pos):
                    self._slider = sl
                    self._slide(ev.pos[0])
                    return
            if self.scene_rect.collidepoint(ev.pos):
                self._drag_tilt = True
        elif ev.type == pg.MOUSEMOTION:
            if self._slider is not None:
                self._slide(ev.pos[0])
            elif self._drag_tilt:
                dx, dy = ev.rel
                self.session.tilt_by(0.25 * (dx - dy))
        elif ev.type == pg.MOUSEBUTTONUP and ev.button == 1:
            if self._slider is not None:
                sl = self._slider
                if sl.preview is not None:
                    sl.set(sl.preview)
                sl.preview = None
                self._slider = None
            self._drag_tilt = False

    def _slide(self, x: float) -> None:
        sl = self._slider
        v = sl.value_at(x)
        if sl.live:
            sl.set(v)
        else:
            sl.preview = v

    def _key(self, key: int, mod: int) -> None:
        pg, s = self.pg, self.session
        shift = bool(mod & pg.KMOD_SHIFT)
        sign = -1 if shift else 1
        if key in (pg.K_ESCAPE, pg.K_q):
            self.running = False
        elif key == pg.K_UP:
            s.tilt_by(5.0 if shift else 1.0)
        elif key == pg.K_DOWN:
            s.tilt_by(-5.0 if shift else -1.0)
        elif key == pg.K_RIGHT:
            s.tilt_by(1.0 if shift else 0.2)
        elif key == pg.K_LEFT:
            s.tilt_by(-1.0 if shift else -0.2)
        elif key == pg.K_c:
            s.step_phi_c(sign)
        elif key == pg.K_w:
            s.step_w_over_d(sign)
        elif key == pg.K_n:
            s.step_n(sign)
        elif key in (pg.K_PLUS, pg.K_EQUALS, pg.K_KP_PLUS):
            s.step_speed(+1)
        elif key in (pg.K_MINUS, pg.K_KP_MINUS):
            s.step_speed(-1)
        elif key == pg.K_SPACE:
            s.toggle_pause()
        elif key == pg.K_s:
            s.single_step()
        elif key == pg.K_o:
            s.open_exit()
        elif key == pg.K_f:
            s.refill()
        elif key == pg.K_r:
            s.reset()
        elif key == pg.K_k:
            self.color_by = COLOR_MODES[(COLOR_MODES.index(self.color_by) + 1) % len(COLOR_MODES)]
        elif key == pg.K_h:
            self.show_help = not self.show_help
        elif key == pg.K_p:
            self.screenshot()
        elif key == pg.K_g:
            self.toggle_recording()

    # -- frames ------------------------------------------------------------------------------
    def step_frame(self, real_dt: float) -> bool:
        """One frame: handle pending events, advance the physics by ``real_dt`` wall seconds,
        draw and show. Returns False once the app should quit."""
        for ev in self.pg.event.get():
            self.handle(ev)
        if not self.running:
            return False
        self.session.update(real_dt)
        t0 = time.perf_counter()
        self.draw()
        self.pg.display.flip()
        self.recorder.offer(self.pg, self.screen)
        if self.min_fps is not None:
            # the physics gets what is left of the frame after drawing (running estimate)
            self._draw_cost = 0.8 * self._draw_cost + 0.2 * (time.perf_counter() - t0)
            self.session.budget = float(
                np.clip(1.0 / self.min_fps - self._draw_cost, MIN_BUDGET, MAX_BUDGET)
            )
        return self.running

    def run(self, max_frames: int | None = None, until: str | None = None) -> dict[str, float]:
        """The main loop, capped at ``fps``; ``max_frames`` ends it early, and so does reaching
        the phase ``until`` (e.g. ``"clogged"``; headless runs).

        Returns:
            frames drawn, wall seconds, mean frames per second, simulated time per second.
        """
        t_start = time.perf_counter()
        sim0 = self.session.sim_time
        frames = 0
        self.clock.tick()
        if until is not None and until not in PHASES:
            raise ValueError(f"until must be one of {', '.join(PHASES)}; got {until!r}")
        while self.running and (max_frames is None or frames < max_frames):
            real_dt = self.clock.tick(self.fps) / 1000.0
            self.step_frame(real_dt)
            frames += 1
            if until is not None and self.session.phase == until:
                break
        wall = time.perf_counter() - t_start
        if self.recorder.active:
            self.toggle_recording()
        return {
            "frames": frames,
            "wall_s": wall,
            "fps": frames / max(wall, 1e-9),
            "sim_time_per_s": (self.session.sim_time - sim0) / max(wall, 1e-9),
        }

    def frame(self) -> np.ndarray:
        """The window's current picture [H, W, 3] uint8."""
        return self.pg.surfarray.array3d(self.screen).swapaxes(0, 1).copy()

    def _stamp(self, stem: str) -> Path:
        self._shots += 1
        return self.out_dir / f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}-{self._shots:03d}"

    def screenshot(self, path: str | Path | None = None) -> Path:
        """Save the window as PNG (default: a time-stamped name in ``out_dir``)."""
        p = Path(path) if path is not None else self._stamp("hopper").with_suffix(".png")
        p.parent.mkdir(parents=True, exist_ok=True)
        self.pg.image.save(self.screen, str(p))
        self.last_saved = p
        self.session.message = f"saved {p}"
        return p

    def toggle_recording(self) -> Path | None:
        """Start, or stop and write, a recording. Returns what was written on stop."""
        if not self.recorder.active:
            self.recorder.start()
            self._rec_path = self._stamp("hopper-rec")
            self.session.message = "recording ..."
            return None
        out = self.recorder.stop(self._rec_path, self.fps, self.pg)
        self.session.message = f"saved {out}" if out else "recording empty"
        self.last_saved = out
        return out

    def close(self) -> None:
        """Close the window."""
        self.pg.display.quit()

    # -- drawing -----------------------------------------------------------------------------
    def scene(self) -> Any:
        """The shared renderer's scene of the current state, with the clog marked: the arch
        red (the renderer's highlight), the rest of its cohesive cluster amber (as in the
        paper's Fig. 1c)."""
        s = self.session
        arch = s.arch if s.clogged else None
        scene = self._build_scene(
            s.sim,
            s.state,
            0,
            color_by=self.color_by,
            overlay_lines=[],
            highlight=None if arch is None else arch.mask,
        )
        if arch is not None:
            alive = s.state.alive[0]
            tint = (arch.cluster_mask & ~arch.mask)[alive]
            if tint.any():
                colors = scene.colors.copy()
                colors[tint] = CLUSTER_TINT
                scene = dataclasses.replace(scene, colors=colors)
        return scene

    def draw(self) -> None:
        """Draw the scene (shared renderer), the panel and, if on, the help overlay."""
        pg = self.pg
        self._draw_scene(self.screen.subsurface(self.scene_rect), self.scene())
        self._draw_panel()
        if self.show_help:
            self._draw_help()
        if self.recorder.active:
            pg.draw.circle(self.screen, FG_ALERT, (self.scene_rect.right - 18, 18), 8)

    def _text(
        self,
        txt: str,
        pos: tuple[int, int],
        color: tuple[int, int, int] = FG_TEXT,
        small: bool = False,
    ) -> None:
        font = self.font_small if small else self.font
        self.screen.blit(font.render(txt, True, color), pos)

    def _draw_panel(self) -> None:
        pg, s = self.pg, self.session
        pr = self.panel_rect
        pg.draw.rect(self.screen, BG_PANEL, pr)
        x = pr.x + 14
        self._text("cohesive hopper", (x, 10))
        y = HUD_TOP
        for label, value in s.hud():
            col = FG_ALERT if label == "clog" and s.clogged else FG_TEXT
            self._text(label, (x, y), FG_DIM)
            self._text(value, (x + 100, y), col)
            y += HUD_ROW
        self._draw_gauge(x, y)
        for sl in self.sliders:
            v = sl.preview if sl.preview is not None else sl.get()
            self._text(f"{sl.label}: {sl.fmt(v)}", (sl.rect.x, sl.rect.y - 20))
            pg.draw.rect(self.screen, (190, 190, 185), sl.rect, border_radius=4)
            kx = sl.rect.x + sl.fraction(v) * sl.rect.w
            pg.draw.circle(self.screen, (60, 90, 160), (kx, sl.rect.centery), 8)
        msg = s.message[:48]
        self._text(msg, (x, pr.bottom - 44), FG_DIM, small=True)
        self._text("H: keys   P: screenshot   G: record", (x, pr.bottom - 24), FG_DIM, small=True)

    def _draw_gauge(self, x: int, y: int) -> None:
        """Side view of the chamber: a bar at the tilt angle above the horizontal."""
        pg, s = self.pg, self.session
        cx, cy, ln = x + 10, y + 52, 44
        pg.draw.line(self.screen, FG_DIM, (cx - 4, cy), (cx + ln + 6, cy), 1)
        pg.draw.line(self.screen, FG_DIM, (cx, cy), (cx, cy - ln - 4), 1)
        a = math.radians(s.tilt_deg)
        end = (cx + ln * math.cos(a), cy - ln * math.sin(a))
        col = FG_ALERT if s.tilt_deg > CLEAR_TILT else (60, 90, 160)
        pg.draw.line(self.screen, col, (cx, cy), end, 5)
        self._text("chamber tilt (side view)", (cx + 60, cy - 30), FG_DIM, small=True)
        self._text("> 90 deg clears", (cx + 60, cy - 14), FG_DIM, small=True)

    def _draw_help(self) -> None:
        pg = self.pg
        r = self.scene_rect.inflate(-60, -60)
        box = pg.Surface(r.size, pg.SRCALPHA)
        box.fill((255, 255, 255, 225))
        self.screen.blit(box, r.topleft)
        y = r.y + 16
        self._text("keys", (r.x + 16, y))
        y += 26
        for k, what in KEYS:
            self._text(k, (r.x + 16, y))
            self._text(what, (r.x + 170, y), FG_DIM)
            y += 21


def play(
    session_kw: dict[str, Any] | None = None,
    size: tuple[int, int] = (1180, 740),
    fps: float = 60.0,
    min_fps: float | None = 40.0,
    out_dir: str | Path = ".",
    max_frames: int | None = None,
    screenshot: str | Path | None = None,
    color_by: str = "speed",
    until: str | None = None,
) -> dict[str, Any]:
    """Open the window and run until closed (or ``max_frames``, or the phase ``until``);
    optionally save a screenshot of the last frame. Returns the loop's statistics (see
    :meth:`HopperApp.run`) with the start-up time, the backend and N."""
    t0 = time.perf_counter()
    app = HopperApp(
        size=size,
        fps=fps,
        min_fps=min_fps,
        out_dir=out_dir,
        color_by=color_by,
        **(session_kw or {}),
    )
    startup = time.perf_counter() - t0
    try:
        stats: dict[str, Any] = dict(app.run(max_frames, until))
        if screenshot is not None:
            app.screenshot(screenshot)
    finally:
        app.close()
    stats["startup_s"] = startup
    stats["backend"] = app.session.backend
    stats["n"] = app.session.n
    return stats


if __name__ == "__main__":  # pragma: no cover - ``python -m cohesive_hopper.app``
    import sys

    from .cli import main

    sys.exit(main(["play", *sys.argv[1:]]))
