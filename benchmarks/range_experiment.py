"""Eq. 1 at phi_c = 1e-4 against the depletion range a and the initial placement.

    python benchmarks/range_experiment.py --a 0.02,0.046,0.1 --trials 30 --store range.sqlite
    python benchmarks/range_experiment.py --a 0.046 --placement rows --trials 40 \\
        --store rows.sqlite

At each micelle radius a, kT is set so that the equilibrium pair force F_c equals that of the
default calibration at phi_c = 1e-4 (:func:`cohesive_hopper.cohesion.kT_for_force`), or that
times ``--force-factor``. The trials run at Fig. 2's g_s points for phi_c = 1e-4 (w/d = 3,
the g_s of Supplemental Table 2) through :func:`cohesive_hopper.sweep.run_sweep`, so a run
resumes from its store. ``--placement rows`` uses the original code's placement (jittered rows,
pitch 2.3 R, jitter +-0.15 R, settled on a floor at y = 0.5; ``geometry.ORIGINAL_PLACEMENT``).
Prints, per a, the clog counts, the Eq. 1 fit (g0, b, b/g0 with standard errors) and the
paper's values (Supplemental Table 1: g0 = 10.1e-3 +- 0.2e-3, b = 0.9e-3 +- 0.2e-3).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from cohesive_hopper import presets
from cohesive_hopper.analysis import FitError, fit_sigmoid
from cohesive_hopper.cohesion import cohesion_force, kT_for_force
from cohesive_hopper.geometry import ORIGINAL_PLACEMENT
from cohesive_hopper.store import ResultStore
from cohesive_hopper.sweep import expand_grid, run_sweep

G_POINTS = (0.0075, 0.009, 0.01, 0.015, 0.02, 0.03)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--a", default="0.02,0.046,0.1", help="micelle radii [R], comma-separated")
    ap.add_argument("--force-factor", type=float, default=1.0, help="F_c over the default's")
    ap.add_argument("--placement", default="random", choices=("random", "rows"))
    ap.add_argument("--g", default=",".join(map(str, G_POINTS)), help="g_s points")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--store", required=True)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--analyse-only", action="store_true", help="fit what the store holds, run nothing"
    )
    args = ap.parse_args()
    base = presets.fast(w_over_d=3.0, phi_c=1e-4)
    if args.placement == "rows":
        base = base.updated(ORIGINAL_PLACEMENT)
    f_ref = cohesion_force(base.interactions)
    gs = [float(g) for g in args.g.split(",")]
    points, per_a = [], {}
    for a in (float(x) for x in args.a.split(",")):
        kT = kT_for_force(base.interactions, a, args.force_factor * f_ref)
        if abs(a - base.interactions.a) < 1e-15 and abs(kT - base.interactions.kT) < 1e-9:
            cal = {"interactions.a": base.interactions.a, "kT": base.interactions.kT}
        else:
            cal = {"interactions.a": a, "kT": kT, "calibration": "custom"}
        per_a[a] = (kT, [dict(cal, g_s=g) for g in gs])
        points += per_a[a][1]
    if not args.analyse_only:
        s = run_sweep(
            base,
            points,
            args.trials,
            args.store,
            root_seed=args.seed,
            backend="numba",
            max_workers=args.workers,
            progress=False,
        )
        print(f"# ran {s.ran} trials ({s.skipped} stored) in {s.wall_time:.0f} s")
    print(f"# placement {args.placement}, F_c = {args.force_factor:g} x {f_ref:.5f}")
    print("| a [R] | kT | P_c per g_s | g0 | b | b/g0 |")
    print("|---|---|---|---|---|---|")
    with ResultStore(args.store) as db:
        for a, (kT, pts) in per_a.items():
            k, n = [], []
            for pt in expand_grid(base, pts):
                res = [t.result for t in db.trials(pt.key, "numba") if t.trial < args.trials]
                ended = [r for r in res if r.status != "timeout"]
                k.append(sum(r.clogged for r in ended))
                n.append(len(ended))
            pcs = " ".join(f"{ki}/{ni}" for ki, ni in zip(k, n, strict=True))
            try:
                f = fit_sigmoid(np.array(gs), np.array(k), np.array(n))
                (g0, g0e), (b, be) = f["g0"], f["b"]
                r = b / g0
                cov = float(f.covariance[0, 1])  # g0 and b are correlated
                re = r * math.sqrt((be / b) ** 2 + (g0e / g0) ** 2 - 2 * cov / (b * g0))
                fit = f"{g0:.4g} +- {g0e:.2g} | {b:.3g} +- {be:.2g} | {r:.3f} +- {re:.3f}"
            except FitError as e:
                fit = f"fit failed: {e} | | "
            print(f"| {a:g} | {kT:.4g} | {pcs} | {fit} |")


if __name__ == "__main__":
    main()
