"""Cost per unit of simulated time: ``fast`` on the compiled backend vs ``paper`` on NumPy.

    python benchmarks/speed_ratio.py [--n 190] [--time 2.0] [--pymunk]

Standard scene N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01. Every setting integrates the same
state (the settled packing just after the exit opened, the start of the discharge that
dominates a trial) for a fixed simulated time, interleaved and repeated in this process; the
best time of each and their ratios are printed. With ``--pymunk``, plain pymunk steps the same
state too (hard disks: weight and drag only, Chipmunk's default solver of 10 iterations, at the
paper's dt = 0.1 t0 and at 1 t0), the comparison asked of a general-purpose physics engine.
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


def pymunk_cost_per_time(params, state, sim_time: float) -> float:
    """Wall seconds per unit of simulated time of plain pymunk hard disks from ``state``."""
    from cohesive_hopper.engine.backends.pymunk import PymunkSimulator

    sim = PymunkSimulator(params, attraction="off", iterations=10)
    st = sim.init([int(x) for x in state.seed])
    st = sim.open_exit(sim.set_positions(st, state.pos), state.phase != 0)
    st = sim.advance(st, 2)  # arbiters
    n = max(1, round(sim_time / params.dt))
    t = time.perf_counter()
    sim.advance(st, n)
    return (time.perf_counter() - t) / (n * params.dt)


def _label(p) -> str:
    n = p.numerics
    return f"{n.integrator}, dt {n.dt:g} t0, {n.solver}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=190)
    ap.add_argument("--time", type=float, default=2.0, help="simulated time of each run")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pymunk", action="store_true", help="also time plain pymunk hard disks")
    a = ap.parse_args()
    paper = presets.paper(n=a.n, **SCENE)
    fast = presets.fast(n=a.n, **SCENE)
    sim = make_simulator(fast, "numba")
    # the state of the dominant phase: a settled packing just after the exit opened
    s = sim.init([trial_seed(1, 0)])
    while s.phase[0] == 0:
        s = sim.update_protocol(sim.advance(s, 50))
    # interleaved repeats, best of each: the minimum is the least disturbed by other load
    runs = {"paper_numpy": [], "paper_numba": [], "fast_numba": []}
    if a.pymunk:
        runs.update({"pymunk_0.1": [], "pymunk_1": []})
    for _ in range(a.repeat):
        runs["paper_numpy"].append(cost_per_time(paper, "numpy", s, a.time))
        runs["fast_numba"].append(cost_per_time(fast, "numba", s, 50 * a.time))
        runs["paper_numba"].append(cost_per_time(paper, "numba", s, 5 * a.time))
        if a.pymunk:
            runs["pymunk_0.1"].append(pymunk_cost_per_time(paper, s, 5 * a.time))
            runs["pymunk_1"].append(
                pymunk_cost_per_time(paper.updated({"numerics.dt": 1.0}), s, 50 * a.time)
            )
    c = {k: min(v) for k, v in runs.items()}
    print(f"N = {a.n}: wall seconds per unit of simulated time (best of {a.repeat})")
    print(f"  paper ({_label(paper)}), numpy : {c['paper_numpy']:10.4f}")
    print(f"  paper ({_label(paper)}), numba : {c['paper_numba']:10.4f}")
    print(f"  fast  ({_label(fast)}), numba : {c['fast_numba']:10.5f}")
    print(f"  ratio paper+numpy / fast+numba : {c['paper_numpy'] / c['fast_numba']:10.0f}")
    print(f"  compiled backend alone (paper numerics): {c['paper_numpy'] / c['paper_numba']:.1f}")
    print(f"  numerics alone (numba): {c['paper_numba'] / c['fast_numba']:.1f}")
    if a.pymunk:
        for key, dt in (("pymunk_0.1", 0.1), ("pymunk_1", 1.0)):
            print(
                f"  pymunk hard disks, dt {dt:g} t0 : {c[key]:10.5f}  "
                f"(fast+numba is {c[key] / c['fast_numba']:.0f}x cheaper, "
                f"paper+numpy {c['paper_numpy'] / c[key]:.1f}x dearer)"
            )


if __name__ == "__main__":
    main()
