"""Trials of one numerical setting on a comparison scene, appended to a JSON-lines file.

    python studies/numerics/reduced_campaign.py SETTING --trials M [--scene reduced|full] [--root R]
        [--start S] [--batch K] [--out F]

The ``reduced`` scene is N = 30 droplets, w/d = 2, phi_c = 1e-4, g_s = 0.03, where the clog
probability is about 1/2 and a trial costs about a second with the ``fast`` preset on the
compiled backend. The ``full`` scene is the paper's standard scene, N = 190, w/d = 3,
phi_c = 1e-4, g_s = 0.01 (P_c about 1/2 in the paper's Fig. 2). SETTING names the numerics (see
SETTINGS). Each line of the output holds the setting, the scene, the trial's seed index and its
TrialResult. Trial i uses trial_seed(R, i), so runs can be split into several calls (--start)
and merged; K trials share one engine call (the result of a trial does not depend on K). A
trial the engine stops with NumericalInstabilityError (dt above the stability limit of one of its
packings, or chatter) is written as a line with "error" instead of "result": a setting that loses
trials that way fails the comparison whatever its statistics.
"""

from __future__ import annotations

import argparse
import json
import time

from cohesive_hopper import NumericalInstabilityError, presets, run_trials, trial_seed

SCENES = {
    "reduced": {"n": 30, "w_over_d": 2.0, "phi_c": 1e-4, "g_s": 0.03},
    "full": {"n": 190, "w_over_d": 3.0, "phi_c": 1e-4, "g_s": 0.01},
}


def _euler_jacobi(dt: float) -> dict:
    """Overrides of ``paper`` for Euler + jacobi (3 sweeps) at ``dt`` t0, with ``fast``'s
    settling step (3 t0) and early clog (1e-6 g_s)."""
    return {
        "integrator": "euler",
        "solver": "jacobi",
        "numerics.dt": dt,
        "settle_dt": 3.0,
        "protocol.clog_speed": 1e-6,
    }


SETTINGS = {
    # name: (preset, overrides)
    "paper": ("paper", {}),
    "fast": ("fast", {}),
    "fast_clog1e-10": ("fast", {"protocol.clog_speed": 1e-10}),
    "euler_lagged_1": ("paper", {"integrator": "euler", "numerics.dt": 1.0}),
    # the fast family: Euler + 3 Jacobi sweeps, settling at 3 t0, clog declared at 1e-6 g_s
    **{f"euler_jacobi_{dt}": ("paper", _euler_jacobi(dt)) for dt in (2.5, 3.5, 4.0)},
    "heun_lagged_1": (
        "paper",
        {"integrator": "heun", "numerics.dt": 1.0, "settle_dt": 1.2, "protocol.clog_speed": 1e-6},
    ),
    "heun_lagged_0.5": ("paper", {"integrator": "heun", "numerics.dt": 0.5}),
    "rk4_lagged_1": ("paper", {"numerics.dt": 1.0}),
    "rk4_lagged_0.5": ("paper", {"numerics.dt": 0.5}),
    "rk4_exact_2": ("paper", {"numerics.dt": 2.0, "solver": "exact"}),
    # the paper's integration of the discharge (RK4, 0.1 t0, lagged) with the two shortcuts of
    # the protocol that are checked on their own: settling at 60 % of the RK4 + lagged limit
    # (2.0 t0 at N = 190) and the early clog declaration at 1e-6 g_s
    "paper_early": ("paper", {"settle_dt": 1.2, "protocol.clog_speed": 1e-6}),
}


def params_of(setting: str, scene: str = "reduced"):
    """Params of a named setting on a named scene."""
    preset, over = SETTINGS[setting]
    return presets.get(preset, **SCENES[scene]).updated(over)


def _one(p, seed: int, backend: str):
    """One trial's result, or the message of the instability error that stopped it."""
    try:
        return run_trials(p, [seed], backend=backend)[0]
    except NumericalInstabilityError as e:
        return str(e)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("setting", choices=sorted(SETTINGS))
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--root", type=int, default=2024)
    ap.add_argument("--scene", choices=sorted(SCENES), default="reduced")
    ap.add_argument("--batch", type=int, default=1, help="trials per engine call")
    ap.add_argument("--out", default="studies/numerics/results/reduced.jsonl")
    ap.add_argument("--backend", default="numba")
    a = ap.parse_args()
    if a.batch < 1:
        ap.error(f"--batch must be >= 1; got {a.batch}")
    p = params_of(a.setting, a.scene)
    idx = list(range(a.start, a.start + a.trials))
    t = time.perf_counter()
    with open(a.out, "a") as fh:
        for lo in range(0, len(idx), a.batch):
            chunk = idx[lo : lo + a.batch]
            seeds = [trial_seed(a.root, i) for i in chunk]
            try:
                results = run_trials(p, seeds, batch_size=len(seeds), backend=a.backend)
            except NumericalInstabilityError:
                results = [_one(p, s, a.backend) for s in seeds]  # find the trials that fail
            for i, r in zip(chunk, results, strict=True):
                rec = {"setting": a.setting, "root": a.root, "index": i}
                if isinstance(r, str):
                    rec["error"] = r
                else:
                    rec["result"] = r.to_dict()
                if a.scene != "reduced":
                    rec["scene"] = a.scene
                fh.write(json.dumps(rec) + "\n")
            fh.flush()
    print(f"{a.setting}: {a.trials} trials in {time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()
