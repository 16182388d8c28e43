"""The fitted g0 of Fig. 2 against the discharge step: is the offset from the paper numerical?

    python studies/reproduction/dt_scan.py --run DT DIR [--run DT DIR ...] [--out DIR]

Each ``--run`` names a step (in units of t0) and the folder where ``cohesive-hopper reproduce
fig2`` wrote that campaign (``fig2_fits.csv``: Eq. 1 fits of g0 per phi_c with standard
errors); several campaigns may share a step. For each phi_c the script tabulates g0 of every
campaign beside the paper's (Supplemental Table 1), the chi-squared of one g0 for all campaigns,
and a weighted straight line g0 = g0(0) + k dt with its chi-squared and the extrapolated g0(0)
against the paper's; then the pooled g0 against the paper's, the combined z of the slopes, and
each campaign against the weighted mean of the others (the campaigns are independent samples:
the seed of a trial depends on the point's full parameters). Euler is first order, so a bias
linear in dt is what a smooth dependence on the step gives at small dt; near the stability limit
it need not be linear, and chi-squared says whether it is. When the fits carry their deviance,
everything is repeated with the errors scaled by sqrt(deviance / dof). Writes ``g0_vs_dt.md``
and ``g0_vs_dt.png``.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from scipy import stats

from cohesive_hopper.analysis import z_score


def read_fits(folder: Path, scaled: bool = False) -> dict[float, tuple[float, float, float, float]]:
    """phi_c (paper's value) -> (g0, g0_err, paper_g0, paper_g0_err) from ``fig2_fits.csv``.

    With ``scaled`` the error is multiplied by sqrt(max(1, deviance / dof)) of the Eq. 1 fit
    (the quasi-binomial correction for counts that scatter more than Eq. 1 allows)."""
    out = {}
    with (folder / "fig2_fits.csv").open() as fh:
        for r in csv.DictReader(fh):
            if r["g0"]:
                err = float(r["g0_err"])
                if scaled:
                    err *= math.sqrt(max(1.0, float(r["deviance"]) / max(int(r["dof"]), 1)))
                out[float(r["phi_c_paper"])] = (
                    float(r["g0"]),
                    err,
                    float(r["paper_g0"]),
                    float(r["paper_g0_err"]),
                )
    return out


def weighted_mean(v: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Inverse-variance weighted mean of ``v`` with errors ``e``, and its error."""
    w = 1.0 / np.asarray(e) ** 2
    return float(np.sum(w * v) / np.sum(w)), float(1.0 / np.sqrt(np.sum(w)))


def line_fit(x: np.ndarray, y: np.ndarray, e: np.ndarray) -> tuple[float, ...]:
    """Weighted least squares y = a + k x: (a, a_err, k, k_err, chi2)."""
    w = 1.0 / e**2
    A = np.stack([np.ones_like(x), x], 1)
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    a, k = cov @ (A.T @ (w * y))
    chi2 = float(np.sum(w * (y - a - k * x) ** 2))
    return float(a), math.sqrt(cov[0, 0]), float(k), math.sqrt(cov[1, 1]), chi2


def analyse(a_runs: list[tuple[str, str]], scaled: bool) -> tuple[list[str], list, np.ndarray]:
    """Report lines, plot data and the steps of the campaigns ``a_runs`` [(dt, folder)]."""
    runs = sorted(
        ((float(dt), Path(d).name, read_fits(Path(d), scaled)) for dt, d in a_runs),
        key=lambda r: r[0],
    )
    dts = np.array([dt for dt, _, _ in runs])
    phis = sorted(set.intersection(*(set(f) for _, _, f in runs)))
    head = " | ".join(f"g0, {dt:g} t0 ({name})" for dt, name, _ in runs)
    lines = [
        "g0 errors: "
        + (
            "scaled by sqrt(deviance / dof) of each Eq. 1 fit (quasi-binomial)."
            if scaled
            else "inverse Fisher information of the binomial fit (as in the reports)."
        ),
        "",
        f"| phi_c | {head} | paper | constant: chi2 / dof | line: g0(0) | slope k [1/t0] "
        "| line: chi2 / dof | g0(0) - paper (z) |",
        "|---" * (len(runs) + 7) + "|",
    ]
    plot, chi_c, dof_c, kz, pooled = [], 0.0, 0, [], []
    for phi in phis:
        g = np.array([f[phi][0] for _, _, f in runs])
        e = np.array([f[phi][1] for _, _, f in runs])
        pg, pe = runs[0][2][phi][2], runs[0][2][phi][3]
        mean, mean_err = weighted_mean(g, e)
        c2 = float(np.sum((g - mean) ** 2 / e**2))
        chi_c, dof_c = chi_c + c2, dof_c + len(g) - 1
        pooled.append(
            f"{phi:g}: {mean:.5f} +- {mean_err:.5f} ({100 * (mean / pg - 1):+.0f} %, "
            f"z = {z_score(mean, mean_err, pg, pe):+.1f})"
        )
        cells = [f"{phi:g}", *(f"{v:.5f} +- {s:.5f}" for v, s in zip(g, e, strict=True))]
        cells += [f"{pg:.4f} +- {pe:.4f}", f"{c2:.1f} / {len(g) - 1}"]
        if len(set(dts)) >= 2 and len(dts) >= 3:
            g00, g0e, k, ke, chi2 = line_fit(dts, g, e)
            kz.append(k / ke)
            cells += [
                f"{g00:.5f} +- {g0e:.5f}",
                f"{k:+.5f} +- {ke:.5f}",
                f"{chi2:.1f} / {len(dts) - 2}",
                f"{z_score(g00, g0e, pg, pe):+.1f}",
            ]
        else:
            cells += ["", "", "", ""]
        lines.append("| " + " | ".join(cells) + " |")
        plot.append((phi, g / pg, e / pg, pe / pg))
    lines.append("")
    lines.append("All campaigns pooled, g0 against the paper's: " + "; ".join(pooled) + ".")
    lines.append(
        f"g0 the same at every step (a constant per phi_c): chi2 = {chi_c:.1f} / {dof_c} "
        f"(p = {stats.chi2.sf(chi_c, dof_c):.3f})."
    )
    if kz:
        lines.append(
            f"Slopes over the {len(kz)} phi_c (independent campaigns): combined z = "
            f"{sum(kz) / math.sqrt(len(kz)):+.2f} (sum k / err / sqrt(n))."
        )
    # pairwise, each campaign against the others' mean at the same phi_c set: who stands out
    for i, (dt, name, f) in enumerate(runs):
        zs = []
        for phi in phis:
            others = np.array([r[2][phi][:2] for j, r in enumerate(runs) if j != i])
            zs.append(z_score(f[phi][0], f[phi][1], *weighted_mean(others[:, 0], others[:, 1])))
        lines.append(
            f"{name} (dt = {dt:g} t0) against the weighted mean of the others: z = "
            + ", ".join(f"{z:+.1f}" for z in zs)
            + f"; combined {sum(zs) / math.sqrt(len(zs)):+.2f}"
        )
    return lines, plot, dts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", nargs=2, action="append", metavar=("DT", "DIR"), required=True)
    ap.add_argument("--out", type=Path, default=Path("docs/reproduction/dt-scan"))
    a = ap.parse_args()
    names = ", ".join(f"{Path(d).name} (dt = {dt} t0)" for dt, d in a.run)
    lines = ["# Fig. 2: g0 against the Euler discharge step", "", f"Campaigns: {names}.", ""]
    fisher, plot, dts = analyse(a.run, scaled=False)
    lines += ["## As fitted", "", *fisher, ""]
    if all(
        "deviance" in next(csv.DictReader((Path(d) / "fig2_fits.csv").open())) for _, d in a.run
    ):
        scaled, _, _ = analyse(a.run, scaled=True)
        lines += ["## Allowing for the lack of fit of Eq. 1", "", *scaled, ""]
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
