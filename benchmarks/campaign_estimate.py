"""Extrapolated cost of the paper's campaign with the ``fast`` preset on the compiled backend.

    python benchmarks/campaign_estimate.py --trials 8 [--points w/d:phi_c:g ...]

Runs ``--trials`` full N = 190 trials at each given parameter point (default: the standard
point w/d = 3, phi_c = 1e-4, g_s = 0.01, near P_c = 1/2), one process, and prints the mean wall
time per trial. The campaign estimate is (number of trials of the paper's Figs. 2b and 3b) x
(mean wall time per trial) / (cores), assuming trials at other points cost the same on average
(they differ in discharge length; stated as the method's main uncertainty).
"""

from __future__ import annotations

import argparse
import json
import time

from cohesive_hopper import presets, run_trials, trial_seed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--points", nargs="*", default=["3:1e-4:0.01"])
    ap.add_argument("--campaign-trials", type=int, default=7500)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    walls = []
    for pt in a.points:
        wd, phi, g = (float(x) for x in pt.split(":"))
        p = presets.fast(w_over_d=wd, phi_c=phi, g_s=g)
        seeds = [trial_seed(4242, i) for i in range(a.trials)]
        t = time.perf_counter()
        res = run_trials(p, seeds, batch_size=1, backend="numba")
        wall = (time.perf_counter() - t) / a.trials
        walls.append(wall)
        pc = sum(r.clogged for r in res) / len(res)
        print(
            f"point w/d={wd} phi_c={phi} g={g}: {a.trials} trials, {wall:.1f} s/trial, "
            f"P_c = {pc:.2f}, <s> = {sum(r.avalanche for r in res) / len(res):.1f}"
        )
        if a.out:
            with open(a.out, "a") as fh:
                for r in res:
                    fh.write(json.dumps({"point": pt, "result": r.to_dict()}) + "\n")
    mean = sum(walls) / len(walls)
    hours = a.campaign_trials * mean / a.cores / 3600
    print(
        f"campaign of {a.campaign_trials} trials on {a.cores} cores: {hours:.2f} h "
        f"(mean {mean:.1f} s per trial)"
    )


if __name__ == "__main__":
    main()
