"""Named parameter sets.

``paper``: the published simulation settings exactly (Hoggarth et al., simulation section):
N = 190 droplets, polydispersity 0.01, f0 = 10, B = b = c = 1, 45 degree walls, classical RK4 at
dt = 0.1 t0, the original code's lagged viscous solve, clog at max speed < 1e-12 (= 1e-10 g_s at
g_s = 0.01). The scene (w/d, phi_c, g_s) is passed as overrides.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .params import Droplets, Gravity, Hopper, Interactions, Numerics, Params, Protocol


def paper(**overrides: Any) -> Params:
    """The paper's settings; keyword overrides by short or dotted name (e.g. ``phi_c=2e-4``)."""
    p = Params(
        droplets=Droplets(n=190, radius=1.0, polydispersity=0.01),
        interactions=Interactions(f0=10.0, b=1.0, c=1.0, phi_c=1e-4),
        hopper=Hopper(w_over_d=3.0, wall_angle_deg=45.0),
        gravity=Gravity(g_s=0.01),
        protocol=Protocol(clog_speed=1e-10),
        numerics=Numerics(integrator="rk4", dt=0.1, solver="lagged"),
    )
    return p.updated(overrides) if overrides else p


PRESETS: dict[str, Callable[..., Params]] = {"paper": paper}


def get(name: str, **overrides: Any) -> Params:
    """Preset by name with overrides; ValueError lists the known presets."""
    try:
        make = PRESETS[name]
    except KeyError:
        raise ValueError(f"preset must be one of {', '.join(PRESETS)}; got {name!r}") from None
    return make(**overrides)
