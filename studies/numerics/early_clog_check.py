"""Do early-declared clogs ever flow again? Continue them to the paper's criterion.

    python studies/numerics/early_clog_check.py --trials 60 [--batch 10] [--scene reduced|full]

Runs ``fast`` (clog declared below 1e-6 g_s) on the reduced scene (N = 30, w/d = 2,
phi_c = 1e-4, g_s = 0.03) or the full standard scene (N = 190, w/d = 3, phi_c = 1e-4,
g_s = 0.01), then continues every clogged trial with the same numerics until the
paper's criterion (every droplet in the hopper slower than 1e-10 g_s) and counts the trials that
discharged another droplet meanwhile, and the simulated time the early declaration saved.
"""

from __future__ import annotations

import argparse

import numpy as np
from reduced_campaign import SCENES  # the comparison scenes, from the script beside this one

from cohesive_hopper import make_simulator, presets, trial_seed
from cohesive_hopper.engine.state import DISCHARGING, DONE


def run_to_done(sim, state, max_checks=20_000):
    """Advance until every trial of ``state`` is DONE."""
    every = sim.params.protocol.check_every
    for _ in range(max_checks):
        state = sim.advance(state, every)
        state = sim.update_protocol(state)
        if (state.phase == DONE).all():
            break
    return state


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--batch", type=int, default=10)
    ap.add_argument("--root", type=int, default=5150)
    ap.add_argument("--scene", choices=sorted(SCENES), default="reduced")
    a = ap.parse_args()
    p = presets.fast(**SCENES[a.scene])
    sim = make_simulator(p, "numba")
    strict = make_simulator(p.updated({"protocol.clog_speed": 1e-10}), "numba")
    n_clog = n_flowed = n_strict = 0
    saved = []
    for b in range(0, a.trials, a.batch):
        seeds = [trial_seed(a.root, i) for i in range(b, min(a.trials, b + a.batch))]
        st = run_to_done(sim, sim.init(seeds))
        idx = np.flatnonzero(st.status == "clogged")
        if idx.size == 0:
            continue
        c = st.select(idx)
        c = c.replace(phase=np.full(c.k, DISCHARGING, np.int8), status=np.full(c.k, "", "<U8"))
        before, t_before = c.n_exited.copy(), c.time.copy()
        c = run_to_done(strict, c)
        n_clog += idx.size
        n_flowed += int((c.n_exited > before).sum())
        n_strict += int((c.status == "clogged").sum())
        saved += list(c.time - t_before)
    print(
        f"{a.scene} scene, {a.trials} trials, {n_clog} declared clogged at 1e-6 g_s; continued "
        f"to 1e-10 g_s: {n_strict} reached it, {n_flowed} discharged another droplet; "
        f"simulated time saved per clog: mean {np.mean(saved):.0f}, max {np.max(saved):.0f}"
        " time units"
    )


if __name__ == "__main__":
    main()
