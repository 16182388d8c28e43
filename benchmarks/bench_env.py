"""Environment throughput beside Gymnasium's LunarLanderContinuous (Box2D), in one run.

    python benchmarks/bench_env.py [--seconds 5] [--k 64] [--resets 1000] [--backend numba]

Measured in this one process, interleaved in rounds so a shared machine's load hits every
configuration alike:

* ``CohesiveHopper-v1`` single env (``gymnasium.make``) and the native vector env of ``--k``
  sub-hoppers (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``), random
  actions, autoreset included;
* ``LunarLanderContinuous-v3`` single and as a ``"sync"`` vector env of ``--k`` (the yardstick of
  a fast Box2D env), random actions;
* resets: ``--resets`` resets with fresh seeds, amortised, with the env's settled-packing pool
  first cold (made during those resets) and then warm (on disk).

Reported: steps per second (sub-env steps for vector envs), and each as a ratio to the
LunarLander figure of the same shape measured in the same rounds.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import cohesive_hopper_envs  # noqa: F401  (registers the ids)
import gymnasium as gym

ENV = "cohesive_hopper_envs:CohesiveHopper-v1"
LUNAR = "LunarLanderContinuous-v3"


def _runner(env, vector: bool, seed: int):
    env.reset(seed=seed)
    env.action_space.seed(seed)

    def step(n: int) -> int:
        for _ in range(n):
            out = env.step(env.action_space.sample())
            if not vector and (out[2] or out[3]):  # vector envs autoreset themselves
                env.reset()
        return n * (env.num_envs if vector else 1)

    return step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="timed seconds per setting")
    ap.add_argument("--k", type=int, default=64, help="sub-envs of the vector envs")
    ap.add_argument("--resets", type=int, default=1000, help="fresh seeds for the reset cost")
    ap.add_argument("--backend", default="numba")
    a = ap.parse_args()
    import numba

    cache = tempfile.mkdtemp(prefix="hopper-packings-")
    kw = {"backend": a.backend, "packing_cache": cache}
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numba {numba.__version__} ({numba.get_num_threads()} "
        f"threads), gymnasium {gym.__version__}; backend {a.backend}"
    )
    setups = {
        "hopper single": (gym.make(ENV, **kw), False),
        f"hopper vector {a.k}": (
            gym.make_vec(ENV, num_envs=a.k, vectorization_mode="vector_entry_point", **kw),
            True,
        ),
        "LunarLander single": (gym.make(LUNAR), False),
        f"LunarLander sync {a.k}": (
            gym.make_vec(LUNAR, num_envs=a.k, vectorization_mode="sync"),
            True,
        ),
    }
    steppers = {name: _runner(env, vec, 0) for name, (env, vec) in setups.items()}
    for f in steppers.values():  # warm up (compilation, first autoresets)
        f(3)
    done = dict.fromkeys(setups, 0)
    spent = dict.fromkeys(setups, 0.0)
    rounds = 0
    while min(spent.values()) < a.seconds:
        rounds += 1
        for name, f in steppers.items():
            n = 1 if "vector" in name or "sync" in name else 10
            t = time.perf_counter()
            done[name] += f(n)
            spent[name] += time.perf_counter() - t
    rate = {name: done[name] / spent[name] for name in setups}
    print(f"\n| env | steps/s | vs LunarLander of the same shape |  ({rounds} rounds)")
    print("|---|---|---|")
    for name in setups:
        peer = "LunarLander single" if "single" in name else f"LunarLander sync {a.k}"
        print(f"| {name} | {rate[name]:,.0f} | {rate[name] / rate[peer]:.2f} |")
    for env, _ in setups.values():
        env.close()

    # resets with fresh seeds: a cold packing pool (made during these resets, in a new folder
    # and a new pool object), the same pool warm on disk, and no pool (a fresh settle each)
    from cohesive_hopper_envs import core

    kw["packing_cache"] = tempfile.mkdtemp(prefix="hopper-packings-")
    for label in ("cold pool", "warm pool (on disk)", "no pool (fresh settle)"):
        core._pool.cache_clear()
        if label.startswith("no pool"):
            kw["packing_pool"] = None
            a.resets = min(a.resets, 50)
        env = gym.make(ENV, **kw)
        t = time.perf_counter()
        for s in range(a.resets):
            env.reset(seed=10_000 + s)
        dt = (time.perf_counter() - t) / a.resets
        print(f"reset, {label}: {1e3 * dt:.2f} ms per reset over {a.resets} fresh seeds")
        env.close()
    lunar = gym.make(LUNAR)
    t = time.perf_counter()
    for s in range(a.resets):
        lunar.reset(seed=10_000 + s)
    print(f"reset, LunarLander: {1e3 * (time.perf_counter() - t) / a.resets:.2f} ms")


if __name__ == "__main__":
    main()
