"""What a step decides, written once: exits, removals, the jump check, the settle and clog tests.

A step takes each droplet from an old position to a new one in a time h; what the protocol reads
of it is decided here, by functions of the droplet's state before the step (alive, exited, the
exit open or closed), its old and new positions, and h:

* a droplet *exits* (:func:`crosses_exit`) when its centre first falls below the exit, y = 0,
  in a step with the exit open; its exit time is interpolated linearly within the step
  (:func:`exit_time`);
* it is *removed* (:func:`removed`) once its centre is below the channel, y < -L;
* a step *jumps* (:func:`jumped`) when a droplet's largest coordinate change
  (:func:`coordinate_change`) exceeds the simulator's ``max_jump`` (NaN counts as a jump): the
  step is far beyond its stability limit;
* a trial has *settled* (:func:`settled`) or is *clogged* (:func:`clogged`) when its fastest
  droplet above the exit moves slower than ``settle_speed * g`` or ``clog_speed * g``.

Every function is elementwise, written with arithmetic, comparisons and the operations of
:mod:`cohesive_hopper.engine.ops`, so one text serves every caller: the NumPy reference and the
pymunk cross-check apply them to whole arrays (``[k, n]`` droplets, per-trial values broadcast),
the compiled backend compiles them for one droplet at a time
(:mod:`cohesive_hopper.engine.backends.numba_backend`), and the protocol
(:mod:`~cohesive_hopper.engine.protocol`), the packings (:mod:`~cohesive_hopper.engine.packings`),
the interactive session and the Gymnasium layer call the settle and clog tests.
:func:`record_exits` is the exit bookkeeping of the array backends, on top of the two exit
functions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .ops import absolute, logical_not, maximum, minimum, sqrt

Real = Any  # a number, or an array of numbers broadcast elementwise
Flag = Any  # a bool, or an array of bools


def norm(x: Real, y: Real) -> Real:
    """Length sqrt(x^2 + y^2) of the vector (x, y): a droplet's speed, or its step length."""
    return sqrt(x * x + y * y)


def in_hopper(alive: Flag, y: Real) -> Flag:
    """True for a droplet still in the system whose centre is above the exit (y > 0)."""
    return alive & (y > 0.0)


def crosses_exit(exited: Flag, alive: Flag, open_: Flag, y_old: Real, y_new: Real) -> Flag:
    """True where a droplet exits in this step: alive, not exited before, its exit open (the
    trial running with its floor removed), and its centre below y = 0 after the step."""
    return logical_not(exited) & alive & (y_new < 0.0) & open_


def exit_time(t: Real, y_old: Real, y_new: Real, h: Real) -> Real:
    """Time at which the centre crossed y = 0 in the step from time t to t + h [time].

    Linear interpolation of y over the step, t + h y_old / (y_old - y_new), the fraction clipped
    to [0, 1] (a centre already at or below the exit when the step began exits at t)."""
    frac = y_old / (y_old - y_new)
    return t + minimum(maximum(frac, 0.0), 1.0) * h


def removed(alive: Flag, y_new: Real, channel_length: float) -> Flag:
    """True where a droplet still in the system has left the channel (y < -channel_length)."""
    return alive & (y_new < -channel_length)


def coordinate_change(dx: Real, dy: Real) -> Real:
    """Largest coordinate change max(|dx|, |dy|) of a droplet's step [length] (NaN propagates)."""
    return maximum(absolute(dx), absolute(dy))


def jumped(change: Real, max_jump: float) -> Flag:
    """True where a coordinate change exceeds ``max_jump``, or is NaN: the step tunnels."""
    return logical_not(change <= max_jump)


def settled(vmax: Real, g: Real, settle_speed: float) -> Flag:
    """The settle test: the fastest droplet above the exit (``vmax``) is slower than
    ``settle_speed * g`` (``protocol.settle_speed``, in units of the gravity g)."""
    return vmax < settle_speed * g


def clogged(vmax: Real, g: Real, clog_speed: float) -> Flag:
    """The clog test: the fastest droplet above the exit is slower than ``clog_speed * g``."""
    return vmax < clog_speed * g


def settle_over(vmax: Real, g: Real, settle_speed: float, t: Real, max_time: float) -> Flag:
    """A settling run stops: :func:`settled`, or its time ``t`` has reached ``max_time``."""
    return settled(vmax, g, settle_speed) | (t >= max_time)


def record_exits(
    exited: np.ndarray,
    times: np.ndarray,
    alive: np.ndarray,
    open_: np.ndarray | bool,
    t: np.ndarray | float,
    y_old: np.ndarray,
    y_new: np.ndarray,
    h: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray]:
    """The exits of one step over arrays: (exited, exit times) after it.

    Args:
        exited, times: before the step, [k, n] or [n] (times NaN where not exited) [time].
        alive: droplets in the system before the step. open_: exit open (and the trial
            running), broadcast against them ([k, 1], or a bool).
        t, h: time at the start of the step and the step taken, broadcast likewise [time].
        y_old, y_new: heights of the centres before and after the step [length].

    Returns:
        New arrays (the inputs are not changed): exited | crossed, and the crossing droplets'
        times from :func:`exit_time`.
    """
    cross = crosses_exit(exited, alive, open_, y_old, y_new)
    if not cross.any():
        return exited, times
    times = times.copy()
    times[cross] = exit_time(
        np.broadcast_to(t, cross.shape)[cross],
        y_old[cross],
        y_new[cross],
        np.broadcast_to(h, cross.shape)[cross],
    )
    return exited | cross, times
