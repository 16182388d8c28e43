"""The pymunk backend's attraction and contact viscosity, the reference's laws applied two ways.

* ``attraction="callback"``: :func:`pair_callback` and :func:`wall_callback` build the
  ``pre_solve`` callbacks of the droplets' sensor halos, called by Chipmunk for every
  overlapping pair of halos (one pair at a time, the laws of :mod:`cohesive_hopper.model.laws`
  evaluated on floats);
* ``attraction="batched"``: :func:`batched_forces` evaluates the same forces with NumPy for a
  whole batch over a Verlet list, the reference's kernels over arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ....model import geometry, laws
from ... import forces, neighbors
from .space import SpaceOwner, TrialSpace


def pair_callback(sim: SpaceOwner) -> Callable[..., None]:
    """The ``pre_solve`` callback of two overlapping droplet halos: the depletion force of the
    pair (:func:`~cohesive_hopper.model.laws.depletion_force`) and, when coupled, one lagged
    Jacobi pass of the contact viscosity (D_i += b, F_i += b v_j of the previous step); forces
    divided by the step, as Chipmunk applies them for one step."""
    inter = sim.params.interactions
    a, pressure, b = inter.a, sim.pressure, inter.b
    vr = inter.visc_range
    coupled = sim.coupled
    dt = sim.dt
    dep_range = 2.0 * a

    def pre_solve(arb: Any, space: Any, data: Any) -> None:
        sa, sb = arb.shapes
        ba, bb = sa.body, sb.body
        pa, pb = ba.position, bb.position
        dx, dy = pa.x - pb.x, pa.y - pb.y
        r = math.sqrt(dx * dx + dy * dy)
        ra, rb = ba.R, bb.R
        fax = fay = fbx = fby = 0.0
        if pressure > 0.0 and r < ra + rb + dep_range:
            s = float(laws.depletion_force(r, ra, rb, a, pressure)) / (r * dt)
            fax, fay = s * dx, s * dy
            fbx, fby = -fax, -fay
        if coupled and r < vr * (ra + rb):
            # one lagged Jacobi pass: D_i += b, F_i += b v_j (previous step's velocity)
            va, vb = ba.velocity, bb.velocity
            fax += b * vb.x / dt
            fay += b * vb.y / dt
            fbx += b * va.x / dt
            fby += b * va.y / dt
            ba.mass += b
            bb.mass += b
        if fax or fay or fbx or fby:
            ba.apply_force_at_local_point((fax, fay))
            bb.apply_force_at_local_point((fbx, fby))

    return pre_solve


def wall_callback(sim: SpaceOwner) -> Callable[..., None]:
    """The ``pre_solve`` callback of a droplet halo on a wall halo: the wall depletion force
    (:func:`~cohesive_hopper.model.laws.wall_depletion_force`) through the segment's closest
    point, the segment speaking only for its side of the exit (``ylim``), and a viscous wall
    neighbour at rest when coupled."""
    inter = sim.params.interactions
    a, pressure, b = inter.a, sim.pressure, inter.b
    vr = inter.visc_range
    coupled = sim.coupled
    attract = pressure > 0.0 and inter.wall_attraction
    dt = sim.dt

    def pre_solve(arb: Any, space: Any, data: Any) -> None:
        sa, sw = arb.shapes
        body = sa.body
        p = body.position
        lo, hi = sw.ylim
        if not lo <= p.y < hi:
            return
        dx, dy, d2 = laws.segment_offset(p.x, p.y, *sw.geom)
        s = math.sqrt(d2)
        rad = body.R
        if attract and s < rad + 2.0 * a:
            fs = float(laws.wall_depletion_force(s, rad, a, pressure)) / (max(s, 1e-12) * dt)
            body.apply_force_at_local_point((fs * dx, fs * dy))
        if coupled and s < vr * rad:
            body.mass += b  # a wall is a viscous neighbour at rest

    return pre_solve


def batched_forces(
    sim: SpaceOwner,
    trials: Sequence[TrialSpace],
    h: float,
    cache: tuple[neighbors.PairList, int] | None,
) -> tuple[np.ndarray, np.ndarray, tuple[neighbors.PairList, int]]:
    """Depletion and viscous forces of a batch of trials with NumPy (the reference's kernels).

    Forces are evaluated at x + v dt, where Chipmunk's position update is about to put the
    droplets (up to its contact bias), i.e. where the halo callbacks would evaluate them. One
    array call serves every trial of the batch (pairs never mix trials), so the per-step NumPy
    overhead is shared.

    Args:
        sim: the simulator; trials: its running trials (k of them); h: the step [time];
        cache: (Verlet list, living droplets) of the previous call for these trials, or None.

    Returns:
        (F, D, cache): forces [k, n, 2] (depletion between droplets and toward walls, plus
        b sum_j v_j over viscous neighbours), friction coefficients D = c R^2 + b n_i [k, n], and
        the cache to pass next time.
    """
    inter = sim.params.interactions
    k, n = len(trials), trials[0].n
    alive = np.stack([tr.alive for tr in trials])
    pos = np.stack([tr.pos for tr in trials])
    vel = np.stack([tr.vel for tr in trials])
    rad = np.stack([tr.radius for tr in trials])
    x = np.where(alive[..., None], pos + vel * h, pos)
    n_alive = int(alive.sum())
    if (
        cache is None
        or cache[0].ref_pos.shape != x.shape
        or cache[1] != n_alive  # a removal: drop the removed droplets' pairs
        or cache[0].needs_rebuild(x, alive)
    ):
        cache = (neighbors.build(x, alive, sim.range, sim.skin), n_alive)
    pairs = cache[0]
    m = k * n
    i, j = pairs.i, pairs.j
    xf, vf, rf = x.reshape(m, 2), vel.reshape(m, 2), rad.reshape(m)
    d = xf[i] - xf[j]
    r = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    ri, rj = rf[i], rf[j]
    f = np.zeros((m, 2))
    nb = np.zeros(m)
    if sim.pressure > 0:
        fp = forces.depletion_force(r, ri, rj, inter.a, sim.pressure) / np.maximum(r, 1e-12)
        for c in (0, 1):
            f[:, c] += np.bincount(i, fp * d[:, c], minlength=m)
            f[:, c] -= np.bincount(j, fp * d[:, c], minlength=m)
    f = f.reshape(k, n, 2)
    sep, dist = geometry.closest_points(x, sim.walls)  # [k, n, 3, 2], [k, n, 3]
    on = np.ones((k, n, 3), bool)
    on[:, :, geometry.FLOOR] = np.array([not tr.floor_open for tr in trials])[:, None]
    on &= alive[..., None]
    if sim.pressure > 0 and inter.wall_attraction:
        fw = forces.wall_depletion_force(dist, rad[..., None], inter.a, sim.pressure)
        fw = np.where(on, fw / np.maximum(dist, 1e-12), 0.0)
        f += np.sum(fw[..., None] * sep, axis=2)
    if sim.coupled:
        wv = (r < inter.visc_range * (ri + rj)).astype(float)
        nb += np.bincount(i, wv, minlength=m) + np.bincount(j, wv, minlength=m)
        nb += np.sum(on & (dist < inter.visc_range * rad[..., None]), axis=2).reshape(m)
        fv = np.empty((m, 2))
        for c in (0, 1):
            fv[:, c] = inter.b * (
                np.bincount(i, wv * vf[j, c], minlength=m)
                + np.bincount(j, wv * vf[i, c], minlength=m)
            )
        f += fv.reshape(k, n, 2)
    gamma = np.stack([tr.gamma for tr in trials])
    return f, gamma + inter.b * nb.reshape(k, n), cache
