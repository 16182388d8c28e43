"""Calibration of the depletion parameters (a, kT) against the paper's Supplemental Tables 1 and 2.

The paper gives the cohesion of its simulations only through phi_c and the cohesive lengths of
Supplemental Table 2 (right, 19 entries delta(phi_c, g_s) in units of d); it does not give the
micelle radius a or kT. Clogging depends on the range a at a fixed F_c, so a and kT are fitted
to Table 2 *and* to Supplemental Table 1 (right: g0 and b of Eq. 1 at the four phi_c):

* **Table 2.** delta = sqrt(F_c / (rho g_s pi R)) / 2 with F_c the calibration's reading of the
  pair force (:mod:`cohesive_hopper.model.cohesion`). The table prints three significant figures, so
  each entry carries a rounding error, uniform over +-half a unit of its last digit (standard
  deviation u / sqrt(3)); chi2_T2 = sum ((delta_model - delta_table) / sd)^2 over the 19 entries.
  At a given a the kT that minimises chi2_T2
  (:func:`~cohesive_hopper.analysis.table_fits.kT_from_table2`, Brent's method in log kT) is "kT
  set by Table 2".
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
killed calibration resumes where it stopped and runs on a Dask cluster unchanged
(``RunConfig(scheduler=...)``).
Every candidate's parameters carry ``interactions.calibration = "custom"`` and their own a and kT,
so each candidate is its own point in the store.

``quick=True`` runs the reduced scene of :mod:`cohesive_hopper.campaigns.reproduce` (N = 16, g_s and
phi_c scaled by 3, the paper's g0 and b scaled with them) with few trials: it exercises the
machinery in minutes and is *not* the calibration; its report says so.

The statistics are the analysis layer's (:mod:`cohesive_hopper.analysis.table_fits`,
:mod:`cohesive_hopper.analysis.profile`); the package holds the campaign:
:mod:`~cohesive_hopper.campaigns.calibrate.candidates` (the plan and the stored outcomes),
:mod:`~cohesive_hopper.campaigns.calibrate.fits` (each candidate's fits, the profile) and
:mod:`~cohesive_hopper.campaigns.calibrate.report` (figure and report).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...analysis import ProfileEstimate
from ...analysis.table_fits import birge_ratio
from ..campaign import write_csv
from ..run_config import RunConfig, as_run_config
from ..store import ResultStore
from ..sweep import SweepSummary, run_sweep
from .candidates import (
    A_GRID,
    FORCE_FACTORS,
    KT_MODES,
    QUICK_A_GRID,
    QUICK_TRIALS,
    CalibrationPlan,
    Candidate,
    collect,
    plan,
)
from .fits import CandidateResult, analyse, profile_table, table1_estimate
from .report import plot, write_report

__all__ = [
    "A_GRID",
    "FORCE_FACTORS",
    "KT_MODES",
    "QUICK_A_GRID",
    "QUICK_TRIALS",
    "CalibrationOutput",
    "CalibrationPlan",
    "Candidate",
    "CandidateResult",
    "analyse",
    "calibrate",
    "collect",
    "plan",
    "plot",
    "profile_table",
    "table1_estimate",
]


@dataclass(frozen=True)
class CalibrationOutput:
    """Where a calibration wrote its results, and what ran."""

    report: Path
    table: Path
    figure: Path | None
    summary: SweepSummary
    a: ProfileEstimate
    factor: ProfileEstimate | None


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
    write_report(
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
