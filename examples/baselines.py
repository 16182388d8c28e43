"""Scripted baseline controllers of both tasks, evaluated on a batch of seeds at once.

Every controller runs the first episode of each sub-hopper of one native vector environment
(one batched engine call per step). Prints mean return +- standard error per controller.

Usage::

    python examples/baselines.py --task discharge --seeds 16
    python examples/baselines.py --task dose --seeds 16
"""

from __future__ import annotations

import argparse
import time

from cohesive_hopper_envs import CohesiveHopperVectorEnv, baselines

CONTROLLERS = {
    "discharge": {
        "max tilt": lambda n: baselines.constant(1.0),
        "constant 30 deg": lambda n: baselines.constant(baselines.tilt_action(30.0)),
        "clog breaker (30 deg, kick 90)": lambda n: baselines.clog_breaker(30.0),
        "random": None,
    },
    "dose": {
        "max tilt": lambda n: baselines.constant(1.0),
        "valve (lead 1)": lambda n: baselines.valve(n, lead=1),
        "valve (lead 3)": lambda n: baselines.valve(n, lead=3),
        "random": None,
    },
}


def run(task: str, seeds: int, backend: str | None, seed: int = 1000) -> dict[str, object]:
    """Evaluate every controller of ``task``; returns {name: Evaluation}."""
    import numpy as np

    envs = CohesiveHopperVectorEnv(
        num_envs=seeds, max_episode_steps=200, task=task, backend=backend
    )
    n = envs.core.params.droplets.n
    out = {}
    for name, make in CONTROLLERS[task].items():
        if make is None:
            rng = np.random.default_rng(seed)

            def ctrl(obs, rng=rng):
                return rng.uniform(-1, 1, (len(obs), 1)).astype(np.float32)
        else:
            ctrl = make(n)
        t0 = time.perf_counter()
        ev = baselines.evaluate(envs, ctrl, seed=seed)
        out[name] = ev
        print(
            f"{task:>9} | {name:<30} | {ev.summary()} | {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="discharge", choices=["discharge", "dose"])
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--backend", default=None)
    a = ap.parse_args()
    run(a.task, a.seeds, a.backend)


if __name__ == "__main__":
    main()
