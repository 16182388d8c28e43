"""Run a few trials of the paper's protocol and summarise them.

    python examples/run_trials.py

Uses a reduced scene (60 droplets, a larger stable time step) so it finishes in a minute or two
with the NumPy reference; pass ``--full`` for the paper's exact setting (hours per trial in NumPy).
"""

from __future__ import annotations

import argparse

import numpy as np

from cohesive_hopper import presets, run_trials, trial_seed
from cohesive_hopper.model.cohesion import delta_over_d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--full", action="store_true", help="the paper's N = 190, dt = 0.1 t0")
    ap.add_argument("--trials", type=int, default=4)
    args = ap.parse_args()
    p = presets.paper(w_over_d=2.5, phi_c=1e-4, g_s=0.01)
    if not args.full:
        p = p.updated(n=60, dt=1.0, solver="jacobi", fill_fraction=0.5)
    d = delta_over_d(p.interactions, p.gravity.g_s)
    print(
        f"N={p.droplets.n} w/d={p.hopper.w_over_d} phi_c={p.interactions.phi_c} "
        f"g_s={p.gravity.g_s}: delta/d={d:.3f}, w/delta={p.hopper.w_over_d / d:.2f}"
    )
    res = run_trials(p, [trial_seed(2024, i) for i in range(args.trials)], batch_size=4)
    for r in res:
        rate = r.avalanche / r.exit_times[-1] if r.avalanche > 1 else float("nan")
        print(
            f"seed {r.seed:>20d}: {r.status:8s} s={r.avalanche:3d} left={r.left:3d} "
            f"settle {r.settle_time:7.0f}  discharge {r.discharge_time:7.0f}  "
            f"rate {rate:.4f} droplets/time"
        )
    pc = np.mean([r.clogged for r in res])
    print(f"P_c = {pc:.2f} over {len(res)} trials; <s> = {np.mean([r.avalanche for r in res]):.1f}")


if __name__ == "__main__":
    main()
