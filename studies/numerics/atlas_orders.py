"""Orders of the integrators by refinement: a smooth test, and the real scene with its events.

    python studies/numerics/atlas_orders.py [--out benchmarks/results]

Smooth test: seven equal droplets (a hexagon round a centre, centre distances 1.9 R, so every
neighbour pair overlaps) far from the walls of a w/d = 3 hopper, relaxing under contact
repulsion, depletion and gravity (g_s = 0.03) for T = 1 time unit (10 t0). Along the reference
every neighbour pair stays in contact and the other pairs stay beyond the viscous switch
1.1 (R_i + R_j) and the depletion range R_i + R_j + 2a, and no droplet comes near a wall: the
right-hand side is smooth (this is checked, not assumed). Every integrator with the exact solve
(cg_tol 1e-14) should then show its order (euler 1, heun 2, rk4 4, bs32 3); the lagged and jacobi
solves carry last evaluation's velocity, whose error is O(dt), so they are first order whatever
the integrator.

Real scene: the mid-discharge N = 30 state of ``studies/numerics/work_precision.py`` (reduced scene,
3 droplets out), horizon 5 time units (50 t0), the same refinement; along the reference every
crossing of a kink or switch is counted: pair contact d = R_i + R_j (the Durian force has a kink
there), the viscous switch d = 1.1 (R_i + R_j) (the velocity field jumps), the end of the depletion
range R_i + R_j + 2a (a kink), and the same three for the walls (s = R_i, 1.1 R_i, R_i + 2a). The
same refinement over a horizon shorter than the first event shows what the events cost.

Errors are max |x - x_ref| over the droplets (units of R), the reference RK4 + exact (cg_tol
1e-14) at a 10x smaller step than the smallest of the ladder. Orders are least-squares slopes
(``cohesive_hopper.analysis.observed_order``) over the errors above the reference's round-off
floor (1e-11 R in the smooth test, whose droplets sit at |x| ~ 25 R; 1e-13 R in the real
scene). Writes ``atlas_orders.{txt,png}``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from work_precision import SCENE, _start_state  # noqa: E402

from cohesive_hopper import NumericalInstabilityError, make_simulator, presets  # noqa: E402
from cohesive_hopper.analysis import observed_order  # noqa: E402
from cohesive_hopper.engine import integrators  # noqa: E402
from cohesive_hopper.model import tableaux  # noqa: E402
from cohesive_hopper.model.geometry import closest_points, hopper_walls  # noqa: E402

METHODS = ("euler", "heun", "rk4")
SOLVERS = ("exact", "lagged", "jacobi")
SMOOTH_DTS = (0.4, 0.2, 0.1, 0.05, 0.025)  # [t0]
REAL_DTS = (1.0, 0.5, 0.2, 0.1, 0.05)  # [t0]
#: [R] errors below these are left out of the order fits: the round-off of the reference, about
#: sqrt(steps) eps |x| (4000 steps at |x| ~ 25 R in the smooth test, 1000 at |x| ~ 5 R in the real
#: scene), with the CG solve at 1e-14
FLOOR = {"smooth": 1e-11, "real": 1e-13}


def smooth_case():
    """The seven-droplet cluster (see module doc): params and state on the compiled backend."""
    p = presets.paper(n=7, w_over_d=3.0, phi_c=1e-4, g_s=0.03).updated(
        {"solver": "exact", "cg_tol": 1e-14, "polydispersity": 0.0}
    )
    sim = make_simulator(p, "numba")
    s = sim.init([1])
    ang = np.arange(6) * np.pi / 3
    pos = np.concatenate([[[0.0, 25.0]], np.c_[1.9 * np.cos(ang), 25.0 + 1.9 * np.sin(ang)]])
    return p, s.replace(pos=pos[None], vel=np.zeros_like(s.vel), pairs=None)


def _trajectory(p, s0, dt: float, T: float, every: int = 1):
    """Positions [m, n, 2] every ``every`` steps of the engine at dt [t0] over T."""
    sim = make_simulator(p.updated({"numerics.dt": dt}), "numba")
    n = round(T / sim.dt)
    snaps = [s0.pos[0]]
    s = s0
    for _ in range(n // every):
        s = sim.advance(s, every)
        snaps.append(s.pos[0])
    return np.array(snaps), s


def events(p, s0, snaps: np.ndarray, alive: np.ndarray) -> dict[str, list[int]]:
    """Snapshot indices at which a pair or a droplet-wall distance crosses a kink or switch."""
    r = s0.radius[0]
    a = p.interactions.a
    vr = p.interactions.visc_range
    live = np.flatnonzero(alive)
    i, j = np.triu_indices(live.size, 1)
    i, j = live[i], live[j]
    rs = r[i] + r[j]
    d = np.linalg.norm(snaps[:, i] - snaps[:, j], axis=-1)  # [m, pairs]
    walls = hopper_walls(p)
    _, sd = closest_points(snaps[:, live], walls, floor=False)  # [m, live, 2]
    rl = r[live][None, :, None]
    tests = {
        "pair contact": d - rs,
        "pair viscous switch": d - vr * rs,
        "pair depletion range": d - (rs + 2 * a),
        "wall contact": sd - rl,
        "wall viscous switch": sd - vr * rl,
        "wall depletion range": sd - (rl + 2 * a),
    }
    out = {}
    for k, v in tests.items():
        sg = np.sign(v).reshape(v.shape[0], -1)
        ch = np.any(sg[1:] != sg[:-1], axis=1)
        out[k] = list(np.flatnonzero(ch) + 1)
    return out


def _bs32_fixed(p, s0, h: float, T: float) -> np.ndarray:
    """bs32's tableau at fixed steps h [time] (the engine's bs32 adapts its step) with the
    NumPy simulator's exact velocity field."""
    sim = make_simulator(p, "numpy")
    tab = tableaux.get("bs32")
    x, v = s0.pos, s0.vel
    pairs = sim._pairs(s0)
    hv = np.full(1, h)

    def field(xx, vg):
        return sim.velocity(xx, vg, s0, pairs)

    for _ in range(round(T / h)):
        x, v = integrators.rk_step(x, v, hv, field, tab)
    return x[0]


def refine(p, s0, dts, T: float, ref_pos: np.ndarray, alive: np.ndarray, bs32: bool):
    """Errors [R] of every method x solver at each dt [t0] against ``ref_pos``."""
    rows = []
    for integ in METHODS:
        for solver in SOLVERS:
            for dt in dts:
                q = p.updated(
                    {"integrator": integ, "solver": solver, "numerics.dt": dt, "sweeps": 3}
                )
                sim = make_simulator(q, "numba")
                try:
                    x = sim.advance(s0, round(T / sim.dt)).pos[0]
                    err = float(np.max(np.abs(x[alive] - ref_pos[alive])))
                except NumericalInstabilityError:
                    err = float("nan")
                rows.append((integ, solver, dt, err))
    if bs32:
        q = p.updated({"solver": "exact"})
        for dt in dts:
            x = _bs32_fixed(q, s0, dt * q.t0, T)
            rows.append(("bs32", "exact", dt, float(np.max(np.abs(x[alive] - ref_pos[alive])))))
    return rows


def _orders(rows, floor: float):
    out = {}
    for key in sorted({(r[0], r[1]) for r in rows}):
        # errors near the round-off floor of the reference (a few 1e-12 R) carry no order
        sel = [
            (r[2], r[3]) for r in rows if (r[0], r[1]) == key and np.isfinite(r[3]) and r[3] > floor
        ]
        if len(sel) >= 2:
            h, e = np.array(sel).T
            f = observed_order(h, e)
            out[key] = f
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    charts = []

    # smooth
    p, s0 = smooth_case()
    T = 1.0
    ref_p = p.updated({"integrator": "rk4", "numerics.dt": min(SMOOTH_DTS) / 10})
    snaps, ref = _trajectory(ref_p, s0, ref_p.numerics.dt, T)
    alive = np.ones(p.droplets.n, bool)
    ev = events(p, s0, snaps, alive)
    r = s0.radius[0]
    i, j = np.triu_indices(7, 1)
    dd = np.linalg.norm(snaps[:, i] - snaps[:, j], axis=-1) / (r[i] + r[j])
    touching = dd[0] < 1
    lines.append(
        f"smooth test: 7 droplets, T = {T} (10 t0), reference rk4 + exact at "
        f"{ref_p.numerics.dt} t0; along it the {touching.sum()} touching pairs keep "
        f"d/(R_i+R_j) in [{dd[:, touching].min():.4f}, {dd[:, touching].max():.4f}], the other "
        f"{(~touching).sum()} in [{dd[:, ~touching].min():.3f}, {dd[:, ~touching].max():.3f}] "
        f"(switch at 1.1, depletion ends at 1.046); events: "
        + ", ".join(f"{k} {len(v)}" for k, v in ev.items())
    )
    rows = refine(p, s0, SMOOTH_DTS, T, ref.pos[0], alive, bs32=True)
    charts.append(("(a) smooth: fixed contacts, no switch crossed", rows, FLOOR["smooth"]))
    lines += _table(rows, FLOOR["smooth"])

    # real scene, full horizon and the event-free start
    s0 = _start_state()
    p = presets.paper(**SCENE).updated({"cg_tol": 1e-14})
    ref_dt = min(REAL_DTS) / 10
    ref_p = p.updated({"integrator": "rk4", "solver": "exact", "numerics.dt": ref_dt})
    T = 5.0
    snaps, ref = _trajectory(ref_p, s0, ref_dt, T)
    alive = ref.alive[0] & s0.alive[0]
    ev = events(p, s0, snaps, alive)
    first = min((v[0] for v in ev.values() if v), default=len(snaps) - 1)
    t_first = first * ref_p.dt
    lines.append("")
    lines.append(
        f"real scene: N = 30 mid-discharge, T = {T} (50 t0), reference rk4 + exact at {ref_dt} t0; "
        "events over the horizon: "
        + ", ".join(f"{k} {len(v)}" for k, v in ev.items())
        + f"; first event at t = {t_first:.3f} ({t_first / p.t0:.1f} t0)"
    )
    rows = refine(p, s0, REAL_DTS, T, ref.pos[0], alive, bs32=False)
    charts.append(
        (f"(b) real scene, T = 50 t0 ({sum(map(len, ev.values()))} events)", rows, FLOOR["real"])
    )
    lines += _table(rows, FLOOR["real"])
    # the start of the same horizon before the first event, with steps that divide it
    Ts = float(np.floor(0.9 * t_first / (max(REAL_DTS) * p.t0))) * max(REAL_DTS) * p.t0
    if Ts >= 4 * max(REAL_DTS) * p.t0:
        ref_s = snaps[round(Ts / ref_p.dt)]
        rows = refine(p, s0, REAL_DTS, Ts, ref_s, alive, bs32=False)
        lines.append("")
        lines.append(f"real scene before its first event: T = {Ts:.2f} ({Ts / p.t0:.0f} t0)")
        lines += _table(rows, FLOOR["real"])
        charts.append((f"(c) real scene, first {Ts / p.t0:.0f} t0 (no event)", rows, FLOOR["real"]))
    else:
        lines.append(
            f"(the first event comes too early, at {t_first / p.t0:.1f} t0, for an event-free "
            "refinement)"
        )
    (out / "atlas_orders.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    _plot(charts, out / "atlas_orders.png")


def _table(rows, floor: float) -> list[str]:
    lines = [
        f"{'method':8s} {'solver':7s} "
        + " ".join(f"{'dt=' + format(d, 'g'):>9s}" for d in sorted({r[2] for r in rows}))
        + "   order (lsq)  local orders"
    ]
    dts = sorted({r[2] for r in rows})
    fits = _orders(rows, floor)
    for key in sorted({(r[0], r[1]) for r in rows}):
        e = {r[2]: r[3] for r in rows if (r[0], r[1]) == key}
        f = fits.get(key)
        o = (
            f"{f.order:5.2f} +- {f.stderr:4.2f}  " + " ".join(f"{x:5.2f}" for x in f.local)
            if f
            else "-"
        )
        lines.append(
            f"{key[0]:8s} {key[1]:7s} "
            + " ".join(f"{e.get(d, np.nan):9.2e}" for d in dts)
            + f"   {o}"
        )
    return lines


def _plot(charts, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"euler": "tab:blue", "heun": "tab:orange", "rk4": "tab:green", "bs32": "tab:purple"}
    styles = {"exact": "o-", "lagged": "s--", "jacobi": "^-."}
    fig, axes = plt.subplots(1, len(charts), figsize=(5.5 * len(charts), 4.8))
    for ax, (title, rows, floor) in zip(np.atleast_1d(axes), charts, strict=True):
        fits = _orders(rows, floor)
        for key in sorted({(r[0], r[1]) for r in rows}):
            sel = sorted((r[2], r[3]) for r in rows if (r[0], r[1]) == key and np.isfinite(r[3]))
            if sel:
                f = fits.get(key)
                lab = f"{key[0]}/{key[1]} p = {f.order:.2f}" if f else f"{key[0]}/{key[1]}"
                ax.loglog(
                    *zip(*sel, strict=True), styles[key[1]], color=colors[key[0]], label=lab, ms=4
                )
        h = np.array(sorted({r[2] for r in rows}))
        for q in (1, 2, 3, 4):
            ax.loglog(h, 1e-9 * (h / h[0]) ** q, color="0.8", lw=0.6)
        ax.set_xlabel("dt [t0]")
        ax.set_ylabel("max |x - x_ref| [R]")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6, ncol=2)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
