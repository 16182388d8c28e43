"""Anatomy of the late clogs in the tail of Fig. 2 (phi_c = 1e-4, w/d = 3, N = 190, ``fast``).

    python studies/reproduction/tail_anatomy.py --trials 100 --workers 2 --out tail.json \\
        --picture docs/reproduction/tail/late_clog.png

Runs the trial protocol at a tail point (``--g``, default 0.015 = 1.5 g0 of the paper's Eq. 1
fit at this phi_c) for the same trial seeds under several variants of the scene and keeps the
final state of every clogged trial. For each clog it records the droplets left, the clogging
arch (:func:`cohesive_hopper.analysis.arches.find_arch`: the lowest bonded wall-to-wall chain)
and its cohesive cluster, where the arch's end droplets sit (on the exit corners, on the
slanted walls higher up, or on the channel walls below the exit), and how many droplets below
the exit (in the channel, not yet removed) are bonded into that cluster.

The variants: the default scene; a channel (and removal depth) of 5 R and of 2 R instead of
10 R; no depletion attraction of any wall (corners included); the settle criterion 10 times
stricter and 10 times looser. Prints a table per variant (clog probability with its Wilson
interval, and the anatomy of its clogs), writes every clog's record to ``--out`` (JSON) and
draws one late clog of the default scene (``--picture``).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from cohesive_hopper import make_simulator, presets, trial_seed
from cohesive_hopper.analysis import paired_binary, wilson_interval
from cohesive_hopper.analysis.arches import bond_gap, clusters, find_arch
from cohesive_hopper.engine.protocol import check_runnable, result, update
from cohesive_hopper.engine.state import DONE
from cohesive_hopper.model import geometry
from cohesive_hopper.model.laws import segment_offset

VARIANTS = {
    "default": {},
    "channel 5 R": {"hopper.channel_length": 5.0},
    "channel 2 R": {"hopper.channel_length": 2.0},
    "no wall attraction": {"interactions.wall_attraction": False},
    "settle 10x stricter": {"protocol.settle_speed": 0.001},
    "settle 10x looser": {"protocol.settle_speed": 0.1},
}


def scene(g: float, variant: str):
    """The tail point's scene under ``variant``."""
    return presets.fast(w_over_d=3.0, phi_c=1e-4).updated({"g_s": g, **VARIANTS[variant]})


def anatomy(params, pos, radius, alive, exited) -> dict:
    """What holds one clog: droplets left, arch and cluster, arch ends, channel droplets."""
    sim = make_simulator(params, "numpy")
    gap = bond_gap(params)
    left = alive & ~exited
    rec: dict = {"left": int(left.sum()), "in_channel": int((alive & (pos[:, 1] < 0)).sum())}
    arch = find_arch(pos, radius, left, sim.walls, gap)
    if arch is None:
        rec.update(arch=0, cluster=0, ends=[], channel_in_cluster=0)
        return rec
    ends = []
    heights = []
    for q, side in ((arch.indices[0], geometry.LEFT), (arch.indices[-1], geometry.RIGHT)):
        # the end droplet's closest point on its wall: the exit corner (y = 0), the slanted
        # wall above it or the channel wall below it
        best = None
        for sg in np.flatnonzero(sim.walls.obj == side):
            a, b = sim.walls.a[sg], sim.walls.b[sg]
            sx, sy, d2 = segment_offset(pos[q, 0], pos[q, 1], a[0], a[1], b[0], b[1])
            if best is None or d2 < best[0]:
                best = (d2, pos[q, 1] - sy)
        yc = best[1]
        heights.append(float(yc))
        ends.append("corner" if abs(yc) < 1e-6 else ("slanted" if yc > 0 else "channel"))
    # bonded clusters of every droplet still in the system, channel included
    lab = clusters(pos[alive], radius[alive], gap)
    idx = np.flatnonzero(alive)
    own = lab[np.searchsorted(idx, arch.indices[0])]
    members = idx[lab == own]
    rec.update(
        arch=int(arch.size),
        cluster=int(len(members)),
        ends=ends,
        end_heights=heights,
        channel_in_cluster=int((pos[members, 1] < 0).sum()),
        arch_height=float(pos[arch.indices, 1].max()),
    )
    return rec


def run_chunk(job: tuple[float, str, list[int]]) -> list[dict]:
    """The protocol for the seeds of one job, one batch, keeping each clog's final state."""
    g, variant, seeds = job
    params = scene(g, variant)
    check_runnable(params)
    sim = make_simulator(params, "numba")
    st = sim.init(seeds)
    slot = np.arange(len(seeds))
    out: list[dict] = []
    while st.k:
        st = update(params, sim.advance(st, params.protocol.check_every))
        done = st.phase == DONE
        for t in np.flatnonzero(done):
            res = result(st, t)
            rec = {"variant": variant, "g_s": g, "seed": int(seeds[slot[t]]), "status": res.status}
            if res.clogged:
                rec.update(
                    anatomy(params, st.pos[t], st.radius[t], st.alive[t], st.exited[t]),
                    state={
                        "pos": st.pos[t].tolist(),
                        "radius": st.radius[t].tolist(),
                        "alive": st.alive[t].tolist(),
                        "exited": st.exited[t].tolist(),
                    },
                )
            out.append(rec)
        keep = np.flatnonzero(~done)
        st, slot = st.select(keep), slot[keep]
    return out


def _paired(recs: list[dict], base: list[dict]) -> str:
    """Outcome changes against the default scene on the same seeds, with the exact McNemar
    test (:func:`cohesive_hopper.analysis.paired_binary`)."""
    ref = {r["seed"]: r["status"] == "clogged" for r in base if r["status"] != "timeout"}
    now = {r["seed"]: r["status"] == "clogged" for r in recs if r["status"] != "timeout"}
    both = sorted(ref.keys() & now.keys())
    pb = paired_binary([ref[s] for s in both], [now[s] for s in both])
    return f"{pb.n10} / {pb.n01} | {pb.p_value:.2g}"


def _summary(name: str, recs: list[dict]) -> str:
    n = sum(r["status"] != "timeout" for r in recs)
    clogs = [r for r in recs if r["status"] == "clogged"]
    k = len(clogs)
    lo, hi = wilson_interval(np.array([k]), np.array([max(n, 1)]), z=1.96)
    if not clogs:
        return f"| {name} | {k}/{n} | [{lo[0]:.2f}, {hi[0]:.2f}] | | | | | | {{paired}} |"
    left = np.array([c["left"] for c in clogs])
    arch = np.array([c["arch"] for c in clogs])
    ends = [e for c in clogs for e in c["ends"]]
    corners = ends.count("corner") / max(len(ends), 1)
    heights = np.median([h for c in clogs for h in c["end_heights"]])
    chan = np.mean([c["channel_in_cluster"] > 0 for c in clogs])
    late = np.mean(left <= 40)
    return (
        f"| {name} | {k}/{n} = {k / n:.2f} | [{lo[0]:.2f}, {hi[0]:.2f}] | "
        f"{np.median(left):.0f} ({late:.2f}) | {np.median(arch):.0f} | {corners:.2f}, "
        f"{heights:.2f} R | "
        f"{chan:.2f} | {np.mean([c['in_channel'] for c in clogs]):.1f} | {{paired}} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--g", type=float, default=0.015, help="g_s of the tail point")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=10, help="trials per job")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--out", default=None, help="JSON of every trial's record")
    ap.add_argument("--picture", default=None, help="PNG of one late clog (default scene)")
    a = ap.parse_args()
    names = a.variants.split(",")
    seeds = [trial_seed(0, t) for t in range(a.trials)]
    jobs = [(a.g, v, seeds[s : s + a.batch]) for v in names for s in range(0, a.trials, a.batch)]
    with ProcessPoolExecutor(a.workers) as ex:
        recs = [r for chunk in ex.map(run_chunk, jobs) for r in chunk]
    print(f"# tail point phi_c = 1e-4, w/d = 3, g_s = {a.g}; {a.trials} trials per variant, "
          "the same seeds")  # fmt: skip
    print(
        "| variant | P_c | 95 % interval | droplets left, median (fraction <= 40) | arch size, "
        "median | arch ends on an exit corner (fraction), contact height of the ends "
        "(median) | clogs with channel droplets in the cluster | "
        "droplets in the channel, mean | clogs lost / gained vs default (same seeds) | "
        "McNemar p |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    base = [r for r in recs if r["variant"] == "default"]
    for v in names:
        mine = [r for r in recs if r["variant"] == v]
        paired = _paired(mine, base) if base and v != "default" else "| "
        print(_summary(v, mine).replace("{paired}", paired))
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(recs, fh)
    if a.picture:
        _picture(a, [r for r in recs if r["variant"] == "default" and r["status"] == "clogged"])


def _picture(a: argparse.Namespace, clogs: list[dict]) -> None:
    """Draw the latest default-scene clog (fewest droplets left), its arch in red."""
    import os

    from cohesive_hopper.analysis.arches import bond_gap, find_arch
    from cohesive_hopper.engine.state import State
    from cohesive_hopper.render import build_scene, rasterize

    if not clogs:
        return
    c = min(clogs, key=lambda r: r["left"])
    params = scene(a.g, "default")
    sim = make_simulator(params, "numpy")
    s = c["state"]
    pos, rad = np.array(s["pos"]), np.array(s["radius"])
    alive, exited = np.array(s["alive"]), np.array(s["exited"])
    st = sim.init([c["seed"]])
    st = State(**{**st.__dict__, "pos": pos[None], "vel": np.zeros_like(pos)[None],
                  "alive": alive[None], "exited": exited[None], "floor": np.zeros(1, bool),
                  "pairs": None})  # fmt: skip
    arch = find_arch(pos, rad, alive & ~exited, sim.walls, bond_gap(params))
    lines = [
        f"late clog at g_s = {a.g}: {c['left']} droplets left, arch of {c['arch']}",
        f"cluster {c['cluster']}, {c['channel_in_cluster']} of it below the exit",
    ]
    img = rasterize(
        build_scene(sim, st, 0, "cluster", lines, None if arch is None else arch.mask), 480, 480
    )
    os.makedirs(os.path.dirname(a.picture) or ".", exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(a.picture, img)


if __name__ == "__main__":
    main()
