"""Scripted controllers of the tasks, open loop and closed loop.

A controller maps the state observations [k, d] of k sub-hoppers (the observation of
:class:`~cohesive_hopper_envs.hopper_env.CohesiveHopperEnv`) to tilt commands [k, 1] in [-1, 1],
so it drives a vector environment directly; :meth:`Controller.reset` starts k new episodes (the
open-loop ones count their steps). Observation indices used: 3 time since the last exit, 4 clog
indicator, 5 (target - discharged) / N: the dose still to deliver in ``dose``, the deficit
against the schedule in ``feed``.

*Open loop* (the command is a function of the step alone): :class:`Constant`,
:class:`Schedule`. *Closed loop* (it reads the observation): :class:`ClogBreaker` (hold a tilt,
kick while the outflow is stalled), :class:`Valve` (``dose``: flow, then close the outflow by
cohesion near the target), :class:`Feeder` (``feed``: proportional-integral on the deficit, kick
on a clog).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def tilt_action(theta_deg: float, theta_min: float = 5.0, theta_max: float = 90.0) -> float:
    """The action that commands the tilt ``theta_deg`` (inverse of the env's linear map)."""
    return float(np.clip(2.0 * (theta_deg - theta_min) / (theta_max - theta_min) - 1.0, -1, 1))


class Controller:
    """Base of the controllers: observations [k, d] -> actions [k, 1] float32."""

    #: ``True`` where the command depends on the observation
    closed_loop = False

    def reset(self, k: int) -> None:
        """Start k new episodes."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class Constant(Controller):
    """Always the same tilt command (``1.0``: the maximum tilt)."""

    def __init__(self, action: float) -> None:
        self.action = float(action)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.full((len(obs), 1), self.action, np.float32)


class Schedule(Controller):
    """A fixed tilt schedule: command ``values[j]`` during steps [j seg, (j + 1) seg), the last
    value after the end. The same sequence for every episode, whatever happens."""

    def __init__(self, values: Sequence[float], seg: int) -> None:
        self.values = np.clip(np.asarray(values, np.float32), -1.0, 1.0)
        if self.values.ndim != 1 or not len(self.values):
            raise ValueError("values must be a non-empty 1-d sequence of actions")
        self.seg = int(seg)
        if self.seg < 1:
            raise ValueError(f"seg must be an integer >= 1, got {seg!r}")
        self.t = 0

    def reset(self, k: int) -> None:
        self.t = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = self.values[min(self.t // self.seg, len(self.values) - 1)]
        self.t += 1
        return np.full((len(obs), 1), a, np.float32)


class ClogBreaker(Controller):
    """Hold the tilt ``base_deg``; while the outflow is stalled (clog indicator on, or no exit
    for ``stall`` in units of 20 steps) command ``kick`` until droplets flow again. For
    ``discharge`` the base is near the cost optimum sin(theta*) = 1/sqrt(tilt_cost) (30 degrees
    for tilt_cost = 4)."""

    closed_loop = True

    def __init__(self, base_deg: float = 30.0, kick: float = 1.0, stall: float = 0.2) -> None:
        self.base = tilt_action(base_deg)
        self.kick, self.stall = float(kick), float(stall)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        stalled = (obs[:, 4] > 0.5) | (obs[:, 3] > self.stall)
        return np.where(stalled, self.kick, self.base).astype(np.float32)[:, None]


class Valve(Controller):
    """``dose``: flow at ``flow`` until ``lead`` droplets short of the target, then the smallest
    tilt so that cohesion closes the outflow; a clog short of the target gets a kick."""

    closed_loop = True

    def __init__(self, n_total: int, lead: int = 1, flow: float = 1.0) -> None:
        self.n, self.lead, self.flow = int(n_total), int(lead), float(flow)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        remaining = np.rint(obs[:, 5] * self.n)
        clogged = obs[:, 4] > 0.5
        a = np.where(remaining > self.lead, self.flow, -1.0)
        a = np.where(clogged & (remaining > 0), 1.0, a)
        return a.astype(np.float32)[:, None]


class Feeder(Controller):
    """``feed``: a proportional-integral controller of the tilt on the deficit against the
    schedule, e = N obs[5] droplets (positive: behind), a = a0 + kp e + ki sum(e), with the
    integral clipped at +-``windup`` droplet-steps; while the clog indicator is on, ``kick``."""

    closed_loop = True

    def __init__(
        self,
        n_total: int,
        base_deg: float = 20.0,
        kp: float = 0.3,
        ki: float = 0.0,
        kick: float = 1.0,
        windup: float = 50.0,
    ) -> None:
        self.n, self.a0 = int(n_total), tilt_action(base_deg)
        self.kp, self.ki, self.kick, self.windup = float(kp), float(ki), float(kick), windup
        self.integral = np.zeros(0)

    def reset(self, k: int) -> None:
        self.integral = np.zeros(k)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        e = obs[:, 5].astype(float) * self.n
        if self.integral.shape != e.shape:
            self.integral = np.zeros_like(e)
        self.integral = np.clip(self.integral + e, -self.windup, self.windup)
        a = np.clip(self.a0 + self.kp * e + self.ki * self.integral, -1.0, 1.0)
        a = np.where(obs[:, 4] > 0.5, self.kick, a)
        return a.astype(np.float32)[:, None]


class Random(Controller):
    """Uniform random commands from its own generator (seeded)."""

    def __init__(self, seed: int = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, k: int) -> None:
        self.rng = np.random.default_rng(self.seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1, 1, (len(obs), 1)).astype(np.float32)


# the former function names
def constant(action: float) -> Constant:
    """:class:`Constant` (always the same command)."""
    return Constant(action)


def clog_breaker(base_deg: float = 30.0, kick: float = 1.0, stall: float = 0.2) -> ClogBreaker:
    """:class:`ClogBreaker`."""
    return ClogBreaker(base_deg, kick, stall)


def valve(n_total: int, lead: int = 1, flow: float = 1.0) -> Valve:
    """:class:`Valve`."""
    return Valve(n_total, lead, flow)
