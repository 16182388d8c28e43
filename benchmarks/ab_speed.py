"""Speed of two source trees of this project, compared burst by burst in one run.

    python benchmarks/ab_speed.py --a TREE_A --b TREE_B [--reps 30] step SOLVER K BACKEND STEPS
    python benchmarks/ab_speed.py --a TREE_A --b TREE_B [--reps 30] discharge SOLVER K BACKEND STEPS
    python benchmarks/ab_speed.py --a TREE_A --b TREE_B [--reps 30] env STEPS
    python benchmarks/ab_speed.py --a TREE_A --b TREE_B [--reps 30] envvec STEPS

TREE_A and TREE_B are checkouts of the repository (e.g. ``git worktree add /tmp/before
<commit>``). Each side runs in a worker process of its own that imports the library and the
environments from its tree (``PYTHONPATH``), builds the workload once, compiles it, then runs
it once per line it reads. The workers run alternately, A then B, then B then A, and so on, so
both see the same machine; the report is the median of the ratios of the paired bursts (time
of A / time of B: above 1, B is faster) with their quartiles. On a shared machine, where two
runs of the same code minutes apart can differ twice over, this is the comparison to read;
figures of separate runs (``step_cost.py``, ``bench_env.py``) are not.

Workloads (numba on one thread):

* ``step SOLVER K BACKEND STEPS``: ``advance`` by STEPS steps of K trials of the standard scene
  (w/d = 3, phi_c = 1e-4, g_s = 0.01) after 20 steps; ``N``, ``INTEG`` and ``DT`` (in t0) from
  the environment (default 190, rk4, 0.1);
* ``discharge SOLVER K BACKEND STEPS``: the same from a discharging state (1,500 steps of
  settling, then 600 with the exit open: some droplets are gone, the others are packed);
* ``env STEPS``: STEPS random steps of ``CohesiveHopper-v1`` (resets included);
* ``envvec STEPS``: STEPS random steps of its native vector env of 16.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def worker(args: list[str]) -> None:
    """Build the workload from the code on ``sys.path``, then time it once per stdin line."""
    kind = args[0]
    if kind in ("step", "discharge"):
        import numpy as np

        from cohesive_hopper import make_simulator, presets, trial_seed

        solver, k, backend, steps = args[1], int(args[2]), args[3], int(args[4])
        p = presets.paper(
            n=int(os.environ.get("N", "190")), w_over_d=3.0, phi_c=1e-4, g_s=0.01
        ).updated(
            {
                "solver": solver,
                "integrator": os.environ.get("INTEG", "rk4"),
                "numerics.dt": float(os.environ.get("DT", "0.1")),
            }
        )
        sim = make_simulator(p, backend)
        s0 = sim.advance(sim.init([trial_seed(1, i) for i in range(k)]), 20)
        if kind == "discharge":  # settled, then discharging: droplets gone, the rest packed
            s0 = sim.advance(s0, 1500)
            s0 = sim.advance(sim.open_exit(s0, np.ones(k, bool)), 600)

        def run() -> None:
            sim.advance(s0, steps)

    else:
        import cohesive_hopper_envs  # noqa: F401
        import gymnasium as gym

        kw = {"backend": "numba", "packing_cache": tempfile.mkdtemp(prefix="hopper-ab-")}
        vec = kind == "envvec"
        env_id = "cohesive_hopper_envs:CohesiveHopper-v1"
        env = (
            gym.make_vec(env_id, num_envs=16, vectorization_mode="vector_entry_point", **kw)
            if vec
            else gym.make(env_id, **kw)
        )
        env.reset(seed=0)
        env.action_space.seed(0)
        n = int(args[1])

        def run() -> None:
            for _ in range(n):
                out = env.step(env.action_space.sample())
                if not vec and (out[2] or out[3]):
                    env.reset()

    run()  # compile, first pair lists
    print("ready", flush=True)
    for _line in sys.stdin:
        t = time.perf_counter()
        run()
        print(time.perf_counter() - t, flush=True)


def start(tree: Path, args: list[str]) -> subprocess.Popen:
    """A worker importing the library and the environments of ``tree``."""
    link = Path(tempfile.mkdtemp(prefix="ab-envs-"))
    (link / "cohesive_hopper_envs").symlink_to(tree / "envs")
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=f"{tree}{os.pathsep}{link}")
    return subprocess.Popen(
        [sys.executable, __file__, "--worker", *args],
        cwd=tree,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def main() -> None:
    if sys.argv[1:2] == ["--worker"]:
        worker(sys.argv[2:])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=Path, required=True, help="source tree A (before)")
    ap.add_argument("--b", type=Path, required=True, help="source tree B (after)")
    ap.add_argument("--reps", type=int, default=30, help="paired bursts")
    ap.add_argument(
        "workload", nargs="+", help="step|discharge SOLVER K BACKEND STEPS | env N | envvec N"
    )
    a = ap.parse_args()
    for side in (a.a, a.b):
        if not (side / "cohesive_hopper").is_dir() or not (side / "envs").is_dir():
            ap.error(f"{side} is not a source tree of this project (no cohesive_hopper/, envs/)")
    procs = {"A": start(a.a.resolve(), a.workload), "B": start(a.b.resolve(), a.workload)}
    for side, p in procs.items():
        line = p.stdout.readline().strip()
        if line != "ready":
            sys.exit(f"worker {side} failed to start (its output: {line!r})")
    ratios, ta, tb = [], [], []
    for i in range(a.reps):
        t = {}
        for side in "AB" if i % 2 == 0 else "BA":
            procs[side].stdin.write("go\n")
            procs[side].stdin.flush()
            t[side] = float(procs[side].stdout.readline())
        ratios.append(t["A"] / t["B"])
        ta.append(t["A"])
        tb.append(t["B"])
    for p in procs.values():
        p.stdin.close()
        p.wait()
    q = statistics.quantiles(ratios, n=4)
    print(
        f"{' '.join(a.workload)}: speed B/A median {statistics.median(ratios):.3f} "
        f"(quartiles {q[0]:.3f} {q[2]:.3f}) over {a.reps} paired bursts; median burst "
        f"A {statistics.median(ta) * 1e3:.1f} ms, B {statistics.median(tb) * 1e3:.1f} ms"
    )


if __name__ == "__main__":
    main()
