"""Largest stable dt for each integrator and velocity solver: linear theory vs the engine.

    python benchmarks/stability_table.py [--n 30] [--g 0.01] [--seed 5] [--measure]

Settles one cohesive packing (w/d = 3, phi_c = 1e-4) on the closed floor to 1e-7 g_s, linearises
the velocity field (finite-difference Hessian of the forces, viscous matrix of the packing), and
prints dt_max from the spectral radius of the whole-step map (cohesive_hopper.stability), and
with --measure the engine's largest stable dt found by bisection (compiled backend).
"""

from __future__ import annotations

import argparse
import time

from cohesive_hopper import make_simulator, presets
from cohesive_hopper import stability as S


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--g", type=float, default=0.01)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--measure", action="store_true")
    a = ap.parse_args()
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
