"""Statistics of the pymunk backend against the NumPy reference on reduced scenes.

Three comparisons, each with the same seeds (hence the same radii and initial placement) on both
engines, at the cross-check setting (Euler with one lagged Jacobi pass per step, dt = 1 t0, on
both; N = 30 droplets):

1. ``packing``: packing fraction of the settled pile (cohesionless, g_s = 0.03) in an interior
   window, the soft pile also with its elastic compression removed;
2. ``rate``: discharge rate (droplets per unit time) of cohesionless droplets at three openings;
3. ``pc``: clog probability P_c at three cohesive parameter points, with a two-proportion
   z-test;
4. ``stiff``: the reference with 4x stiffer springs at the first P_c point (the soft-contact
   explanation of the P_c difference).

Run: ``python studies/numerics/compare_pymunk.py --trials 24 --json out.json`` (``--only rate``
to run one part). Results recorded in ``docs/pymunk.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time

import numpy as np

from cohesive_hopper import make_simulator, presets, run_trials, trial_seed
from cohesive_hopper.analysis.observables import (
    compression,
    cover_fraction,
    discharge_rate,
    two_proportion_p,
)
from cohesive_hopper.engine.runner import settled_piles as settled


def scene(**kw):
    """Reduced scene on both engines: N = 30, Euler, lagged viscous pass, dt = 1 t0."""
    base = {"n": 30, "w_over_d": 3.0, "phi_c": 0.0, "g_s": 0.03}
    base.update(kw)
    return presets.paper(**base).updated({"numerics.dt": 1.0, "integrator": "euler"})


BACKENDS = ("numpy", "pymunk-batched")
WINDOW = (-2.5, 2.5, 1.5, 5.5)


def run_packing(trials: int) -> dict:
    p = scene()
    seeds = [trial_seed(11, i) for i in range(trials)]
    res = {}
    for be in BACKENDS:
        t = time.perf_counter()
        piles = settled(make_simulator(p, be), seeds)
        phi = np.array([cover_fraction(x, r, WINDOW) for x, r in piles])
        comp = np.array([compression(x, r) for x, r in piles])
        res[be] = {
            "phi": phi.mean(),
            "se": phi.std(ddof=1) / math.sqrt(trials),
            "phi_decompressed": (phi * comp).mean(),
            "se_decompressed": (phi * comp).std(ddof=1) / math.sqrt(trials),
            "wall": time.perf_counter() - t,
        }
        print("packing", be, res[be], flush=True)
    return res


def run_rates(trials: int, openings=(3.0, 4.0, 5.0)) -> dict:
    res = {}
    for wd in openings:
        p = scene(w_over_d=wd, fill_fraction=0.5)
        seeds = [trial_seed(31, int(wd * 10), i) for i in range(trials)]
        row = {}
        for be in BACKENDS:
            t = time.perf_counter()
            out = run_trials(p, seeds, batch_size=8, backend=be)
            rates = np.array([discharge_rate(r.exit_times, p.droplets.n) for r in out])
            ok = rates[np.isfinite(rates)]
            row[be] = {
                "rate": ok.mean(),
                "se": ok.std(ddof=1) / math.sqrt(len(ok)),
                "trials": int(len(ok)),
                "clogged": int(sum(r.clogged for r in out)),
                "wall": time.perf_counter() - t,
            }
            print("rate", wd, be, row[be], flush=True)
        a, b = row["pymunk-batched"], row["numpy"]
        row["ratio"] = a["rate"] / b["rate"]
        row["ratio_se"] = row["ratio"] * math.hypot(a["se"] / a["rate"], b["se"] / b["rate"])
        res[str(wd)] = row
    return res


# (seed key, scene): the seeds of a point are trial_seed(47, key, i)
PC_POINTS = (
    (0, {"w_over_d": 2.5, "phi_c": 2e-4, "g_s": 0.03}),
    (0, {"w_over_d": 2.5, "phi_c": 1e-4, "g_s": 0.03}),
    (1, {"w_over_d": 3.0, "phi_c": 2e-4, "g_s": 0.03}),
)


def run_pc(trials: int) -> dict:
    res = {}
    for q, pt in PC_POINTS:
        p = scene(fill_fraction=0.5, clog_speed=1e-8, **pt)
        seeds = [trial_seed(47, q, i) for i in range(trials)]
        row = {}
        for be in BACKENDS:
            t = time.perf_counter()
            out = run_trials(p, seeds, batch_size=8, backend=be)
            row[be] = {
                "clogged": int(sum(r.clogged for r in out)),
                "trials": len(out),
                "mean_s": float(np.mean([r.avalanche for r in out])),
                "timeouts": int(sum(r.status == "timeout" for r in out)),
                "wall": time.perf_counter() - t,
            }
            print("pc", pt, be, row[be], flush=True)
        a, b = row["pymunk-batched"], row["numpy"]
        row["p_value"] = two_proportion_p(a["clogged"], a["trials"], b["clogged"], b["trials"])
        res[json.dumps(pt)] = row
        print("pc", pt, "p =", row["p_value"], flush=True)
    return res


def run_stiff(trials: int, f0: float = 40.0) -> dict:
    """The reference with stiffer springs at the first P_c point: if the P_c difference comes
    from the soft contacts, stiffening them moves the reference toward the hard result."""
    q, pt = PC_POINTS[0]
    p = scene(fill_fraction=0.5, clog_speed=1e-8, f0=f0, **pt)
    seeds = [trial_seed(47, q, i) for i in range(trials)]
    t = time.perf_counter()
    out = run_trials(p, seeds, batch_size=8, backend="numpy")
    res = {
        "f0": f0,
        "clogged": int(sum(r.clogged for r in out)),
        "trials": len(out),
        "mean_s": float(np.mean([r.avalanche for r in out])),
        "wall": time.perf_counter() - t,
    }
    print("stiff", pt, res, flush=True)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=24)
    ap.add_argument("--only", choices=("packing", "rate", "pc", "stiff"), default=None)
    ap.add_argument("--json", default="")
    args = ap.parse_args()
    out = {"meta": {"machine": platform.platform(), "trials": args.trials}}
    parts = {"packing": run_packing, "rate": run_rates, "pc": run_pc, "stiff": run_stiff}
    for name, fn in parts.items():
        if args.only in (None, name):
            out[name] = fn(args.trials)
            if args.json:
                with open(args.json, "w") as fh:
                    json.dump(out, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
