"""The P_c(N) figure: the hazard against droplets left and the fraction left, P_c(N) with Eq. 6,
and the sigmoids."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ...model import data
from ..campaign import pyplot, save_png, wilson_bars
from .points import LATE, PHI_C, REFERENCE_N


def plot(rows: list[dict[str, Any]], pdata: dict, path: Path) -> None:
    """Hazard against droplets left and against the fraction left, per N and g_s; P_c(N) with
    Eq. 6; the sigmoids."""
    plt = pyplot()
    fig, ax = plt.subplots(2, 3, figsize=(15, 8.5))
    labels = {"left": "droplets left L", "fraction": "fraction left L / N"}
    for row, (g0, sc) in enumerate(pdata["scan"].items()):
        for col, name in enumerate(labels):
            a = ax[row, col]
            shared, own, _ = sc["models"][name]
            lo, hi = own.edges[:-1], own.edges[1:]
            # geometric bin centres (the open last bin and the bin from 0 at their lower edge)
            mid = np.where(
                (lo > 0) & np.isfinite(hi), np.sqrt(lo * np.where(np.isfinite(hi), hi, 1)), lo
            )
            mid = np.where(lo > 0, mid, hi / 2)
            per = own.per_hopper()
            for i, n in enumerate(own.n):
                ok = (own.exposures[i] > 0) & (per[i] > 0)
                a.plot(mid[ok], per[i][ok], "o-", alpha=0.8, label=f"N = {n}")
            ok = np.isfinite(shared.hazard) & (shared.hazard > 0)
            a.plot(mid[ok], shared.hazard[ok], "k_", ms=14, label="shared by every N")
            span = np.array(LATE, float) / (1.0 if name == "left" else REFERENCE_N)
            a.axvspan(*span, color="orange", alpha=0.15)
            a.set(xscale="log", yscale="log", xlabel=labels[name], title=f"g_s = {g0:g}")
            a.set_ylabel("clog hazard per droplet")
            a.legend(fontsize=7)
    a = ax[0, 2]
    for g0, sc in pdata["scan"].items():
        n = np.array([c[0] for c in sc["points"]])
        sub = [r for r in rows if r["N"] in n and math.isclose(r["g_s_paper"], g0)]
        sub.sort(key=lambda r: r["N"])
        line = a.errorbar(
            n,
            [r["P_c"] for r in sub],
            yerr=wilson_bars(sub),
            fmt="o",
            capsize=2,
            label=f"measured, g_s = {g0:g}",
        )
        c = line[0].get_color()
        same = [x[3][0] for x in sc["points"]]
        a.plot(n, same, "^", mfc="none", color=c, label="Eq. 6, bulk h of the same N")
        hp = sc["pooled"][0]
        if np.isfinite(hp) and 0 < hp < 1:
            nn = np.geomspace(n.min() / 1.5, n.max() * 1.5, 100)
            a.plot(nn, -np.expm1(-nn * hp / (1 - hp)), "--", color=c, label="Eq. 6, pooled bulk h")
        a.plot(n, [x[5] for x in sc["points"]], "s", mfc="none", color=c, label="shared h(L)")
    a.set(xscale="log", xlabel="N", ylabel="P_c", ylim=(-0.05, 1.05))
    a.set_title("P_c(N), w/d = 3, phi_c = 1e-4")
    a.legend(fontsize=6)
    a = ax[1, 2]
    t1 = data.load("table1_simulation")
    sel = np.isclose(t1["phi_c"], PHI_C)
    sc = pdata["scale"]
    for n, (g, fit) in pdata["sigmoids"].items():
        sub = sorted((r for r in rows if r["N"] == n), key=lambda r: r["g_s"])
        line = a.errorbar(
            [r["g_s"] for r in sub],
            [r["P_c"] for r in sub],
            yerr=wilson_bars(sub),
            fmt="o",
            capsize=2,
            label=f"N = {n}",
        )
        if fit is not None:
            gg = np.linspace(g.min(), g.max(), 200)
            a.plot(
                gg,
                fit.predict(gg),
                color=line[0].get_color(),
                label=f"Eq. 1, b = {fit['b'][0]:.2g}",
            )
    g0t, bt = float(t1["g0"][sel][0]) * sc, float(t1["b"][sel][0]) * sc
    gg = np.linspace(0.005 * sc, 0.032 * sc, 200)
    a.plot(gg, 1 / (1 + np.exp((gg - g0t) / bt)), "k:", label="Supp. Table 1 (N = 190)")
    a.set(xlabel="g_s", ylabel="P_c", ylim=(-0.05, 1.05), title="Fig. 2 sigmoid, phi_c = 1e-4")
    a.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)
