"""The whole path of one trial at N = 10^4 and 10^5: numba backend, ``fast`` preset.

    python benchmarks/large_n.py [--sizes 10000 100000] [--seed 1] [--settle-cap 100000=2000]
        [--stretch 10000=20000 100000=500] [--frac 0.01] [--threads-at 100000]
        [--scan 1000 3000] [--json benchmarks/results/large_n.json]

Each size runs in a fresh interpreter (``--child``), so the first step pays what a user's first
step pays (loading numba's compiled kernels from its disk cache, or compiling them) and the peak
memory is that size's own. Imports are excluded. For each N, on one thread, with the protocol's
own calls (``init``, ``advance`` by ``check_every`` steps, ``protocol.update``), in order:

1. **Params -> first step**: ``presets.fast(n=N)`` and ``make_simulator``, ``init([seed])`` (the
   O(N) random placement), the first ``advance`` of one step; whether numba's kernels came from
   its cache (hits and misses of the dispatchers that step calls).
2. **Settling** to the protocol's criterion (every droplet above the exit slower than
   0.01 g_s), or to a simulated-time cap (``--settle-cap N=T``): then the wall time per
   simulated time unit is reported, and the settle time is projected from full settles at
   smaller N (``--scan``, the same seed, and every size settled here) by a power law in N.
3. **Open**: the protocol opens the exit (forced at the cap, the pile still settling).
4. **A stretch of discharge**: until ``--frac`` of the droplets are out, the trial ends (clog or
   empty), or a simulated-time cap (``--stretch N=T``); the droplets out, the flow rate and the
   wall time per simulated time unit; the full discharge is projected (see ``project``).
5. **Store**: the trial's :class:`TrialResult` (every exit time; status ``timeout`` if the
   stretch ended it) into a new :class:`ResultStore`, read back and compared; then a result
   with N exit times, what a trial that emptied the hopper would store.
6. **Render**: ``render.build_scene`` (speed and cluster colours) and ``render.rasterize`` of
   one 800 x 800 frame.
7. **Memory**: the State's arrays and the numba backend's pair lists (bytes per droplet), the
   peak of allocations during one ``advance`` from the protocol's start (tracemalloc, which
   sees numba's arrays too: the call's copies and the kernel's scratch buffers), and the
   process's peak RSS growth per droplet over init and the first two checks and over the whole
   run (which adds the render's and the store's imports and buffers). The pair list's
   capacity (it starts with room for 4 pairs per droplet and reruns a call with twice the room
   on overflow): the largest count per droplet, and every rerun.
   The same on a dense pile (``--dense-at``): the lattice-filled silo of
   ``benchmarks/scale.py`` relaxed for that script's time.
8. **Threads** (``--threads-at``): one trial advanced 100 steps with ``numba.set_num_threads``
   1 and 2, alternately, three times each, the best kept (the trials of a batch are what run in
   parallel: one trial runs on one thread either way), and a batch of two trials the same way;
   positions, velocities and exit records compared bit for bit between thread counts and with
   each trial run alone.

Numbers are printed as tables and written to ``--json``; the load average is recorded with each
stage (the machine may be shared).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def proc_status(key: str) -> int:
    """A size from /proc/self/status [bytes] (VmRSS, VmHWM)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return 0


def reset_peak_rss() -> bool:
    """Reset VmHWM to the current RSS (Linux clear_refs 5); False if not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def state_bytes(st) -> int:
    return sum(
        v.nbytes for f in dataclasses.fields(st) if isinstance(v := getattr(st, f.name), np.ndarray)
    )


def pairs_bytes(st) -> int:
    p = st.pairs
    return 0 if p is None else p.i.nbytes + p.j.nbytes + p.count.nbytes + p.ref_pos.nbytes


def cache_report(dispatchers) -> dict:
    hits = sum(sum(d.stats.cache_hits.values()) for d in dispatchers)
    misses = sum(sum(d.stats.cache_misses.values()) for d in dispatchers)
    return {"cache_hits": hits, "cache_misses": misses, "cached": misses == 0 and hits > 0}


def same(a, b) -> bool:
    """Positions, velocities, exit records and times of two states, bit for bit."""
    return all(
        np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True)
        for f in ("pos", "vel", "alive", "exited", "exit_time", "time", "steps")
    )


# ---------------------------------------------------------------------------------------------
# one size, in its own interpreter
# ---------------------------------------------------------------------------------------------


def child(a: argparse.Namespace) -> dict:
    import tracemalloc

    import numba

    from cohesive_hopper import make_simulator, presets
    from cohesive_hopper.campaigns.store import ResultStore, point_key
    from cohesive_hopper.engine import protocol
    from cohesive_hopper.engine.backends import numba_backend as nb
    from cohesive_hopper.engine.state import DISCHARGING, DONE, SETTLING
    from cohesive_hopper.render import build_scene, rasterize

    numba.set_num_threads(1)
    n, seed = a.child, a.seed
    out: dict = {"n": n, "seed": seed, "load_start": load()}

    # 1. Params -> first step
    t = time.perf_counter()
    p = presets.fast(n=n)
    sim = make_simulator(p, "numba")
    t_build = time.perf_counter() - t
    t = time.perf_counter()
    st = sim.init([seed])
    t_init = time.perf_counter() - t
    t = time.perf_counter()
    st = sim.advance(st, 1)
    t_first = time.perf_counter() - t
    used = [nb._advance_batch_serial, nb._motion, nb._fit_attempts]
    out["first"] = {
        "build_s": t_build,
        "init_s": t_init,
        "first_step_s": t_first,
        "total_s": t_build + t_init + t_first,
        **cache_report(used),
        "load": load(),
    }
    del st
    gc.collect()

    # 7. memory, from a fresh start of the same trial (the kernels now loaded): init and the
    # protocol's first two checks; the trial then goes on from there
    events: list[tuple] = []  # every pair list the simulator makes: (cap asked, cap made)
    new_pairs = sim._new_pairs

    def counted(state, cap=None):
        r = new_pairs(state, cap)
        events.append((cap, int(r.i.shape[1])))
        return r

    sim._new_pairs = counted
    every = p.protocol.check_every
    rss0 = proc_status("VmRSS")
    reset = reset_peak_rss()
    tracemalloc.start()
    st = sim.init([seed])
    traced_init = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    st = protocol.update(p, sim.advance(st, every))
    traced_now, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    st = protocol.update(p, sim.advance(st, every))
    out["memory"] = {
        "state_bytes_per_droplet": state_bytes(st) / n,
        "pairs_bytes_per_droplet": pairs_bytes(st) / n,
        "traced_after_init_per_droplet": traced_init / n,
        "traced_peak_advance_per_droplet": traced_peak / n,
        "traced_after_advance_per_droplet": traced_now / n,
        "rss_before_init_bytes": rss0,
        "peak_rss_reset": reset,
        "peak_rss_growth_start_per_droplet": (proc_status("VmHWM") - rss0) / n,
    }

    # 2. settling
    cap = a.settle_cap.get(n, math.inf)
    max_pairs = int(st.pairs.count[0])
    t0, c0 = time.perf_counter(), time.process_time()
    trace = []
    last = t0
    while st.phase[0] == SETTLING and st.time[0] < cap:
        st = protocol.update(p, sim.advance(st, every))
        max_pairs = max(max_pairs, int(st.pairs.count[0]))
        if time.perf_counter() - last > 20:
            last = time.perf_counter()
            v = float(protocol.max_speed_in_hopper(st)[0] / st.g[0])
            trace.append((round(float(st.time[0]), 1), round(last - t0, 1), v))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    settled = bool(st.phase[0] != SETTLING)
    t_set = float(st.settle_time[0] if settled else st.time[0])
    out["settle"] = {
        "settled": settled,
        "cap": None if math.isinf(cap) else cap,
        "sim_time": t_set,
        "steps": int(st.settle_steps[0] if settled else st.steps[0]),
        "wall_s": wall,
        "cpu_s": cpu,
        "wall_per_time_unit_s": wall / t_set,
        "cpu_per_time_unit_s": cpu / t_set,
        "vmax_over_g_end": float(protocol.max_speed_in_hopper(st)[0] / st.g[0]),
        "top_y_end": float(st.pos[0, st.alive[0], 1].max()),
        "trace": trace,
        "load": load(),
    }

    # 3. open
    t = time.perf_counter()
    if not settled:
        st = sim.open_exit(st, np.array([True]))
    t_open_call = time.perf_counter() - t
    t = time.perf_counter()
    st = protocol.update(p, sim.advance(st, every))
    out["open"] = {
        "forced": not settled,
        "open_call_s": t_open_call,
        "first_check_after_s": time.perf_counter() - t,
    }

    # 4. a stretch of discharge
    stretch = a.stretch.get(n, math.inf)
    target = math.ceil(a.frac * n)
    t_open = float(st.settle_time[0])
    t0, c0 = time.perf_counter(), time.process_time()
    while (
        st.phase[0] == DISCHARGING
        and int(st.n_exited[0]) < target
        and st.time[0] - t_open < stretch
    ):
        st = protocol.update(p, sim.advance(st, every))
        max_pairs = max(max_pairs, int(st.pairs.count[0]))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    dis_t = float(st.time[0] - t_open)
    n_out = int(st.n_exited[0])
    ended = "target" if n_out >= target else ("trial " + str(st.status[0]))
    if st.phase[0] != DONE and n_out < target:
        ended = "time cap"
    out["discharge"] = {
        "sim_time": dis_t,
        "steps": int(st.steps[0] - st.settle_steps[0]),
        "out": n_out,
        "target": target,
        "ended_by": ended,
        "status": str(st.status[0]),
        "wall_s": wall,
        "cpu_s": cpu,
        "wall_per_time_unit_s": wall / dis_t if dis_t > 0 else math.nan,
        "cpu_per_time_unit_s": cpu / dis_t if dis_t > 0 else math.nan,
        "flow_rate": n_out / dis_t if dis_t > 0 else math.nan,
        "load": load(),
    }
    out["pairs"] = {
        "capacity_per_droplet": st.pairs.i.shape[1] / n,
        "max_count": max_pairs,
        "max_per_droplet": max_pairs / n,
        "lists_made": len(events),
        "overflow_reruns": sum(1 for c, _ in events if c is not None),
        "capacities": sorted({c for _, c in events}),
        "list_bytes_per_droplet": pairs_bytes(st) / n,
    }

    # 5. store
    res = protocol.result(st, 0, out["settle"]["wall_s"] + wall)
    if not res.status:  # the stretch's cap ended it: what max_time there would have called it
        res = dataclasses.replace(res, status="timeout")
    full = dataclasses.replace(
        res,
        status="empty",
        avalanche=n,
        left=0,
        exit_times=np.sort(np.random.default_rng(0).random(n)) * max(dis_t, 1.0) * n / 100,
    )
    rows = {}
    with tempfile.TemporaryDirectory() as d:
        for name, r in (("trial", res), ("full", full)):
            path = os.path.join(d, name + ".sqlite")
            t = time.perf_counter()
            with ResultStore(path) as store:
                store.add(point_key(p), "numba", {"n": n}, p, [(0, r)])
            t_add = time.perf_counter() - t
            t = time.perf_counter()
            with ResultStore(path, readonly=True) as store:
                back = [s.result for s in store.trials()]
            t_read = time.perf_counter() - t
            rows[name] = {
                "exit_times": int(r.exit_times.size),
                "add_s": t_add,
                "read_s": t_read,
                "file_bytes": os.path.getsize(path),
                "round_trip_exact": len(back) == 1
                and np.array_equal(back[0].exit_times, r.exit_times)
                and back[0].avalanche == r.avalanche,
            }
    out["store"] = rows

    # 6. render
    frames = {}
    for color_by in ("speed", "cluster"):
        t = time.perf_counter()
        scene = build_scene(sim, st, color_by=color_by)
        t_scene = time.perf_counter() - t
        t = time.perf_counter()
        img = rasterize(scene, a.frame, a.frame)
        frames[color_by] = {
            "scene_s": t_scene,
            "raster_s": time.perf_counter() - t,
            "droplets": len(scene.radii),
            "shape": list(img.shape),
        }
    out["render"] = {"frame_px": a.frame, **frames, "load": load()}

    # 8. threads
    if n in a.threads_at:
        out["memory"]["peak_rss_growth_before_threads_per_droplet"] = (
            proc_status("VmHWM") - rss0
        ) / n
        out["threads"] = threads(sim, st, n, seed)

    # the pair list on a dense pile: the lattice-filled silo of benchmarks/scale.py, relaxed
    if n in a.dense_at:
        out["dense"] = dense_pile(n)

    # 7. peak memory of the whole run (settling, discharge, store, render, threads)
    out["memory"]["peak_rss_growth_run_per_droplet"] = (proc_status("VmHWM") - rss0) / n
    out["load_end"] = load()
    return out


def threads(sim, st, n: int, seed: int, steps: int = 100, rounds: int = 3) -> dict:
    """One trial and a batch of two, ``steps`` steps on 1 and on 2 threads, alternately
    ``rounds`` times (best of each kept: the machine may be shared), bit for bit."""
    import numba

    from cohesive_hopper.engine.packings import concat

    res = {"threads_available": numba.config.NUMBA_NUM_THREADS, "steps": steps, "rounds": rounds}

    def compare(batch) -> dict:
        best = {1: math.inf, 2: math.inf}
        runs = {}
        for _ in range(rounds):
            for k in (1, 2):
                numba.set_num_threads(k)
                t = time.perf_counter()
                runs[k] = sim.advance(batch, steps)
                best[k] = min(best[k], time.perf_counter() - t)
        numba.set_num_threads(1)
        return {
            "s_1_thread": best[1],
            "s_2_threads": best[2],
            "speed_up": best[1] / best[2],
            "bitwise_same": same(runs[1], runs[2]),
            "runs": runs,
        }

    one = st.replace(chatter=None)
    r = compare(one)
    r.pop("runs")
    res["one_trial"] = r
    other = sim.advance(sim.init([seed + 1]), 50)
    both = concat([one.replace(pairs=None), other.replace(pairs=None, chatter=None)])
    # the batch call compiles the parallel kernel if its cache is empty: warm it up first
    numba.set_num_threads(2)
    sim.advance(both, 1)
    r = compare(both)
    runs = r.pop("runs")
    alone = [sim.advance(both.select([i]), steps) for i in range(2)]
    r["bitwise_same_as_alone"] = all(same(runs[2].select([i]), alone[i]) for i in range(2))
    res["two_trials"] = r
    res["load"] = load()
    return res


def dense_pile(n: int) -> dict:
    """The pair list of the compiled backend on a dense pile: N droplets on the hexagonal
    lattice of benchmarks/scale.py (pitch 2.05 R), relaxed with the fast numerics for scale.py's
    time (4,000 time units, 2e7 / N above N = 5,000)."""
    sys.path.insert(0, str(HERE))
    import scale

    from cohesive_hopper import make_simulator

    p = scale.scene(n, "fast")
    sim = make_simulator(p, "numba")
    events: list[tuple] = []
    new_pairs = sim._new_pairs

    def counted(state, cap=None):
        r = new_pairs(state, cap)
        events.append((cap, int(r.i.shape[1])))
        return r

    sim._new_pairs = counted
    st = scale.lattice_state(p)
    relax = scale.relax_time(n)
    steps = max(1, round(relax / p.dt))
    most = 0
    t = time.perf_counter()
    for _ in range(0, steps, 50):
        st = sim.advance(st, 50)
        most = max(most, int(st.pairs.count[0]))
    y = st.pos[0, :, 1]
    return {
        "relax": relax,
        "steps": steps - steps % 50 + (50 if steps % 50 else 0),
        "wall_s": time.perf_counter() - t,
        "max_count": most,
        "max_per_droplet": most / n,
        "capacity_per_droplet": st.pairs.i.shape[1] / n,
        "overflow_reruns": sum(1 for c, _ in events if c is not None),
        "capacities": sorted({c for _, c in events}),
        "top_y": float(y.max()),
        "load": load(),
    }


def settle_scan(sizes: list[int], seed: int) -> list[dict]:
    """Full settles at small N (the protocol's criterion), one thread."""
    import numba

    from cohesive_hopper import make_simulator, presets
    from cohesive_hopper.engine import protocol
    from cohesive_hopper.engine.state import SETTLING

    numba.set_num_threads(1)
    out = []
    for n in sizes:
        p = presets.fast(n=n)
        sim = make_simulator(p, "numba")
        st = sim.init([seed])
        t = time.perf_counter()
        while st.phase[0] == SETTLING:
            st = protocol.update(p, sim.advance(st, p.protocol.check_every))
        wall = time.perf_counter() - t
        out.append(
            {
                "n": n,
                "settle_time": float(st.settle_time[0]),
                "wall_s": wall,
                "wall_per_time_unit_s": wall / float(st.settle_time[0]),
                "load": load(),
            }
        )
        print(f"scan: N = {n}: settled at t = {out[-1]['settle_time']:.0f} in {wall:.1f} s")
        sys.stdout.flush()
    return out


# ---------------------------------------------------------------------------------------------
# the driver
# ---------------------------------------------------------------------------------------------


def caps(items: list[str]) -> dict[int, float]:
    out = {}
    for it in items:
        n, t = it.split("=")
        out[int(n)] = float(t)
    return out


def project(results: list[dict], scan: list[dict]) -> dict:
    """Settle time against N by a power law through every full settle; the full discharge of
    a hopper that never clogs: N / q time units at the measured flow rate q, with the cost per
    time unit falling in proportion to the droplets left (N^2 / (2 q) droplet-time units)."""
    pts = [(s["n"], s["settle_time"]) for s in scan]
    pts += [(r["n"], r["settle"]["sim_time"]) for r in results if r["settle"]["settled"]]
    proj: dict = {"points": pts}
    if len({n for n, _ in pts}) >= 2:
        x = np.log([n for n, _ in pts])
        y = np.log([t for _, t in pts])
        alpha, c = np.polyfit(x, y, 1)
        proj["alpha"] = float(alpha)
        proj["settle_time"] = {
            r["n"]: float(math.exp(c) * r["n"] ** alpha) for r in results if r["n"]
        }
    for r in results:
        q = r["discharge"]["flow_rate"]
        cost = r["discharge"]["wall_per_time_unit_s"]
        if not (q > 0 and cost > 0):
            continue
        n = r["n"]
        full_t = n / q
        r["projection"] = {
            "full_discharge_time": full_t,
            "full_discharge_wall_s": 0.5 * full_t * cost,
        }
        if "settle_time" in proj:
            t_s = proj["settle_time"][n]
            r["projection"]["settle_time"] = t_s
            r["projection"]["settle_wall_s"] = t_s * r["settle"]["wall_per_time_unit_s"]
    return proj


def duration(sec: float) -> str:
    if sec < 120:
        return f"{sec:.0f} s"
    if sec < 7200:
        return f"{sec / 60:.0f} min"
    if sec < 3 * 86400:
        return f"{sec / 3600:.1f} h"
    return f"{sec / 86400:.1f} days"


def report(results: list[dict], proj: dict) -> None:
    print("\nParams -> first step (import excluded), one thread")
    print(f"{'N':>7} {'build s':>8} {'init s':>7} {'1st step s':>10} {'total s':>8}  kernels")
    for r in results:
        f = r["first"]
        c = "cached" if f["cached"] else f"compiled ({f['cache_misses']} misses)"
        print(
            f"{r['n']:7d} {f['build_s']:8.3f} {f['init_s']:7.2f} {f['first_step_s']:10.2f} "
            f"{f['total_s']:8.2f}  {c}  load {f['load']}"
        )
    print("\nSettling (fast preset: Euler at 3 t0 while settling)")
    for r in results:
        s = r["settle"]
        what = "settled" if s["settled"] else f"capped at t = {s['cap']:g}, not settled"
        line = (
            f"N = {r['n']}: {what}: {s['sim_time']:.0f} time units, {s['steps']} steps, "
            f"{s['wall_s']:.1f} s wall ({s['cpu_s']:.1f} s CPU), "
            f"{s['wall_per_time_unit_s'] * 1e3:.2f} ms per time unit "
            f"({s['wall_s'] / s['steps'] / r['n'] * 1e9:.0f} ns per droplet-step; CPU "
            f"{s['cpu_s'] / s['steps'] / r['n'] * 1e9:.0f}); "
            f"fastest droplet {s['vmax_over_g_end']:.3g} g_s; load {s['load']}"
        )
        pr = r.get("projection", {})
        if not s["settled"] and "settle_time" in pr:
            line += (
                f"\n  projected settle time {pr['settle_time']:.3g} time units, "
                f"{duration(pr['settle_wall_s'])} at this cost per time unit"
            )
        print(line)
    if "alpha" in proj:
        print(
            f"settle time ~ N^{proj['alpha']:.2f} through "
            + ", ".join(f"N = {n}: {t:.0f}" for n, t in proj["points"])
        )
    print("\nOpen and a stretch of discharge")
    for r in results:
        o, d = r["open"], r["discharge"]
        print(
            f"N = {r['n']}: open {'forced' if o['forced'] else 'by the protocol'} "
            f"({o['open_call_s'] * 1e3:.1f} ms, next check {o['first_check_after_s']:.2f} s); "
            f"{d['out']} out (target {d['target']}) in {d['sim_time']:.0f} time units, "
            f"ended by {d['ended_by']}; {d['wall_s']:.1f} s wall ({d['cpu_s']:.1f} s CPU), "
            f"{d['wall_per_time_unit_s'] * 1e3:.2f} ms per time unit; load {d['load']}"
        )
        pr = r.get("projection")
        if pr:
            print(
                f"  a full discharge without a clog: {pr['full_discharge_time']:.3g} time units "
                f"at {d['flow_rate']:.3g} droplets per time unit, about "
                f"{duration(pr['full_discharge_wall_s'])}"
            )
    print("\nStore (TrialResult with every exit time) and one rendered frame")
    for r in results:
        for name, s in r["store"].items():
            print(
                f"N = {r['n']} {name}: {s['exit_times']} exit times, add {s['add_s']:.3f} s, "
                f"read {s['read_s']:.3f} s, {s['file_bytes'] / 1e6:.2f} MB, "
                f"round trip exact: {s['round_trip_exact']}"
            )
        rd = r["render"]
        for cb in ("speed", "cluster"):
            print(
                f"N = {r['n']} frame {rd['frame_px']} px, colour by {cb}: scene "
                f"{rd[cb]['scene_s']:.3f} s, rasterize {rd[cb]['raster_s']:.2f} s "
                f"({rd[cb]['droplets']} droplets); load {rd['load']}"
            )
    print(
        "\nMemory per droplet [bytes] (allocations: tracemalloc, numba's included), the pair list"
    )
    for r in results:
        m, q = r["memory"], r["pairs"]
        before = m.get("peak_rss_growth_before_threads_per_droplet")
        print(
            f"N = {r['n']}: State {m['state_bytes_per_droplet']:.0f}, its pair lists "
            f"{m['pairs_bytes_per_droplet']:.0f}; allocations: after init "
            f"{m['traced_after_init_per_droplet']:.0f}, peak during one advance "
            f"{m['traced_peak_advance_per_droplet']:.0f}; peak RSS growth: init + 2 checks "
            f"{m['peak_rss_growth_start_per_droplet']:.0f}"
            + (f", to the end before the thread test {before:.0f}" if before else "")
            + f", whole run {m['peak_rss_growth_run_per_droplet']:.0f}"
        )
        print(
            f"  pairs: capacity {q['capacity_per_droplet']:.0f} per droplet, at most "
            f"{q['max_count']} ({q['max_per_droplet']:.2f} per droplet); {q['lists_made']} "
            f"lists made, {q['overflow_reruns']} overflow reruns, capacities {q['capacities']}"
        )
    for r in results:
        if "dense" in r:
            x = r["dense"]
            print(
                f"  dense pile at N = {r['n']} (lattice relaxed {x['relax']:g} time units, "
                f"{x['wall_s']:.0f} s): at most {x['max_count']} pairs "
                f"({x['max_per_droplet']:.2f} per droplet), capacity "
                f"{x['capacity_per_droplet']:.0f} per droplet, {x['overflow_reruns']} overflow "
                f"reruns; load {x['load']}"
            )
    for r in results:
        if "threads" not in r:
            continue
        t = r["threads"]
        print(
            f"\nThreads at N = {r['n']} ({t['steps']} steps, best of {t['rounds']} alternating "
            f"rounds; load {t['load']})"
        )
        for key in ("one_trial", "two_trials"):
            x = t[key]
            extra = (
                f", same as each trial alone: {x['bitwise_same_as_alone']}"
                if "bitwise_same_as_alone" in x
                else ""
            )
            print(
                f"  {key.replace('_', ' ')}: 1 thread {x['s_1_thread']:.2f} s, 2 threads "
                f"{x['s_2_threads']:.2f} s, speed-up {x['speed_up']:.2f}; bit for bit the "
                f"same: {x['bitwise_same']}{extra}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--settle-cap", nargs="*", default=["100000=2000"], help="N=T ...")
    ap.add_argument("--stretch", nargs="*", default=["10000=20000", "100000=500"], help="N=T ...")
    ap.add_argument(
        "--frac", type=float, default=0.01, help="stop the stretch at this fraction out"
    )
    ap.add_argument("--threads-at", type=int, nargs="*", default=[100_000])
    ap.add_argument("--scan", type=int, nargs="*", default=[1000, 3000])
    ap.add_argument("--dense-at", type=int, nargs="*", default=[100_000])
    ap.add_argument("--frame", type=int, default=800)
    ap.add_argument("--json", default=str(HERE / "results" / "large_n.json"))
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--scan-child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    a.settle_cap = caps(a.settle_cap)
    a.stretch = caps(a.stretch)
    if a.child is not None:
        print("RESULT " + json.dumps(child(a)))
        return
    if a.scan_child:
        print("RESULT " + json.dumps(settle_scan(a.scan, a.seed)))
        return
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next((ln.split(":", 1)[1].strip() for ln in cpu.splitlines() if "Model name" in ln), "")
    head = {
        "machine": f"{platform.machine()}, {model}, {os.cpu_count()} cores",
        "python": platform.python_version(),
        "argv": sys.argv[1:],
        "load_start": load(),
    }
    print(f"machine: {head['machine']}, Python {head['python']}; load {head['load_start']}")
    base = [sys.executable, str(Path(__file__).resolve()), "--seed", str(a.seed)]
    base += ["--frame", str(a.frame), "--frac", str(a.frac)]
    base += ["--settle-cap", *[f"{n}={t:g}" for n, t in a.settle_cap.items()]]
    base += ["--stretch", *[f"{n}={t:g}" for n, t in a.stretch.items()]]
    base += ["--threads-at", *[str(n) for n in a.threads_at]]
    base += ["--dense-at", *[str(n) for n in a.dense_at]]

    def run(extra: list[str]):
        proc = subprocess.run(base + extra, capture_output=True, text=True, check=False)
        for line in proc.stdout.splitlines():
            if line.startswith("RESULT "):
                return json.loads(line[7:])
            print(line)
        raise SystemExit(f"child {extra} failed:\n{proc.stderr[-3000:]}")

    scan = run(["--scan-child", "--scan", *map(str, a.scan)]) if a.scan else []
    results = []
    for n in a.sizes:
        print(f"N = {n} ...")
        sys.stdout.flush()
        results.append(run(["--child", str(n)]))
    proj = project(results, scan)
    report(results, proj)
    head["load_end"] = load()
    print(f"\nload at the end {head['load_end']}")
    if a.json:
        Path(a.json).write_text(
            json.dumps({**head, "scan": scan, "projection": proj, "sizes": results}, indent=1)
        )


if __name__ == "__main__":
    main()
