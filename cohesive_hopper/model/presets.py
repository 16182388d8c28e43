"""Named parameter sets.

``paper``: the published simulation settings exactly (Hoggarth et al., simulation section):
N = 190 droplets, polydispersity 0.01, f0 = 10, B = b = c = 1, 45 degree walls, classical RK4 at
dt = 0.1 t0, the original code's lagged viscous solve, clog at max speed < 1e-12 (= 1e-10 g_s at
g_s = 0.01). The scene (w/d, phi_c, g_s) is passed as overrides.

``fast``: the same model with the cheapest numerics found indistinguishable from ``paper`` in
clog probability and mean avalanche size (evidence and commands: ``docs/speed.md``): explicit
Euler at dt = 3.5 t0 with 3 warm-started Jacobi sweeps per evaluation, settling at 3 t0, and a
clog declared once every droplet in the hopper moves slower than 1e-6 g_s (the packing has then
relaxed far enough never to flow again: continued to the paper's 1e-10 g_s, none did). Against
``paper`` on a reduced scene (N = 30, 200 + 200 trials): P_c 0.510 +- 0.035 against
0.530 +- 0.035. Against the paper's integration at the full standard point (N = 190, w/d = 3,
phi_c = 1e-4, g_s = 0.01, 100 + 100 trials): 0.630 +- 0.048 against 0.590 +- 0.049. Whole
full-size Fig. 2 campaigns at 1.5, 2.5 (twice) and 3.5 t0 give the same g0 within their errors
(chi2 14.8 / 12 for one g0 per phi_c; no trend with dt, combined z of the slopes +1.3); the next
candidate step, 4.0 t0, fails at the standard point (P_c 0.740 +- 0.044, z = +2.3). dt is 80 %
of the euler + jacobi linear stability limit of the standard settled packing (4.38 t0) and
87 % of the lowest limit found over the packings of the paper's parameter points (4.04 t0).
Meant for the compiled backend (``backend="numba"``). Results of the earlier 2.5 t0 step:
``numerics.dt=2.5``.

``rl``: what the Gymnasium environment steps (``cohesive_hopper_envs.default_params``): the paper's
force laws and hopper with 40 droplets, phi_c = 1e-4, g_max = 0.04 (the packing settles at
g_s = g_max), with the ``fast`` numerics (explicit Euler at 3.5 t0, 3 warm-started Jacobi sweeps,
settling at 3 t0), placement at area fraction 0.5 so settling is short, and the protocol checked
every 20 steps. Driven through the environment with fixed tilt schedules, these numerics are
indistinguishable from the paper's RK4 at 0.1 t0 with the lagged solve in clog probability,
discharge-time distributions and per-step outflow, while RK4 at 2 t0 (the earlier setting) and
Euler at 4.0 t0 are not (``studies/numerics/env_numerics.py``, ``docs/environment.md``). The
agent tilts the chamber between decisions, so the clog indicator is the environment's own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .params import Droplets, Gravity, Hopper, Interactions, Numerics, Params, Protocol


def paper(**overrides: Any) -> Params:
    """The paper's settings; keyword overrides by short or dotted name (e.g. ``phi_c=2e-4``)."""
    p = Params(
        droplets=Droplets(n=190, radius=1.0, polydispersity=0.01),
        interactions=Interactions(f0=10.0, b=1.0, c=1.0),  # phi_c: the default, 1e-4
        hopper=Hopper(w_over_d=3.0, wall_angle_deg=45.0),
        gravity=Gravity(g_s=0.01),
        protocol=Protocol(clog_speed=1e-10),
        numerics=Numerics(integrator="rk4", dt=0.1, solver="lagged"),
    )
    return p.updated(overrides) if overrides else p


def fast(**overrides: Any) -> Params:
    """``paper``'s model with the ``fast`` numerics (see module doc); keyword overrides."""
    p = paper().updated(
        {
            "numerics.integrator": "euler",
            "numerics.dt": 3.5,
            "numerics.solver": "jacobi",
            "numerics.sweeps": 3,
            "numerics.settle_dt": 3.0,
            "protocol.clog_speed": 1e-6,
        }
    )
    return p.updated(overrides) if overrides else p


RL_SCENE: dict[str, Any] = {
    "n": 40,
    "w_over_d": 3.0,
    "phi_c": 1e-4,
    "g_s": 0.04,
    "g_max": 0.04,
    "numerics.dt": 3.5,
    "integrator": "euler",
    "solver": "jacobi",
    "sweeps": 3,
    "settle_dt": 3.0,
    "fill_fraction": 0.5,
    "check_every": 20,
}


def rl(**overrides: Any) -> Params:
    """The Gymnasium environment's scene (see module doc); keyword overrides."""
    changes = dict(RL_SCENE)
    changes.update(overrides)
    return paper().updated(changes)


PRESETS: dict[str, Callable[..., Params]] = {"paper": paper, "fast": fast, "rl": rl}


def get(name: str, **overrides: Any) -> Params:
    """Preset by name with overrides; ValueError lists the known presets."""
    try:
        make = PRESETS[name]
    except KeyError:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}; got {name!r}") from None
    return make(**overrides)
