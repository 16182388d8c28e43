"""Calibration probe: P_c at the paper's g0 values (w/d = 3, N = 190), where the paper has 1/2.

Answers the calibration question of the cohesion strength: with the default
cohesion calibration (delta of Supp. Table 2 read in units of d, a = 0.046, kT = 0.42), is the
clogging probability at the published g0 near 1/2? Under the literal reading (delta in units of
R, a quarter of the cohesion) a prototype measured P_c = 0.07 +- 0.03 and 0.03 +- 0.03 there.

Settings: the paper's scene with RK4 at dt = 0.5 t0 and 3 Jacobi sweeps (the prototype's; halving
dt did not change P_c there), the compiled backend, one trial per task so that each finished
trial is stored at once. Stop it at any time; running it again resumes.

    python examples/calibration_probe.py TRIALS [all|low|high|mid1|mid2]
"""

import sys

from cohesive_hopper import presets
from cohesive_hopper.analysis import wilson_interval
from cohesive_hopper.campaigns.store import ResultStore, point_key
from cohesive_hopper.campaigns.sweep import run_sweep

# the paper's g0 of each phi_c (Supp. Table 1, right)
POINTS = {
    "low": {"phi_c": 7.5e-5, "g_s": 0.008},
    "high": {"phi_c": 2e-4, "g_s": 0.019},
    "mid1": {"phi_c": 1e-4, "g_s": 0.0101},
    "mid2": {"phi_c": 1.5e-4, "g_s": 0.0147},
}

if __name__ == "__main__":
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 8
    which = sys.argv[2] if len(sys.argv) > 2 else "all"
    base = presets.paper(w_over_d=3.0).updated(
        {"numerics.dt": 0.5, "solver": "jacobi", "sweeps": 3}
    )
    points = list(POINTS.values()) if which == "all" else [POINTS[which]]
    run_sweep(
        base,
        points,
        trials,
        "calib.sqlite",
        root_seed=0,
        batch_size=1,
        backend="numba",
        max_workers=2,
    )
    with ResultStore("calib.sqlite") as db:
        for name, pt in POINTS.items():
            res = [t.result for t in db.trials(point_key(base.updated(pt)), "numba")]
            k, n = sum(r.clogged for r in res), len(res)
            if n:
                lo, hi = wilson_interval(k, n)
                print(
                    f"{name}: {pt}: {k}/{n} clogged, P_c = {k / n:.2f} "
                    f"(Wilson 68 %: {float(lo):.2f} ... {float(hi):.2f})"
                )
