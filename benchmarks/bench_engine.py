"""Reference-engine benchmarks: cost of one RK4 step, and one full trial of the paper's setting.

    python benchmarks/bench_engine.py steps          # us per RK4 step, N = 190, k = 1 and 10
    python benchmarks/bench_engine.py full-trial     # one `paper` trial to its end (long)
    python benchmarks/bench_engine.py drop           # a step in mid-discharge, removed
                                                     # droplets kept in or dropped from arrays

Absolute times vary on a shared machine; compare figures from one run.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from cohesive_hopper import make_simulator, presets, run_trials, trial_seed
from cohesive_hopper.engine.state import DONE, drop_removed


def bench_steps(backend: str, n_steps: int) -> list[dict]:
    rows = []
    base = presets.paper(w_over_d=3.0, phi_c=1e-4, g_s=0.01)
    for k in (1, 10):
        for solver in ("lagged", "jacobi", "exact", "none"):
            p = base.updated(solver=solver)
            sim = make_simulator(p, backend)
            st = sim.init(list(range(k)))
            # a packed state: fall for a while at a large stable step first
            st = make_simulator(p.updated({"numerics.dt": 1.0}), backend).advance(st, 3000)
            sim.advance(st, 5)  # warm-up (and compilation for compiled backends)
            best = np.inf
            for _ in range(3):
                t = time.perf_counter()
                sim.advance(st, n_steps)
                best = min(best, (time.perf_counter() - t) / n_steps)
            rows.append(
                {
                    "backend": backend,
                    "k": k,
                    "solver": solver,
                    "us_per_step": best * 1e6,
                    "us_per_trial_step": best * 1e6 / k,
                }
            )
            print(
                f"{backend:6s} k={k:2d} {solver:7s} {best * 1e6:9.0f} us/step "
                f"{best * 1e6 / k:9.0f} us/(trial step)",
                flush=True,
            )
    return rows


def full_trial(backend: str, seed: int) -> dict:
    p = presets.paper(w_over_d=3.0, phi_c=1e-4, g_s=0.01)
    t = time.perf_counter()
    (r,) = run_trials(p, [seed], backend=backend)
    wall = time.perf_counter() - t
    out = {
        "status": r.status,
        "avalanche": r.avalanche,
        "left": r.left,
        "settle_time": r.settle_time,
        "discharge_time": r.discharge_time,
        "settle_steps": r.settle_steps,
        "discharge_steps": r.discharge_steps,
        "wall_s": wall,
        "us_per_step": wall / (r.settle_steps + r.discharge_steps) * 1e6,
    }
    print(json.dumps(out))
    return out


def bench_drop(backend: str, steps: int, repeats: int = 3) -> dict:
    """Cost of a step in mid-discharge with the removed droplets kept in the arrays and dropped
    from them (state.drop_removed): a ``fast`` trial at w/d = 4 (it flows) is run until half of
    its droplets have been removed below the channel, then both states are stepped, interleaved,
    best of ``repeats``; the two must give the same positions."""
    p = presets.fast(w_over_d=4.0, phi_c=1e-4, g_s=0.01)
    prep = make_simulator(p, "numba" if backend == "numba" else "numpy")
    st = prep.init([trial_seed(11, 0)])
    while st.alive.sum() > p.droplets.n // 2 and st.phase[0] != DONE:
        st = prep.update_protocol(prep.advance(st, p.protocol.check_every))
    small, _ = drop_removed(st)
    sim = make_simulator(p, backend)
    sim.advance(small, 2)  # warm-up (and compilation)
    best = {"kept": np.inf, "dropped": np.inf}
    for _ in range(repeats):
        for name, s0 in (("kept", st), ("dropped", small)):
            t = time.perf_counter()
            end = sim.advance(s0, steps)
            best[name] = min(best[name], (time.perf_counter() - t) / steps)
            if name == "kept":
                ref = end.pos[0][st.alive[0]]
            elif not np.array_equal(ref, end.pos[0][: ref.shape[0]]):
                raise AssertionError("dropping removed droplets changed the trajectory")
    out = {
        "backend": backend,
        "n": st.n,
        "left": int(st.alive.sum()),
        "us_per_step_kept": best["kept"] * 1e6,
        "us_per_step_dropped": best["dropped"] * 1e6,
        "speedup": best["kept"] / best["dropped"],
    }
    print(json.dumps(out))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("what", choices=["steps", "full-trial", "drop"])
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    print(
        f"# {platform.processor() or platform.machine()}, python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
    if a.what == "steps":
        res = bench_steps(a.backend, a.steps)
    elif a.what == "drop":
        res = bench_drop(a.backend, a.steps)
    else:
        res = full_trial(a.backend, a.seed)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
