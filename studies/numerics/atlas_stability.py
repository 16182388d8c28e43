"""Stability map: measured limits against linear theory, what happens beyond, preset margins.

    python studies/numerics/atlas_stability.py [--out benchmarks/results] [--no-full]

1. On the settled reduced-scene packing of the atlas (N = 30, w/d = 2, phi_c = 1e-4, g_s = 0.03,
   seed 5, settled to 1e-7 g_s): the linear theory limit (``stability.theory_limit``: spectral
   radius of the whole-step map, warm starts of lagged / jacobi included) and the engine's
   limit by bisection (``stability.measure_limit``: a perturbed packing relaxes or grows), for
   every fixed-step integrator x solver.
2. Just beyond: the same packing perturbed by 1e-6 R and stepped at 0.95 and 1.05 x the measured
   limit; the fastest droplet's speed is recorded every 10 steps (below the engine's chatter
   window, so the run is not stopped) until it is non-finite or 3000 steps have passed. The
   whole trials at 1.1 x the limit are in the atlas (``atlas_reduced.txt``).
3. The margin dt / limit of every shipped preset on a settled packing of its own scene:
   ``paper`` and ``fast`` at the standard point (N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01),
   ``rl`` (its N = 40 scene at g_s = g_max = 0.04), the interactive program
   (``cohesive_hopper.interactive.app.default_params`` with the compiled backend, N = 190, at its
   initial tilt of 30 degrees, g_s = 0.02) and the soft-droplet side of the pymunk cross-check
   (``studies/numerics/compare_pymunk.py``: Euler + lagged at 1 t0, N = 30, w/d = 3,
   g_s = 0.03, here with phi_c = 1e-4). Chipmunk's own solver is outside this theory.

Writes ``atlas_stability.{txt,png}``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from reduced_campaign import SCENES  # noqa: E402

from cohesive_hopper import NumericalInstabilityError, make_simulator, presets  # noqa: E402
from cohesive_hopper.engine import stability as S  # noqa: E402

METHODS = ("euler", "heun", "rk4")
SOLVERS = ("exact", "lagged", "jacobi", "none")


def _packing(p, seed: int = 5):
    q = p.updated({"numerics.dt": 1.0, "solver": "exact", "integrator": "euler"})
    st = S.settle(q, seed, speed=1e-7)
    return st, S.linearise(make_simulator(q, "numpy"), st)


def beyond_run(p, st, dt: float, steps: int = 3000, eps: float = 1e-6) -> np.ndarray:
    """Fastest speed [R / time] every 10 steps of ``st`` (perturbed by ``eps`` R) at dt [time]."""
    sim = make_simulator(p, "numba")
    rng = np.random.default_rng(0)
    s = st.select([0])
    d = rng.standard_normal(s.pos.shape) * s.alive[0][None, :, None]
    s = s.replace(pos=s.pos + eps * d / np.max(np.abs(d)))
    out = []
    for _ in range(steps // 10):
        try:
            s = sim.advance(s, 10, dt=dt)
        except NumericalInstabilityError:  # non-finite or a jump: the run ends here
            out.append(np.inf)
            break
        v = float(np.max(np.abs(s.vel)))
        out.append(v)
        if not np.isfinite(v):
            break
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--no-full", action="store_true", help="skip the N = 190 preset margins")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    base = presets.paper(**SCENES["reduced"])
    st, lin = _packing(base)
    t0 = base.t0
    rows = []
    for integ in METHODS:
        for solver in SOLVERS:
            th = S.theory_limit(lin, integ, solver, sweeps=3)
            q = base.updated({"integrator": integ, "solver": solver, "sweeps": 3})
            me = S.measure_limit(q, st, 0.8 * th, 1.25 * th, iters=10)
            rows.append((integ, solver, th / t0, me / t0))
    lines = [
        "(1) reduced-scene packing (N = 30, w/d = 2, phi_c = 1e-4, g_s = 0.03, seed 5, 1e-7 g_s): "
        "limits [t0]",
        f"{'method':6s} {'solver':7s} {'theory':>8s} {'measured':>9s} {'ratio':>6s}",
    ]
    lines += [f"{i:6s} {s:7s} {th:8.3f} {me:9.3f} {me / th:6.3f}" for i, s, th, me in rows]
    # (2) beyond
    traces = {}
    for integ, solver in (
        ("euler", "jacobi"),
        ("rk4", "lagged"),
        ("rk4", "exact"),
        ("euler", "none"),
    ):
        me = next(r[3] for r in rows if r[:2] == (integ, solver))
        q = base.updated({"integrator": integ, "solver": solver, "sweeps": 3})
        for f in (0.95, 1.05):
            traces[(integ, solver, f)] = beyond_run(q, st, f * me * t0)
    lines.append("")
    lines.append(
        "(2) perturbed packing stepped at 0.95 / 1.05 x the measured limit: fastest speed / g_s "
        "after 10 steps and at the end (3000 steps, or where it stopped)"
    )
    g = base.gravity.g_s
    for (integ, solver, f), v in traces.items():
        lines.append(
            f"{integ:6s} {solver:7s} {f:4.2f} x: {v[0] / g:9.2e} -> {v[-1] / g:9.2e} after "
            f"{10 * len(v)} steps"
        )
    # (3) preset margins
    margins = []
    if not a.no_full:
        from compare_pymunk import scene as pymunk_scene

        from cohesive_hopper.interactive.app import default_params

        std = {"n": 190, "w_over_d": 3.0, "phi_c": 1e-4, "g_s": 0.01}
        cases = (
            ("paper", presets.paper(**std), "standard point N = 190"),
            ("fast", presets.fast(**std), "standard point N = 190"),
            ("rl", presets.rl(), "env scene N = 40, g_s = 0.04"),
            ("interactive", default_params("numba").updated({"g_s": 0.02}), "N = 190, g_s = 0.02"),
            ("pymunk cross-check", pymunk_scene(phi_c=1e-4), "N = 30, w/d = 3, g_s = 0.03"),
        )
        for name, p, where in cases:
            t = time.perf_counter()
            _, lin_p = _packing(p)
            n = p.numerics
            lim = S.theory_limit(lin_p, n.integrator, n.solver, sweeps=n.sweeps) / p.t0
            margins.append((name, n.integrator, n.solver, n.dt, lim, where))
            print(f"margin {name}: {time.perf_counter() - t:.0f} s", flush=True)
        lines.append("")
        lines.append(
            "(3) shipped presets: dt against the linear limit of a settled packing of their scene"
        )
        lines.append(
            f"{'preset':20s} {'numerics':22s} {'dt/t0':>6s} {'limit/t0':>8s} "
            f"{'dt/limit':>8s}  scene"
        )
        for name, i, s, dt, lim, where in margins:
            lines.append(
                f"{name:20s} {i + ' + ' + s:22s} {dt:6.2f} {lim:8.3f} {dt / lim:8.2f}  {where}"
            )
        lines.append(
            "fast over the paper's parameter points: lowest euler + jacobi (3) limit 4.036 t0 "
            "(studies/numerics/results/stability_campaign.txt), dt/limit = "
            f"{presets.fast().numerics.dt / 4.036:.2f}"
        )
    (out / "atlas_stability.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    _plot(rows, traces, margins, g, out / "atlas_stability.png")


def _plot(rows, traces, margins, g, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"euler": "tab:blue", "heun": "tab:orange", "rk4": "tab:green"}
    marks = {"exact": "o", "lagged": "s", "jacobi": "^", "none": "x"}
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    for i, s, th, me in rows:
        ax.plot(
            th,
            me,
            marks[s],
            color=colors[i],
            ms=7,
            mfc="none" if i == "heun" else None,
            label=f"{i}/{s}",
        )
    lo = min(r[2] for r in rows) * 0.8
    hi = max(r[2] for r in rows) * 1.2
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("linear theory limit [t0]")
    ax.set_ylabel("measured limit of the engine [t0]")
    ax.set_title(
        "(1) limits, reduced-scene packing (heun = euler: same real-axis limit)", fontsize=9
    )
    ax.legend(fontsize=6, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[1]
    for (i, s, f), v in traces.items():
        y = np.where(np.isfinite(v), v, np.nan) / g
        ax.semilogy(
            10 * np.arange(1, len(v) + 1),
            y,
            "-" if f > 1 else ":",
            color=colors[i] if s != "none" else "tab:red",
            label=f"{i}/{s} {f:.2f}x",
        )
        if not np.isfinite(v[-1]):
            ax.plot(10 * len(v), np.nanmax(y), "kx", ms=8)
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("steps")
    ax.set_ylabel("fastest droplet [g_s]")
    ax.set_title("(2) a perturbed packing just below / beyond the limit (x: stopped)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    ax = axes[2]
    if margins:
        names = [m[0] for m in margins]
        ratio = [m[3] / m[4] for m in margins]
        ax.barh(names, ratio, color="tab:gray")
        for k, (m, r) in enumerate(zip(margins, ratio, strict=True)):
            ax.annotate(
                f"{m[1]}/{m[2]} {m[3]:g} t0 of {m[4]:.2f}",
                (r, k),
                fontsize=7,
                va="center",
                xytext=(3, 0),
                textcoords="offset points",
            )
        ax.axvline(1.0, color="r", lw=0.8)
        ax.set_xlim(0, 1.6)
        ax.set_xlabel("dt / linear stability limit of a settled packing of the preset's scene")
        ax.set_title("(3) margins of the shipped presets", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
