"""The P_c(N) report and its fits table (every kind of fit in one CSV)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..._version import __version__
from ..campaign import fmt, write_csv
from ..store import atomic_write
from ..sweep import SweepSummary
from .points import PHI_C, W_OVER_D, SizePlan


def write_fits(path: Path, fits: list[dict[str, Any]]) -> None:
    """The fit rows of every kind in one CSV (the union of their columns)."""
    cols: list[str] = []
    for f in fits:
        cols += [c for c in f if c not in cols]
    write_csv(path, [{c: f.get(c, "") for c in cols} for f in fits])


def write_report(
    path: Path,
    pl: SizePlan,
    rows: list[dict[str, Any]],
    lines: list[str],
    summary: SweepSummary,
    backend: str,
    command: str | None,
    fig: Path | None,
    fig_note: str,
) -> None:
    b = pl.base
    n_to = sum(r["timeouts"] for r in rows)
    n_all = sum(r["trials"] for r in rows)
    notes = list(pl.notes)
    if n_to:
        notes.append(
            f"WARNING: {n_to} of {n_all} trials timed out (max_time {b.protocol.max_time:g}); "
            "they are left out of P_c and of every hazard (see the timeouts column)."
        )
    txt = ["# P_c(N): clogging against the number of droplets", ""]
    txt += [f"> {n}" for n in notes] + ([""] if notes else [])
    txt += [
        f"- command: `{command}`" if command else "- command: (called from Python)",
        f"- code version {__version__}, backend `{backend}`; w/d = {W_OVER_D:g}, phi_c = "
        f"{PHI_C * pl.scale:g}; integrator {b.numerics.integrator}, dt = {b.numerics.dt:g} t0, "
        f"solver {b.numerics.solver}, clog at max speed < {b.protocol.clog_speed:g} g_s",
        f"- {summary.points} points; this call ran {summary.ran} trials ({summary.skipped} found "
        f"stored) in {summary.wall_time:.0f} s wall time",
        f"- timeouts: {n_to} of {n_all} trials",
        "- hazard per droplet: exposure k is the k-th droplet to leave (or the clog in front of "
        "it); L = N - k + 1 droplets are in the hopper then (cohesive_hopper.analysis.survival)",
    ]
    txt += lines
    txt += [
        "",
        "## Points",
        "",
        "| N | g_s | w/delta | trials | clogs | timeouts | P_c | <s> |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        txt.append(
            f"| {r['N']} | {r['g_s']:.4g} | {r['w_over_delta']:.3f} | {r['trials']} | "
            f"{r['clogs']} | {r['timeouts']} | {fmt(r['P_c'], r['P_c_err'])} | "
            f"{fmt(r['s_mean'], r['s_sem'])} |"
        )
    txt += [
        "",
        "Every table above is in `pcn_fits.csv` (column `kind`), the points in `pcn_points.csv`.",
        "",
        f"Figure: `{fig.name}`" if fig else f"Figure not drawn: {fig_note}",
        "",
    ]
    atomic_write(path, lambda fh: fh.write("\n".join(txt)))
