"""Reward functions of the environment's tasks, as pure functions of one step's outcome.

Both tasks charge ``time_cost`` per step, so finishing sooner pays. The functions take Python
numbers (and return Python floats and bools) or arrays [k] of a batch of sub-hoppers (and work
elementwise).

``discharge``: empty the hopper fast, but tilting costs. Per step

    r = dN / N - time_cost (1 + tilt_cost u^2),       u = g_s / g_max = sin(theta)

with dN the droplets discharged in the step. Over an episode the first term sums to the fraction
discharged. In the overdamped model every speed scales with g_s, so the time to empty scales as
1 / u and the cost of emptying as (1 + tilt_cost u^2) / u: it is least at u* = 1/sqrt(tilt_cost)
(theta* = asin(1/2) = 30 degrees for the default tilt_cost = 4), not at the largest tilt, and below
u* cohesion makes clogs likely (w/delta falls as sqrt(g_s)), which stops the flow and keeps the
costs running (measured constant-tilt returns: ``docs/environment.md``).

``dose``: deliver ``target`` droplets as precisely and quickly as possible. Per step

    r = (|target - N_before| - |target - N_after|) / target - time_cost

a potential-based shaping whose sum over an episode is (target - |target - N_end|) / target minus
the time costs: each droplet delivered up to the target earns 1/target, each one beyond it loses
1/target. The episode ends when the outflow has stopped (clog indicator) with at least ``target``
delivered, or when the hopper is empty; a cohesive clog, formed by lowering the tilt, is the
valve that stops the dose.
"""

from __future__ import annotations

from typing import Any

Num = Any  # a Python number, or an array [k] of them

TASKS = ("discharge", "dose")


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
