"""Speed-accuracy atlas: paired accuracy, wall-clock cost, orders and stability of every numerics.

    python studies/numerics/atlas.py --quick            # reduced-scene atlas, ~14 CPU-minutes
    python studies/numerics/atlas.py [--trials 200]     # the same with more seeds per setting
    python studies/numerics/atlas.py tail [--trials K]  # full-size candidates at the tail of Fig. 2
    python studies/numerics/atlas.py report             # tables and charts from what is stored

Reduced scene (``studies/numerics/reduced_campaign.py``): N = 30, w/d = 2, phi_c = 1e-4, g_s = 0.03,
P_c ~ 1/2. Every setting (integrator x velocity solver x dt, and the numerics of every shipped
scene) runs trial i on the seed ``trial_seed(root, i)``, the seeds of the reference (the paper's
RK4 at 0.1 t0 with the lagged solve, the ``paper`` preset): the same radii and the same initial
placement, so each trial is a pair (reference, setting) and the accuracy is measured by paired
statistics (``cohesive_hopper.analysis.paired``): the fraction of pairs whose outcome (clogged or
not) differs, the difference of the clog probabilities (McNemar), the mean |delta s| of the
avalanche sizes, and the difference of the discharge times of the trials that emptied, each with
a 95 % interval, and the smallest P_c difference the paired and the independent design of the
same size detect (5 % level, 80 % power).

The grid: euler, heun, rk4 with the exact, lagged and jacobi (3 sweeps) solves at 25, 50 and 90 %
of the pair's linear stability limit on a settled packing of the scene
(``cohesive_hopper.engine.stability.theory_limit``), the solve ``none`` (no viscous coupling: a
different model, not an approximation; labelled so) at 50 and 90 %, bs32 (adaptive) at
rtol = 1e-9 (its residual speed ~260 rtol g_s must fall below the clog criterion 1e-6 g_s), and
at 110 % of every fixed-step limit a few trials to see what happens beyond it (bs32 runs on an
eighth of the seeds, ``paper_early`` and the trials beyond the limit on a quarter). Every grid
setting settles at its own dt and declares a clog at 1e-6 g_s, the shortcut checked on its own
in ``studies/numerics/early_clog_check.py``.

Every finished trial is stored in a SQLite result store
(``cohesive_hopper.campaigns.store.ResultStore``, keyed by the full parameters, backend and seed
index), a trial stopped by ``NumericalInstabilityError`` in a JSON-lines file beside it: a killed
atlas resumes where it stopped. The cost axis is measured apart, in one process, interleaved
(``atlas_cost``). Writes ``studies/numerics/results/atlas*.{txt,png}``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from reduced_campaign import SCENES  # noqa: E402

from cohesive_hopper import (  # noqa: E402
    NumericalInstabilityError,
    Params,
    TrialResult,
    make_simulator,
    presets,
    run_trials,
    trial_seed,
)
from cohesive_hopper.analysis import (  # noqa: E402
    detectable_difference_independent,
    detectable_difference_paired,
    detectable_mean_difference,
    independent_difference,
    paired_binary,
    paired_real,
)
from cohesive_hopper.campaigns.store import ResultStore, canonical_params_json, point_key  # noqa: E402
from cohesive_hopper.engine import stability as S  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
BACKEND = "numba"  # the campaign backend
# the seeds of studies/numerics/reduced_campaign.py, so its stored trials pair with these
ROOT = 2024
INTEGRATORS = ("euler", "heun", "rk4")
SOLVERS = ("exact", "lagged", "jacobi")
FRACTIONS = (0.25, 0.5, 0.9)
NONE_FRACTIONS = (0.5, 0.9)
BEYOND = 1.1
LIMIT_SEED = 5  # the packing the limits are computed on (as studies/numerics/stability_table.py)
EARLY_CLOG = 1e-6


@dataclass(frozen=True)
class Setting:
    """One numerics setting of the atlas.

    Attributes:
        name: label, e.g. ``rk4/lagged/0.50L`` or ``fast``.
        params: full parameters on the scene.
        integrator, solver: its method.
        dt: step [t0] (for bs32 the first step).
        frac: dt over the pair's linear stability limit on the scene's settled packing.
        group: ``reference``, ``grid``, ``none`` (a different model), ``bs32``, ``beyond``
            (above the limit) or ``scene`` (the numerics of a shipped scene).
        marks: shipped scenes that use these numerics.
    """

    name: str
    params: Params
    integrator: str
    solver: str
    dt: float
    frac: float
    group: str
    marks: tuple[str, ...] = field(default=())


def scene_limits(scene: str = "reduced", seed: int = LIMIT_SEED) -> dict[tuple[str, str], float]:
    """Linear stability limit [t0] of every integrator x solver on a settled packing of a scene.

    The packing is settled on the closed floor to 1e-7 g_s (``stability.settle``) and
    linearised (``stability.linearise``); the limit is ``stability.theory_limit`` (spectral
    radius of the whole-step map, warm starts included), jacobi with 3 sweeps.
    """
    p = presets.paper(**SCENES[scene]).updated({"numerics.dt": 1.0, "solver": "exact"})
    st = S.settle(p, seed, speed=1e-7)
    lin = S.linearise(make_simulator(p, "numpy"), st)
    out = {}
    for integ in (*INTEGRATORS, "bs32"):
        for solver in (*SOLVERS, "none"):
            out[(integ, solver)] = S.theory_limit(lin, integ, solver, sweeps=3) / p.t0
    return out


def _dt(x: float) -> float:
    """A step rounded to 3 significant digits, so a setting's key does not move with the last
    bits of a computed limit."""
    return float(f"{x:.3g}")


def settings(limits: dict[tuple[str, str], float], scene: str = "reduced") -> list[Setting]:
    """Every setting of the reduced-scene atlas (see module doc)."""
    base = presets.paper(**SCENES[scene])
    out = [
        Setting(
            "paper",
            base,
            "rk4",
            "lagged",
            0.1,
            0.1 / limits[("rk4", "lagged")],
            "reference",
            ("paper",),
        )
    ]

    def grid(integ, solver, frac, group):
        dt = _dt(frac * limits[(integ, solver)])
        p = base.updated(
            {
                "integrator": integ,
                "solver": solver,
                "sweeps": 3,
                "numerics.dt": dt,
                "protocol.clog_speed": EARLY_CLOG,
            }
        )
        if group == "beyond":
            # an undetected chatter that never settles or clogs ends here, not at 1e6
            p = p.updated({"protocol.max_time": 2e4})
        tag = f"{frac:.2f}L"
        return Setting(
            f"{integ}/{solver}/{tag}", p, integ, solver, dt, dt / limits[(integ, solver)], group
        )

    for integ in INTEGRATORS:
        for solver in SOLVERS:
            out += [grid(integ, solver, f, "grid") for f in FRACTIONS]
        out += [grid(integ, "none", f, "none") for f in NONE_FRACTIONS]
    for solver in SOLVERS:
        p = base.updated(
            {
                "integrator": "bs32",
                "solver": solver,
                "sweeps": 3,
                "numerics.dt": 1.0,
                "numerics.rtol": 1e-9,
                "protocol.clog_speed": EARLY_CLOG,
                # a bs32 trial that never reaches the clog criterion stops here, not at 1e6
                "protocol.max_time": 2e4,
            }
        )
        out.append(Setting(f"bs32/{solver}/rtol1e-9", p, "bs32", solver, 1.0, math.nan, "bs32"))
    for integ in INTEGRATORS:
        for solver in (*SOLVERS, "none"):
            s = grid(integ, solver, BEYOND, "beyond")
            out.append(s)
    # the numerics of the shipped scenes, on this scene
    fast = presets.fast(**SCENES[scene])
    early = base.updated({"settle_dt": 1.2, "protocol.clog_speed": EARLY_CLOG})
    rl = base.updated(
        {
            "integrator": "rk4",
            "solver": "jacobi",
            "sweeps": 3,
            "numerics.dt": 2.0,
            "protocol.clog_speed": EARLY_CLOG,
        }
    )
    pym = base.updated(
        {"integrator": "euler", "numerics.dt": 1.0, "protocol.clog_speed": EARLY_CLOG}
    )
    for name, p, marks in (
        ("fast", fast, ("campaign (fast)", "Gymnasium env (rl)")),
        ("paper_early", early, ("full-size reference",)),
        ("rk4/jacobi/2t0", rl, ("interactive program",)),
        ("euler/lagged/1t0", pym, ("pymunk cross-check",)),
    ):
        n = p.numerics
        out.append(
            Setting(
                name,
                p,
                n.integrator,
                n.solver,
                n.dt,
                n.dt / limits[(n.integrator, n.solver)],
                "scene",
                marks,
            )
        )
    return out


# -- running -------------------------------------------------------------------------------


def _run_chunk(params_json: str, items: list[tuple[int, int]]) -> list[tuple[int, dict | str]]:
    """Trials (index, seed) of one setting, one engine call each so that an instability stops
    only its own trial; returns (index, TrialResult dict or the error message)."""
    p = Params.from_dict(json.loads(params_json))
    out = []
    for i, seed in items:
        try:
            out.append((i, run_trials(p, [seed], backend=BACKEND)[0].to_dict()))
        except NumericalInstabilityError as e:
            out.append((i, str(e)))
    return out


def _errors_path(store: Path) -> Path:
    return store.with_suffix(".errors.jsonl")


def _load_errors(store: Path) -> dict[str, dict[int, str]]:
    out: dict[str, dict[int, str]] = {}
    f = _errors_path(store)
    if f.exists():
        for line in f.read_text().splitlines():
            r = json.loads(line)
            out.setdefault(r["key"], {})[r["index"]] = r["error"]
    return out


def run_settings(
    sets: list[Setting], trials: dict[str, int], store: Path, workers: int = 2, chunk: int = 5
) -> None:
    """Run the missing trials of every setting (``trials[group]`` seeds each) into ``store``."""
    errors = _load_errors(store)
    todo = []
    with ResultStore(store) as db:
        for s in sets:
            key = point_key(s.params)
            have = db.stored_trials(key, BACKEND) | set(errors.get(key, {}))
            m = trials.get(s.name, trials[s.group])
            idx = [i for i in range(m) if i not in have]
            for lo in range(0, len(idx), chunk):
                todo.append((s, key, [(i, trial_seed(ROOT, i)) for i in idx[lo : lo + chunk]]))
    n_trials = sum(len(t[2]) for t in todo)
    print(f"{len(sets)} settings, {n_trials} trials to run", flush=True)
    if not todo:
        return
    # dear chunks first, so the two workers finish together
    todo.sort(
        key=lambda t: -(t[0].params.numerics.dt ** -1) * (4 if t[0].integrator == "rk4" else 1)
    )
    t0 = time.perf_counter()
    done = 0
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as ex, ResultStore(store) as db:
        futs = {
            ex.submit(_run_chunk, canonical_params_json(s.params), items): (s, key)
            for s, key, items in todo
        }
        with _errors_path(store).open("a") as fe:
            for fut in as_completed(futs):
                s, key = futs[fut]
                res = fut.result()
                ok = [(i, TrialResult.from_dict(r)) for i, r in res if isinstance(r, dict)]
                if ok:
                    db.add(key, BACKEND, {"setting": s.name}, s.params, ok)
                for i, r in res:
                    if isinstance(r, str):
                        fe.write(
                            json.dumps({"key": key, "setting": s.name, "index": i, "error": r})
                            + "\n"
                        )
                fe.flush()
                done += len(res)
                print(
                    f"  {done}/{n_trials} trials, {time.perf_counter() - t0:.0f} s ({s.name})",
                    flush=True,
                )


def load(sets: list[Setting], store: Path) -> dict[str, dict[int, TrialResult | str]]:
    """Stored outcomes of every setting: index -> TrialResult, or the instability message."""
    errors = _load_errors(store)
    out: dict[str, dict[int, TrialResult | str]] = {}
    with ResultStore(store) as db:
        for s in sets:
            key = point_key(s.params)
            d: dict[int, TrialResult | str] = {t.trial: t.result for t in db.trials(key, BACKEND)}
            d.update(errors.get(key, {}))
            out[s.name] = d
    return out


# -- cost ----------------------------------------------------------------------------------


def opened_state(params: Params):
    """The state of the dominant phase of a trial: the packing of seed 0 settled with the
    ``fast`` numerics, just after the exit opened."""
    sim = make_simulator(presets.fast().updated(_scene_of(params)), BACKEND)
    s = sim.init([trial_seed(ROOT, 0)])
    while s.phase[0] == 0:
        s = sim.update_protocol(sim.advance(s, 50))
    return s.replace(pairs=None)


def _scene_of(p: Params) -> dict:
    return {
        "n": p.droplets.n,
        "w_over_d": p.hopper.w_over_d,
        "phi_c": p.interactions.phi_c,
        "g_s": p.gravity.g_s,
    }


def cost_per_time(params: Params, state, sim_time: float) -> float:
    """Wall seconds per unit of simulated time of ``params`` on the compiled backend, stepping
    ``state`` for at least ``sim_time`` (compiled and warmed up before the timing)."""
    sim = make_simulator(params, BACKEND)
    sim.advance(state, 2)  # compile / warm up outside the timing
    t = time.perf_counter()
    s = state
    t_sim = 0.0
    while t_sim < sim_time:
        s1 = sim.advance(s, 200)
        t_sim += float(s1.time[0] - s.time[0])
        s = s1
    return (time.perf_counter() - t) / t_sim


def measure_costs(
    sets: list[Setting], sim_time: float = 300.0, repeat: int = 5
) -> dict[str, float]:
    """Cost per simulated time unit of every setting, in this one process, from the same state
    (see :func:`opened_state`): ``repeat`` interleaved rounds over all settings, the best of
    each kept (the round least disturbed by other load)."""
    state = opened_state(sets[0].params)
    todo = [s for s in sets if s.group != "beyond"]
    best = {s.name: math.inf for s in todo}
    for _ in range(repeat):
        for s in todo:
            try:
                best[s.name] = min(best[s.name], cost_per_time(s.params, state, sim_time))
            except NumericalInstabilityError:
                best[s.name] = math.nan
    return best


# -- paired statistics ----------------------------------------------------------------------


def _last_exit(r: TrialResult) -> float:
    return float(r.exit_times[-1]) if len(r.exit_times) else 0.0


def paired_rows(sets: list[Setting], data: dict, ref: str = "paper") -> list[dict]:
    """Paired statistics of every setting against ``ref`` on their common finished seeds."""
    rd = data[ref]
    rows = []
    for s in sets:
        if s.name == ref:
            continue
        d = data[s.name]
        n_err = sum(isinstance(v, str) for v in d.values())
        idx = sorted(
            i for i, v in d.items() if not isinstance(v, str) and isinstance(rd.get(i), TrialResult)
        )
        row = {"setting": s, "n": len(idx), "errors": n_err, "tried": len(d)}
        row["timeouts"] = sum(d[i].status == "timeout" for i in idx)
        if len(idx) >= 2:
            a = np.array([rd[i].clogged for i in idx], float)
            b = np.array([d[i].clogged for i in idx], float)
            row["pc_ref"], row["pc"] = a.mean(), b.mean()
            row["bin"] = paired_binary(a, b)
            sa = np.array([rd[i].avalanche for i in idx], float)
            sb = np.array([d[i].avalanche for i in idx], float)
            row["s"] = paired_real(sa, sb)
            both = [i for i in idx if rd[i].status == "empty" and d[i].status == "empty"]
            row["n_empty"] = len(both)
            if len(both) >= 3:
                row["T"] = paired_real(
                    np.array([_last_exit(rd[i]) for i in both]),
                    np.array([_last_exit(d[i]) for i in both]),
                )
            n = len(idx)
            row["dd_paired"] = detectable_difference_paired(n, row["bin"].discordant.value)
            row["dd_indep"] = detectable_difference_independent(n, 0.5 * (a.mean() + b.mean()))
            row["ds_paired"] = detectable_mean_difference(n, row["s"].sd_difference)
            row["ds_indep"] = detectable_mean_difference(
                n, math.hypot(row["s"].sd_a, row["s"].sd_b)
            )
            row["steps"] = float(np.mean([d[i].settle_steps + d[i].discharge_steps for i in idx]))
            row["wall"] = float(np.mean([d[i].wall_time for i in idx]))
        rows.append(row)
    return rows


def _ci(x, fmt=".3f") -> str:
    return f"{x.value:{fmt}} [{x.lo:{fmt}}, {x.hi:{fmt}}]"


def write_tables(
    rows: list[dict], costs: dict[str, float], data: dict, out: Path, stem: str, title: str
) -> None:
    """The paired-accuracy table (text), with costs, steps and detectable differences."""
    ref = data["paper"]
    ref_ok = [v for v in ref.values() if isinstance(v, TrialResult)]
    ref_cost = costs.get("paper", math.nan)
    lines = [
        title,
        f"reference paper (rk4, 0.1 t0, lagged, clog 1e-10 g_s): {len(ref_ok)} trials, "
        f"P_c = {np.mean([r.clogged for r in ref_ok]):.3f}, "
        f"<s> = {np.mean([r.avalanche for r in ref_ok]):.2f}, "
        f"cost {ref_cost:.2e} s per time unit, "
        f"{np.mean([r.settle_steps + r.discharge_steps for r in ref_ok]):.0f} steps per trial",
        "paired over the same seeds; intervals 95 %; discordant = fraction of pairs whose outcome "
        "(clogged or not) differs; dP_c = P_c - P_c(paper) with McNemar's exact p; |ds| = mean "
        "|s - s(paper)|; dT = mean difference of the last exit time over pairs that both emptied; "
        "dd = smallest P_c difference detectable (5 % level, 80 % power) by the paired / the "
        "independent design of the same size",
        "",
        f"{'setting':22s} {'dt/t0':>6s} {'dt/L':>5s} {'n':>4s} {'err':>3s} {'P_c':>5s} "
        f"{'discordant':>20s} {'dP_c':>22s} {'p':>5s} {'|ds|':>20s} {'dT':>24s} "
        f"{'dd pair':>7s} {'dd ind':>6s} {'s/time':>9s} {'x paper':>7s} {'steps':>8s}",
    ]
    for r in rows:
        s = r["setting"]
        if "bin" not in r:
            lines.append(
                f"{s.name:22s} {s.dt:6.3g} {s.frac:5.2f} {r['n']:4d} {r['errors']:3d}  "
                "(too few finished pairs)"
            )
            continue
        T = _ci(r["T"].difference, ".1f") if "T" in r else "-"
        c = costs.get(s.name, math.nan)
        lines.append(
            f"{s.name:22s} {s.dt:6.3g} {s.frac:5.2f} {r['n']:4d} {r['errors']:3d} {r['pc']:5.2f} "
            f"{_ci(r['bin'].discordant):>20s} {_ci(r['bin'].difference):>22s} "
            f"{r['bin'].p_value:5.2f} "
            f"{_ci(r['s'].abs_difference, '.2f'):>20s} {T:>24s} "
            f"{r['dd_paired']:7.3f} {r['dd_indep']:6.3f} {c:9.2e} {ref_cost / c:7.1f} "
            f"{r['steps']:8.0f}"
        )
    lines.append("")
    for r in rows:
        if r["errors"]:
            msgs = [v for v in data[r["setting"].name].values() if isinstance(v, str)]
            lines.append(
                f"{r['setting'].name}: {r['errors']} of {r['tried']} trials stopped: "
                f"{msgs[0][:160]}"
            )
        if r.get("timeouts"):
            lines.append(f"{r['setting'].name}: {r['timeouts']} trials reached max_time (timeout)")
    (out / f"{stem}.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


# -- charts --------------------------------------------------------------------------------

_COLORS = {"euler": "tab:blue", "heun": "tab:orange", "rk4": "tab:green", "bs32": "tab:purple"}
_STYLES = {"exact": "o-", "lagged": "s--", "jacobi": "^-.", "none": "x:"}


#: short labels of the shipped scenes' stars and their offsets [points], staggered so they
#: do not overlap
_SHORT = {
    "fast": ("fast (campaign, rl env)", (6, 8)),
    "paper_early": ("paper_early (full-size ref.)", (6, -12)),
    "rk4/jacobi/2t0": ("interactive", (6, 14)),
    "euler/lagged/1t0": ("pymunk cross-check", (6, -16)),
}


def plot_main(rows: list[dict], costs: dict[str, float], path: Path, title: str) -> None:
    """Main chart: paired accuracy against cost per simulated time, shipped scenes marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    panels = (
        ("discordant", lambda r: r["bin"].discordant, "fraction of seeds whose outcome differs"),
        ("dpc", lambda r: r["bin"].difference, "P_c - P_c(paper), paired"),
        ("ds", lambda r: r["s"].abs_difference, "mean |s - s(paper)| [droplets]"),
    )
    ok = [
        r
        for r in rows
        if "bin" in r
        and r["setting"].group != "beyond"
        and np.isfinite(costs.get(r["setting"].name, np.nan))
    ]
    for ax, (_, get, ylabel) in zip(axes, panels, strict=True):
        lines = {}
        for r in ok:
            s = r["setting"]
            if s.group in ("grid", "none", "bs32"):
                lines.setdefault((s.integrator, s.solver), []).append(r)
        for (integ, solver), rr in sorted(lines.items()):
            rr.sort(key=lambda r: costs[r["setting"].name])
            x = [costs[r["setting"].name] for r in rr]
            iv = [get(r) for r in rr]
            y = [v.value for v in iv]
            err = [[v.value - v.lo for v in iv], [v.hi - v.value for v in iv]]
            lab = f"{integ}/{solver}" + (" (other model)" if solver == "none" else "")
            ax.errorbar(
                x,
                y,
                yerr=err,
                fmt=_STYLES[solver],
                color=_COLORS[integ],
                label=lab,
                ms=4,
                capsize=2,
                lw=1,
                alpha=0.8,
            )
        for r in ok:
            s = r["setting"]
            if s.group == "scene":
                v = get(r)
                c = costs[s.name]
                ax.errorbar(
                    [c],
                    [v.value],
                    yerr=[[v.value - v.lo], [v.hi - v.value]],
                    fmt="*",
                    color="k",
                    ms=12,
                    capsize=3,
                )
                lab, off = _SHORT.get(s.name, (s.name, (6, 6)))
                ax.annotate(lab, (c, v.value), textcoords="offset points", xytext=off, fontsize=7)
        if "paper" in costs:
            ax.axvline(costs["paper"], color="gray", lw=0.8, ls=":")
            ax.annotate(
                "paper", (costs["paper"], ax.get_ylim()[1]), fontsize=7, color="gray", va="top"
            )
        ax.set_xscale("log")
        ax.set_xlabel("wall seconds per simulated time unit (numba, one run)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    pcs = [r["pc_ref"] for r in ok]
    if pcs:
        p = float(np.mean(pcs))
        axes[0].axhline(2 * p * (1 - p), color="r", lw=0.8, ls="--")
        axes[0].annotate(
            "independent outcomes: 2 P_c (1 - P_c)",
            (axes[0].get_xlim()[0], 2 * p * (1 - p)),
            fontsize=7,
            color="r",
            va="bottom",
        )
    axes[1].axhline(0.0, color="k", lw=0.6)
    axes[0].legend(fontsize=6, ncol=2, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- command line --------------------------------------------------------------------------


def reduced(args) -> None:
    """The reduced-scene atlas: limits, trials, costs, tables and the main chart."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    limits = scene_limits("reduced")
    lim_lines = [
        "linear stability limits [t0] on the settled reduced-scene packing (seed 5, 1e-7 g_s)"
    ]
    lim_lines += [f"{i:6s} {s:7s} {v:7.3f}" for (i, s), v in limits.items()]
    (out / "atlas_limits.txt").write_text("\n".join(lim_lines) + "\n")
    print(f"limits in {time.perf_counter() - t:.1f} s", flush=True)
    sets = settings(limits)
    n = args.trials
    # the dear and the side settings get a quarter of the seeds: paper_early (the full-size
    # reference, paired with paper on 200 seeds in reduced.jsonl) and the trials beyond the
    # limit (what happens there, not how accurate)
    few = max(2, n // 4)
    # bs32 at rtol 1e-9 is the dearest of all (up to 1.1 M steps for one trial): an eighth
    trials = {"reference": n, "grid": n, "none": n, "bs32": max(2, n // 8), "scene": n}
    trials["beyond"] = few
    trials["paper_early"] = few
    store = Path(args.store)
    if not args.report_only:
        run_settings(sets, trials, store, workers=args.workers)
    costs_f = out / "atlas_cost.json"
    if costs_f.exists() and not args.recost:
        costs = json.loads(costs_f.read_text())
    else:
        t = time.perf_counter()
        costs = measure_costs(sets)
        costs_f.write_text(json.dumps(costs, indent=1) + "\n")
        print(f"costs in {time.perf_counter() - t:.1f} s", flush=True)
    data = load(sets, store)
    with ResultStore(store) as db:  # the store file stays local; its rows go with the results
        db.export_csv(out / "atlas_trials.csv")
    rows = paired_rows(sets, data)
    title = (
        f"reduced scene (N = 30, w/d = 2, phi_c = 1e-4, g_s = 0.03), {n} seeds per setting paired "
        "with the paper's numerics (RK4, 0.1 t0, lagged); 95 % intervals"
    )
    write_tables(rows, costs, data, out, "atlas_reduced", title)
    plot_main(rows, costs, out / "atlas_main.png", title)


#: the tail of Fig. 2 (phi_c = 1e-4, g_s = 0.015) at full size
TAIL = {"n": 190, "w_over_d": 3.0, "phi_c": 1e-4, "g_s": 0.015}
#: equivalence margin of the tail comparison: |dP_c| below it counts as indistinguishable
TAIL_MARGIN = 0.1


def tail_settings() -> list[Setting]:
    """Full-size candidates at the tail point: the paper's integration with the protocol
    shortcuts (``paper_early``, the reference), ``fast``, and the ``fast`` family at 1 t0."""
    early = presets.paper(**TAIL).updated({"settle_dt": 1.2, "protocol.clog_speed": EARLY_CLOG})
    fast = presets.fast(**TAIL)
    e1 = fast.updated({"numerics.dt": 1.0})
    return [
        Setting("paper_early", early, "rk4", "lagged", 0.1, math.nan, "reference"),
        Setting("fast", fast, "euler", "jacobi", 3.5, math.nan, "scene", ("campaign (fast)",)),
        Setting("euler/jacobi/1t0", e1, "euler", "jacobi", 1.0, math.nan, "scene"),
    ]


def tail(args) -> None:
    """Full size at the tail of Fig. 2: run, then the paired and the independent comparison."""
    out = Path(args.out)
    sets = tail_settings()
    store = Path(args.store)
    trials = {"reference": args.ref_trials, "scene": args.trials}
    if args.e1_trials is not None:
        trials["euler/jacobi/1t0"] = args.e1_trials
    if not args.report_only:
        run_settings(sets, trials, store, workers=args.workers, chunk=1)
    data = load(sets, store)
    with ResultStore(store) as db:
        db.export_csv(out / "atlas_tail_trials.csv")
    rows = paired_rows(sets, data, ref="paper_early")
    lines = [
        "full size at the tail of Fig. 2 (N = 190, w/d = 3, phi_c = 1e-4, g_s = 0.015), seeds "
        f"trial_seed({ROOT}, i), compiled backend"
    ]
    for s in sets:
        d = [v for v in data[s.name].values() if isinstance(v, TrialResult)]
        if d:
            pc = np.mean([r.clogged for r in d])
            lines.append(
                f"{s.name:18s} {len(d):4d} trials  P_c = {pc:.3f} +- "
                f"{math.sqrt(pc * (1 - pc) / len(d)):.3f}"
                f"  <s> = {np.mean([r.avalanche for r in d]):6.1f}  wall/trial "
                f"{np.mean([r.wall_time for r in d]):7.1f} s"
                f"  steps/trial {np.mean([r.settle_steps + r.discharge_steps for r in d]):9.0f}"
            )
    fa = [v for v in data["fast"].values() if isinstance(v, TrialResult)]
    e1 = data["euler/jacobi/1t0"]
    pairs = [
        i
        for i, v in data["fast"].items()
        if isinstance(v, TrialResult) and isinstance(e1.get(i), TrialResult)
    ]
    if len(pairs) >= 2:
        pb = paired_binary([e1[i].clogged for i in pairs], [data["fast"][i].clogged for i in pairs])
        lines.append(
            f"fast against euler/jacobi/1t0 on {len(pairs)} shared seeds: discordant "
            f"{_ci(pb.discordant)}, dP_c {_ci(pb.difference)}, McNemar p = {pb.p_value:.2f}"
        )
    for r in rows:
        if "bin" in r:
            lines.append(
                f"{r['setting'].name} against paper_early on {r['n']} shared seeds: discordant "
                f"{_ci(r['bin'].discordant)}, dP_c {_ci(r['bin'].difference)}, McNemar p = "
                f"{r['bin'].p_value:.2f}, mean |ds| {_ci(r['s'].abs_difference, '.1f')}"
            )
    # the deciding comparison: independent samples (outcomes of two numerics on one seed are
    # uncorrelated at this size), every trial of each setting, a 90 % interval against the
    # equivalence margin (two one-sided tests at 5 %), looked at after each block of trials
    ref = [v for v in data["paper_early"].values() if isinstance(v, TrialResult)]
    for name in ("fast", "euler/jacobi/1t0"):
        d = [v for v in data[name].values() if isinstance(v, TrialResult)]
        if len(d) >= 2 and len(ref) >= 2:
            kr, kd = sum(r.clogged for r in ref), sum(r.clogged for r in d)
            iv = independent_difference(kr, len(ref), kd, len(d), level=0.90)
            m = TAIL_MARGIN
            verdict = (
                "equivalent"
                if -m < iv.lo and iv.hi < m
                else ("different" if iv.lo > m or iv.hi < -m else "undecided")
            )
            lines.append(
                f"{name} against paper_early, independent ({len(d)} and {len(ref)} trials): "
                f"dP_c {iv.value:+.3f} [{iv.lo:+.3f}, {iv.hi:+.3f}] (90 %, Newcombe); margin "
                f"+-{m}: {verdict}"
            )
    if fa:
        p = float(np.mean([r.clogged for r in fa]))
        for d in (0.06, 0.1):
            n = math.ceil(((1.959964 + 0.841621) ** 2) * 2 * p * (1 - p) / d**2)
            lines.append(
                f"trials per setting for 80 % power at |dP_c| = {d} (P_c = {p:.2f}, outcomes "
                f"uncorrelated across numerics as measured at N = 190): {n}"
            )
    text = "\n".join(lines) + "\n"
    (out / "atlas_tail.txt").write_text(text)
    print(text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "part",
        nargs="?",
        default="reduced",
        choices=("reduced", "report", "tail", "orders", "stability"),
    )
    ap.add_argument(
        "--quick", action="store_true", help="40 seeds per setting (10 beyond the limit)"
    )
    ap.add_argument(
        "--trials", type=int, default=None, help="seeds per setting (default 200; --quick 40)"
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--store", default=None, help="result store (default studies/numerics/results/atlas.sqlite)"
    )
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--ref-trials", type=int, default=4, help="tail: paper_early seeds")
    ap.add_argument(
        "--e1-trials", type=int, default=None, help="tail: euler/jacobi/1t0 seeds (def. --trials)"
    )
    ap.add_argument("--tail-report", action="store_true", help="tail: tables from the store only")
    ap.add_argument("--recost", action="store_true", help="measure the costs again")
    a = ap.parse_args()
    if a.trials is None:
        a.trials = 40 if a.quick else 200
    if a.trials < 2:
        ap.error(f"--trials must be >= 2; got {a.trials}")
    if a.workers < 1:
        ap.error(f"--workers must be >= 1; got {a.workers}")
    if a.ref_trials < 1:
        ap.error(f"--ref-trials must be >= 1; got {a.ref_trials}")
    if a.e1_trials is not None and a.e1_trials < 2:
        ap.error(f"--e1-trials must be >= 2; got {a.e1_trials}")
    if a.store is None:
        a.store = str(Path(a.out) / "atlas.sqlite")
    a.report_only = a.part == "report"
    if a.part in ("reduced", "report"):
        reduced(a)
    elif a.part == "tail":
        if a.store == str(Path(a.out) / "atlas.sqlite"):
            a.store = str(Path(a.out) / "atlas_tail.sqlite")
        a.report_only = a.tail_report
        tail(a)


if __name__ == "__main__":
    main()
