"""Reproduce the paper's simulation figures: sweep, fit, compare, report.

Targets (Hoggarth et al., simulation section and supplement):

* ``fig2``: P_c against g_s at w/d = 3 for phi_c = 7.5e-5, 1e-4, 1.5e-4, 2e-4 at the g_s values
  of Supplemental Table 2 (right); Eq. 1 fits give g0 and b per phi_c (against Supplemental
  Table 1, right); g0 against phi_c as a line through the origin (g0 w^2 proportional to the
  cohesion).
* ``fig3``: P_c and <s> against w/delta at g_s = 0.01, w from 1.75 d to 6 d, the four phi_c;
  the master curve Eq. 6 (N = 190) fitted for C from P_c (paper: C = 0.690 +- 0.004) and Eq. 5
  (alpha = 2) from <s>.
* ``supp``: the same points against w/d (Supplemental Figure), with Eq. 5 fitted per phi_c.

Each target writes into ``out``: the shared result store ``results.sqlite`` (re-running resumes),
``<target>_points.csv`` (one line per point: counts, P_c with Poisson and Wilson errors, <s> with
its standard error, delta and w/delta), ``<target>_fits.csv``, ``<target>.png`` (needs the
``plot`` extra) and ``<target>_report.md``, which sets every fitted number beside the paper's.

``quick=True`` runs a *reduced scene* so the whole pipeline finishes in minutes: N = 16
droplets, RK4 at dt = 2 t0 with 3 Jacobi sweeps, a denser start (fill fraction 0.5), the exit
opened at max speed < 0.1 g_s, a clog at max speed < 1e-5 g_s, 4 opening widths (fig3, supp),
8 trials per point, and g_s and phi_c both multiplied by :data:`QUICK_SCALE` (which keeps
delta within 5-19 % of the paper's, F_c growing a little faster than phi_c, while the flow
runs 3x faster). Its numbers test
the machinery, not the paper; its report says so.
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..analysis import (
    FitError,
    FitResult,
    fit_line_origin,
    fit_master_pc,
    fit_master_s,
    fit_sigmoid,
    master_pc,
    master_s,
    mean_sem,
    poisson_error,
    simulation_delta_over_d,
    wilson_interval,
)
from ..model import data
from ..model.params import Params
from .campaign import (
    QUICK_SCALE,
    QUICK_SCENE,
    TABLE_HEAD,
    Reproduction,
    cmp_row,
    fmt,
    prepare_out,
    preset_scene,
    pyplot,
    save_png,
    wilson_bars,
    write_csv,
)
from .pcn import reproduce_pcn
from .run_config import RunConfig, as_run_config
from .store import ResultStore, atomic_write
from .sweep import SweepSummary, expand_grid, run_sweep

TARGETS = ("fig2", "fig3", "supp")
PHI_C = (7.5e-5, 1e-4, 1.5e-4, 2e-4)
#: opening widths of fig3 / supp (w/d), 1.75 to 6 as in the paper (which ran 51 points)
W_OVER_D = (1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0)
QUICK_TRIALS = 8
QUICK_PHI_C = PHI_C
QUICK_W_OVER_D = (2.0, 2.5, 3.0, 4.0)
PAPER_C_SIM = (0.690, 0.004)


@dataclass(frozen=True)
class Plan:
    """What a target runs: base parameters, explicit points, trials, and notes for the report."""

    target: str
    base: Params
    points: list[dict[str, Any]]
    trials: int
    quick: bool
    scale: float
    notes: list[str] = field(default_factory=list)


def plan(
    target: str,
    trials: int | None = None,
    quick: bool = False,
    preset: str = "paper",
    overrides: Mapping[str, Any] | None = None,
) -> Plan:
    """The points of ``target`` (see module doc); ``trials`` defaults to 100 (8 if quick).

    ``overrides`` (names as in :meth:`Params.updated`, e.g. ``{"numerics.dt": 2.5}``) are set
    on the preset after the quick scene, for every point; the points' own w/d, phi_c and g_s
    win over them.
    """
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}; got {target!r}")
    if trials is None:
        trials = QUICK_TRIALS if quick else 100
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    base, scale = preset_scene(preset, quick)
    notes: list[str] = []
    if quick:
        notes.append(
            "QUICK MODE: reduced scene, not the paper's: "
            + ", ".join(f"{k} = {v}" for k, v in QUICK_SCENE.items())
            + f"; g_s and phi_c multiplied by {QUICK_SCALE:g} (delta 5-19 % above the paper's); "
            f"{trials} trials per point. Differences from the paper are expected "
            f"and say nothing about the model."
        )
    if overrides:
        base = base.updated(dict(overrides))
        notes.append(
            "numerics and parameters set on the preset: "
            + ", ".join(f"{k} = {v}" for k, v in overrides.items())
        )
    points: list[dict[str, Any]] = []
    if target == "fig2":
        t2 = data.load("table2_simulation")
        for phi in PHI_C:
            gs = t2["g_s"][np.isclose(t2["phi_c"], phi)]
            for g in sorted(float(x) for x in gs):
                points.append({"w_over_d": 3.0, "phi_c": phi * scale, "g_s": g * scale})
    else:
        phis = QUICK_PHI_C if quick else PHI_C
        ws = QUICK_W_OVER_D if quick else W_OVER_D
        for phi in phis:
            for w in ws:
                points.append({"w_over_d": w, "phi_c": phi * scale, "g_s": 0.01 * scale})
    return Plan(
        target=target,
        base=base,
        points=points,
        trials=trials,
        quick=quick,
        scale=scale,
        notes=notes,
    )


# -- collecting -------------------------------------------------------------------------------
def collect(store: ResultStore, pl: Plan, backend: str) -> list[dict[str, Any]]:
    """One row per point of ``pl`` from the stored trials with index < ``pl.trials``.

    Columns: the point's w_over_d, phi_c, g_s, phi_c_paper and g_s_paper (unscaled), delta/d and
    w/delta (equilibrium reading), trials, clogs, timeouts, P_c (of the trials that ended:
    clogs / (trials - timeouts)), its Poisson error and Wilson 68 % interval, and the mean
    avalanche size <s> (s = N for a hopper that emptied) with its standard error.
    """
    rows = []
    for pt in expand_grid(pl.base, pl.points):
        res = [t.result for t in store.trials(pt.key, backend) if t.trial < pl.trials]
        p = pt.params
        d_over_d = simulation_delta_over_d(p)
        ended = [r for r in res if r.status != "timeout"]
        k, n = sum(r.clogged for r in ended), len(ended)
        row: dict[str, Any] = {
            "w_over_d": p.hopper.w_over_d,
            "phi_c": p.interactions.phi_c,
            "g_s": p.gravity.g_s,
            "phi_c_paper": p.interactions.phi_c / pl.scale,
            "g_s_paper": p.gravity.g_s / pl.scale,
            "N": p.droplets.n,
            "delta_over_d": d_over_d,
            "w_over_delta": p.hopper.w_over_d / d_over_d,
            "trials": len(res),
            "timeouts": len(res) - n,
            "clogs": k,
        }
        if n:
            lo, hi = wilson_interval(k, n)
            ms = mean_sem(np.array([r.avalanche for r in ended], float))
            row.update(
                P_c=k / n,
                P_c_err=float(poisson_error(k, n)),
                P_c_lo=float(lo),
                P_c_hi=float(hi),
                s_mean=ms.mean,
                s_sem=ms.sem,
            )
        else:
            row.update(
                P_c=math.nan,
                P_c_err=math.nan,
                P_c_lo=math.nan,
                P_c_hi=math.nan,
                s_mean=math.nan,
                s_sem=math.nan,
            )
        rows.append(row)
    return rows


# -- analyses ---------------------------------------------------------------------------------
def table2_delta2g(phi_c: float) -> float:
    """delta^2 g_s of Supplemental Table 2 at ``phi_c`` (delta in units of d): the mean over the
    table's entries at that phi_c, constant among them within 1.5 %."""
    t2 = data.load("table2_simulation")
    sel = np.isclose(t2["phi_c"], phi_c)
    return float(np.mean(t2["delta"][sel] ** 2 * t2["g_s"][sel]))


def published_check() -> list[str]:
    """Report lines: are the paper's tables consistent with each other, and under which unit?

    At g = g0 (Supp. Table 1) P_c = 1/2. Supp. Table 2 gives delta(g) with delta^2 g constant per
    phi_c, hence delta at g0; the master curve (C = 0.690, N = 190) then predicts P_c at
    x = w/delta for w/d = 3 under the two readings of delta's unit. Only numbers printed in the
    paper enter.
    """
    t1 = data.load("table1_simulation")
    out = [
        "| phi_c | g0 (Table 1) | delta/d at g0 (Table 2) | x = (w/d)/(delta/d) | P_c(x), "
        "Eq. 6 | x if delta is in units of R | P_c there |",
        "|---|---|---|---|---|---|---|",
    ]
    for phi, g0 in zip(t1["phi_c"], t1["g0"], strict=True):
        d = math.sqrt(table2_delta2g(phi) / g0)
        x = 3.0 / d
        out.append(
            f"| {phi:g} | {g0:g} | {d:.3f} | {x:.3f} | "
            f"{float(master_pc(x, PAPER_C_SIM[0])):.2f} | {2 * x:.3f} | "
            f"{float(master_pc(2 * x, PAPER_C_SIM[0])):.1e} |"
        )
    return out


def master_curve_sigmoid(
    delta2g: float, C: float = PAPER_C_SIM[0], w_over_d: float = 3.0, N: float = 190.0
) -> tuple[float, float]:
    """(g0, b) of Eq. 1 that the master curve (Eq. 6 with Eq. 5) implies at a fixed opening.

    With cohesion delta^2 g = ``delta2g`` constant (Supplemental Table 2, delta in units of d),
    x = w/delta = (w/d) sqrt(g / delta2g), and Eq. 6 reads P_c(g) = 1 - exp(-N / s(x)),
    s = exp(C (x^2 - 1)) - 1. P_c = 1/2 at s0 = N / ln 2, so x0^2 = 1 + ln(1 + s0) / C and
    g0 = delta2g x0^2 / (w/d)^2. Eq. 1's slope at g0 is -1 / (4 b); matching it gives
    b / g0 = s0^2 / (2 N C x0^2 (1 + s0)), the same at every cohesion strength (0.114 for
    C = 0.690, N = 190): a master curve in w/delta fixes the relative width of Fig. 2's sigmoids.
    """
    s0 = N / math.log(2.0)
    x02 = 1.0 + math.log1p(s0) / C
    g0 = delta2g * x02 / w_over_d**2
    return g0, g0 * s0**2 / (2.0 * N * C * x02 * (1.0 + s0))


def master_curve_table1(C: float = PAPER_C_SIM[0], w_over_d: float = 3.0) -> list[str]:
    """Report lines: Supplemental Table 1 beside the g0 and b its own master curve implies.

    delta^2 g per phi_c from :func:`table2_delta2g`; (g0, b) from :func:`master_curve_sigmoid`;
    the differences are in Table 1's errors."""
    t1 = data.load("table1_simulation")
    out = [
        f"| phi_c | g0, Table 1 | g0, Eq. 6 (C = {C:g}) | difference [s.e.] | b, Table 1 | "
        "b, Eq. 6 | difference [s.e.] | b/g0, Table 1 | b/g0, Eq. 6 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for phi, g0, ge, b, be in zip(
        t1["phi_c"], t1["g0"], t1["g0_err"], t1["b"], t1["b_err"], strict=True
    ):
        g0m, bm = master_curve_sigmoid(table2_delta2g(phi), C, w_over_d)
        out.append(
            f"| {phi:g} | {g0:.4g} +- {ge:.1g} | {g0m:.4g} | {(g0m - g0) / ge:+.1f} | "
            f"{b:.2g} +- {be:.1g} | {bm:.3g} | {(bm - b) / be:+.1f} | {b / g0:.3f} | "
            f"{bm / g0m:.3f} |"
        )
    return out


# -- the goals of a reproduction -----------------------------------------------------------------
def goal_check(
    fig2_fits: Sequence[Mapping[str, Any]], fig3_fits: Sequence[Mapping[str, Any]], k: float = 2.0
) -> tuple[list[str], bool]:
    """The goals of a calibration's out-of-sample check, as report lines, and whether all hold.

    Goals: g0 and b of Eq. 1 within ``k`` combined standard errors of Supplemental Table 1 at
    every phi_c (fig2's fits, rows as in ``fig2_fits.csv``); C of Eq. 6 from P_c(w/delta)
    within ``k`` combined errors of the paper's 0.690 +- 0.004; and Eq. 5 for <s> with the same
    C: the <s> fit's C within ``k`` combined errors of the P_c fit's (fig3's fits, rows as in
    ``fig3_fits.csv``, delta in units of d). Combined error: sqrt(err_model^2 + err_paper^2).
    """

    def f(row: Mapping[str, Any], key: str) -> float:
        return float(row[key])

    lines = [
        "| quantity | phi_c | this run | paper | difference [combined s.e.] | within |",
        "|---|---|---|---|---|---|",
    ]

    def add(name: str, phi: str, v: float, e: float, p: float, pe: float) -> bool:
        z = (v - p) / math.hypot(e, pe) if math.isfinite(v) and math.isfinite(e) else math.nan
        ok = bool(abs(z) <= k)  # a failed fit (NaN) is not within
        lines.append(
            f"| {name} | {phi} | {v:.4g} +- {e:.2g} | {p:.4g} +- {pe:.2g} | {z:+.1f} | "
            f"{'yes' if ok else 'no'} |"
        )
        return ok

    n = {}
    for name in ("g0", "b"):
        n[name] = sum(
            add(
                name,
                f"{f(row, 'phi_c_paper'):g}",
                f(row, name),
                f(row, name + "_err"),
                f(row, "paper_" + name),
                f(row, "paper_" + name + "_err"),
            )
            for row in sorted(fig2_fits, key=lambda r: f(r, "phi_c_paper"))
        )
    d_rows = [r for r in fig3_fits if "units of d" in str(r["x"])]
    pc = next(r for r in d_rows if r["fit"] == "P_c")
    sm = next(r for r in d_rows if r["fit"] == "s")
    ok_c = add("C from P_c (Eq. 6)", "all", f(pc, "C"), f(pc, "C_err"), *PAPER_C_SIM)
    ok_s = add(
        "C from <s> (Eq. 5), against C from P_c",
        "all",
        f(sm, "C"),
        f(sm, "C_err"),
        f(pc, "C"),
        f(pc, "C_err"),
    )
    ng = len(fig2_fits)
    ok_all = n["g0"] == ng and n["b"] == ng and ok_c and ok_s
    lines += [
        "",
        f"g0 within {k:g} s.e.: {n['g0']} of {ng}; b: {n['b']} of {ng}; "
        f"<s> fit chi2/dof = {f(sm, 'statistic'):.0f} / {int(f(sm, 'dof'))}; "
        f"all goals {'met' if ok_all else 'not met'}",
    ]
    return lines, ok_all


def write_goals(out: str | os.PathLike[str], k: float = 2.0) -> tuple[Path, bool]:
    """Write ``goals.md`` into a reproduction folder holding fig2's and fig3's fits CSVs.

    The table of :func:`goal_check` (Eq. 1's g0 and b per phi_c, C of Eq. 6 and Eq. 5 against
    the paper); returns (path, whether all goals are met)."""
    outp = Path(out)
    rows = {}
    for t in ("fig2", "fig3"):
        with open(outp / f"{t}_fits.csv", newline="") as fh:
            rows[t] = list(csv.DictReader(fh))
    lines, ok = goal_check(rows["fig2"], rows["fig3"], k)
    path = outp / "goals.md"
    head = [
        "# The reproduction against the paper's numbers",
        "",
        f"Goal: every number within {k:g} combined standard errors of the paper's "
        "(Supplemental Table 1; Fig. 3b's C = 0.690 +- 0.004; Eq. 5 with the C of Eq. 6).",
        "",
    ]
    text = "\n".join(head + lines) + "\n"
    atomic_write(path, lambda fh: fh.write(text))
    return path, ok


def analyse_fig2(rows: list[dict[str, Any]], pl: Plan) -> tuple[list[dict], list[str], dict]:
    """Eq. 1 per phi_c and g0 = k phi_c; returns (fit rows, report lines, plot data)."""
    t1 = data.load("table1_simulation")
    fits, lines, plot = [], list(TABLE_HEAD), {"curves": {}, "g0": []}
    for phi in sorted({r["phi_c_paper"] for r in rows}):
        pts = [r for r in rows if r["phi_c_paper"] == phi and np.isfinite(r["P_c"])]
        g = np.array([r["g_s"] for r in pts])
        k = np.array([r["clogs"] for r in pts])
        n = np.array([r["trials"] - r["timeouts"] for r in pts])
        sel = np.isclose(t1["phi_c"], phi)
        ref_g0 = (float(t1["g0"][sel][0]) * pl.scale, float(t1["g0_err"][sel][0]) * pl.scale)
        ref_b = (float(t1["b"][sel][0]) * pl.scale, float(t1["b_err"][sel][0]) * pl.scale)
        fit: FitResult | None
        why = ""
        try:
            fit = fit_sigmoid(g, k, n)
        except (FitError, ValueError) as e:
            fit, why = None, str(e)
        g0 = fit["g0"] if fit else None
        b = fit["b"] if fit else None
        fits.append(
            {
                "phi_c": phi * pl.scale,
                "phi_c_paper": phi,
                # trials that neither clogged nor emptied: left out of every P_c above
                "trials": sum(r["trials"] for r in rows if r["phi_c_paper"] == phi),
                "timeouts": sum(r["timeouts"] for r in rows if r["phi_c_paper"] == phi),
                "g0": g0[0] if g0 else math.nan,
                "g0_err": g0[1] if g0 else math.nan,
                "b": b[0] if b else math.nan,
                "b_err": b[1] if b else math.nan,
                "paper_g0": ref_g0[0],
                "paper_g0_err": ref_g0[1],
                "paper_b": ref_b[0],
                "paper_b_err": ref_b[1],
                # binomial deviance of the Eq. 1 fit: ~dof if P_c(g) follows Eq. 1 within the
                # binomial noise; larger means the g0, b errors (Fisher) are too small
                "deviance": fit.statistic if fit else math.nan,
                "dof": fit.dof if fit else 0,
                "note": why,
            }
        )
        red = "not comparable: reduced scene (N = 16); " if pl.quick else ""
        lines.append(cmp_row(f"g0 (phi_c = {phi:g})", g0, ref_g0, (red + why)[:120], not pl.quick))
        lines.append(cmp_row(f"b (phi_c = {phi:g})", b, ref_b, red, not pl.quick))
        plot["curves"][phi] = (g, k / np.maximum(n, 1), wilson_bars(pts), fit)
        if g0:
            plot["g0"].append((phi, g0[0], g0[1]))
    devs = [f"{f['deviance']:.1f}/{f['dof']}" for f in fits if np.isfinite(f["deviance"])]
    if devs:
        lines.append(
            "\nEq. 1 fits, binomial deviance / dof per phi_c: "
            + ", ".join(devs)
            + ". About 1 per degree of freedom if P_c(g_s) follows Eq. 1 within the binomial "
            "noise; where it is larger, the g0 and b errors above (inverse Fisher information) "
            "understate the uncertainty by about sqrt(deviance / dof)."
        )
    # g0 against phi_c, line through the origin: ours and the paper's (refitted from Table 1)
    paper_line = fit_line_origin(t1["phi_c"], t1["g0"], t1["g0_err"])
    good = [f for f in fits if np.isfinite(f["g0_err"]) and f["g0_err"] > 0]
    ours = None
    if len(good) >= 1:
        try:
            ours = fit_line_origin(
                np.array([f["phi_c_paper"] for f in good]),
                np.array([f["g0"] for f in good]) / pl.scale,
                np.array([f["g0_err"] for f in good]) / pl.scale,
            )
        except FitError:
            ours = None
    lines.append(
        cmp_row(
            "slope g0 / phi_c (w/d = 3)",
            ours["k"] if ours else None,
            paper_line["k"],
            ("not comparable: reduced scene (N = 16); " if pl.quick else "")
            + f"paper value refitted from Supp. Table 1; chi2/dof = "
            f"{paper_line.statistic:.1f}/{paper_line.dof}",
            not pl.quick,
        )
    )
    if ours is not None:
        lines.append(f"\nOur line through the origin: chi2/dof = {ours.statistic:.2f}/{ours.dof}.")
    plot["line"] = (ours, paper_line)
    return fits, lines, plot


def _master_fits(
    rows: list[dict[str, Any]], x_key: str, N: float, x_factor: float = 1.0
) -> tuple[FitResult | None, FitResult | None, str]:
    pts = [r for r in rows if np.isfinite(r["P_c"])]
    x = np.array([r[x_key] for r in pts]) * x_factor
    k = np.array([r["clogs"] for r in pts])
    n = np.array([r["trials"] - r["timeouts"] for r in pts])
    why = []
    try:
        fpc = fit_master_pc(x, k, n, N=N)
    except (FitError, ValueError) as e:
        fpc = None
        why.append(f"P_c fit: {e}")
    # Eq. 5 on points below the plateau <s> ~ N, with a positive standard error
    sp = [
        (xi, r)
        for xi, r in zip(x, pts, strict=True)
        if xi > 1 and r["s_mean"] < 0.5 * N and np.isfinite(r["s_sem"]) and r["s_sem"] > 0
    ]
    fs = None
    if sp:
        try:
            fs = fit_master_s(
                np.array([a for a, _ in sp]),
                np.array([r["s_mean"] for _, r in sp]),
                np.array([r["s_sem"] for _, r in sp]),
            )
        except (FitError, ValueError) as e:
            why.append(f"<s> fit: {e}")
    else:
        why.append("<s> fit: no point below the plateau with a standard error")
    return fpc, fs, "; ".join(why)


def analyse_fig3(rows: list[dict[str, Any]], pl: Plan) -> tuple[list[dict], list[str], dict]:
    """Master curve C from P_c(w/delta) (Eq. 6) and from <s>(w/delta) (Eq. 5)."""
    N = float(rows[0]["N"])
    lines = list(TABLE_HEAD)
    fits = []
    readings = (
        ("w/delta, delta in units of d (the same unit as w)", 1.0),
        ("w/d over the tabulated delta taken in units of R (literal reading)", 0.5),
    )
    out_fits = {}
    for label, factor in readings:
        fpc, fs, why = _master_fits(rows, "w_over_delta", N, factor)
        out_fits[factor] = (fpc, fs)
        ok = N == 190
        note = "" if ok else f"not comparable: the paper's C is for N = 190, here N = {N:g}; "
        lines.append(
            cmp_row(
                f"C from P_c, {label}",
                fpc["C"] if fpc else None,
                PAPER_C_SIM,
                (note + why)[:120],
                comparable=ok,
            )
        )
        lines.append(
            cmp_row(
                f"C from <s>, {label}",
                fs["C"] if fs else None,
                PAPER_C_SIM,
                note + "the paper uses the same C as from P_c",
                comparable=ok,
            )
        )
        for nm, f in (("P_c", fpc), ("s", fs)):
            fits.append(
                {
                    "fit": nm,
                    "x": label,
                    "trials": sum(r["trials"] for r in rows),
                    "timeouts": sum(r["timeouts"] for r in rows),
                    "C": f["C"][0] if f else math.nan,
                    "C_err": f["C"][1] if f else math.nan,
                    "statistic": f.statistic if f else math.nan,
                    "dof": f.dof if f else "",
                    "paper_C": PAPER_C_SIM[0],
                    "paper_C_err": PAPER_C_SIM[1],
                    "note": why,
                }
            )
    return fits, lines, {"fits": out_fits[1.0], "N": N}


def analyse_supp(rows: list[dict[str, Any]], pl: Plan) -> tuple[list[dict], list[str], dict]:
    """Against w/d: Eq. 6 and Eq. 5 fitted per phi_c (Supp. Table 3 lists C per phi_c)."""
    t3 = data.load("table3_simulation")
    N = float(rows[0]["N"])
    lines = list(TABLE_HEAD)
    fits, per = [], {}
    for phi in sorted({r["phi_c_paper"] for r in rows}):
        sub = [r for r in rows if r["phi_c_paper"] == phi]
        fpc, fs, why = _master_fits(sub, "w_over_d", N)
        sel = np.isclose(t3["phi_c"], phi)
        ref = (float(t3["C"][sel][0]), float(t3["C_err"][sel][0])) if sel.any() else None
        lines.append(
            cmp_row(
                f"C from <s>(w/d), phi_c = {phi:g}",
                fs["C"] if fs else None,
                ref,
                # the printed column repeats Table 1's g0, so it cannot be compared with a C
                "not comparable: Supp. Table 3 as printed repeats Table 1's g0 in its C column"
                + ("" if N == 190 else f"; N = {N:g}"),
                comparable=False,
            )
        )
        lines.append(
            cmp_row(f"C from P_c(w/d), phi_c = {phi:g}", fpc["C"] if fpc else None, None, why[:80])
        )
        per[phi] = (fpc, fs)
        for nm, f in (("P_c", fpc), ("s", fs)):
            fits.append(
                {
                    "fit": nm,
                    "phi_c_paper": phi,
                    "trials": sum(r["trials"] for r in sub),
                    "timeouts": sum(r["timeouts"] for r in sub),
                    "C": f["C"][0] if f else math.nan,
                    "C_err": f["C"][1] if f else math.nan,
                    "paper_C": ref[0] if ref else math.nan,
                    "paper_C_err": ref[1] if ref else math.nan,
                    "note": why,
                }
            )
    return fits, lines, {"per": per, "N": N}


# -- figures ----------------------------------------------------------------------------------
def plot_target(target: str, rows: list[dict[str, Any]], pdata: dict, path: Path) -> None:
    """Draw ``target``'s figure to ``path`` (PNG)."""
    plt = pyplot()
    if target == "fig2":
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        for phi, (g, p, e, fit) in pdata["curves"].items():
            line = a.errorbar(g, p, yerr=e, fmt="o", capsize=2, label=f"phi_c = {phi:g}")
            if fit is not None:
                gg = np.linspace(g.min(), g.max(), 200)
                a.plot(gg, fit.predict(gg), color=line[0].get_color())
        a.set(xlabel="g_s", ylabel="P_c", title="P_c against g_s, w/d = 3", ylim=(-0.05, 1.05))
        a.legend(fontsize=8)
        sc = pdata.get("scale", 1.0)
        if pdata["g0"]:
            phi, g0, e = (np.array(v) for v in zip(*pdata["g0"], strict=True))
            b.errorbar(
                phi,
                g0 / sc,
                yerr=e / sc,
                fmt="o",
                label="this run" + (f" (g0 / {sc:g})" if sc != 1 else ""),
            )
        ours, paper = pdata["line"]
        t1 = data.load("table1_simulation")
        b.errorbar(
            t1["phi_c"],
            t1["g0"],
            yerr=t1["g0_err"],
            fmt="s",
            mfc="none",
            label="paper (Supp. Table 1)",
        )
        xx = np.linspace(0, 2.2e-4, 50)
        b.plot(xx, paper.predict(xx), ":", color="gray")
        if ours is not None:
            b.plot(xx, ours.predict(xx), "-")
        b.set(xlabel="phi_c", ylabel="g0", title="g0 against phi_c")
        b.legend(fontsize=8)
    else:
        key = "w_over_delta" if target == "fig3" else "w_over_d"
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        phis = sorted({r["phi_c_paper"] for r in rows})
        for j, phi in enumerate(phis):
            sub = [r for r in rows if r["phi_c_paper"] == phi and np.isfinite(r["P_c"])]
            x = np.array([r[key] for r in sub])
            if target == "supp":  # the same w/d for every phi_c: shift the markers apart
                x = x + 0.02 * (j - (len(phis) - 1) / 2)
            a.errorbar(
                x,
                [r["P_c"] for r in sub],
                yerr=wilson_bars(sub),
                fmt="o",
                capsize=2,
                label=f"phi_c = {phi:g}",
            )
            b.errorbar(
                x,
                [r["s_mean"] for r in sub],
                yerr=[r["s_sem"] for r in sub],
                fmt="o",
                capsize=2,
                label=f"phi_c = {phi:g}",
            )
        N = pdata["N"]
        allx = np.array([r[key] for r in rows])
        xx = np.linspace(max(1.01, allx.min()), allx.max(), 200)
        if target == "fig3":
            fpc, fs = pdata["fits"]
            if fpc is not None:
                a.plot(xx, fpc.predict(xx), "k-", label=f"Eq. 6, C = {fpc.value[0]:.3f}")
                b.plot(xx, master_s(xx, fpc.value[0]), "k-", label="Eq. 5, same C")
            if fs is not None:
                b.plot(xx, fs.predict(xx), "k:", label=f"Eq. 5 fit, C = {fs.value[0]:.3f}")
            b.set_ylim(0.5, 5 * N)
            b.legend(fontsize=8)
        b.axhline(N, ls="--", color="gray")
        a.set(xlabel=key.replace("_over_", "/"), ylabel="P_c", ylim=(-0.05, 1.05))
        b.set(xlabel=key.replace("_over_", "/"), ylabel="<s>", yscale="log")
        a.legend(fontsize=8)
    fig.tight_layout()
    save_png(fig, path)


# -- the driver -------------------------------------------------------------------------------
def reproduce(
    target: str,
    out: str | os.PathLike[str],
    trials: int | None = None,
    quick: bool = False,
    *,
    preset: str = "paper",
    command: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    sizes: Sequence[int] | None = None,
    run: RunConfig | None = None,
) -> Reproduction:
    """Run (or resume) ``target``'s sweep into ``out``, fit, draw and write the report.

    Args:
        target: ``"fig2"``, ``"fig3"``, ``"supp"``, or ``"pcn"`` (P_c(N), beyond the paper:
            :func:`cohesive_hopper.campaigns.pcn.reproduce_pcn`, which takes ``sizes``).
        out: output folder (created if missing; its parent must exist).
        trials: trials per point (default 100, as in the paper; 8 with ``quick``).
        quick: the reduced scene (module doc).
        preset: the parameter preset (:func:`cohesive_hopper.model.presets.get`).
        command: the command line to quote in the report.
        overrides: parameters set on the preset for every point (see :func:`plan`).
        run: how to run the trials (:class:`~cohesive_hopper.campaigns.run_config.RunConfig`;
            default ``RunConfig()``); its store defaults to ``out/results.sqlite``, shared by
            the targets.

    Raises:
        ValueError: before any work, for a bad argument or an ``out`` that is a file, has no
            parent folder, or cannot be written.
    """
    run = as_run_config(run)
    if target == "pcn":
        return reproduce_pcn(
            out,
            trials,
            quick,
            preset=preset,
            command=command,
            overrides=overrides,
            sizes=sizes,
            run=run,
        )
    if sizes is not None:
        raise ValueError("sizes belongs to the pcn target only")
    pl = plan(target, trials, quick, preset, overrides)
    backend = run.resolved_backend
    outp = prepare_out(out, f"{target}_report.md")
    run = run.with_default_store(outp / "results.sqlite")
    t0 = time.perf_counter()
    summary = run_sweep(pl.base, pl.points, pl.trials, run=run)
    db_path = run.store
    with ResultStore(db_path, readonly=True) as db:
        rows = collect(db, pl, backend)
    analyse = {"fig2": analyse_fig2, "fig3": analyse_fig3, "supp": analyse_supp}[target]
    fits, lines, pdata = analyse(rows, pl)
    pdata["scale"] = pl.scale
    points_csv, fits_csv = outp / f"{target}_points.csv", outp / f"{target}_fits.csv"
    write_csv(points_csv, rows)
    write_csv(fits_csv, fits)
    fig_path: Path | None = outp / f"{target}.png"
    fig_note = ""
    try:
        plot_target(target, rows, pdata, fig_path)
    except ImportError as e:
        fig_path, fig_note = None, str(e)
    wall = time.perf_counter() - t0
    report = outp / f"{target}_report.md"
    _write_report(report, pl, rows, lines, summary, wall, backend, command, fig_path, fig_note)
    return Reproduction(
        target=target,
        report=report,
        points_csv=points_csv,
        fits_csv=fits_csv,
        figure=fig_path,
        summary=summary,
        timeouts=sum(r["timeouts"] for r in rows),
    )


def _write_report(
    path: Path,
    pl: Plan,
    rows: list[dict[str, Any]],
    lines: list[str],
    summary: SweepSummary,
    wall: float,
    backend: str,
    command: str | None,
    fig: Path | None,
    fig_note: str,
) -> None:
    b = pl.base
    n_to = sum(r["timeouts"] for r in rows)
    n_all = sum(r["trials"] for r in rows)
    txt = [f"# Reproduction of {pl.target}", ""]
    notes = list(pl.notes)
    if n_to:
        # P_c counts only trials that ended; timeouts that are secretly slow clogs (or slow
        # flows) bias it, so the reader must see them before any number
        notes.append(
            f"WARNING: {n_to} of {n_all} trials timed out (max_time "
            f"{b.protocol.max_time:g}); P_c = clogs / (trials - timeouts) leaves them out, "
            f"which biases it if they would have clogged: see the timeouts column below."
        )
    txt += [f"> {n}" for n in notes]
    if notes:
        txt.append("")
    txt += [
        f"- command: `{command}`" if command else "- command: (called from Python)",
        f"- code version {__version__}, backend `{backend}`; N = {b.droplets.n}, "
        f"integrator {b.numerics.integrator}, dt = {b.numerics.dt:g} t0, solver "
        f"{b.numerics.solver}, clog at max speed < {b.protocol.clog_speed:g} g_s, "
        f"max_time {b.protocol.max_time:g}",
        f"- {summary.points} points x {pl.trials} trials; this call ran {summary.ran} trials "
        f"({summary.skipped} found stored) in {wall:.0f} s wall time",
        f"- timeouts (neither emptied nor clogged by max_time, left out of P_c, counted per "
        f"point below): {n_to} of {n_all} trials",
        "- delta from the equilibrium reading of F_c, in units of d "
        "(cohesive_hopper.model.cohesion.delta_over_d)",
        "",
        "## Fitted numbers beside the paper's",
        "",
        "Difference: (this run - paper) / sqrt(err^2 + err_paper^2); in parentheses where the "
        "two numbers do not describe the same system.",
        "",
    ]
    if pl.scale != 1.0 and pl.target == "fig2":
        txt += [
            f"(paper values of g0 and b multiplied by the quick scale {pl.scale:g}; phi_c "
            "labels are the paper's)",
            "",
        ]
    txt += lines
    if pl.target in ("fig2", "fig3"):
        txt += [
            "",
            "## The paper's own numbers, checked against each other",
            "",
            "At g0 the paper has P_c = 1/2; its master curve should agree there. "
            "The delta unit that makes it agree is the one the paper used:",
            "",
        ]
        txt += published_check()
        txt += [
            "",
            "Over Fig. 2's sigmoids (w/d = 3) the same master curve implies an Eq. 1 of its own "
            "at each phi_c; set beside Supplemental Table 1:",
            "",
        ]
        txt += master_curve_table1()
    txt += [
        "",
        "## Points",
        "",
        "| w/d | phi_c | g_s | delta/d | w/delta | trials | clogs | timeouts | P_c | <s> |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        txt.append(
            f"| {r['w_over_d']:g} | {r['phi_c']:.3g} | {r['g_s']:.4g} | {r['delta_over_d']:.3f} "
            f"| {r['w_over_delta']:.3f} | {r['trials']} | {r['clogs']} | {r['timeouts']} | "
            f"{fmt(r['P_c'], r['P_c_err'])} | {fmt(r['s_mean'], r['s_sem'])} |"
        )
    txt += [
        "",
        "P_c = clogs / (trials - timeouts). "
        "P_c errors in this table: Poisson, sqrt(clogs)/trials (the paper's); the figure draws "
        "the Wilson 68 % interval (P_c_lo, P_c_hi in the points CSV). <s>: mean +- standard "
        "error, with s = N for a hopper that emptied.",
        "",
        f"Figure: `{fig.name}`" if fig else f"Figure not drawn: {fig_note}",
        "",
    ]
    atomic_write(path, lambda fh: fh.write("\n".join(txt)))
