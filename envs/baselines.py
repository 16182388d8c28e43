"""Scripted baseline controllers of the two tasks, and a batched evaluator.

Each controller maps observations [k, d] (the state observation of
:class:`~cohesive_hopper_envs.hopper_env.CohesiveHopperEnv`) to tilt commands [k, 1] in [-1, 1],
so it drives a vector environment directly. Indices used: 3 time since the last exit, 4 clog
indicator, 5 (target - discharged) / N.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

Controller = Callable[[np.ndarray], np.ndarray]


def tilt_action(theta_deg: float, theta_min: float = 5.0, theta_max: float = 90.0) -> float:
    """The action that commands the tilt ``theta_deg`` (inverse of the env's linear map)."""
    return float(np.clip(2.0 * (theta_deg - theta_min) / (theta_max - theta_min) - 1.0, -1, 1))


def constant(action: float) -> Controller:
    """Always the same tilt command (``1.0``: the maximum tilt)."""

    def act(obs: np.ndarray) -> np.ndarray:
        return np.full((len(obs), 1), action, np.float32)

    return act


def clog_breaker(base_deg: float = 30.0, kick: float = 1.0, stall: float = 0.2) -> Controller:
    """``discharge`` baseline: hold a moderate tilt, tilt fully while the outflow is stalled.

    The moderate tilt ``base_deg`` is near the cost optimum sin(theta*) = 1/sqrt(tilt_cost)
    (30 degrees for tilt_cost = 4); a clog (indicator on) or no exit for ``stall`` (in units of
    20 steps) switches to ``kick`` until droplets flow again.
    """
    base = tilt_action(base_deg)

    def act(obs: np.ndarray) -> np.ndarray:
        stalled = (obs[:, 4] > 0.5) | (obs[:, 3] > stall)
        return np.where(stalled, kick, base).astype(np.float32)[:, None]

    return act


def valve(n_total: int, lead: int = 1, flow: float = 1.0) -> Controller:
    """``dose`` baseline: flow at ``flow`` until ``lead`` droplets short of the target, then the
    smallest tilt so that cohesion closes the outflow; a clog short of the target gets a kick.
    """

    def act(obs: np.ndarray) -> np.ndarray:
        remaining = np.rint(obs[:, 5] * n_total)
        clogged = obs[:, 4] > 0.5
        a = np.where(remaining > lead, flow, -1.0)
        a = np.where(clogged & (remaining > 0), 1.0, a)
        return a.astype(np.float32)[:, None]

    return act


@dataclass(frozen=True)
class Evaluation:
    """First-episode statistics of a controller over k seeds.

    Attributes:
        returns: episode returns [k].
        lengths: episode lengths in steps [k].
        discharged: droplets discharged at the end [k].
        terminated: episode ended by the task (not truncated) [k].
    """

    returns: np.ndarray
    lengths: np.ndarray
    discharged: np.ndarray
    terminated: np.ndarray

    def summary(self) -> str:
        """Mean +- standard error of the return, mean length, mean discharged."""
        k = len(self.returns)
        se = self.returns.std(ddof=1) / np.sqrt(k) if k > 1 else 0.0
        return (
            f"return {self.returns.mean():+.3f} +- {se:.3f}, length "
            f"{self.lengths.mean():.1f} steps, discharged {self.discharged.mean():.1f}, "
            f"terminated {int(self.terminated.sum())}/{k}"
        )


def evaluate(envs, controller: Controller, seed: int = 0) -> Evaluation:
    """Run the first episode of every sub-env of a vector env under ``controller``.

    Returns and lengths come from Gymnasium's vector ``RecordEpisodeStatistics``.

    Args:
        envs: a :class:`~cohesive_hopper_envs.vector_env.CohesiveHopperVectorEnv` (or any vector
            env with the same observations and infos, e.g. ``gym.make_vec(..., "sync")``).
        controller: observations [k, d] -> actions [k, 1].
        seed: ``reset(seed=seed)``; sub-env i gets seed + i.
    """
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    rec = RecordEpisodeStatistics(envs)
    k = envs.num_envs
    obs, _ = rec.reset(seed=seed)
    ret = np.zeros(k)
    length = np.zeros(k, np.int64)
    out = np.zeros(k, np.int64)
    term = np.zeros(k, bool)
    running = np.ones(k, bool)
    while running.any():
        obs, _, te, tr, info = rec.step(controller(obs))
        out[running] = info["n_discharged"][running]
        term[running] = te[running]
        ended = running & (te | tr)
        if ended.any():
            ret[ended] = info["episode"]["r"][ended]
            length[ended] = info["episode"]["l"][ended]
        running &= ~ended
    return Evaluation(returns=ret, lengths=length, discharged=out, terminated=term)
