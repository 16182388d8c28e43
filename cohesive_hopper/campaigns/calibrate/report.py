"""The calibration's figure (the chi2 profile over a; g0 and b against phi_c beside Table 1) and
its report."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from ..._version import __version__
from ...analysis import ProfileEstimate
from ...analysis.table_fits import (
    birge_ratio,
    table1,
    table2_minimum,
    table2_profile,
)
from ..campaign import pyplot, save_png
from ..store import atomic_write
from ..sweep import SweepSummary
from .candidates import CalibrationPlan
from .fits import CandidateResult, table1_estimate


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


def write_report(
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
