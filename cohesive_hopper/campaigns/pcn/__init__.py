"""P_c(N): clogging against the number of droplets, the paper's Eq. 6 tested beyond N = 190.

Target ``pcn`` of ``cohesive-hopper reproduce`` (:func:`reproduce_pcn`). The paper ran N = 190
droplets only, yet its Eq. 6, P_c(N) = 1 - exp(-N / <s>), is a statement about N: with a clog
hazard per droplet h that does not change during the discharge, avalanche sizes are geometric,
<s> = (1 - h) / h, and a hopper of N droplets empties with probability (1 - h)^N. The hazard
measured at N = 190 is not constant (``docs/reproduction.md``, "The clog hazard"): it rises as
the hopper empties and peaks when 20-38 droplets are left. This target asks what N does to it.

Points (w/d = 3, phi_c = 1e-4, the standard scene of Fig. 2):

* the *scan*: N = 95, 190, 380, 760 (:data:`SIZES`) at g_s = 0.01 and at the tail point 0.015,
  200 trials each;
* the *sigmoids*: Fig. 2's six g_s at phi_c = 1e-4 (0.0075 ... 0.03) at N = 190 and at the
  largest N of the scan (:data:`SIGMOID_SIZES`), 100 trials at the points the scan does not
  hold, so Eq. 1's width b can be set beside Supplemental Table 1's at both sizes.

The analysis (:func:`analyse`):

* the life table of the hazard per droplet at every point, against droplets left;
* where the hazard depends on: three models of one hazard per bin shared by every N, binned in
  droplets left L, in the fraction left L / N, or in droplets discharged k - 1, fitted to the
  trials of all N at one g_s by binomial likelihood (:func:`analysis.binned_hazard`) and
  compared by AIC; each is also tested against its per-N twin (likelihood ratio). The bins of
  L and of L / N coincide at N = 190 (:data:`LEFT_EDGES`, :data:`FRACTION_EDGES`), so the two
  models differ only in how the N = 190 structure carries to other N;
* the late window: the hazard with 20 <= L < 40 droplets left (where N = 190 peaks) and with
  20 / 190 <= L / N < 40 / 190, each over the bulk hazard (L >= 40) of the same trials;
* Eq. 6: the bulk hazard h_b (exposures with L >= 40: the discharge before the late window)
  gives <s> = (1 - h_b) / h_b and P_c = 1 - exp(-N / <s>), per N and pooled over N, set beside
  the measured P_c(N); and the P_c(N) that the shared hazard-of-L model implies,
  1 - prod_L (1 - h(L));
* Eq. 1 at each sigmoid size, b beside Table 1's.

``quick=True`` runs the reduced scene of :mod:`cohesive_hopper.campaigns.reproduce` at N = 8, 16,
32 with 8 trials per point: it tests the machinery, and its report says so.

The package: :mod:`~cohesive_hopper.campaigns.pcn.points` (the points, the stored trials, a row
per point), :mod:`~cohesive_hopper.campaigns.pcn.hazards` (the analysis),
:mod:`~cohesive_hopper.campaigns.pcn.figure` and :mod:`~cohesive_hopper.campaigns.pcn.report`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..campaign import Reproduction, prepare_out, write_csv
from ..run_config import RunConfig, as_run_config
from ..store import ResultStore
from ..sweep import SweepSummary, run_sweep
from .figure import plot
from .hazards import analyse, bulk_hazard, eq6
from .points import (
    DISCHARGED_EDGES,
    FRACTION_EDGES,
    LATE,
    LEFT_EDGES,
    MODELS,
    PHI_C,
    QUICK_SIGMOID_SIZES,
    QUICK_SIZES,
    QUICK_TRIALS,
    REFERENCE_N,
    SCAN_G,
    SCAN_TRIALS,
    SIGMOID_G,
    SIGMOID_SIZES,
    SIGMOID_TRIALS,
    SIZES,
    W_OVER_D,
    PointTrials,
    SizePlan,
    collect,
    plan,
    point_rows,
)
from .report import write_fits, write_report

__all__ = [
    "DISCHARGED_EDGES",
    "FRACTION_EDGES",
    "LATE",
    "LEFT_EDGES",
    "MODELS",
    "PHI_C",
    "QUICK_SIGMOID_SIZES",
    "QUICK_SIZES",
    "QUICK_TRIALS",
    "REFERENCE_N",
    "SCAN_G",
    "SCAN_TRIALS",
    "SIGMOID_G",
    "SIGMOID_SIZES",
    "SIGMOID_TRIALS",
    "SIZES",
    "W_OVER_D",
    "PointTrials",
    "SizePlan",
    "analyse",
    "bulk_hazard",
    "collect",
    "eq6",
    "plan",
    "plot",
    "point_rows",
    "reproduce_pcn",
]


def reproduce_pcn(
    out: str | os.PathLike[str],
    trials: int | None = None,
    quick: bool = False,
    *,
    preset: str = "fast",
    command: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    sizes: Sequence[int] | None = None,
    sigmoid_trials: int | None = None,
    run: RunConfig | None = None,
) -> Reproduction:
    """Run (or resume) the P_c(N) sweep into ``out``, analyse, draw and write the report.

    Arguments as :func:`cohesive_hopper.campaigns.reproduce.reproduce`, and ``sizes`` and
    ``sigmoid_trials`` (:func:`plan`). Writes ``pcn_points.csv``, ``pcn_fits.csv``,
    ``pcn.png`` and ``pcn_report.md`` beside the shared store ``results.sqlite`` (or ``run.store``).
    """
    run = as_run_config(run)
    pl = plan(trials, quick, preset, overrides, sizes, sigmoid_trials)
    backend = run.resolved_backend
    outp = prepare_out(out, "pcn_report.md")
    run = run.with_default_store(outp / "results.sqlite")
    db_path = run.store
    t0 = time.perf_counter()
    ran = skipped = n_points = n_trials = clogged = timeouts = 0
    summary: SweepSummary | None = None
    # the cheap scan first: its points are what the analysis needs most
    for pts, trials_g in pl.groups:
        if not pts:
            continue
        summary = run_sweep(pl.base, pts, trials_g, run=run)
        ran += summary.ran
        skipped += summary.skipped
        n_points += summary.points
        n_trials += summary.trials
        clogged += summary.clogged
        timeouts += summary.timeouts
    assert summary is not None
    summary = SweepSummary(
        store=str(db_path),
        points=n_points,
        trials=n_trials,
        skipped=skipped,
        ran=ran,
        clogged=clogged,
        wall_time=time.perf_counter() - t0,
        timeouts=timeouts,
    )
    with ResultStore(db_path, readonly=True) as db:
        points = collect(db, pl, backend)
    rows = point_rows(points, pl.scale)
    fits, lines, pdata = analyse(points, pl)
    points_csv, fits_csv = outp / "pcn_points.csv", outp / "pcn_fits.csv"
    write_csv(points_csv, rows)
    write_fits(fits_csv, fits)
    fig: Path | None = outp / "pcn.png"
    fig_note = ""
    try:
        plot(rows, pdata, fig)
    except ImportError as e:
        fig, fig_note = None, str(e)
    report = outp / "pcn_report.md"
    write_report(report, pl, rows, lines, summary, backend, command, fig, fig_note)
    return Reproduction(
        target="pcn",
        report=report,
        points_csv=points_csv,
        fits_csv=fits_csv,
        figure=fig,
        summary=summary,
        timeouts=sum(r["timeouts"] for r in rows),
    )
