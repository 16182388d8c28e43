"""Cost per simulated time: the pymunk backend against the NumPy reference, on the standard scene.

Standard scene: N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01 (``presets.paper``). Every engine
starts from the same positions: the droplets of the same seeds after ``--warm`` time units of
settling (pymunk batched at dt = 1 t0), so the timed steps see a pile with its contacts (the cost
of a step grows with the number of contacts and halo pairs).
Costs are reported per unit of simulated time (seconds of computing / time unit) and as ratios
to the reference at the paper's setting, all measured in one run so machine load cancels as far
as it can.

Engines:

* ``numpy paper``: the reference, RK4 at dt = 0.1 t0, lagged viscous solve (the paper's);
* ``numpy euler dt=1``: the reference at the setting the cross-check tests use;
* ``pymunk callback``: sensor halos with pre_solve callbacks (the ``"pymunk"`` backend);
* ``pymunk batched``: NumPy forces through ``pymunk.batch`` (``"pymunk-batched"``), one trial
  and a batch of ``--batch`` trials;
* ``pymunk hard disks``: weight and drag only, Chipmunk's default solver (10 iterations):
  "pymunk stepping the same scene".

Run: ``python benchmarks/bench_pymunk.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from cohesive_hopper import make_simulator, presets, trial_seed
from cohesive_hopper.engine.backends.pymunk import PymunkSimulator


def warm_piles(params, seeds, warm: float) -> np.ndarray:
    """Positions [k, n, 2] after ``warm`` time units of settling (pymunk batched, dt = 1 t0):
    the common starting configuration of every engine, a pile with its contacts formed."""
    sim = PymunkSimulator(params.updated({"numerics.dt": 1.0}), attraction="batched")
    st = sim.init(seeds)
    st = sim.advance(st, max(1, int(round(warm / sim.dt))))
    return st.pos


def cost_per_time(sim, seeds, start: np.ndarray, steps: int) -> float:
    """Seconds of computing per unit of simulated time per trial, from positions ``start``."""
    st = sim.init(seeds)
    if isinstance(sim, PymunkSimulator):
        st = sim.set_positions(st, start)
    else:
        st = st.replace(pos=start.copy(), pairs=None)
    st = sim.advance(st, 2)  # pair lists, arbiters
    t = time.perf_counter()
    st = sim.advance(st, steps)
    el = time.perf_counter() - t
    return el / (steps * sim.dt) / len(seeds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--warm", type=float, default=800.0, help="time units of settling first")
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default="", help="write the table as JSON here")
    args = ap.parse_args()
    scale = 0.2 if args.quick else 1.0
    std = presets.paper(w_over_d=3.0, phi_c=1e-4, g_s=0.01)
    one = [trial_seed(190, 0)]
    many = [trial_seed(190, i) for i in range(args.batch)]
    rows = []

    start = warm_piles(std, many, args.warm * scale)

    def add(name, sim, seeds, dt_t0, steps):
        c = cost_per_time(sim, seeds, start[: len(seeds)], max(2, int(steps * scale)))
        rows.append({"engine": name, "dt_t0": dt_t0, "trials": len(seeds), "s_per_time": c})
        print(
            f"{name:40s} dt={dt_t0:4.1f} t0  k={len(seeds):2d}  {c:.4g} s / time unit", flush=True
        )

    paper = std
    euler1 = std.updated({"numerics.dt": 1.0, "integrator": "euler"})
    p01 = std  # the paper's dt = 0.1 t0
    p1 = std.updated({"numerics.dt": 1.0})
    add("numpy paper (rk4, lagged)", make_simulator(paper, "numpy"), one, 0.1, 20)
    add("numpy euler lagged", make_simulator(euler1, "numpy"), one, 1.0, 60)
    add("numpy euler lagged (batch)", make_simulator(euler1, "numpy"), many, 1.0, 30)
    for dt_t0, p in ((0.1, p01), (1.0, p1)):
        add("pymunk callback", PymunkSimulator(p, attraction="callback"), one, dt_t0, 100)
        add("pymunk batched", PymunkSimulator(p, attraction="batched"), one, dt_t0, 200)
        add("pymunk batched (batch)", PymunkSimulator(p, attraction="batched"), many, dt_t0, 100)
        add(
            "pymunk hard disks (default solver)",
            PymunkSimulator(p, attraction="off", iterations=10),
            one,
            dt_t0,
            400,
        )
    ref = rows[0]["s_per_time"]
    print("\nratio to the reference at the paper's setting (cost per simulated time):")
    for r in rows:
        r["speedup_vs_paper_numpy"] = ref / r["s_per_time"]
        print(
            f"  {r['engine']:40s} dt={r['dt_t0']:4.1f} t0 k={r['trials']:2d}: "
            f"{r['speedup_vs_paper_numpy']:8.2f}x cheaper"
        )
    cb = {r["dt_t0"]: r["s_per_time"] for r in rows if r["engine"] == "pymunk callback"}
    bt = {r["dt_t0"]: r["s_per_time"] for r in rows if r["engine"] == "pymunk batched"}
    for dt_t0 in cb:
        print(f"callback / batched cost at dt = {dt_t0} t0: {cb[dt_t0] / bt[dt_t0]:.2f}")
    if args.json:
        meta = {
            "machine": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        }
        with open(args.json, "w") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
