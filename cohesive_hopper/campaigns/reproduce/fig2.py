"""Target ``fig2``: P_c against g_s at w/d = 3, Eq. 1 per phi_c against Supplemental Table 1,
and g0 against phi_c as a line through the origin; its figure."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis import FitError, FitResult, fit_line_origin, fit_sigmoid
from ...model import data
from ..campaign import TABLE_HEAD, cmp_row, pyplot, save_png, wilson_bars
from .points import Plan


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


def plot_fig2(rows: list[dict[str, Any]], pdata: dict, path: Path) -> None:
    """Draw fig2 to ``path`` (PNG): P_c against g_s with the Eq. 1 fits; g0 against phi_c."""
    plt = pyplot()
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
    fig.tight_layout()
    save_png(fig, path)
