"""Calibration of the depletion parameters (a, kT) against the paper's Supplemental Tables 1 and 2.

The paper gives the cohesion of its simulations only through phi_c and the cohesive lengths of
Supplemental Table 2 (right, 19 entries delta(phi_c, g_s) in units of d); it does not give the
micelle radius a or kT. Clogging depends on the range a at a fixed F_c, so a and kT are fitted
to Table 2 *and* to Supplemental Table 1 (right: g0 and b of Eq. 1 at the four phi_c):

* **Table 2.** delta = sqrt(F_c / (rho g_s pi R)) / 2 with F_c the calibration's reading of the
  pair force (:mod:`cohesive_hopper.model.cohesion`). The table prints three significant figures, so
  each entry carries a rounding error, uniform over +-half a unit of its last digit (standard
  deviation u / sqrt(3)); chi2_T2 = sum ((delta_model - delta_table) / sd)^2 over the 19 entries.
  At a given a the kT that minimises chi2_T2 (:func:`kT_from_table2`, Brent's method in log kT)
  is "kT set by Table 2".
* **Table 1.** At each candidate (a, kT) the model's trials run at Fig. 2's points (w/d = 3, the
  g_s of Table 2 at each phi_c); Eq. 1 is fitted to the clog counts by binomial maximum likelihood
  (:func:`cohesive_hopper.analysis.fit_sigmoid`), and
  chi2_T1 = sum over phi_c of r^T (C_model + C_paper)^-1 r, r = (g0 - g0_paper, b - b_paper),
  with C_model the fit's covariance (g0 and b correlated) and C_paper the table's errors squared.
* **Beside it**, the binomial deviance of each candidate's trial outcomes against Table 1's own
  Eq. 1 (:func:`cohesive_hopper.analysis.binomial_deviance`, one degree of freedom per point):
  the likelihood of the outcomes if P_c(g) were the paper's sigmoid, without a fit of their own.
* **Profile.** chi2 = chi2_T1 + chi2_T2 is profiled over a on a grid: with ``kt="table"`` kT is
  Table 2's at each a; with ``kt="free"`` kT also runs over factors of F_c (``force_factors``) and
  is profiled out by a parabola in log F_c. The estimate of a (and its one-sigma error, from
  Delta chi2 = 1) comes from a parabola in log a through the lowest grid points, fitted with
  :func:`scipy.optimize.curve_fit`. An estimate at the edge of the grid is reported as a bound.

The trials run through :func:`cohesive_hopper.campaigns.sweep.run_sweep` into one result store, so a
killed calibration resumes where it stopped and runs on a Dask cluster unchanged (``scheduler``).
Every candidate's parameters carry ``interactions.calibration = "custom"`` and their own a and kT,
so each candidate is its own point in the store.

``quick=True`` runs the reduced scene of :mod:`cohesive_hopper.campaigns.reproduce` (N = 16, g_s and
phi_c scaled by 3, the paper's g0 and b scaled with them) with few trials: it exercises the
machinery in minutes and is *not* the calibration; its report says so.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .._version import __version__
from ..analysis import ProfileEstimate, binomial_deviance, profile_minimum, sigmoid
from ..analysis.table_fits import (
    PhiFit,
    birge_ratio,
    combined_minimum,
    custom_interactions,
    kT_from_table2,
    table1,
    table1_chi2,
    table2,
    table2_chi2,
    table2_minimum,
    table2_profile,
)
from ..model.checks import check_choice, check_int, check_real
from ..model.cohesion import READINGS, cohesion_force, kT_for_force
from ..model.params import Interactions, Params
from .campaign import QUICK_SCALE, QUICK_SCENE, preset_scene, pyplot, save_png, write_csv
from .run_config import RunConfig, as_run_config
from .store import ResultStore, atomic_write
from .sweep import SweepSummary, expand_grid, run_sweep

#: default grid of micelle radii [R]
A_GRID = (0.01, 0.02, 0.046, 0.1, 0.2)
#: default factors on F_c for ``kt="free"``
FORCE_FACTORS = (0.55, 0.75, 1.0)
KT_MODES = ("table", "free")
QUICK_A_GRID = (0.046, 0.1)
QUICK_TRIALS = 12


def table1_estimate(results: Sequence[CandidateResult]) -> ProfileEstimate:
    """Minimum over a of the Table 1 part alone (kT set by Table 2; F_c factor 1).

    A parabola in log a through the lowest grid points (:func:`profile_minimum`): what Table 1
    alone says of a, to set beside Table 2's own minimum (:func:`table2_minimum`)."""
    rs = sorted((r for r in results if r.candidate.factor == 1.0), key=lambda r: r.candidate.a)
    return profile_minimum([r.candidate.a for r in rs], [r.chi2_t1 for r in rs])


# -- plan and analysis -----------------------------------------------------------------------
@dataclass(frozen=True)
class Candidate:
    """One (a, kT) the calibration runs trials at.

    Attributes:
        a: micelle radius [R]; kT: thermal energy [force * length].
        factor: F_c over Table 2's F_c at this a (1 for ``kt="table"``).
        chi2_t2: chi2_T2 of this (a, kT).
    """

    a: float
    kT: float
    factor: float
    chi2_t2: float

    def changes(self) -> dict[str, Any]:
        """The parameter changes of this candidate (names as in :meth:`Params.updated`)."""
        return {"interactions.a": self.a, "kT": self.kT, "calibration": "custom"}


@dataclass(frozen=True)
class CalibrationPlan:
    """What a calibration runs: base parameters, candidates, Fig. 2's points, trials."""

    base: Params
    candidates: list[Candidate]
    fig2: list[tuple[float, float]]
    trials: int
    quick: bool
    scale: float
    kt: str
    reading: str
    notes: list[str] = field(default_factory=list)

    def points(self) -> list[dict[str, Any]]:
        """Every sweep point: candidates x Fig. 2's (phi_c, g_s), scaled in quick mode."""
        out = []
        for c in self.candidates:
            for phi, g in self.fig2:
                pt = dict(c.changes())
                pt.update({"w_over_d": 3.0, "phi_c": phi * self.scale, "g_s": g * self.scale})
                out.append(pt)
        return out


def plan(
    a_values: Sequence[float] | None = None,
    kt: str = "table",
    force_factors: Sequence[float] = FORCE_FACTORS,
    trials: int | None = None,
    quick: bool = False,
    preset: str = "fast",
    reading: str = "equilibrium",
    overrides: Mapping[str, Any] | None = None,
) -> CalibrationPlan:
    """The candidates and points of a calibration (validated before any work).

    Args:
        a_values: micelle radii [R] (default :data:`A_GRID`, :data:`QUICK_A_GRID` if quick).
        kt: ``"table"`` (kT from Table 2 at each a) or ``"free"`` (also F_c x ``force_factors``).
        force_factors: factors on F_c for ``kt="free"``.
        trials: trials per point (default 100, :data:`QUICK_TRIALS` if quick).
        quick: the reduced scene (module doc).
        preset: parameter preset of the trials.
        reading: which pair force F_c is (:data:`cohesive_hopper.model.cohesion.READINGS`).
        overrides: parameters set on the preset for every point.
    """
    check_choice("kt", kt, KT_MODES)
    check_choice("reading", reading, READINGS)
    if a_values is None:
        a_values = QUICK_A_GRID if quick else A_GRID
    a_values = [check_real("a", a, 0.0, 0.5, lo_open=True) for a in a_values]
    if not a_values:
        raise ValueError("a_values must hold at least one micelle radius")
    factors = (
        [check_real("force factor", f, 0.05, 5.0) for f in force_factors] if kt == "free" else [1.0]
    )
    if not factors:
        raise ValueError("force_factors must hold at least one factor")
    if trials is None:
        trials = QUICK_TRIALS if quick else 100
    trials = check_int("trials", trials, 1, None)
    base, scale = preset_scene(preset, quick)
    notes: list[str] = []
    if quick:
        notes.append(
            "QUICK MODE: this is NOT the calibration. Reduced scene ("
            + ", ".join(f"{k} = {v}" for k, v in QUICK_SCENE.items())
            + f"), g_s and phi_c x {QUICK_SCALE:g} and the paper's g0 and b scaled with them, "
            f"{trials} trials per point: it exercises the machinery only."
        )
    if overrides:
        base = base.updated(dict(overrides))
        notes.append("set on the preset: " + ", ".join(f"{k} = {v}" for k, v in overrides.items()))
    cands: list[Candidate] = []
    for a in sorted(set(a_values)):
        kT0, _ = kT_from_table2(a, reading, base.interactions)
        f0 = cohesion_force(custom_interactions(base.interactions, a, kT0, 1e-4), reading=reading)
        for fac in factors:
            kT = (
                kT0
                if fac == 1.0
                else kT_for_force(
                    custom_interactions(base.interactions, a, kT0, 1e-4),
                    a,
                    fac * f0,
                    reading=reading,
                )
            )
            cands.append(Candidate(a, kT, fac, table2_chi2(a, kT, reading, base.interactions)))
    phi, g, _, _ = table2()
    fig2 = sorted(zip(phi.tolist(), g.tolist(), strict=True))
    pl = CalibrationPlan(base, cands, fig2, trials, quick, scale, kt, reading, notes)
    expand_grid(base, pl.points())  # every point valid before any work
    return pl


@dataclass(frozen=True)
class CandidateResult:
    """The fits of one candidate: Eq. 1 per phi_c, chi2_T1, chi2_T2 and their sum."""

    candidate: Candidate
    fits: list[PhiFit]
    chi2_t1: float
    chi2: float
    dof_t1: int
    #: binomial deviance of the trial outcomes against Table 1's own Eq. 1 (all points)
    deviance_t1: float = math.nan
    #: points in that deviance
    points: int = 0


def analyse(
    outcomes: Mapping[Candidate, Mapping[tuple[float, float], tuple[int, int]]],
    scale: float = 1.0,
    t2_weight: float = 1.0,
    reading: str = "equilibrium",
    base: Interactions | None = None,
) -> tuple[list[CandidateResult], ProfileEstimate, ProfileEstimate | None]:
    """Fit every candidate and profile chi2 over a (and over F_c when several factors ran).

    Args:
        outcomes: candidate -> {(phi_c unscaled, g_s): (clogs, trials)}.
        scale: the g scale of the run (quick mode), applied to Table 1.
        t2_weight: factor on chi2_T2: 1 / Birge ratio^2 (:func:`birge_ratio`) to inflate
            Table 2's rounding errors to the model's reach, 0 for the Table 1 part alone.
        reading, base: the F_c reading and base interactions of chi2_T2 (as in :func:`plan`).

    Returns:
        (per-candidate results, estimate of a, estimate of the F_c factor or None).
        With kT set by Table 2 (one factor, 1, per a) and ``t2_weight`` > 0, the estimate of a
        is :func:`combined_minimum` (chi2_T2 exact between the grid points); otherwise a
        parabola through the lowest grid points of the profile (:func:`profile_minimum`).
        A failed Eq. 1 fit makes that candidate's chi2 infinite (reported, not hidden).
    """
    paper = table1(scale)
    results: list[CandidateResult] = []
    for cand, pts in outcomes.items():
        # the binomial likelihood of the outcomes under Table 1's sigmoids, against the
        # saturated model: what the trials say of the paper's Eq. 1 without a fit of their own
        keys = sorted(pts)
        kk = np.array([pts[q][0] for q in keys], float)
        nn = np.array([pts[q][1] for q in keys], float)
        pp = np.array([sigmoid(np.array(g), paper[phi][0], paper[phi][2]) for phi, g in keys])
        dev = binomial_deviance(kk, nn, np.clip(pp, 1e-300, 1.0 - 1e-16))
        fits = []
        for phi in sorted({p for p, _ in pts}):
            gs = sorted(g for p, g in pts if p == phi)
            k = np.array([pts[(phi, g)][0] for g in gs])
            n = np.array([pts[(phi, g)][1] for g in gs])
            f = table1_chi2(np.array(gs), k, n, paper[phi])
            fits.append(dataclasses.replace(f, phi_c=phi))
        c1 = (
            float(sum(f.chi2 for f in fits)) if all(np.isfinite(f.chi2) for f in fits) else math.inf
        )
        total = c1 + t2_weight * cand.chi2_t2
        results.append(CandidateResult(cand, fits, c1, total, 2 * len(fits), dev, len(keys)))
    # profile over the force factor at each a, then over a
    by_a: dict[float, list[CandidateResult]] = {}
    for r in results:
        by_a.setdefault(r.candidate.a, []).append(r)
    prof_a, prof_c = [], []
    fac_est = None
    for a, rs in sorted(by_a.items()):
        if len(rs) >= 3:
            est = profile_minimum([r.candidate.factor for r in rs], [r.chi2 for r in rs])
            prof_c.append(est.chi2_min if est.bracketed else min(r.chi2 for r in rs))
        else:
            prof_c.append(min(r.chi2 for r in rs))
        prof_a.append(a)
    table_kt = all(len(rs) == 1 and rs[0].candidate.factor == 1.0 for rs in by_a.values())
    if table_kt and t2_weight > 0:
        t1 = [by_a[a][0].chi2_t1 for a in prof_a]
        a_est = combined_minimum(prof_a, t1, t2_weight, reading, base)
    else:
        a_est = profile_minimum(prof_a, prof_c)
    if any(len(rs) >= 3 for rs in by_a.values()):
        best_a = min(by_a, key=lambda a: min(r.chi2 for r in by_a[a]))
        rs = by_a[best_a]
        fac_est = profile_minimum([r.candidate.factor for r in rs], [r.chi2 for r in rs])
    return results, a_est, fac_est


def profile_table(results: Sequence[CandidateResult]) -> list[dict[str, Any]]:
    """One row per candidate (a, kT, F_c factor, chi2 parts, Eq. 1 fits per phi_c)."""
    rows = []
    for r in sorted(results, key=lambda r: (r.candidate.a, r.candidate.factor)):
        row: dict[str, Any] = {
            "a": r.candidate.a,
            "kT": r.candidate.kT,
            "F_c_factor": r.candidate.factor,
            "chi2_T2": r.candidate.chi2_t2,
            "chi2_T1": r.chi2_t1,
            "dof_T1": r.dof_t1,
            "chi2": r.chi2,
            "deviance_T1": r.deviance_t1,
            "points": r.points,
        }
        for f in r.fits:
            tag = f"{f.phi_c:g}"
            row.update(
                {
                    f"g0[{tag}]": f.g0,
                    f"g0_err[{tag}]": f.g0_err,
                    f"b[{tag}]": f.b,
                    f"b_err[{tag}]": f.b_err,
                }
            )
        rows.append(row)
    return rows


# -- running ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class CalibrationOutput:
    """Where a calibration wrote its results, and what ran."""

    report: Path
    table: Path
    figure: Path | None
    summary: SweepSummary
    a: ProfileEstimate
    factor: ProfileEstimate | None


def collect(store: ResultStore, pl: CalibrationPlan, backend: str) -> dict:
    """candidate -> {(phi_c, g_s): (clogs, trials ended)} from the stored trials of ``pl``."""
    out: dict[Candidate, dict[tuple[float, float], tuple[int, int]]] = {}
    pts = expand_grid(pl.base, pl.points())
    i = 0
    for cand in pl.candidates:
        d: dict[tuple[float, float], tuple[int, int]] = {}
        for phi, _ in pl.fig2:
            pt = pts[i]
            i += 1
            res = [t.result for t in store.trials(pt.key, backend) if t.trial < pl.trials]
            ended = [r for r in res if r.status != "timeout"]
            g = pt.params.gravity.g_s
            d[(phi, g)] = (sum(r.clogged for r in ended), len(ended))
        out[cand] = d
    return out


def calibrate(
    out: str | os.PathLike[str],
    a_values: Sequence[float] | None = None,
    kt: str = "table",
    force_factors: Sequence[float] = FORCE_FACTORS,
    trials: int | None = None,
    quick: bool = False,
    preset: str = "fast",
    reading: str = "equilibrium",
    *,
    command: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    run: RunConfig | None = None,
) -> CalibrationOutput:
    """Run (or resume) a calibration into the folder ``out`` and write its report.

    Writes ``calibration.sqlite`` (the result store, unless ``run.store`` names another),
    ``calibration.csv`` (the profile table), ``calibration.png`` (the profile over a and g0, b
    against phi_c; extra ``plot``) and ``calibration_report.md``; the last three each through a
    temporary file renamed over it, so a kill or a full disk leaves the previous file, never a
    truncated one. Arguments as in :func:`plan`; ``command`` is quoted in the report; ``run``:
    how to run the trials (:class:`~cohesive_hopper.campaigns.run_config.RunConfig`, default
    ``RunConfig()``).
    """
    run = as_run_config(run)
    pl = plan(a_values, kt, force_factors, trials, quick, preset, reading, overrides)
    backend = run.resolved_backend
    outp = Path(out)
    if not outp.parent.is_dir():
        raise ValueError(f"out: parent folder {str(outp.parent)!r} does not exist")
    outp.mkdir(exist_ok=True)
    if not os.access(outp, os.W_OK):
        raise ValueError(f"out: folder {str(outp)!r} is not writable")
    run = run.with_default_store(outp / "calibration.sqlite")
    db_path = run.store
    t0 = time.perf_counter()
    summary = run_sweep(pl.base, pl.points(), pl.trials, run=run)
    with ResultStore(db_path) as db:
        outcomes = collect(db, pl, backend)
    # the store holds scaled g_s; Table 1 is scaled the same way
    results, a_est, f_est = analyse(
        outcomes,
        pl.scale,
        1.0 / birge_ratio(pl.reading) ** 2,
        pl.reading,
        pl.base.interactions,
    )
    # every file goes through a temporary file and a rename (campaign.write_csv, save_png,
    # store.atomic_write): a kill or a full disk mid-write leaves the previous file, never a
    # truncated one beside a report that names it
    rows = profile_table(results)
    table = outp / "calibration.csv"
    write_csv(table, rows)
    fig: Path | None = outp / "calibration.png"
    fig_note = ""
    try:
        plot(results, pl, fig)
    except ImportError as e:
        fig, fig_note = None, str(e)
    report = outp / "calibration_report.md"
    _report(
        report,
        pl,
        results,
        a_est,
        f_est,
        summary,
        time.perf_counter() - t0,
        backend,
        command,
        fig,
        fig_note,
    )
    return CalibrationOutput(report, table, fig, summary, a_est, f_est)


def plot(results: Sequence[CandidateResult], pl: CalibrationPlan, path: Path) -> None:
    """The chi2 profile over a (left) and g0, b against phi_c beside Table 1 (right), written
    atomically (:func:`cohesive_hopper.campaigns.campaign.save_png`): a failed write keeps the
    previous figure."""
    plt = pyplot()
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(14, 4))
    table_kt = all(r.candidate.factor == 1.0 for r in results)
    for fac in sorted({r.candidate.factor for r in results}):
        rs = sorted((r for r in results if r.candidate.factor == fac), key=lambda r: r.candidate.a)
        a = [r.candidate.a for r in rs]
        tag = "" if table_kt else f", F_c x {fac:g}"
        # with kT set by Table 2 the curves between the points are drawn below, not lines
        style = ("o", "s") if table_kt else ("o-", "s:")
        ax.plot(a, [r.chi2 for r in rs], style[0], color="C0", label="total" + tag)
        ax.plot(a, [r.chi2_t1 for r in rs], style[1], color="C1", label="Table 1 part" + tag)
    rs = sorted((r for r in results if r.candidate.factor == 1.0), key=lambda r: r.candidate.a)
    ax.plot(
        [r.candidate.a for r in rs], [r.candidate.chi2_t2 for r in rs], "k^", label="Table 2 part"
    )
    if len(rs) >= 2:
        # Table 2's part is exact between the grid points; Table 1's is the spline of the
        # estimate (combined_minimum), the total their sum
        from scipy.interpolate import CubicSpline

        av = np.geomspace(rs[0].candidate.a, rs[-1].candidate.a, 120)
        t2 = np.array([table2_profile(x, pl.reading, pl.base.interactions) for x in av])
        ax.plot(av, t2, "k--", lw=0.8, label="Table 2, exact")
        t1 = [r.chi2_t1 for r in rs]
        if table_kt and len(rs) >= 3 and all(np.isfinite(t1)):
            sp = CubicSpline(np.log([r.candidate.a for r in rs]), t1)
            t1s = np.maximum(sp(np.log(av)), 1e-1)
            ax.plot(av, t1s, ":", color="C1", lw=1.0, label="Table 1, spline")
            ax.plot(av, t1s + t2, "-", color="C0", lw=1.0, label="total")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("micelle radius a [R]")
    ax.set_ylabel("chi2")
    ax.legend(fontsize=7)
    paper = table1(pl.scale)
    phis = sorted(paper)
    for xx, name, idx in ((bx, "g0", 0), (cx, "b", 2)):
        xx.errorbar(
            phis,
            [paper[p][idx] for p in phis],
            yerr=[paper[p][idx + 1] for p in phis],
            fmt="ks",
            capsize=3,
            label="paper (Supp. Table 1)",
        )
        for r in results:
            v = [getattr(f, name) for f in r.fits]
            e = [getattr(f, name + "_err") for f in r.fits]
            xx.errorbar(
                [f.phi_c for f in r.fits],
                v,
                yerr=e,
                fmt="o-",
                capsize=2,
                alpha=0.8,
                label=f"a = {r.candidate.a:g}, F_c x {r.candidate.factor:g}",
            )
        xx.set_xlabel("phi_c")
        xx.set_ylabel(name + (" (scaled)" if pl.quick else ""))
        # undetermined fits carry huge error bars: keep the axis on the physical range
        xx.set_ylim(0.0, 2.5 * max(paper[p][idx] for p in phis))
    cx.legend(fontsize=7)
    if pl.quick:
        fig.suptitle("QUICK MODE (reduced scene): not the calibration")
    fig.tight_layout()
    save_png(fig, path, dpi=110)


def _fmt_est(e: ProfileEstimate, name: str) -> str:
    if e.bracketed:
        return (
            f"{name} = {e.value:.4g} (-{e.err_lo:.2g} / +{e.err_hi:.2g}), "
            f"chi2_min = {e.chi2_min:.1f}"
        )
    return (
        f"{name}: not bracketed ({e.note}); best grid point {e.value:.4g}, chi2 = {e.chi2_min:.1f}"
    )


def _report(
    path: Path,
    pl: CalibrationPlan,
    results: Sequence[CandidateResult],
    a_est: ProfileEstimate,
    f_est: ProfileEstimate | None,
    summary: SweepSummary,
    wall: float,
    backend: str,
    command: str | None,
    fig: Path | None,
    fig_note: str,
) -> None:
    txt = ["# Calibration of the depletion parameters (a, kT)", ""]
    txt += [f"> {n}" for n in pl.notes]
    txt += [
        "",
        f"- command: `{command}`" if command else "- called from Python",
        f"- cohesive-hopper {__version__}, backend {backend}; kT mode `{pl.kt}`, F_c reading "
        f"`{pl.reading}`; {len(pl.candidates)} candidates x {len(pl.fig2)} points x {pl.trials} "
        f"trials; this call ran {summary.ran} trials ({summary.skipped} already stored) in "
        f"{wall:.0f} s",
        "- chi2 = chi2_T1 (g0 and b of Eq. 1 against Supp. Table 1, both errors, 8 numbers) + "
        "chi2_T2 / B^2 (19 deltas of Supp. Table 2 against their rounding error, inflated by "
        f"the Birge ratio B = {birge_ratio(pl.reading):.3f} of Table 2's own best fit: "
        "a = {:.4g}, kT = {:.4g}, chi2 = {:.1f} / {})".format(*table2_minimum(pl.reading)),
        "",
        "## Estimates",
        "",
        "- " + _fmt_est(a_est, "a [R]"),
    ]
    if pl.kt == "table":
        t1 = table1_estimate(results)
        a2, k2, c2, d2 = table2_minimum(pl.reading)
        txt += [
            "- Table 1 alone (kT set by Table 2 at each a): " + _fmt_est(t1, "a [R]"),
            f"- Table 2 alone: a [R] = {a2:.4g}, kT = {k2:.4g}, chi2_T2 = {c2:.1f} / {d2} dof",
        ]
        best = min(results, key=lambda r: r.chi2)
        if np.isfinite(best.chi2_t1):
            p_t1 = float(stats.chi2.sf(best.chi2_t1, best.dof_t1))
            txt.append(
                f"- at the best candidate (a = {best.candidate.a:.4g}): chi2_T1 = "
                f"{best.chi2_t1:.1f} for {best.dof_t1} numbers of Table 1, p = {p_t1:.2g}"
            )
    if f_est is not None:
        txt.append("- at the best a: " + _fmt_est(f_est, "F_c / F_c(Table 2)"))
    txt += [
        "",
        "## Profile",
        "",
        "| a | kT | F_c factor | chi2_T2 | chi2_T1 (dof) | chi2 | binomial deviance against "
        "Table 1's Eq. 1 (points) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(results, key=lambda r: (r.candidate.a, r.candidate.factor)):
        c = r.candidate
        txt.append(
            f"| {c.a:g} | {c.kT:.4g} | {c.factor:g} | {c.chi2_t2:.1f} | {r.chi2_t1:.1f} "
            f"({r.dof_t1}) | {r.chi2:.1f} | {r.deviance_t1:.0f} ({r.points}) |"
        )
    txt += [
        "",
        "## Eq. 1 per candidate",
        "",
        "| a | F_c factor | phi_c | g0 | b | paper g0 | paper b | chi2 | note |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    paper = table1(pl.scale)
    for r in sorted(results, key=lambda r: (r.candidate.a, r.candidate.factor)):
        for f in r.fits:
            p = paper[f.phi_c]
            txt.append(
                f"| {r.candidate.a:g} | {r.candidate.factor:g} | {f.phi_c:g} | "
                f"{f.g0:.3e} +- {f.g0_err:.1e} | {f.b:.2e} +- {f.b_err:.1e} | {p[0]:.3e} +- "
                f"{p[1]:.1e} | {p[2]:.2e} +- {p[3]:.1e} | {f.chi2:.1f} | {f.note[:60]} |"
            )
    txt.append("")
    txt.append(f"![profile]({fig.name})" if fig is not None else f"(no figure: {fig_note})")
    text = "\n".join(txt) + "\n"
    atomic_write(path, lambda fh: fh.write(text))
