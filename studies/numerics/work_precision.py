"""Work-precision chart: cost against error for every integrator and velocity solver.

    python studies/numerics/work_precision.py trajectory [--out benchmarks/results]
    python studies/numerics/work_precision.py physics RESULTS.jsonl [...] [--out benchmarks/results]
        [--scene reduced|full] [--ref SETTING]

``trajectory`` (a): from one state of the reduced scene in mid-discharge (N = 30, w/d = 2,
phi_c = 1e-4, g_s = 0.03, a few droplets out), every integrator / solver / dt integrates the
same horizon T = 5 time units (50 t0); the error is the largest position difference from
RK4 + exact at dt = 0.01 t0, the cost the number of velocity evaluations (chart) and the wall
time of the compiled backend (table). The viscous coupling switches on and off where a pair
crosses 1.1 (R_i + R_j), a jump of the velocity field, so over a horizon with such crossings
every method converges at first order: the chart shows where that floor sits. Writes
``work_precision_trajectory.{txt,png}``.

``physics`` (b): reads the JSON-lines files written by ``studies/numerics/reduced_campaign.py`` and
compares each setting's clog probability P_c and mean avalanche <s> with the ``paper`` setting's
(binomial standard error sqrt(P (1 - P) / M) for P_c, standard error of the mean for <s>, the
two added in quadrature for the differences), against the mean number of steps per trial (the
table also has the wall time, which depends on the load of the machine during each run).
Trials stopped by NumericalInstabilityError are counted and fail their setting. Writes
``work_precision_physics.{txt,png}`` (``work_precision_physics_full.*`` with ``--scene full``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from cohesive_hopper import make_simulator, presets, trial_seed

SCENE = {"n": 30, "w_over_d": 2.0, "phi_c": 1e-4, "g_s": 0.03}
DTS = {  # dt / t0 per integrator, up to near the stability limit of the lagged solve
    "euler": (0.05, 0.1, 0.2, 0.5, 1.0),
    "heun": (0.1, 0.2, 0.5, 1.0),
    "rk4": (0.1, 0.2, 0.5, 1.0, 2.0),
}
SOLVERS = ("exact", "lagged", "jacobi", "none")


def _start_state():
    p = presets.fast(**SCENE)
    sim = make_simulator(p, "numba")
    s = sim.init([trial_seed(1, 0)])
    while sim.update_protocol(s).phase[0] == 0:
        s = sim.advance(s, 50)
    s = sim.open_exit(s, np.ones(1, bool))
    while s.n_exited[0] < 3:
        s = sim.advance(s, 10)
    return s.replace(pairs=None)


def trajectory(out: Path) -> None:
    """Part (a): short-horizon trajectory error against a tiny-dt reference."""
    T = 5.0
    s0 = _start_state()
    base = presets.paper(**SCENE)
    ref_p = base.updated({"integrator": "rk4", "solver": "exact", "numerics.dt": 0.01})
    ref_sim = make_simulator(ref_p, "numba")
    ref = ref_sim.advance(s0, round(T / ref_p.dt))
    alive = ref.alive[0]
    rows = []
    for integ, dts in DTS.items():
        for solver in SOLVERS:
            if solver == "none":  # a different model: its error against the coupled one is
                continue  # the model change, not the discretisation
            for dtt in dts:
                p = base.updated({"integrator": integ, "solver": solver, "numerics.dt": dtt})
                sim = make_simulator(p, "numba")
                sim.advance(s0, 2)  # compile outside the timing
                n = round(T / p.dt)
                t = time.perf_counter()
                try:
                    x = sim.advance(s0, n)
                    err = float(np.max(np.abs(x.pos[0][alive] - ref.pos[0][alive])))
                except Exception:  # noqa: BLE001 - an unstable setting has no error to plot
                    err = float("nan")
                wall = time.perf_counter() - t
                evals = n * len(sim.tableau.b)
                rows.append((integ, solver, dtt, evals, wall, err))
    lines = [
        f"(a) trajectory error after T = {T} (50 t0), reduced scene N = 30, vs RK4 + exact at "
        "dt = 0.01 t0",
        f"{'integrator':10s} {'solver':7s} {'dt/t0':>6s} {'evals':>7s} {'wall_s':>8s} "
        f"{'max|dx|/R':>10s}",
    ]
    lines += [f"{i:10s} {s:7s} {d:6.2f} {e:7d} {w:8.3f} {x:10.2e}" for i, s, d, e, w, x in rows]
    (out / "work_precision_trajectory.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    # wall times of a 5-unit horizon are milliseconds (noisy on a shared machine): the chart's
    # cost axis is the number of velocity evaluations; the table has both
    _plot(
        [(i, s, d, e, e, x) for i, s, d, e, w, x in rows],
        out / "work_precision_trajectory.png",
        "velocity evaluations over the horizon",
        "max position error [R]",
        "(a) short-horizon trajectory error",
    )


def _plot(rows, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    keys = sorted({(r[0], r[1]) for r in rows})
    for integ, solver in keys:
        sel = [r for r in rows if (r[0], r[1]) == (integ, solver) and np.isfinite(r[5])]
        if sel:
            ax.loglog([r[4] for r in sel], [r[5] for r in sel], "o-", label=f"{integ}/{solver}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _stats(recs):
    errors = sum("error" in r for r in recs)
    recs = [r for r in recs if "result" in r]
    m = len(recs)
    c = np.array([r["result"]["clogged"] for r in recs], float)
    s = np.array([r["result"]["avalanche"] for r in recs], float)
    w = np.array([r["result"]["wall_time"] for r in recs], float)
    pc = c.mean()
    return {
        "m": m,
        "errors": errors,
        "pc": pc,
        "pc_se": math.sqrt(max(pc * (1 - pc), 1.0 / m) / m),
        "s": s.mean(),
        "s_se": s.std(ddof=1) / math.sqrt(m) if m > 1 else math.nan,
        "wall": w.mean(),
        "steps": np.mean(
            [r["result"]["settle_steps"] + r["result"]["discharge_steps"] for r in recs]
        ),
    }


SCENE_LABELS = {
    "reduced": "reduced scene N = 30, w/d = 2, phi_c = 1e-4, g_s = 0.03",
    "full": "standard scene N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.01",
}


def physics(files: list[str], out: Path, ref_name: str = "paper", scene: str = "reduced") -> None:
    """Part (b): P_c and <s> of each setting against the reference setting ``ref_name``."""
    by: dict[str, list] = {}
    for f in files:
        for line in Path(f).read_text().splitlines():
            rec = json.loads(line)
            if rec.get("scene", "reduced") == scene:
                by.setdefault(rec["setting"], []).append(rec)
    st = {k: _stats(v) for k, v in by.items()}
    ref = st.get(ref_name)
    stem = "work_precision_physics" if scene == "reduced" else f"work_precision_physics_{scene}"
    lines = [
        f"(b) clog probability and mean avalanche vs the {ref_name} setting, "
        f"{SCENE_LABELS[scene]} (compiled backend)",
        f"{'setting':16s} {'M':>4s} {'P_c':>12s} {'<s>':>12s} {'wall/trial_s':>12s} "
        f"{'steps':>8s} {'dP_c/sigma':>10s} {'d<s>/sigma':>10s}",
    ]
    rows = []
    for k, v in sorted(st.items(), key=lambda kv: kv[1]["wall"]):
        zp = zs = math.nan
        if ref is not None and k != ref_name:
            zp = (v["pc"] - ref["pc"]) / math.hypot(v["pc_se"], ref["pc_se"])
            zs = (v["s"] - ref["s"]) / math.hypot(v["s_se"], ref["s_se"])
            rows.append(
                (
                    k,
                    "",
                    0,
                    0,
                    v["steps"],
                    abs(v["pc"] - ref["pc"]),
                    math.hypot(v["pc_se"], ref["pc_se"]),
                )
            )
        lines.append(
            f"{k:16s} {v['m']:4d} {v['pc']:6.3f}+-{v['pc_se']:.3f} {v['s']:6.2f}+-{v['s_se']:.2f}"
            f" {v['wall']:12.2f} {v['steps']:8.0f} {zp:10.2f} {zs:10.2f}"
        )
    for k, v in st.items():
        if v["errors"]:
            lines.append(
                f"{k}: FAILS, {v['errors']} of {v['m'] + v['errors']} trials stopped by "
                "NumericalInstabilityError (statistics above are of the others)"
            )
    if ref is not None:
        # smallest P_c difference a two-sided 5 % test detects with 80 % power at these sizes
        for k, v in st.items():
            if k != ref_name:
                d = (1.96 + 0.84) * math.hypot(v["pc_se"], ref["pc_se"])
                lines.append(f"{k}: detectable P_c difference (80 % power, 5 % level) ~ {d:.2f}")
    (out / f"{stem}.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if rows:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 5))
        for k, _, _, _, steps, d, se in rows:
            ax.errorbar(
                [steps],
                [max(d, 1e-3)],
                yerr=[[min(se, max(d, 1e-3) * 0.99)], [se]],
                fmt="o",
                capsize=3,
                label=f"{k} (z = {d / se:.1f})",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        # steps, not wall time: the trials of different settings ran at different machine loads
        ax.set_xlabel("steps per trial (velocity evaluations per step: Euler 1, Heun 2, RK4 4)")
        ax.set_ylabel(f"|P_c - P_c({ref_name})| (1 sigma bars)")
        ax.set_title(f"(b) clog probability error vs {ref_name}, {scene} scene")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / f"{stem}.png", dpi=120)
        plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", choices=("trajectory", "physics"))
    ap.add_argument("files", nargs="*")
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--ref", default="paper", help="physics: the reference setting")
    ap.add_argument("--scene", default="reduced", choices=sorted(SCENE_LABELS))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.part == "trajectory":
        trajectory(out)
    else:
        physics(a.files, out, a.ref, a.scene)


if __name__ == "__main__":
    main()
