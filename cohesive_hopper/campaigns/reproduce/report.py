"""A fig2 / fig3 / supp report: its notes, the run, every fitted number beside the paper's, the
paper's own numbers checked against each other, and the points."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..._version import __version__
from ..campaign import fmt
from ..store import atomic_write
from ..sweep import SweepSummary
from .paper import master_curve_table1, published_check
from .points import Plan


def write_report(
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
