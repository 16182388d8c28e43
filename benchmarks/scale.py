"""The compiled kernel from a 190-droplet hopper to a 100,000-droplet silo, beside LAMMPS.

    python benchmarks/scale.py [--sizes 190 1000 5000 20000 100000] [--steps S]
        [--relax T] [--lammps] [--lammps-sizes N ...]

For each N: a silo of the standard scene (w/d = 3, 45 degree walls, phi_c = 1e-4, g_s = 0.01)
filled on a hexagonal lattice of pitch 2.05 R (the start the LAMMPS peer script gives its
hopper; the protocol's random placement, O(N) as well since it was rewritten, starts looser
and would need a much longer relaxation), exit closed, relaxed for a simulated time (a pile
lying still, as the peer times one), then timed on one thread, the best of 5 runs of
``--steps`` steps on both engines (default: as many particle-steps per run as the LAMMPS script
times, 20,000 steps at N = 190, 3.8e6 / N steps above, at least 200; the former default was 200
steps at every N, best of 3), for:

* ``fast``: the campaign numerics (explicit Euler at 3.5 t0, 3 Jacobi sweeps);
* ``no-visc``: the model of the LAMMPS peer (no viscous coupling, no cohesion, linear wall
  springs, Euler at 0.2 t0): the like-for-like comparison.

The relaxation is the peer's 4,000 time units up to N = 5,000 and 2e7 / N above (1,000 at
20,000, 200 at 100,000), the rule of ``benchmarks/lammps_hopper.py``, so that N = 100,000 runs in
minutes; ``--relax`` sets one time for every N. A pile of 20,000 or 100,000 droplets has not
come to rest by then (it is still sinking slowly); both engines time the same stage of it.

Reported: ns per droplet-step of process CPU time (and, in brackets, of wall time: on a shared
machine the CPU time is inflated much less by the other jobs) and the ratio of CPU time to the
first size (goal: <= 1.5 at 20,000). With
``--lammps``, ``benchmarks/lammps_hopper.py`` (a copy of the peer
``../shared/peers/lammps_hopper.py`` with N as a parameter: LAMMPS from its PyPI wheel in its
own venv, 1 MPI rank, the same lattice and relaxation) runs at each size (or at
``--lammps-sizes``) right after this engine's figures for that size, in the same invocation,
and its ns per particle-step (CPU and wall time, measured the same way) is printed beside
``no-visc`` with the ratio LAMMPS / no-visc. The load average is printed with every row.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cohesive_hopper import State, make_simulator, presets
from cohesive_hopper.engine.state import at_rest
from cohesive_hopper.model.geometry import draw_radii

PEER = Path(__file__).resolve().parent / "lammps_hopper.py"
PEER_DT = 0.02  # the peer's time step
REPEATS = 5  # timed runs per figure, the best is kept (both engines)


def relax_time(n: int) -> float:
    """Simulated relaxation before timing: 4,000 time units up to N = 5,000, then 2e7 / N (as
    ``lammps_hopper.default_settle``)."""
    return min(4000.0, 2e7 / n)


def lattice_state(params, seed: int = 1) -> State:
    """N droplets on a hexagonal lattice (pitch 2.05 R) inside the closed hopper."""
    n = params.droplets.n
    rad = draw_radii(params, np.random.default_rng(seed))
    w = params.opening
    a, y, row, pos = 2.05, 1.05, 0, []
    while len(pos) < n:
        half = w / 2 + y - 1.05 * math.sqrt(2)  # 45 degree walls: keep 1.05 from both
        x = -half + (a / 2 if row % 2 else 0.0)
        while x <= half and len(pos) < n:
            pos.append((x, y))
            x += a
        y, row = y + a * math.sqrt(3) / 2, row + 1
    return at_rest(np.array(pos)[None], rad[None], params.gravity.g_s, [seed])


def scene(n: int, numerics: str):
    fill_h = 1.05 + 2.05 * math.sqrt(3) / 2 * (math.sqrt(2 * n) + 4)  # room for the lattice
    base = presets.fast(n=n, w_over_d=3.0, phi_c=1e-4, g_s=0.01)
    base = base.updated(height=max(fill_h * 1.2, 20.0), settle_dt=None)
    if numerics == "fast":
        return base
    return base.updated({"phi_c": 0.0, "solver": "none", "wall_law": "linear", "numerics.dt": 0.2})


def settled(n: int, relax: float) -> State:
    """The lattice relaxed for ``relax`` (simulated time) with the fast numerics: a pile lying
    still or, at large N, sinking slowly, as the LAMMPS peer times one (its list then rebuilds
    rarely, as LAMMPS's does)."""
    p = scene(n, "fast")
    sim = make_simulator(p, "numba")
    return sim.advance(lattice_state(p), max(1, round(relax / p.dt)))


def timed_steps(n: int) -> int:
    """Steps per timed run: the LAMMPS script's particle-steps per run (20,000 x 190), at least
    200 (``lammps_hopper.default_steps``), so both engines time runs of similar length."""
    return 20_000 if n <= 190 else max(200, round(20_000 * 190 / n))


def per_droplet_step(st: State, numerics: str, steps: int) -> tuple[float, float]:
    """(wall, process CPU time) per droplet-step [ns], each the best of REPEATS runs."""
    n = st.n
    p = scene(n, numerics)
    sim = make_simulator(p, "numba")
    st = sim.advance(st.replace(pairs=None, chatter=None), 20)  # its own list (and compile)
    best, best_cpu = math.inf, math.inf
    for _ in range(REPEATS):
        t, c = time.perf_counter(), time.process_time()
        sim.advance(st, steps)
        best = min(best, (time.perf_counter() - t) / steps / n)
        best_cpu = min(best_cpu, (time.process_time() - c) / steps / n)
    return best * 1e9, best_cpu * 1e9


def lammps(n: int, relax: float) -> str:
    """What benchmarks/lammps_hopper.py prints at N = n after ``relax`` time units: its settle,
    timed and pile lines, its CPU-time line and its last line (and its static-pile warning)."""
    settle = max(1, round(relax / PEER_DT))
    out = subprocess.run(
        ["python3", str(PEER), "--n", str(n), "--settle", str(settle), "--repeats", str(REPEATS)],
        capture_output=True,
        text=True,
        timeout=3600,
        check=False,
    ).stdout
    lines = [ln for ln in out.splitlines() if ln.startswith("lammps:")]
    if not lines:
        return "lammps: no result (" + out.strip()[-200:] + ")"
    keep = [ln for ln in out.splitlines() if ln.startswith(("settle:", "timed:", "pile:"))]
    keep += [ln for ln in out.splitlines() if ln.startswith("lammps-cpu:")]
    warn = " (WARNING: pile not static by the peer's checks)" if "WARNING" in out else ""
    return "\n".join(keep + [lines[-1] + warn])


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[190, 1000, 5000, 20000, 100000])
    ap.add_argument(
        "--steps",
        type=int,
        default=None,
        help="timed steps per run (default: 20,000 up to N = 190, 3.8e6 / N, at least 200)",
    )
    ap.add_argument(
        "--lammps", action="store_true", help="run benchmarks/lammps_hopper.py at each size"
    )
    ap.add_argument("--lammps-sizes", type=int, nargs="+", default=None, help="only at these sizes")
    ap.add_argument(
        "--relax",
        type=float,
        default=None,
        help="simulated relaxation before timing (default: 4000, 2e7 / N above N = 5000)",
    )
    a = ap.parse_args()
    import numba

    numba.set_num_threads(1)
    with_lammps = set(a.sizes if a.lammps_sizes is None else a.lammps_sizes) if a.lammps else set()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numba {numba.__version__}, 1 thread; {load()}"
    )
    print(
        f"ns per droplet-step, best of {REPEATS}: process CPU time (wall time in brackets); "
        "ratio: CPU time against the first size; LAMMPS / no-visc of CPU (and wall) time"
    )
    print(
        f"{'N':>6} {'relax':>5} {'steps':>6} {'fast':>15} {'ratio':>5} {'no-visc':>14} "
        f"{'ratio':>5} {'LAMMPS':>15} {'LAMMPS/no-visc':>15}  load (1, 5, 15 min)"
    )
    ref: dict[str, float] = {}
    notes = []
    for n in a.sizes:
        relax = relax_time(n) if a.relax is None else a.relax
        steps = timed_steps(n) if a.steps is None else a.steps
        row = [f"{n:6d}", f"{relax:5.0f}", f"{steps:6d}"]
        st = settled(n, relax)
        cost = {}
        for num in ("fast", "no-visc"):
            wall, cpu = cost[num] = per_droplet_step(st, num, steps)
            ref.setdefault(num, cpu)
            row.append(
                f"{f'{cpu:.1f} ({wall:.1f})':>15}"
                if num == "fast"
                else f"{f'{cpu:.1f} ({wall:.1f})':>14}"
            )
            row.append(f"{cpu / ref[num]:5.2f}")
        del st
        if n in with_lammps:
            peer = lammps(n, relax)
            notes.append(peer)
            m = re.search(r"lammps:.* ([\d.]+) ns/particle-step", peer)
            mc = re.search(r"lammps-cpu:.* ([\d.]+) ns/particle-step", peer)
            if m and mc:
                lam, lam_cpu = float(m.group(1)), float(mc.group(1))
                nv_wall, nv_cpu = cost["no-visc"]
                row += [
                    f"{f'{lam_cpu:.1f} ({lam:.1f})':>15}",
                    f"{f'{lam_cpu / nv_cpu:.2f} ({lam / nv_wall:.2f})':>15}",
                ]
            else:
                row += [f"{'-':>15}", f"{'-':>15}"]
        else:
            row += [f"{'':>15}", f"{'':>15}"]
        print(" ".join(row) + "  " + load())
        sys.stdout.flush()
    for line in notes:
        print(line)


if __name__ == "__main__":
    main()
