"""Targets ``fig3`` and ``supp``: the master curve, P_c and <s> against w/delta (Eq. 6 for C from
P_c, Eq. 5 from <s>) and the same points against w/d with Eq. 5 per phi_c; their figure."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis import FitError, FitResult, fit_master_pc, fit_master_s, master_s
from ...model import data
from ..campaign import TABLE_HEAD, cmp_row, pyplot, save_png, wilson_bars
from .points import PAPER_C_SIM, Plan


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


def plot_master(target: str, rows: list[dict[str, Any]], pdata: dict, path: Path) -> None:
    """Draw fig3 (against w/delta, with the master curve) or supp (against w/d) to ``path``."""
    plt = pyplot()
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
