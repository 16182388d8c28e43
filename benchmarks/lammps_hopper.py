#!/usr/bin/env python3
"""Peer benchmark at any N: the project's settled hopper pile, simulated in LAMMPS.

    python3 benchmarks/lammps_hopper.py [--n 190] [--settle STEPS] [--steps STEPS]
        [--repeats 3] [--types auto|disk|class]

A copy of the peer script ``../shared/peers/lammps_hopper.py`` (same physics mapping, same
lattice start, same checks, same last line) with the number of disks N as a parameter and what
large N needs scaled with it. At N = 190 with the defaults it runs exactly the peer's job.

What it measures: wall time per step and per particle-step of LAMMPS (PyPI wheel, 1 MPI rank,
OMP_NUM_THREADS=1) on N disks lying settled in a closed hopper, best of ``--repeats`` timed runs
of ``--steps`` steps each, after a settling run of ``--settle`` steps. Beside the wall time it
prints the process's CPU time per particle-step (one line above the last), which a shared,
loaded machine inflates much less.

How it maps onto the project's scene (docs/model.md), as the peer:
  - N disks, radius 1 with 1 % Gaussian polydispersity (clipped at +-3 sigma, rescaled to a
    mean of 1), in a 2D V hopper: two 45-degree walls, opening w = 6 at the bottom, closed by a
    floor (the "temporary floor" phase), filled from the bottom on a hexagonal lattice of pitch
    2.05 R (the lattice start benchmarks/scale.py gives the project's engine too).
  - Durian repulsion |F| = f0 (1 - r/(Ri+Rj)), f0 = 10: pair_style harmonic/cut
    (F = 2k (rc - r)) with, for every pair of atom types, rc = Ri+Rj and k = f0 / (2 (Ri+Rj)).
    Exact for the radii simulated. Atom types (``--types``): ``disk``, one type per disk, as the
    peer (N (N + 1) / 2 pair_coeff lines: 18,145 at N = 190, 50 million at N = 10,000, which
    LAMMPS cannot hold); ``class``, the radii rounded to multiples of 0.001 R (at most 61 types,
    since the radii lie within +-3 %), one type per rounded radius, the force exact for the
    rounded radii (they differ from the drawn ones by at most 0.05 %). ``auto`` (default):
    ``disk`` up to N = 1,000, ``class`` above.
  - Walls: analytic planes (fix wall/region, harmonic, F = f0 (1 - s/R)) with
    R = 1, the mean radius (per-disk radii are not used at walls: a 1 % error).
  - Overdamped motion, drag c = 1 and no contact viscosity (the project's
    "no viscous coupling" model): fix brownian with rng none is exactly
    forward Euler x += dt F / c. dt = 0.02.
  - Gravity: a constant 0.01 per disk downward (fix addforce).

What is scaled with N (defaults; each can be set):
  - the box holds the lattice with the peer's margins (the peer's box, x in [-45, 45] and y in
    [-3, 60], up to N ~ 300; above, 30 R above the lattice's top row and 10 R beyond the V's
    half-width there);
  - the settling run: the peer's 200,000 steps (4,000 time units) up to N = 5,000, then
    2e7 / N time units (1,000 at N = 20,000; 200 at N = 100,000: 10,000 steps), so that
    N = 100,000 runs in minutes (a pile that high is then still sinking: see the checks);
  - the timed steps: the peer's 20,000 up to N = 190, then 3.8e6 / N (at least 200): the same
    number of particle-steps per timed run (200 steps at N >= 19,000).

It then checks the pile is static, as the peer: largest step, overlaps, every disk still inside
the hopper, and the largest displacement over the timed runs, here as a speed (displacement
over the timed runs' simulated time) against the peer's bound, 0.1 R over 3 x 20,000 steps of
0.02 (8.3e-5 R per time unit), so that fewer timed steps do not loosen it. The overlap check
uses a cell grid (the peer's double loop is O(N^2)). The last line of output is the summary, in
the peer's format; the exit status is 1 if the pile was not stable.

Plain python3: it creates peer-lammps-venv in the temp dir (pip install "lammps[mpi]",
which brings mpich) if needed and re-executes itself there with
LD_LIBRARY_PATH=<venv>/lib, without which libmpi.so.12 is not found.
"""

import argparse
import math
import os
import random
import subprocess
import sys
import time

VENV = os.path.join(__import__("tempfile").gettempdir(), "peer-lammps-venv")
PKG = "lammps[mpi]==2025.7.22.4.0"
F0, C, G, DT, W = 10.0, 1.0, 0.01, 0.02, 6.0
PEER_N, PEER_SETTLE, PEER_STEPS, REPEATS = 190, 200_000, 20_000, 3
#: the peer's displacement bound (0.1 R over 3 x 20,000 steps of 0.02) as a speed
STATIC_SPEED = 0.1 / (REPEATS * PEER_STEPS * DT)
CLASS_STEP = 0.001  # radius rounding of --types class [R]


def default_settle(n):
    """Settling steps: the peer's 4,000 time units up to N = 5,000, then 2e7 / N."""
    return round(min(PEER_SETTLE * DT, 2e7 / n) / DT)


def default_steps(n):
    """Timed steps per run: the peer's particle-steps per run (20,000 x 190), at least 200."""
    return PEER_STEPS if n <= PEER_N else max(200, round(PEER_STEPS * PEER_N / n))


def ensure_venv():
    """Create the venv if needed and re-exec this script inside it."""
    py = os.path.join(VENV, "bin", "python")
    lib = os.path.join(VENV, "lib")
    if os.environ.get("PEER_LAMMPS_CHILD") == "1":
        return
    env = dict(
        os.environ,
        OMP_NUM_THREADS="1",
        PEER_LAMMPS_CHILD="1",
        LD_LIBRARY_PATH=":".join(p for p in (lib, os.environ.get("LD_LIBRARY_PATH")) if p),
    )
    if not os.path.exists(py):
        subprocess.run([sys.executable, "-m", "venv", VENV], check=True, timeout=120)
    probe = "import lammps; lammps.lammps(cmdargs=['-screen','none','-log','none']).close()"
    if subprocess.run([py, "-c", probe], env=env, capture_output=True, timeout=60).returncode:
        subprocess.run(
            [py, "-m", "pip", "install", "-q", PKG], check=True, timeout=150, stdout=sys.stderr
        )
    os.execve(py, [py, os.path.abspath(__file__)] + sys.argv[1:], env)


def scene(n):
    """Radii and a loose hex lattice of start positions inside the V (the peer's, for n)."""
    rng = random.Random(1)
    r = [1 + 0.01 * max(-3.0, min(3.0, rng.gauss(0, 1))) for _ in range(n)]
    mean = sum(r) / n
    r = [x / mean for x in r]
    pos, a, y, row = [], 2.05, 1.05, 0
    while len(pos) < n:
        half = W / 2 + y - 1.05 * math.sqrt(2)  # keep 1.05 from both walls
        x = -half + (a / 2 if row % 2 else 0.0)
        while x <= half and len(pos) < n:
            pos.append((x, y))
            x += a
        y, row = y + a * math.sqrt(3) / 2, row + 1
    return r, pos


def atom_types(radii, kind):
    """(type of each disk 1.., radius of each type): one per disk, or per rounded radius."""
    if kind == "disk":
        return list(range(1, len(radii) + 1)), list(radii)
    keys = [round(x / CLASS_STEP) for x in radii]
    uniq = sorted(set(keys))
    index = {k: t + 1 for t, k in enumerate(uniq)}
    return [index[k] for k in keys], [k * CLASS_STEP for k in uniq]


def overlaps(x, rad, n):
    """(largest overlap 1 - r/(Ri+Rj), contacts) over all pairs, from a cell grid: O(N)."""
    cs = 2.0 * max(rad)
    cells = {}
    for i in range(n):
        cells.setdefault((math.floor(x[3 * i] / cs), math.floor(x[3 * i + 1] / cs)), []).append(i)
    over, contacts = 0.0, 0
    for (cx, cy), members in cells.items():
        near = [
            j for dx in (-1, 0, 1) for dy in (-1, 0, 1) for j in cells.get((cx + dx, cy + dy), ())
        ]
        for i in members:
            xi, yi = x[3 * i], x[3 * i + 1]
            for j in near:
                if j > i:
                    o = 1 - math.hypot(xi - x[3 * j], yi - x[3 * j + 1]) / (rad[i] + rad[j])
                    over, contacts = max(over, o), contacts + (o > 0)
    return over, contacts


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=PEER_N, help="disks (default: the peer's 190)")
    ap.add_argument("--settle", type=int, default=None, help="settling steps (default: scaled)")
    ap.add_argument("--steps", type=int, default=None, help="timed steps per run (default: scaled)")
    ap.add_argument("--repeats", type=int, default=REPEATS, help="timed runs (best is reported)")
    ap.add_argument("--types", choices=("auto", "disk", "class"), default="auto")
    a = ap.parse_args()
    n = a.n
    settle = default_settle(n) if a.settle is None else a.settle
    steps = default_steps(n) if a.steps is None else a.steps
    kind = a.types if a.types != "auto" else ("disk" if n <= 1000 else "class")

    from lammps import lammps

    R, pos = scene(n)
    types, type_r = atom_types(R, kind)
    R = [type_r[t - 1] for t in types]  # the radii simulated (unchanged with one type per disk)
    nt = len(type_r)
    ytop = max(y for _, y in pos)
    yhi = max(60.0, ytop + 30.0)
    xhi = max(45.0, W / 2 + ytop + 10.0)
    L = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    cmds = [
        "units lj",
        "dimension 2",
        "atom_style sphere",
        "boundary f f p",
        f"region box block {-xhi:g} {xhi:g} -3 {yhi:g} -0.5 0.5",
        f"create_box {nt} box",
    ]
    L.commands_list(cmds)
    flat = [c for x, y in pos for c in (x, y, 0.0)]
    L.create_atoms(n, list(range(1, n + 1)), types, flat)
    cmds = [f"set type {t + 1} diameter {2 * type_r[t]}" for t in range(nt)]
    cmds += ["pair_style harmonic/cut"]
    cmds += [
        f"pair_coeff {i + 1} {j + 1} {F0 / (2 * (type_r[i] + type_r[j]))} {type_r[i] + type_r[j]}"
        for i in range(nt)
        for j in range(i, nt)
    ]
    # interior of the hopper: right of the left wall, left of the right one, above the floor
    cmds += [
        f"region lw plane {-W / 2} 0 0 1 1 0",
        f"region rw plane {W / 2} 0 0 -1 1 0",
        "region fl plane 0 0 0 0 1 0",
        "region hopper intersect 3 lw rw fl",
        "neighbor 0.3 bin",
        "neigh_modify every 1 delay 0 check yes",
        "comm_modify vel yes",
        f"fix move all brownian 1.0 1 gamma_t {C} rng none",  # x += dt F / c, no noise
        f"fix grav all addforce 0.0 {-G} 0.0",
        f"fix walls all wall/region hopper harmonic {F0 / 2} 1.0 1.0",
        "fix flat all enforce2d",
        f"timestep {DT}",
        "thermo 0",
    ]
    L.commands_list(cmds)
    assert L.extract_setting("world_size") == 1
    assert L.get_natoms() == n

    print(
        f"LAMMPS {L.version()} ({PKG}), 1 MPI rank, "
        f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}"
    )
    print(
        f"scene: {n} disks, R = 1 +- 1 %, V hopper 45 deg, opening {W:g}, closed floor; "
        f"f0 = {F0:g}, c = {C:g}, g = {G:g}, forward Euler dt = {DT:g}; {nt} atom types "
        f"({kind}); box x +-{xhi:g}, y -3 .. {yhi:g}"
    )
    t = time.perf_counter()
    L.command(f"run {settle}")
    print(f"settle: {settle} steps ({settle * DT:g} time units) in {time.perf_counter() - t:.1f} s")

    x0 = list(L.gather_atoms("x", 1, 3))
    times, cpu = [], []
    for _ in range(a.repeats):
        t, c = time.perf_counter(), time.process_time()
        L.command(f"run {steps}")
        times.append((time.perf_counter() - t) / steps)
        cpu.append((time.process_time() - c) / steps)
    x = list(L.gather_atoms("x", 1, 3))
    f = list(L.gather_atoms("f", 1, 3))
    natoms = L.get_natoms()
    L.close()
    print(
        f"timed: {a.repeats} x {steps} steps: "
        + ", ".join(f"{s * 1e6:.2f}" for s in times)
        + " us/step"
    )

    # Sanity: is the pile static and whole?
    disp = max(math.hypot(x[3 * i] - x0[3 * i], x[3 * i + 1] - x0[3 * i + 1]) for i in range(n))
    rate = disp / (a.repeats * steps * DT)
    step = DT / C * max(math.hypot(f[3 * i], f[3 * i + 1]) for i in range(n))
    over, contacts = overlaps(x, R, n)
    inside = sum(1 for i in range(n) if x[3 * i + 1] > 0 and abs(x[3 * i]) < W / 2 + x[3 * i + 1])
    print(
        f"pile: max displacement over timed runs {disp:.2e} ({rate:.2e} per time unit, bound "
        f"{STATIC_SPEED:.2e}), max step {step:.2e}, max overlap {over:.4f} of Ri+Rj, "
        f"{contacts} contacts (z = {2 * contacts / n:.2f}), {inside}/{natoms} inside the hopper"
    )
    stable = natoms == n and inside == n and step < 1e-3 and rate < STATIC_SPEED and over < 0.2
    if not stable:
        print("WARNING: the pile is not static or a disk escaped; the timing may not compare")

    best, best_cpu = min(times), min(cpu)
    print(
        f"lammps-cpu: {n} disks, {best_cpu * 1e6:.1f} us/step, "
        f"{best_cpu / n * 1e9:.1f} ns/particle-step of process CPU time (best of {a.repeats})"
    )
    print(f"lammps: {n} disks, {best * 1e6:.1f} us/step, {best / n * 1e9:.1f} ns/particle-step")
    sys.stdout.flush()
    sys.exit(0 if stable else 1)


if __name__ == "__main__":
    ensure_venv()
    main()
