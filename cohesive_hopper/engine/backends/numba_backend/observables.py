"""What the compiled backend measures of a state: the motion of a call, the speed in the hopper
and the band profile.
"""

from __future__ import annotations

import math

from .compiler import _in_hopper, _norm, njit


@njit
def _motion(old_pos, old_vel, old_alive, pos, vel, alive, path, out):  # pragma: no cover
    """:func:`cohesive_hopper.engine.diagnostics.hopper_motion` and the largest |velocity component|
    of every trial, in one pass: ``out`` [k, 6] gets (paths, net, v_start, v_end, counted,
    vmax), vmax NaN if a position or velocity is not finite. Sums run in droplet order (the
    reference's NumPy sums agree to rounding)."""
    n = pos.shape[1]
    for k in range(pos.shape[0]):
        paths = 0.0
        net = 0.0
        v_start = 0.0
        v_end = 0.0
        counted = 0
        vmax = 0.0
        finite = True
        for q in range(n):
            if old_alive[k, q] and old_pos[k, q, 1] > 0.0:
                sp = math.sqrt(old_vel[k, q, 0] ** 2 + old_vel[k, q, 1] ** 2)
                if sp > v_start:
                    v_start = sp
            vx = vel[k, q, 0]
            vy = vel[k, q, 1]
            if not (
                math.isfinite(vx)
                and math.isfinite(vy)
                and math.isfinite(pos[k, q, 0])
                and math.isfinite(pos[k, q, 1])
            ):
                finite = False
            vmax = max(vmax, abs(vx), abs(vy))
            if alive[k, q] and pos[k, q, 1] > 0.0:  # alive now implies alive before
                sp = math.sqrt(vx**2 + vy**2)
                if sp > v_end:
                    v_end = sp
                dx = pos[k, q, 0] - old_pos[k, q, 0]
                dy = pos[k, q, 1] - old_pos[k, q, 1]
                paths += path[k, q]
                net += math.sqrt(dx**2 + dy**2)
                counted += 1
        out[k, 0] = paths
        out[k, 1] = net
        out[k, 2] = v_start
        out[k, 3] = v_end
        out[k, 4] = counted
        out[k, 5] = vmax if finite else math.nan


@njit
def _speed_in_hopper(pos, vel, alive, out):  # pragma: no cover - compiled
    """:func:`cohesive_hopper.engine.protocol.max_speed_in_hopper` into ``out`` [k]."""
    for k in range(pos.shape[0]):
        v = 0.0
        for q in range(pos.shape[1]):
            if _in_hopper(alive[k, q], pos[k, q, 1]):
                sp = _norm(vel[k, q, 0], vel[k, q, 1])
                if not sp <= v:  # NaN propagates, as in np.max
                    v = sp
        out[k] = v


@njit
def _band_profile(pos, vel, rad, alive, edges, count, area, vy):  # pragma: no cover
    """:func:`cohesive_hopper.engine.state.band_profile` into count, area, vy [k, nb] (zeroed)."""
    nb = edges.shape[0] - 1
    for k in range(pos.shape[0]):
        for q in range(pos.shape[1]):
            y = pos[k, q, 1]
            if not alive[k, q] or not (y >= edges[0] and y < edges[nb]):
                continue
            b = 0
            while y >= edges[b + 1]:  # edges[b] <= y < edges[b + 1], as searchsorted
                b += 1
            count[k, b] += 1
            area[k, b] += math.pi * rad[k, q] ** 2
            vy[k, b] += vel[k, q, 1]
