"""The fitted g0 of Fig. 2 against the discharge step: is the offset from the paper numerical?

    python benchmarks/dt_scan.py --run DT DIR [--run DT DIR ...] [--out DIR]

Each ``--run`` names a step (in units of t0) and the folder where ``cohesive-hopper reproduce
fig2`` wrote that campaign (``fig2_fits.csv``: Eq. 1 fits of g0 per phi_c with standard
errors). For each phi_c the script tabulates g0 at every step beside the paper's (Supplemental
Table 1), the difference of each step from the smallest with its z (the campaigns use
independent seeds: the seed of a trial depends on the point's full parameters), and a
weighted straight line g0 = g0(0) + k dt through all steps, with its chi-squared and the
extrapolated g0(0) against the paper's. Euler is first order, so a bias linear in dt is what a
smooth dependence on the step gives at small dt; near the stability limit it need not be
linear, and chi-squared says whether it is. Writes ``g0_vs_dt.md`` and ``g0_vs_dt.png``.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np


def read_fits(folder: Path) -> dict[float, tuple[float, float, float, float]]:
    """phi_c (paper's value) -> (g0, g0_err, paper_g0, paper_g0_err) from ``fig2_fits.csv``."""
    out = {}
    with (folder / "fig2_fits.csv").open() as fh:
        for r in csv.DictReader(fh):
            if r["g0"]:
                out[float(r["phi_c_paper"])] = (
                    float(r["g0"]),
                    float(r["g0_err"]),
                    float(r["paper_g0"]),
                    float(r["paper_g0_err"]),
                )
    return out


def line_fit(x: np.ndarray, y: np.ndarray, e: np.ndarray) -> tuple[float, ...]:
    """Weighted least squares y = a + k x: (a, a_err, k, k_err, chi2)."""
    w = 1.0 / e**2
    A = np.stack([np.ones_like(x), x], 1)
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, k = cov @ (A.T @ (w * y))
    chi2 = float(np.sum(w * (y - a - k * x) ** 2))
    return float(a), math.sqrt(cov[0, 0]), float(k), math.sqrt(cov[1, 1]), chi2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", nargs=2, action="append", metavar=("DT", "DIR"), required=True)
    ap.add_argument("--out", type=Path, default=Path("docs/reproduction/dt-scan"))
    a = ap.parse_args()
    runs = sorted((float(dt), read_fits(Path(d))) for dt, d in a.run)
    dts = np.array([dt for dt, _ in runs])
    phis = sorted(set.intersection(*(set(f) for _, f in runs)))
    head = " | ".join(f"g0, dt = {dt:g} t0" for dt in dts)
    lines = [
        "# Fig. 2: g0 against the Euler discharge step",
        "",
        f"| phi_c | {head} | paper | "
        + " | ".join(f"dt {dt:g} - {dts[0]:g} (z)" for dt in dts[1:])
        + " | line: g0(0) | slope k [1/t0] | chi2 / dof | g0(0) - paper (z) |",
        "|---" * (4 + 2 * (len(dts) - 1) + 3) + "|",
    ]
    plot = []
    for phi in phis:
        g = np.array([f[phi][0] for _, f in runs])
        e = np.array([f[phi][1] for _, f in runs])
        pg, pe = runs[0][1][phi][2], runs[0][1][phi][3]
        diffs = [
            f"{g[i] - g[0]:+.5f} ({(g[i] - g[0]) / math.hypot(e[i], e[0]):+.1f})"
            for i in range(1, len(g))
        ]
        cells = [f"{phi:g}", *(f"{v:.5f} +- {s:.5f}" for v, s in zip(g, e, strict=True))]
        cells += [f"{pg:.4f} +- {pe:.4f}", *diffs]
        if len(dts) >= 3:
            g00, g0e, k, ke, chi2 = line_fit(dts, g, e)
            z = (g00 - pg) / math.hypot(g0e, pe)
            cells += [
                f"{g00:.5f} +- {g0e:.5f}",
                f"{k:+.5f} +- {ke:.5f}",
                f"{chi2:.1f} / {len(dts) - 2}",
                f"{z:+.1f}",
            ]
        else:
            cells += ["", "", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
        plot.append((phi, g / pg, e / pg, pe / pg))
    # the phi_c are independent campaigns: the z of one step difference add as sum / sqrt(n)
    for i in range(1, len(dts)):
        zs = [
            (f[phi][0] - runs[0][1][phi][0]) / math.hypot(f[phi][1], runs[0][1][phi][1])
            for phi in phis
            for f in [runs[i][1]]
        ]
        lines.append(
            f"\ndt {dts[i]:g} - {dts[0]:g} t0 over the {len(zs)} phi_c: combined z = "
            f"{sum(zs) / math.sqrt(len(zs)):+.2f} (sum z / sqrt(n))"
        )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "g0_vs_dt.md").write_text(text)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    for j, (phi, r, re, pe) in enumerate(plot):
        off = 0.04 * (j - 1.5)
        (ln,) = ax.plot(dts + off, r, "-", lw=1)
        ax.errorbar(dts + off, r, yerr=re, fmt="o", color=ln.get_color(), capsize=3)
        ax.errorbar(  # the paper's value (ratio 1) with its own error, drawn at dt = 0
            [off], [1.0], yerr=[pe], fmt="s", mfc="none", color=ln.get_color(), capsize=3
        )
        ln.set_label(f"phi_c = {phi:g}")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.text(0.1, 0.985, "paper (open squares)", fontsize=8, va="top")
    ax.set_xlim(0, dts.max() + 0.5)
    ax.set_xlabel("Euler discharge step dt [t0] (settling at 3 t0, clog at 1e-6 g_s)")
    ax.set_ylabel("g0 / g0 (paper, Supp. Table 1)")
    ax.set_title("Fig. 2 at N = 190, 100 trials per point: g0 against dt")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out / "g0_vs_dt.png", dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
