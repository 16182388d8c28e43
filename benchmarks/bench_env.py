"""Environment throughput: single env and native vector env against raw engine stepping.

For the single env and each vector size k the script settles the packings (not timed), then
runs ``--steps`` rounds; each round times one environment step with random tilts for every
configuration, and one raw ``Simulator.advance`` call of the same substeps with the same tilts
(set through ``state.replace(g=...)``) on a copy of the same settled state. Reported:
environment steps per second (sub-hopper steps for the vector env), the raw engine's, the
env's overhead over the raw engine for the same simulated time (as the ratio of separate calls,
and as the env's own time per step over the engine time inside that same step, which a shared
machine's changing load cannot bias), and the per-hopper cost relative to the single env.

Usage::

    nice -n 10 python benchmarks/bench_env.py --backend numpy --sizes 1 16 64 --steps 10
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from cohesive_hopper_envs import CohesiveHopperEnv, CohesiveHopperVectorEnv, default_params


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="numpy")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--n", type=int, default=40, help="droplets per hopper")
    a = ap.parse_args()
    params = default_params(n=a.n)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; backend {a.backend}, N = {a.n}, {a.steps} rounds"
    )
    setups = [("single env", CohesiveHopperEnv(params=params, backend=a.backend), None)]
    for k in a.sizes:
        setups.append(
            (
                f"vector k={k}",
                CohesiveHopperVectorEnv(num_envs=k, params=params, backend=a.backend),
                k,
            )
        )
    rng = np.random.default_rng(0)
    raw, acts = {}, {}
    for name, env, k in setups:
        env.reset(seed=0)  # settling is not timed
        raw[name] = env.core.state
        acts[name] = rng.uniform(-1, 1, (a.steps, 1 if k is None else k, 1)).astype(np.float32)
    # the engine time inside each env step is measured in the same call, so the env's own cost
    # (the rest of the step) is immune to load changes between separate calls
    raw_advance = {name: env.core.sim.advance for name, env, _ in setups}
    inside: dict[str, list[float]] = {name: [] for name, _, _ in setups}
    for name, env, _ in setups:

        def timed(state, n_steps, dt=None, _f=raw_advance[name], _acc=inside[name]):
            t0 = time.perf_counter()
            out = _f(state, n_steps, dt)
            _acc.append(time.perf_counter() - t0)
            return out

        env.core.sim.advance = timed
    t_env: dict[str, list[float]] = {name: [] for name, _, _ in setups}
    t_raw: dict[str, list[float]] = {name: [] for name, _, _ in setups}
    # rounds interleave every configuration, env and raw, so that the load of a shared machine
    # affects all of them alike (env first in even rounds, raw engine first in odd ones, so that
    # neither always meets a cold cache); the median per step discards the worst disturbances
    for s in range(a.steps):
        for name, env, k in setups:
            act = acts[name][s, 0] if k is None else acts[name][s]
            core = env.core
            g = core.g_of(core.action_to_tilt(acts[name][s, :, 0]))
            for which in ("env", "raw") if s % 2 == 0 else ("raw", "env"):
                t0 = time.perf_counter()
                if which == "env":
                    env.step(act)
                    t_env[name].append(time.perf_counter() - t0)
                else:
                    raw[name] = raw_advance[name](raw[name].replace(g=g), core.n_sub)
                    t_raw[name].append(time.perf_counter() - t0)
    rows = []
    single = float(np.median(t_env["single env"]))
    for name, _env, k in setups:
        kk = 1 if k is None else k
        te, tr = float(np.median(t_env[name])), float(np.median(t_raw[name]))
        own = float(np.median(np.asarray(t_env[name]) / np.asarray(inside[name]) - 1.0))
        rows.append((name, kk / te, kk / tr, te / tr - 1, own, te / kk / single))
    print()
    print(
        "| env | env steps/s (sub-hoppers) | raw engine steps/s | env / raw - 1 | "
        "env overhead inside the step | per-hopper cost vs single env |"
    )
    print("|---|---|---|---|---|---|")
    for name, es, rs, ov, own, ph in rows:
        print(
            f"| {name} | {es:.2f} | {rs:.2f} | {100 * ov:+.1f} % | {100 * own:.1f} % | {ph:.3f} |"
        )
    core = setups[0][1].core
    print(
        f"\none env step = {core.n_sub} engine steps ({core.step_time:g} time units, dt = "
        f"{params.dt:g}); medians over {a.steps} interleaved rounds"
    )


if __name__ == "__main__":
    main()
