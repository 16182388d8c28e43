"""The environment's default scene: a small, fast cohesive hopper.

The paper's scene (N = 190, RK4 at dt = 0.1 t0, the lagged solve) takes millions of steps per
trial; an environment needs episodes of seconds. :func:`default_params` keeps the paper's force
laws, units and hopper shape and changes only what sets the cost:

* N = 40 droplets (polydispersity 0.01), opening w/d = 3, 45 degree walls;
* cohesion phi_c = 1e-4 with the default micelles (a = 0.046 R, kT = 0.42), so the cohesive
  length delta/d = 1.04 at g_s = 0.01 (Supplemental Table 2 of the paper) and w/delta runs
  from about 1.8 at the smallest tilt to 5.8 at the largest: low tilts clog, high tilts flow;
* g_max = 0.04 (g_s = g_max sin(theta)); the packing settles at g_s = g_max;
* the ``fast`` numerics: explicit Euler at dt = 3.5 t0 with 3 warm-started Jacobi sweeps
  (settling at 3 t0), which an agent cannot tell from the paper's RK4 at 0.1 t0: same clog
  probability, discharge-time distributions and per-step outflow under fixed tilt schedules
  (``studies/numerics/env_numerics.py``);
* droplets placed at area fraction 0.5 (denser than the paper's 0.35) so settling is short.
"""

from __future__ import annotations

from typing import Any

from cohesive_hopper import Params, presets

#: the scene's parameters (the library's ``rl`` preset)
DEFAULT_SCENE: dict[str, Any] = presets.RL_SCENE


def default_params(**overrides: Any) -> Params:
    """The environment's default scene (see module doc): ``presets.rl``, with overrides by short
    or dotted name.

    Example:
        ``default_params(n=12)`` for a tiny scene in tests.
    """
    return presets.rl(**overrides)
