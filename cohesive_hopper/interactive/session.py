"""The interactive experiment without a window: a simulator, one trial's state, the tilt, a clock.

A :class:`Session` is the interactive hopper (:mod:`cohesive_hopper.interactive.app`) minus its
window: the window only turns events into calls of its methods and draws, so a session can be driven
and tested without pygame. It follows the experiment of Hoggarth et al.: droplets fill the hopper
with the exit closed, settle, the exit opens, they discharge until the hopper empties or an arch
clogs it, and rotating the chamber past 90 degrees clears it for the next trial.

Physics under control:

* tilt theta in [0, 120] degrees sets the effective gravity g_s = g_max sin(theta)
  (:func:`cohesive_hopper.model.params.g_from_tilt`; in the experiment the tilt of the chamber sets
  the in-plane buoyancy); it is written into the running state with ``state.replace(g=...)``, so
  it acts at once;
* cohesion phi_c: :class:`~cohesive_hopper.model.params.Params` are frozen, so a change rebuilds the
  simulator from the new parameters and carries the state (positions, velocities, exits, time)
  over; only the pair list is rebuilt, because the interaction range 2a is part of it;
* opening w and droplet count N change the scene itself: the hopper is rebuilt and refilled.

The scene a session starts from, and the values its keys and sliders step through, are
:mod:`cohesive_hopper.interactive.settings`.

Time stepping follows the fixed-step pattern of interactive physics programs: each frame adds
``real seconds x speed`` of simulated time owed to an accumulator, and the physics takes as many
fixed steps of dt as are owed, at most as many as fit in the frame's compute budget. The frame
rate therefore never depends on the physics, and the physics never depends on the frame rate
(only on how far it gets per second of wall time, which :class:`RateMeter` reports).

Phases (:attr:`Session.phase`) are the engine's where they mean the same, plus two of the
session's own:

* ``SETTLING``, ``DISCHARGING`` (the engine's; named ``"settling"``, ``"flowing"``): exit
  closed; exit open and droplets flowing;
* ``CLOGGED`` (the session's own): every droplet above the exit moves slower than
  ``stall_speed x g_s`` (default 1e-3: an isolated droplet falls at g_s) *and* an arch spans the
  exit (:func:`cohesive_hopper.analysis.arches.find_arch`). Unlike the engine's clog it does not
  end the trial: the flow keeps being integrated, so a steeper tilt can still break the arch
  (back to ``DISCHARGING``). The paper's criterion (1e-12 at g_s = 0.01) is the one of
  :func:`cohesive_hopper.run_trials`;
* ``DONE`` (the engine's; named ``"empty"``): the hopper has emptied, the only way a trial ends
  by itself here;
* ``CLEARED`` (the session's own): the chamber was emptied by rotating it past 90 degrees.

:data:`PHASE_NAMES` gives their names (HUD, ``--until`` of ``cohesive-hopper play``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..analysis.arches import Arch, bond_gap, find_arch
from ..engine import events, protocol
from ..engine.backends import make_simulator, resolve_backend
from ..engine.contract import Backend
from ..engine.diagnostics import NumericalInstabilityError
from ..engine.runner import trial_seed
from ..engine.state import DISCHARGING, DONE, SETTLING
from ..model.checks import check_bool, check_real, check_seed
from ..model.cohesion import delta_over_d
from ..model.params import Params, g_from_tilt
from .settings import (
    N_STEPS,
    PHI_C_STEPS,
    SPEED_STEPS,
    W_OVER_D_STEPS,
    default_params,
    step_value,
)

#: the session's own phases, numbered after the engine's so that no two phases share a value
CLOGGED = max(SETTLING, DISCHARGING, DONE) + 1
CLEARED = CLOGGED + 1
#: phase -> name, in the order of a trial
PHASE_NAMES: dict[int, str] = {
    SETTLING: "settling",
    DISCHARGING: "flowing",
    CLOGGED: "clogged",
    DONE: "empty",
    CLEARED: "cleared",
}

TILT_MAX = 120  # [deg]: past 90 the chamber is cleared, as in the experiment
CLEAR_TILT = 90  # [deg]
MAX_FRAME_DT = 0.1  # [s]: a stalled frame (window drag, start-up) does not owe more than this


def phase_value(phase: int | str) -> int:
    """The phase constant of ``phase``, given as a constant or as its name in
    :data:`PHASE_NAMES`; anything else is a ValueError listing the names."""
    if isinstance(phase, str):
        for value, name in PHASE_NAMES.items():
            if name == phase:
                return value
    elif isinstance(phase, (int, np.integer)) and not isinstance(phase, bool):
        if int(phase) in PHASE_NAMES:
            return int(phase)
    raise ValueError(
        f"phase must be one of {', '.join(PHASE_NAMES.values())} (or its constant); got {phase!r}"
    )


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
        stall_speed: the flow counts as stalled once every droplet above the exit moves slower
            than ``stall_speed x g_s`` [-], in (0, 1); a stall with an arch across the exit is the
            session's clog (module doc). Not the protocol's ``Params.protocol.clog_speed``.
        warm_up: take one throw-away step at start, so a compiled backend compiles before the
            first frame.

    Attributes:
        phase: ``SETTLING``, ``DISCHARGING``, ``CLOGGED``, ``DONE`` or ``CLEARED`` (module doc).
        state: the simulator's state of the current trial (a batch of one).
        arch: the :class:`~cohesive_hopper.analysis.arches.Arch` of the current clog, or None.
        tally: outcomes of the finished trials at the current (phi_c, w/d, N).

    Raises:
        ValueError, TypeError: an argument out of range or of the wrong type (one line naming
            it), before the simulator is built.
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
        stall_speed: float = 1e-3,
        warm_up: bool = True,
    ) -> None:
        if params is not None and not isinstance(params, Params):
            raise ValueError(f"params must be a Params, got {type(params).__name__}")
        # every argument is checked before the (possibly compiling) simulator is built
        tilt_deg = check_real("tilt_deg", tilt_deg, 0, TILT_MAX)
        speed = check_real("speed", speed, 0, None, lo_open=True)
        budget = check_real("budget", budget, 0, None, lo_open=True)
        stall_speed = check_real("stall_speed", stall_speed, 0, 1, lo_open=True, hi_open=True)
        seed = check_seed("seed", seed)
        self.auto_open = check_bool("auto_open", auto_open)
        warm_up = check_bool("warm_up", warm_up)
        self.backend = resolve_backend(backend)
        if params is None:
            params = default_params(self.backend)
        self.params = params
        self.sim: Backend = make_simulator(params, self.backend)
        self.speed = speed
        self.budget = budget
        self.stall_speed = stall_speed
        self._roots = np.random.default_rng(seed)
        self.root = seed
        self.trial = 0
        self.tilt_deg = tilt_deg
        self._tilt_below = float(min(self.tilt_deg, CLEAR_TILT))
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
    def phase_name(self) -> str:
        """The name of the current phase (:data:`PHASE_NAMES`)."""
        return PHASE_NAMES[self.phase]

    @property
    def clogged(self) -> bool:
        """A clog is detected (flow stopped, arch spanning the exit)."""
        return self.phase == CLOGGED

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
        return float(protocol.max_speed_in_hopper(self.state)[0])

    # -- building --------------------------------------------------------------------------
    def _new_packing(self) -> None:
        seed = trial_seed(self.root, self.trial)
        state = self.sim.init([seed])
        self.state = state.replace(g=np.full(1, self.g))
        self.phase = SETTLING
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
        deg = float(np.clip(check_real("tilt", deg), 0.0, TILT_MAX))
        was = self.tilt_deg
        self.tilt_deg = deg
        if deg <= CLEAR_TILT:
            self._tilt_below = deg
        self.state = self.state.replace(g=np.full(1, self.g))
        if deg > CLEAR_TILT and self.phase != CLEARED:
            self.clear()
        elif deg <= CLEAR_TILT < was and self.phase == CLEARED:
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
        self.speed = check_real("speed", speed, 0, None, lo_open=True)

    def step_phi_c(self, step: int) -> None:
        """Move phi_c ``step`` places along :data:`PHI_C_STEPS`."""
        self.set_phi_c(step_value(PHI_C_STEPS, self.phi_c, step))

    def step_w_over_d(self, step: int) -> None:
        """Move w/d ``step`` places along :data:`W_OVER_D_STEPS`."""
        self.set_w_over_d(step_value(W_OVER_D_STEPS, self.w_over_d, step))

    def step_n(self, step: int) -> None:
        """Move N ``step`` places along :data:`N_STEPS`."""
        self.set_n(int(step_value(N_STEPS, self.n, step)))

    def step_speed(self, step: int) -> None:
        """Move the speed ``step`` places along :data:`SPEED_STEPS`."""
        self.set_speed(step_value(SPEED_STEPS, self.speed, step))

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
        if self.phase == SETTLING:
            self.state = protocol.open_exit(self.state, np.ones(1, bool))
            self.phase = DISCHARGING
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
        self.phase = CLEARED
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
        if self.phase == SETTLING:
            if (
                self.auto_open
                and g > 0
                and events.settled(self.max_speed(), g, self.params.protocol.settle_speed)
            ):
                self.open_exit()
            return
        if self.phase not in (DISCHARGING, CLOGGED):
            return
        if self.in_hopper == 0:
            self.phase = DONE
            self.arch = None
            self._record(False, self.n)
            return
        slow = g > 0 and events.clogged(self.max_speed(), g, self.stall_speed)
        if self.phase == DISCHARGING and slow:
            self.arch = self._find_arch()
            self._arch_time = self.time
            if self.arch is not None:
                self.phase = CLOGGED
                self._clog_exits = self.discharged
                self._record(True, self.avalanche)
        elif self.phase == CLOGGED and self.time != self._arch_time:
            self.arch = self._find_arch()
            self._arch_time = self.time
            if self.arch is None or self.discharged > self._clog_exits:
                # the arch broke (steeper tilt, weaker cohesion): a new avalanche starts
                self.phase = DISCHARGING
                self._avalanche_start = self._clog_exits
                self.arch = None

    def update(self, real_dt: float) -> int:
        """Advance the clock by ``real_dt`` wall seconds and take the fixed steps owed.

        Returns:
            the number of physics steps taken.
        """
        real_dt = check_real("real_dt", real_dt, 0.0)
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
            ("phase", self.phase_name + ("  (paused)" if self.paused else "")),
            ("discharged", f"{self.discharged} / {self.n}"),
            ("avalanche", f"{self.avalanche}"),
            ("clog", clog),
            ("trials", f"{self.tally.clogs} clogged / {self.tally.trials}"),
            ("time", f"{self.time:.0f}  (dt {self.dt:g})"),
            ("frames/s", f"{fps:.0f}"),
            ("sim time/s", f"{sps:.0f}  (target {self.speed:g})"),
        ]
        return rows
