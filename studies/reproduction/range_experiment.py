"""Eq. 1 at phi_c = 1e-4 against the depletion range a and the initial placement.

    python studies/reproduction/range_experiment.py --a 0.02,0.046,0.1 --trials 30 \\
        --store range.sqlite
    python studies/reproduction/range_experiment.py --a 0.046 --placement rows --trials 40 \\
        --store rows.sqlite

At each micelle radius a, kT is set so that the equilibrium pair force F_c equals that of the
default calibration at phi_c = 1e-4 (:func:`cohesive_hopper.model.cohesion.kT_for_force`), or that
times ``--force-factor``. The trials run at Fig. 2's g_s points for phi_c = 1e-4 (w/d = 3,
the g_s of Supplemental Table 2) through :func:`cohesive_hopper.campaigns.sweep.run_sweep`, so a run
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
from cohesive_hopper.campaigns.store import ResultStore
from cohesive_hopper.campaigns.sweep import expand_grid, run_sweep
from cohesive_hopper.model.cohesion import cohesion_force, kT_for_force
from cohesive_hopper.model.geometry import ORIGINAL_PLACEMENT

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
    ap.add_argument("--plot", default=None, help="PNG of P_c against g_s with the Eq. 1 fits")
    ap.add_argument(
        "--reference",
        default=None,
        help="a reproduce fig2 points CSV to draw beside (its phi_c = 1e-4 rows)",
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
    curves = []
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
            f = None
            has = np.array(n) > 0  # a point with no finished trial yet (a run in progress)
            try:
                if has.sum() < 3:
                    raise FitError(f"{int(has.sum())} of {len(gs)} g_s points have trials")
                f = fit_sigmoid(np.array(gs)[has], np.array(k)[has], np.array(n)[has])
                (g0, g0e), (b, be) = f["g0"], f["b"]
                r = b / g0
                cov = float(f.covariance[0, 1])  # g0 and b are correlated
                re = r * math.sqrt((be / b) ** 2 + (g0e / g0) ** 2 - 2 * cov / (b * g0))
                fit = f"{g0:.4g} +- {g0e:.2g} | {b:.3g} +- {be:.2g} | {r:.3f} +- {re:.3f}"
            except FitError as e:
                fit = f"fit failed: {e} | | "
            print(f"| {a:g} | {kT:.4g} | {pcs} | {fit} |")
            curves.append((f"a = {a:g}, {args.placement}", np.array(k), np.array(n), f))
    if args.plot:
        _plot(args, gs, curves)


def _plot(args: argparse.Namespace, gs: list[float], curves: list) -> None:
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cohesive_hopper.analysis import sigmoid, wilson_interval

    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.linspace(min(gs), max(gs), 200)
    g_arr = np.array(gs)
    if args.reference:
        with open(args.reference) as fh:
            rows = [r for r in csv.DictReader(fh) if float(r["phi_c"]) == 1e-4]
        rg = np.array([float(r["g_s"]) for r in rows])
        rk = np.array([int(r["clogs"]) for r in rows])
        rn = np.array([int(r["trials"]) for r in rows])
        lo, hi = wilson_interval(rk, rn)
        ax.errorbar(rg, rk / rn, yerr=[rk / rn - lo, hi - rk / rn], fmt="ks", capsize=2,
                    label="reference: a = 0.046, random (100 trials)")  # fmt: skip
        try:
            fr = fit_sigmoid(rg, rk, rn)
            ax.plot(x, sigmoid(x, *fr.value), "k-", lw=0.8)
        except FitError:
            pass
    for i, (label, k, n, f) in enumerate(curves):
        lo, hi = wilson_interval(k, n)
        p = k / n
        lab = f"{label} ({int(n.min())}-{int(n.max())} trials)"
        ax.errorbar(g_arr * (1 + 0.01 * (i + 1)), p, yerr=[p - lo, hi - p], fmt="o",
                    color=f"C{i}", capsize=2, label=lab)  # fmt: skip
        if f is not None:
            ax.plot(x, sigmoid(x, *f.value), color=f"C{i}", lw=0.8)
    ax.plot(x, sigmoid(x, 10.1e-3, 0.9e-3), "r--", label="paper, Eq. 1 (Supp. Table 1)")
    ax.set_xlabel("g_s")
    ax.set_ylabel("P_c")
    ax.set_title("w/d = 3, phi_c = 1e-4, N = 190, fast preset", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)


if __name__ == "__main__":
    main()
