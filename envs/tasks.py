"""The environment's tasks: each a reward and a termination, pure functions of one step's outcome,
with its own settings, registered by name in :data:`TASKS`.

The reward functions take Python numbers (and return Python floats and bools) or arrays [k] of a
batch of sub-hoppers (and work elementwise). A new task is one :class:`Task` added to
:data:`TASKS` (and, for its own id, one line in ``cohesive_hopper_envs.ENV_IDS``).

``discharge``: empty the hopper fast, but tilting costs. Per step

    r = dN / N - time_cost (1 + tilt_cost u^2),       u = g_s / g_max = sin(theta)

with dN the droplets discharged in the step. Over an episode the first term sums to the fraction
discharged. In the overdamped model every speed scales with g_s, so the time to empty scales as
1 / u and the cost of emptying as (1 + tilt_cost u^2) / u: it is least at u* = 1/sqrt(tilt_cost)
(theta* = asin(1/2) = 30 degrees for the default tilt_cost = 4), not at the largest tilt, and below
u* cohesion makes clogs likely (w/delta falls as sqrt(g_s)), which stops the flow and keeps the
costs running. A constant tilt is the open-loop optimum by construction; feedback can only clear
clogs. Bounds: r in [-time_cost (1 + tilt_cost), 1]; the episode return is at most 1.

``dose``: deliver ``dose_target`` = M droplets as precisely and quickly as possible. Per step

    r = (|M - N_before| - |M - N_after|) / M - time_cost

a potential-based shaping whose sum over an episode is (M - |M - N_end|) / M minus the time
costs: each droplet delivered up to the target earns 1/M, each one beyond it loses 1/M. The
episode ends when the outflow has stopped (clog indicator) with at least M delivered, or when the
hopper is empty; a cohesive clog, formed by lowering the tilt, is the valve that stops the dose.
Bounds: r in [-dN_max / M - time_cost, dN_max / M] per step (dN_max <= N); the return is at most 1.

``feed``: a feeder. Deliver the droplets at a prescribed rate q = ``feed_rate`` [droplets per
step], so that the cumulative delivery N_out(t) follows the dosing schedule min(q t, N), as a
loss-in-weight feeder holds a mass-flow set point. Per step t = 1, 2, ...

    r = -|N_out(t) - min(q t, N)| / N

so the return is minus the mean absolute deviation from the schedule (in units of N) summed over
the steps. Every speed scales with g_s, so a rate q is one tilt on average; but the tilt that
delivers a slow rate is low, where cohesion clogs the outflow at random times, and a clog lets
the deficit grow until the tilt is raised (kicked) to break it. An open-loop schedule cannot know
when the clogs come; a controller that watches the deficit and the clog indicator can. The
episode never terminates (an empty hopper is a delivered schedule, still scored); it is
truncated by the time limit. Bounds: r in [-1, 0] per step; the return over T steps in [-T, 0].
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cohesive_hopper.model.checks import check_int, check_real

Num = Any  # a Python number, or an array [k] of them


def discharge_reward(
    n_out: Num, n_total: int, g_frac: Num, time_cost: float, tilt_cost: float
) -> Num:
    """Reward of one ``discharge`` step: ``n_out / n_total - time_cost (1 + tilt_cost g_frac^2)``.

    Args:
        n_out: droplets discharged during the step.
        n_total: droplets in the scene (N).
        g_frac: g_s / g_max = sin(theta) during the step, in (0, 1].
        time_cost: cost per step [-].
        tilt_cost: weight of the tilt in the per-step cost [-].
    """
    return n_out / n_total - time_cost * (1.0 + tilt_cost * g_frac * g_frac)


def discharge_done(n_exited: Num, n_total: int, clogged: Num, target: int) -> Num:
    """``discharge`` terminates when every droplet has been discharged."""
    return n_exited >= n_total


def dose_reward(n_before: Num, n_after: Num, target: int, time_cost: float) -> Num:
    """Reward of one ``dose`` step: ``(|target - n_before| - |target - n_after|) / target -
    time_cost``.

    Args:
        n_before, n_after: droplets discharged since the opening, before and after the step.
        target: droplets to deliver (>= 1).
        time_cost: cost per step [-].
    """
    return (abs(target - n_before) - abs(target - n_after)) / float(target) - time_cost


def dose_done(n_exited: Num, n_total: int, clogged: Num, target: int) -> Num:
    """``dose`` terminates when the outflow has stopped with the target reached, or when empty."""
    return (clogged & (n_exited >= target)) | (n_exited >= n_total)


def feed_schedule(step: Num, n_total: int, rate: float) -> Num:
    """The droplets the ``feed`` schedule asks for after ``step`` steps: min(rate step, N)."""
    return np.minimum(rate * np.asarray(step, float), float(n_total))


def feed_reward(n_after: Num, step: Num, n_total: int, rate: float) -> Num:
    """Reward of ``feed`` step ``step`` (1 for the first): ``-|n_after - min(rate step, N)| / N``.

    Args:
        n_after: droplets discharged since the opening, after the step.
        step: steps of the episode so far, this one included.
        n_total: droplets in the scene (N).
        rate: the schedule's rate q [droplets per step].
    """
    return -np.abs(n_after - feed_schedule(step, n_total, rate)) / float(n_total)


@dataclass(frozen=True)
class StepOutcome:
    """One environment step, per sub-hopper [k]: what a task's reward and termination read.

    Attributes:
        n_before, n_after: droplets discharged since the opening, before and after the step.
        n_total: droplets in the scene (N).
        g_frac: g_s / g_max = sin(theta) during the step [-].
        clogged: the clog indicator after the step.
        step: steps of the episode so far, this one included (1 on the first step).
    """

    n_before: np.ndarray
    n_after: np.ndarray
    n_total: int
    g_frac: np.ndarray
    clogged: np.ndarray
    step: np.ndarray


@dataclass(frozen=True)
class Task:
    """A task: its reward, its termination, the target it shows, and its own settings.

    Attributes:
        name: the task's name (``task=`` of the environments).
        summary: one line for docs and errors.
        defaults: the task's settings and their defaults (``None``: derived from the scene in
            :meth:`settings`); only these may be given for the task.
        check: validates a settings dict against the scene's N; returns it with every value set.
        reward: (outcome, settings) -> rewards [k].
        done: (outcome, settings) -> terminated [k].
        target: (settings, N, steps [k]) -> the droplets the task asks for by now [k] (the
            observation shows target - discharged).
        reward_range: (settings, N) -> (low, high) of one step's reward.
    """

    name: str
    summary: str
    defaults: Mapping[str, Any]
    check: Callable[[dict[str, Any], int], dict[str, Any]]
    reward: Callable[[StepOutcome, Mapping[str, Any]], np.ndarray]
    done: Callable[[StepOutcome, Mapping[str, Any]], np.ndarray]
    target: Callable[[Mapping[str, Any], int, np.ndarray], np.ndarray]
    reward_range: Callable[[Mapping[str, Any], int], tuple[float, float]]

    def settings(self, given: Mapping[str, Any], n_total: int) -> dict[str, Any]:
        """The task's settings: its defaults with ``given`` (None values keep the default),
        validated. A setting of another task is refused, naming the task's own."""
        unknown = sorted(k for k, v in given.items() if v is not None and k not in self.defaults)
        if unknown:
            own = ", ".join(self.defaults) or "none"
            what = "is not a setting" if len(unknown) == 1 else "are not settings"
            raise ValueError(
                f"{', '.join(unknown)} {what} of the {self.name!r} task (its settings: {own})"
            )
        cfg = dict(self.defaults)
        cfg.update({k: v for k, v in given.items() if v is not None and k in self.defaults})
        return self.check(cfg, n_total)


def _check_discharge(cfg: dict[str, Any], n: int) -> dict[str, Any]:
    cfg["time_cost"] = check_real("time_cost", cfg["time_cost"], 0.0, 1e3)
    cfg["tilt_cost"] = check_real("tilt_cost", cfg["tilt_cost"], 0.0, 1e3)
    return cfg


def _check_dose(cfg: dict[str, Any], n: int) -> dict[str, Any]:
    cfg["dose_target"] = (
        max(1, n // 2)
        if cfg["dose_target"] is None
        else check_int("dose_target", cfg["dose_target"], 1, n - 1)
    )
    cfg["time_cost"] = check_real("time_cost", cfg["time_cost"], 0.0, 1e3)
    return cfg


def _check_feed(cfg: dict[str, Any], n: int) -> dict[str, Any]:
    cfg["feed_rate"] = check_real("feed_rate", cfg["feed_rate"], 0.0, float(n), lo_open=True)
    return cfg


# the tasks' parts, as module functions (an environment holding its task pickles)
def _discharge_step(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return discharge_reward(
        o.n_after - o.n_before, o.n_total, o.g_frac, c["time_cost"], c["tilt_cost"]
    )


def _discharge_end(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return discharge_done(o.n_after, o.n_total, o.clogged, o.n_total)


def _everything(c: Mapping[str, Any], n: int, steps: np.ndarray) -> np.ndarray:
    return np.full(np.shape(steps), float(n))


def _discharge_range(c: Mapping[str, Any], n: int) -> tuple[float, float]:
    return -c["time_cost"] * (1 + c["tilt_cost"]), 1.0


def _dose_step(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return dose_reward(o.n_before, o.n_after, c["dose_target"], c["time_cost"])


def _dose_end(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return dose_done(o.n_after, o.n_total, o.clogged, c["dose_target"])


def _the_dose(c: Mapping[str, Any], n: int, steps: np.ndarray) -> np.ndarray:
    return np.full(np.shape(steps), float(c["dose_target"]))


def _dose_range(c: Mapping[str, Any], n: int) -> tuple[float, float]:
    return -n / c["dose_target"] - c["time_cost"], n / c["dose_target"]


def _feed_step(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return feed_reward(o.n_after, o.step, o.n_total, c["feed_rate"])


def _never(o: StepOutcome, c: Mapping[str, Any]) -> np.ndarray:
    return np.zeros(np.shape(o.n_after), bool)


def _the_schedule(c: Mapping[str, Any], n: int, steps: np.ndarray) -> np.ndarray:
    return feed_schedule(steps, n, c["feed_rate"])


def _feed_range(c: Mapping[str, Any], n: int) -> tuple[float, float]:
    return -1.0, 0.0


TASKS: dict[str, Task] = {
    "discharge": Task(
        name="discharge",
        summary="empty the hopper fast, tilting costs",
        defaults={"time_cost": 0.005, "tilt_cost": 4.0},
        check=_check_discharge,
        reward=_discharge_step,
        done=_discharge_end,
        target=_everything,
        reward_range=_discharge_range,
    ),
    "dose": Task(
        name="dose",
        summary="deliver dose_target droplets (default N/2), cohesion as the valve",
        defaults={"dose_target": None, "time_cost": 0.005},
        check=_check_dose,
        reward=_dose_step,
        done=_dose_end,
        target=_the_dose,
        reward_range=_dose_range,
    ),
    "feed": Task(
        name="feed",
        summary="deliver droplets at feed_rate per step (a feeder), clogs as the disturbance",
        defaults={"feed_rate": 0.25},
        check=_check_feed,
        reward=_feed_step,
        done=_never,
        target=_the_schedule,
        reward_range=_feed_range,
    ),
}

#: every setting of every task (the environments' keyword arguments for them)
TASK_SETTINGS = tuple(dict.fromkeys(k for t in TASKS.values() for k in t.defaults))


def get(name: str) -> Task:
    """The task named ``name``; ValueError lists the tasks."""
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise ValueError(f"task must be one of {', '.join(TASKS)}; got {name!r}") from None


def episode_bound(
    task: str, settings: Mapping[str, Any], n: int, steps: int
) -> tuple[float, float]:
    """(low, high) of an episode's return over at most ``steps`` steps (see the module doc)."""
    lo, hi = get(task).reward_range(settings, n)
    if task == "discharge":
        return steps * lo, 1.0
    if task == "dose":
        return -(n - settings["dose_target"]) / settings["dose_target"] - steps * settings[
            "time_cost"
        ], 1.0
    return steps * lo, 0.0 if math.isfinite(hi) else hi
