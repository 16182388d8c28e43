"""Cost per unit of simulated time: ``fast`` on the compiled backend vs ``paper`` on NumPy.

    python benchmarks/speed_ratio.py [--n 190] [--time 2.0]

Standard scene N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01. Both settings integrate the same
state (the packing after a short fall with the exit closed) for the same simulated time, one
after the other in this process; the ratio of wall times per simulated time is printed.
"""

from __future__ import annotations

import argparse
import time

from cohesive_hopper import make_simulator, presets, trial_seed

SCENE = {"w_over_d": 3.0, "phi_c": 1e-4, "g_s": 0.01}


def cost_per_time(params, backend: str, state, sim_time: float) -> float:
    """Wall seconds per unit of simulated time."""
    sim = make_simulator(params, backend)
    sim.advance(state, 2)  # compile / warm up
    n = max(1, round(sim_time / params.dt))
    t = time.perf_counter()
    sim.advance(state, n)
    return (time.perf_counter() - t) / (n * params.dt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=190)
    ap.add_argument("--time", type=float, default=2.0, help="simulated time of each run")
    a = ap.parse_args()
    paper = presets.paper(n=a.n, **SCENE)
    fast = presets.fast(n=a.n, **SCENE)
    sim = make_simulator(fast, "numba")
    s = sim.advance(sim.init([trial_seed(1, 0)]), 200)
    c_paper = cost_per_time(paper, "numpy", s, a.time)
    c_fast = cost_per_time(fast, "numba", s, 50 * a.time)
    c_paper_nb = cost_per_time(paper, "numba", s, 5 * a.time)
    print(f"N = {a.n}: wall seconds per unit of simulated time")
    print(f"  paper (rk4, dt 0.1 t0, lagged), numpy : {c_paper:10.4f}")
    print(f"  paper (rk4, dt 0.1 t0, lagged), numba : {c_paper_nb:10.4f}")
    print(f"  fast  (heun, dt 1 t0, lagged),  numba : {c_fast:10.5f}")
    print(f"  ratio paper+numpy / fast+numba       : {c_paper / c_fast:10.0f}")
    print(f"  of which compiled backend (same numerics): {c_paper / c_paper_nb:6.1f}")


if __name__ == "__main__":
    main()
