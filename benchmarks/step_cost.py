"""Per-step cost of each velocity solver, NumPy reference vs compiled backend, in one run.

    python benchmarks/step_cost.py [--n 190] [--steps 200]

Prints microseconds per RK4 step per trial at k = 1 and k = 10 trials per batch, for each
solver and backend, on the standard scene (w/d = 3, phi_c = 1e-4, g = 0.01) after a short fall,
and the ratios. All timings come from the same process, one after the other.
"""

from __future__ import annotations

import argparse
import time

from cohesive_hopper import make_simulator, presets, trial_seed

SOLVERS = ("exact", "lagged", "jacobi", "none")


def step_cost(params, backend: str, k: int, steps: int) -> float:
    """Seconds per step per trial (after a warm-up that also compiles)."""
    sim = make_simulator(params, backend)
    s = sim.init([trial_seed(1, i) for i in range(k)])
    s = sim.advance(s, 20)  # warm-up (compilation, first pair list)
    t = time.perf_counter()
    sim.advance(s, steps)
    return (time.perf_counter() - t) / steps / k


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=190)
    ap.add_argument("--steps", type=int, default=200)
    a = ap.parse_args()
    base = presets.paper(n=a.n, w_over_d=3.0, phi_c=1e-4, g_s=0.01)
    print(f"RK4 step cost per trial [us], N = {a.n}, dt = 0.1 t0")
    print(f"{'solver':8s} {'k':>3s} {'numpy':>10s} {'numba':>10s} {'ratio':>8s}")
    for solver in SOLVERS:
        p = base.updated(solver=solver, integrator="rk4")
        for k in (1, 10):
            steps_np = max(10, a.steps // (4 if k == 10 else 1))
            c_np = step_cost(p, "numpy", k, steps_np)
            c_nb = step_cost(p, "numba", k, a.steps * 5)
            print(f"{solver:8s} {k:3d} {c_np * 1e6:10.1f} {c_nb * 1e6:10.1f} {c_np / c_nb:8.1f}")


if __name__ == "__main__":
    main()
