"""Clog hazard per droplet and the geometric avalanche law, from a result store.

    cohesive-hopper sweep --preset fast --backend numba --grid w_over_d=3,2 \\
        --set phi_c=1e-4 --set g_s=0.01 --trials 200 --store hazard.sqlite
    python examples/clog_hazard.py hazard.sqlite --out hazard

For every point of the store: the life-table hazard per droplet against droplets discharged and
against droplets left, Nelson-Aalen and Kaplan-Meier with their 95 % bands (extra ``survival``),
the chi-square and bootstrap KS tests of the geometric law that Eq. 6 assumes, and the discrete
Gompertz fit with its likelihood-ratio test. Writes ``hazard.md`` (a table) and ``hazard.png``
(extra ``plot``) to ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cohesive_hopper.analysis import (
    avalanches,
    fit_gompertz,
    geometric_gof,
    kaplan_meier,
    life_table,
    nelson_aalen,
)
from cohesive_hopper.campaigns.store import ResultStore


def _label(params: dict) -> str:
    h, i, g = params["hopper"], params["interactions"], params["gravity"]
    return f"w/d = {h['w_over_d']:g}, phi_c = {i['phi_c']:g}, g_s = {g['g_s']:g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("store", help="result store of the sweep")
    ap.add_argument("--out", default="hazard", help="output folder")
    ap.add_argument(
        "--width", type=int, default=0, help="droplets per life-table bin (0: ~10 bins per point)"
    )
    ap.add_argument("--boot", type=int, default=1999, help="bootstrap resamples of the KS test")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    by_point: dict[str, list] = {}
    with ResultStore(args.store) as db:
        for t in db.trials():
            by_point.setdefault(t.point_key, []).append(t)
    rows, curves = [], []
    for trials in sorted(by_point.values(), key=lambda ts: -ts[0].params["hopper"]["w_over_d"]):
        n = trials[0].params["droplets"]["n"]
        ended = [t.result for t in trials if t.result.status != "timeout"]
        av = avalanches(
            np.array([r.avalanche for r in ended]), np.array([r.clogged for r in ended]), n
        )
        gof = geometric_gof(av, n_boot=args.boot, seed=1)
        gz = fit_gompertz(av)
        reach = int(av.exposure.max())  # no trial is at risk beyond this exposure
        lt = life_table(av, width=args.width or max(1, round(reach / 10)))
        label = _label(trials[0].params)
        rows.append((label, av, gof, gz, lt))
        curves.append((label, lt, nelson_aalen(av), kaplan_meier(av), gz, gof))

    lines = [
        "| point | trials | clogs | h per droplet (geometric) | P_c = 1-(1-h)^N | chi2/dof (p) "
        "| KS (bootstrap p) | Gompertz beta | LR p (beta = 0) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for label, av, gof, gz, _ in rows:
        f = gof.fit
        lines.append(
            f"| {label} | {av.s.size} | {int(av.clogged.sum())} | {f.h:.2e} +- {f.h_err:.1e} "
            f"| {f.pc:.3f} | {gof.chi2:.1f}/{gof.dof} ({gof.chi2_p:.2g}) | {gof.ks:.3f} "
            f"({gof.ks_p:.2g}) | {gz.beta:+.2f} +- {gz.beta_err:.2f} | {gz.p_value:.2g} |"
        )
    lines += ["", "Life table (hazard per droplet, 95 % exact Poisson interval):", ""]
    for label, av, _, _, lt in rows:
        lines.append(f"{label}:")
        lines.append("")
        lines.append("| discharged | left | exposures | clogs | hazard [95 % CI] |")
        lines.append("|---|---|---|---|---|")
        for i in range(lt.lo.size):
            lines.append(
                f"| {lt.lo[i] - 1}-{lt.hi[i] - 1} | {av.n - lt.lo[i] + 1}-{av.n - lt.hi[i] + 1} "
                f"| {lt.exposures[i]:.0f} | {lt.events[i]:.0f} | {lt.hazard[i]:.2e} "
                f"[{lt.hazard_lo[i]:.1e}, {lt.hazard_hi[i]:.1e}] |"
            )
        lines.append("")
    (out / "hazard.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("no figure: pip install cohesive-hopper[plot]")
        return
    fig, axes = plt.subplots(len(curves), 2, figsize=(10, 3.6 * len(curves)), squeeze=False)
    for row, (label, lt, na, km, gz, gof) in zip(axes, curves, strict=True):
        ax = row[0]
        x = lt.discharged_mid
        ax.errorbar(
            x,
            lt.hazard,
            yerr=[lt.hazard - lt.hazard_lo, lt.hazard_hi - lt.hazard],
            fmt="o",
            capsize=3,
            label="life table (95 %)",
        )
        xs = np.linspace(0, lt.hi[-1] - 1, 200)  # up to the last droplet at risk
        ax.plot(xs, np.full_like(xs, gof.fit.h), "k--", label=f"constant h = {gof.fit.h:.1e}")
        ax.plot(xs, gz.hazard(xs / lt.n), "r-", label=f"Gompertz beta = {gz.beta:+.2f}")
        ax.set_xlabel("droplets discharged")
        ax.set_ylabel("clog hazard per droplet")
        ax.set_title(label, fontsize=10)
        top = ax.secondary_xaxis(
            "top", functions=(lambda d, n=lt.n: n - d, lambda L, n=lt.n: n - L)
        )
        top.set_xlabel("droplets left")
        ax.legend(fontsize=8)
        ax2 = row[1]
        at = na.k <= lt.hi[-1]
        ax2.step(na.k[at] - 1, na.value[at], where="post", label="Nelson-Aalen H (95 %)")
        ax2.fill_between(na.k[at] - 1, na.lo[at], na.hi[at], step="post", alpha=0.3)
        ax2.plot(xs, gof.fit.h * (xs + 1), "k--", label="constant hazard")
        ax2.set_xlabel("droplets discharged")
        ax2.set_ylabel("cumulative hazard")
        ax3 = ax2.twinx()
        ax3.step(km.k[at] - 1, km.value[at], where="post", color="C2", label="Kaplan-Meier S")
        ax3.fill_between(km.k[at] - 1, km.lo[at], km.hi[at], step="post", alpha=0.2, color="C2")
        ax3.set_ylabel("survival S (95 %)", color="C2")
        h1, l1 = ax2.get_legend_handles_labels()
        h2, l2 = ax3.get_legend_handles_labels()
        ax2.legend(h1 + h2, l1 + l2, loc="center left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "hazard.png", dpi=110)
    print(f"wrote {out / 'hazard.png'}")


if __name__ == "__main__":
    main()
