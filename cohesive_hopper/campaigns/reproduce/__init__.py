"""Reproduce the paper's simulation figures: sweep, fit, compare, report (:func:`reproduce`).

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
8 trials per point, and g_s and phi_c both multiplied by
:data:`~cohesive_hopper.campaigns.campaign.QUICK_SCALE` (which keeps delta within 5-19 % of the
paper's, F_c growing a little faster than phi_c, while the flow runs 3x faster). Its numbers test
the machinery, not the paper; its report says so.

The package, a module per target and per part of the report:

* :mod:`~cohesive_hopper.campaigns.reproduce.points`: the targets' points (:func:`plan`) and one
  row per point from the store (:func:`collect`);
* :mod:`~cohesive_hopper.campaigns.reproduce.fig2`, :mod:`~cohesive_hopper.campaigns.reproduce.fig3`
  (fig3 and supp): each target's fits and figure;
* :mod:`~cohesive_hopper.campaigns.reproduce.paper`: the paper's own numbers checked against each
  other; :mod:`~cohesive_hopper.campaigns.reproduce.goals`: the goals of a reproduction;
* :mod:`~cohesive_hopper.campaigns.reproduce.report`: the report of a target.

The target ``pcn``, beyond the paper, is :mod:`cohesive_hopper.campaigns.pcn`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..campaign import Reproduction, prepare_out, write_csv
from ..pcn import reproduce_pcn
from ..run_config import RunConfig, as_run_config
from ..store import ResultStore
from ..sweep import run_sweep
from .fig2 import analyse_fig2, plot_fig2
from .fig3 import analyse_fig3, analyse_supp, plot_master
from .goals import goal_check, write_goals
from .paper import master_curve_sigmoid, master_curve_table1, published_check, table2_delta2g
from .points import (
    PAPER_C_SIM,
    PHI_C,
    QUICK_PHI_C,
    QUICK_TRIALS,
    QUICK_W_OVER_D,
    TARGETS,
    W_OVER_D,
    Plan,
    collect,
    plan,
)
from .report import write_report

__all__ = [
    "PAPER_C_SIM",
    "PHI_C",
    "QUICK_PHI_C",
    "QUICK_TRIALS",
    "QUICK_W_OVER_D",
    "TARGETS",
    "W_OVER_D",
    "Plan",
    "analyse_fig2",
    "analyse_fig3",
    "analyse_supp",
    "collect",
    "goal_check",
    "master_curve_sigmoid",
    "master_curve_table1",
    "plan",
    "plot_target",
    "published_check",
    "reproduce",
    "table2_delta2g",
    "write_goals",
]

#: each target's analysis: rows and plan -> (fit rows, report lines, plot data)
ANALYSES = {"fig2": analyse_fig2, "fig3": analyse_fig3, "supp": analyse_supp}


def plot_target(target: str, rows: list[dict[str, Any]], pdata: dict, path: Path) -> None:
    """Draw ``target``'s figure to ``path`` (PNG)."""
    if target == "fig2":
        plot_fig2(rows, pdata, path)
    else:
        plot_master(target, rows, pdata, path)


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
    sigmoid_trials: int | None = None,
    run: RunConfig | None = None,
) -> Reproduction:
    """Run (or resume) ``target``'s sweep into ``out``, fit, draw and write the report.

    Args:
        target: ``"fig2"``, ``"fig3"``, ``"supp"``, or ``"pcn"`` (P_c(N), beyond the paper:
            :func:`cohesive_hopper.campaigns.pcn.reproduce_pcn`, which takes ``sizes`` and
            ``sigmoid_trials``).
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
            sigmoid_trials=sigmoid_trials,
            run=run,
        )
    if sizes is not None or sigmoid_trials is not None:
        name = "sizes" if sizes is not None else "sigmoid_trials"
        raise ValueError(f"{name} belongs to the pcn target only")
    pl = plan(target, trials, quick, preset, overrides)
    backend = run.resolved_backend
    outp = prepare_out(out, f"{target}_report.md")
    run = run.with_default_store(outp / "results.sqlite")
    t0 = time.perf_counter()
    summary = run_sweep(pl.base, pl.points, pl.trials, run=run)
    db_path = run.store
    with ResultStore(db_path, readonly=True) as db:
        rows = collect(db, pl, backend)
    fits, lines, pdata = ANALYSES[target](rows, pl)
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
    write_report(report, pl, rows, lines, summary, wall, backend, command, fig_path, fig_note)
    return Reproduction(
        target=target,
        report=report,
        points_csv=points_csv,
        fits_csv=fits_csv,
        figure=fig_path,
        summary=summary,
        timeouts=sum(r["timeouts"] for r in rows),
    )
