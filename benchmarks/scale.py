"""The compiled kernel from a 190-droplet hopper to a 20,000-droplet silo, and beside LAMMPS.

    python benchmarks/scale.py [--sizes 190 1000 5000 20000] [--steps 200] [--lammps]

For each N: a silo of the standard scene (w/d = 3, 45 degree walls, phi_c = 1e-4, g_s = 0.01)
filled on a hexagonal lattice of pitch 2.05 R (as the LAMMPS peer script fills its hopper; the
random placement of the protocol is O(N^2) and not what is measured here), exit closed, relaxed
for ``--relax`` time units (a settled pile, as the peer times), then ``--steps`` steps timed
(best of 3) on one thread, for:

* ``fast``: the campaign numerics (explicit Euler at 3.5 t0, 3 Jacobi sweeps);
* ``no-visc``: the model of the LAMMPS peer (no viscous coupling, no cohesion, linear wall
  springs, Euler at 0.2 t0): the like-for-like comparison.

Reported: ns per droplet-step and the ratio to N = 190 (goal: <= 1.5 at 20,000). With
``--lammps`` the peer script ``../shared/peers/lammps_hopper.py`` (LAMMPS from its PyPI wheel,
1 MPI rank, 190 disks, settled pile) runs in the same invocation and its figure is printed beside
``no-visc`` at N = 190.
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

PEER = Path(__file__).resolve().parents[2] / "shared" / "peers" / "lammps_hopper.py"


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


def settled(n: int, relax_time: float) -> State:
    """The lattice relaxed for ``relax_time`` (simulated) with the fast numerics: a settled
    pile, as the LAMMPS peer times one (its list then rebuilds rarely, as LAMMPS's does)."""
    p = scene(n, "fast")
    sim = make_simulator(p, "numba")
    return sim.advance(lattice_state(p), max(1, round(relax_time / p.dt)))


def per_droplet_step(st: State, numerics: str, steps: int) -> float:
    n = st.n
    p = scene(n, numerics)
    sim = make_simulator(p, "numba")
    st = sim.advance(st.replace(pairs=None, chatter=None), 20)  # its own list (and compile)
    best = math.inf
    for _ in range(3):
        t = time.perf_counter()
        sim.advance(st, steps)
        best = min(best, (time.perf_counter() - t) / steps / n)
    return best * 1e9


def lammps() -> str:
    out = subprocess.run(
        ["python3", str(PEER)], capture_output=True, text=True, timeout=3600, check=False
    ).stdout
    lines = [ln for ln in out.splitlines() if ln.startswith("lammps:")]
    return lines[-1] if lines else "lammps: no result (" + out.strip()[-200:] + ")"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[190, 1000, 5000, 20000])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--lammps", action="store_true", help="run the LAMMPS peer in this run")
    ap.add_argument(
        "--relax", type=float, default=4000.0, help="simulated relaxation before timing"
    )
    a = ap.parse_args()
    import numba

    numba.set_num_threads(1)
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numba {numba.__version__}, 1 thread; "
        f"{a.steps} steps, best of 3"
    )
    peer = lammps() if a.lammps else None
    print(f"{'N':>6} {'fast ns/droplet-step':>21} {'ratio':>6} {'no-visc ns':>11} {'ratio':>6}")
    ref: dict[str, float] = {}
    for n in a.sizes:
        row = [f"{n:6d}"]
        st = settled(n, a.relax)
        for num in ("fast", "no-visc"):
            c = per_droplet_step(st, num, a.steps)
            ref.setdefault(num, c)
            row.append(f"{c:21.1f}" if num == "fast" else f"{c:11.1f}")
            row.append(f"{c / ref[num]:6.2f}")
        print(" ".join(row))
        sys.stdout.flush()
    if peer:
        m = re.search(r"([\d.]+) ns/particle-step", peer)
        print(peer)
        if m and "no-visc" in ref:
            print(
                f"no-visc at N = {a.sizes[0]}: {ref['no-visc']:.1f} ns against LAMMPS "
                f"{float(m.group(1)):.1f} ns per particle-step "
                f"(LAMMPS / this = {float(m.group(1)) / ref['no-visc']:.2f})"
            )


if __name__ == "__main__":
    main()
