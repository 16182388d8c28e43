"""Trials of one numerical setting on the reduced scene, appended to a JSON-lines file.

    python benchmarks/reduced_campaign.py SETTING --trials M [--root R] [--start S] [--out F]

The reduced scene is N = 30 droplets, w/d = 2, phi_c = 1e-4, g_s = 0.03, where the clog
probability is about 1/2 and a trial costs about a second with the ``fast`` preset on the
compiled backend. SETTING names the numerics (see SETTINGS). Each line of the output holds the
setting, the trial's seed index and its TrialResult. Trial i uses trial_seed(R, i), so runs can
be split into several calls (--start) and merged.
"""

from __future__ import annotations

import argparse
import json
import time

from cohesive_hopper import presets, run_trials, trial_seed

SCENE = {"n": 30, "w_over_d": 2.0, "phi_c": 1e-4, "g_s": 0.03}

SETTINGS = {
    # name: (preset, overrides)
    "paper": ("paper", {}),
    "fast": ("fast", {}),
    "fast_clog1e-10": ("fast", {"protocol.clog_speed": 1e-10}),
    "euler_lagged_1": ("paper", {"integrator": "euler", "numerics.dt": 1.0}),
    "euler_jacobi_2.5": (
        "paper",
        {
            "integrator": "euler",
            "solver": "jacobi",
            "numerics.dt": 2.5,
            "settle_dt": 3.0,
            "protocol.clog_speed": 1e-6,
        },
    ),
    "heun_lagged_1": (
        "paper",
        {"integrator": "heun", "numerics.dt": 1.0, "settle_dt": 1.2, "protocol.clog_speed": 1e-6},
    ),
    "heun_lagged_0.5": ("paper", {"integrator": "heun", "numerics.dt": 0.5}),
    "rk4_lagged_1": ("paper", {"numerics.dt": 1.0}),
    "rk4_lagged_0.5": ("paper", {"numerics.dt": 0.5}),
    "rk4_exact_2": ("paper", {"numerics.dt": 2.0, "solver": "exact"}),
}


def params_of(setting: str):
    """Params of a named setting on the reduced scene."""
    preset, over = SETTINGS[setting]
    return presets.get(preset, **SCENE).updated(over)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("setting", choices=sorted(SETTINGS))
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--root", type=int, default=2024)
    ap.add_argument("--out", default="benchmarks/results/reduced.jsonl")
    ap.add_argument("--backend", default="numba")
    a = ap.parse_args()
    p = params_of(a.setting)
    idx = list(range(a.start, a.start + a.trials))
    seeds = [trial_seed(a.root, i) for i in idx]
    t = time.perf_counter()
    with open(a.out, "a") as fh:
        for i, s in zip(idx, seeds, strict=True):
            (r,) = run_trials(p, [s], batch_size=1, backend=a.backend)
            rec = {"setting": a.setting, "root": a.root, "index": i, "result": r.to_dict()}
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
    print(f"{a.setting}: {a.trials} trials in {time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()
