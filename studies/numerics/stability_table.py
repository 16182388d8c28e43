"""Largest stable dt for each integrator and velocity solver: linear theory vs the engine.

    python studies/numerics/stability_table.py [--n 30] [--g 0.01] [--seed 5] [--measure]
    python studies/numerics/stability_table.py --campaign

Settles one cohesive packing (w/d = 3, phi_c = 1e-4) on the closed floor to 1e-7 g_s, linearises
the velocity field (finite-difference Hessian of the forces, viscous matrix of the packing), and
prints dt_max from the spectral radius of the whole-step map (cohesive_hopper.engine.stability), and
with --measure the engine's largest stable dt found by bisection (compiled backend).

--campaign prints the theory limit of euler + jacobi (1 and 3 sweeps, the ``fast`` family) for
two settled N = 190 packings at each corner of the paper's parameter points (Figs. 2b and 3b):
the step of ``fast`` has to stay below the lowest of them.
"""

from __future__ import annotations

import argparse
import math
import time

from cohesive_hopper import make_simulator, presets
from cohesive_hopper.engine import stability as S

#: (w/d, phi_c, g_s) corners of the paper's Fig. 2b and Fig. 3b points, and the standard point
CAMPAIGN_CORNERS = (
    (3.0, 1e-4, 0.01),
    (3.0, 2e-4, 0.03),
    (3.0, 1e-4, 0.03),
    (3.0, 7.5e-5, 0.005),
    (6.0, 2e-4, 0.01),
    (1.75, 7.5e-5, 0.01),
    (1.75, 2e-4, 0.01),
)


def campaign_limits(seeds=(5, 6)) -> None:
    """Euler + jacobi theory limits [t0] of settled N = 190 packings over the campaign's corners."""
    print(f"{'w/d':>5s} {'phi_c':>8s} {'g_s':>6s} {'seed':>4s} {'jacobi 1':>9s} {'jacobi 3':>9s}")
    lowest = math.inf
    for w, phi, g in CAMPAIGN_CORNERS:
        p = presets.paper(n=190, w_over_d=w, phi_c=phi, g_s=g).updated(
            {"numerics.dt": 1.0, "solver": "exact"}
        )
        for seed in seeds:
            lin = S.linearise(make_simulator(p, "numpy"), S.settle(p, seed, speed=1e-7))
            j1, j3 = (S.theory_limit(lin, "euler", "jacobi", sweeps=k) / p.t0 for k in (1, 3))
            lowest = min(lowest, j3)
            print(f"{w:5.2f} {phi:8.1e} {g:6.3f} {seed:4d} {j1:9.3f} {j3:9.3f}", flush=True)
    dt = presets.fast().numerics.dt  # in units of t0
    print(
        f"lowest euler + jacobi (3) limit {lowest:.3f} t0; fast dt = {dt:g} t0 = "
        f"{100 * dt / lowest:.0f} % of it"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--g", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--measure", action="store_true")
    ap.add_argument("--campaign", action="store_true", help="limits over the paper's points")
    a = ap.parse_args()
    if a.campaign:
        campaign_limits()
        return
    p = presets.paper(n=a.n, w_over_d=3.0, phi_c=1e-4, g_s=a.g).updated(
        {"numerics.dt": 1.0, "solver": "exact"}
    )
    t = time.perf_counter()
    st = S.settle(p, a.seed, speed=1e-7)
    lin = S.linearise(make_simulator(p, "numpy"), st)
    print(
        f"N = {a.n}, g_s = {a.g}, settled in {st.steps[0]} steps ({time.perf_counter() - t:.1f} s)"
    )
    print(f"{'integrator':10s} {'solver':7s} {'theory/t0':>10s} {'measured/t0':>12s} {'ratio':>6s}")
    for integ in ("euler", "heun", "rk4", "bs32"):
        for solver in ("exact", "lagged", "jacobi", "none"):
            th = S.theory_limit(lin, integ, solver)
            me = float("nan")
            if a.measure and integ != "bs32":
                q = p.updated(integrator=integ, solver=solver)
                me = S.measure_limit(q, st, 0.8 * th, 1.25 * th, iters=6)
            print(f"{integ:10s} {solver:7s} {th / p.t0:10.3f} {me / p.t0:12.3f} {me / th:6.3f}")


if __name__ == "__main__":
    main()
