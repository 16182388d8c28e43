"""Two reproduction campaigns of different numerics, point by point and fit by fit.

    python studies/reproduction/compare_campaigns.py --a DIR [DIR ...] --b DIR [DIR ...]
        [--label-a A] [--label-b B] [--out F]

The directories of each campaign hold what ``cohesive-hopper reproduce`` writes
(``fig2_points.csv``, ``fig2_fits.csv``, ``fig3_points.csv``, ``fig3_fits.csv``; the ones present
are used). At every parameter point found in both, the clog counts are compared by a two-proportion
z-test (pooled P, skipped where both campaigns clogged every trial or none) and the mean avalanche
sizes by a Welch z; the sum of the squared z over the points is chi-squared with one degree of
freedom per point under the hypothesis that both numerics sample the same physics, and sum z /
sqrt(n) (the combined z) tests for a shift of one sign. The fitted g0 (Eq. 1 per phi_c) and C (Eq.
6 and Eq. 5 against w/delta, delta in units of d) are compared by z = (B - A) / sqrt(err_A^2 +
err_B^2). The two campaigns are independent samples: the seed of a reproduce trial depends on its
point's full parameters, numerics included. Prints a Markdown report (and writes it with --out).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from scipy import stats

from cohesive_hopper.analysis import z_score
from cohesive_hopper.analysis.observables import two_proportion_z


def _read(dirs: list[Path], name: str) -> list[dict[str, str]]:
    """Rows of the first ``name`` found in ``dirs`` (empty if none has it)."""
    for d in dirs:
        if (d / name).exists():
            with (d / name).open() as fh:
                return list(csv.DictReader(fh))
    return []


def _key(r: dict[str, str]) -> tuple[float, float, float]:
    return (float(r["w_over_d"]), float(r["phi_c"]), float(r["g_s"]))


def point_tests(a: list[dict[str, str]], b: list[dict[str, str]]) -> dict[str, float]:
    """Chi-squared sums of the per-point z of P_c and <s> over the points of both lists."""
    bi = {_key(r): r for r in b}
    zp, zs = [], []
    for ra in a:
        rb = bi.get(_key(ra))
        if rb is None:
            continue
        na, nb = int(ra["trials"]) - int(ra["timeouts"]), int(rb["trials"]) - int(rb["timeouts"])
        ca, cb = int(ra["clogs"]), int(rb["clogs"])
        if 0 < ca + cb < na + nb:  # skipped where both clogged every trial or none
            zp.append(two_proportion_z(cb, nb, ca, na))
        z = z_score(
            float(rb["s_mean"]), float(rb["s_sem"]), float(ra["s_mean"]), float(ra["s_sem"])
        )
        if math.isfinite(z):
            zs.append(z)
    out = {"points_pc": len(zp), "points_s": len(zs)}
    for name, z in (("pc", zp), ("s", zs)):
        chi2 = sum(v * v for v in z)
        out[f"chi2_{name}"] = chi2
        out[f"p_{name}"] = float(stats.chi2.sf(chi2, len(z))) if z else math.nan
        # a shift of one sign at every point: sum z / sqrt(n) is N(0, 1) under the hypothesis
        out[f"comb_z_{name}"] = sum(z) / math.sqrt(len(z)) if z else math.nan
        out[f"max_abs_z_{name}"] = max((abs(v) for v in z), default=math.nan)
    return out


def report(da: list[Path], db: list[Path], la: str, lb: str) -> str:
    lines = [f"# {lb} against {la}", ""]
    lines += [
        "| target | points | chi2 / dof of P_c (p) | combined z, max abs z | "
        "chi2 / dof of <s> (p) | combined z, max abs z |",
        "|---|---|---|---|---|---|",
    ]
    for target in ("fig2", "fig3"):
        a, b = _read(da, f"{target}_points.csv"), _read(db, f"{target}_points.csv")
        if not a or not b:
            continue
        t = point_tests(a, b)
        lines.append(
            f"| {target} | {t['points_pc']} / {t['points_s']} "
            f"| {t['chi2_pc']:.1f} / {t['points_pc']} ({t['p_pc']:.2f}) "
            f"| {t['comb_z_pc']:+.2f}, {t['max_abs_z_pc']:.2f} "
            f"| {t['chi2_s']:.1f} / {t['points_s']} ({t['p_s']:.2f}) "
            f"| {t['comb_z_s']:+.2f}, {t['max_abs_z_s']:.2f} |"
        )
    lines += ["", f"| fitted | {la} | {lb} | z |", "|---|---|---|---|"]
    fa, fb = _read(da, "fig2_fits.csv"), _read(db, "fig2_fits.csv")
    fbi = {r["phi_c_paper"]: r for r in fb}
    for ra in fa:
        rb = fbi.get(ra["phi_c_paper"])
        if rb is None or not ra["g0"] or not rb["g0"]:
            continue
        ga, ea, gb, eb = (
            float(ra["g0"]),
            float(ra["g0_err"]),
            float(rb["g0"]),
            float(rb["g0_err"]),
        )
        lines.append(
            f"| g0 (phi_c = {float(ra['phi_c_paper']):g}) | {ga:.5f} +- {ea:.5f} "
            f"| {gb:.5f} +- {eb:.5f} | {z_score(gb, eb, ga, ea):+.2f} |"
        )
    ca, cb = _read(da, "fig3_fits.csv"), _read(db, "fig3_fits.csv")
    for ra, rb in zip(ca, cb, strict=False):
        if ra["fit"] != rb["fit"] or ra["x"] != rb["x"] or not ra["x"].startswith("w/delta"):
            continue
        a, ea, b, eb = (float(ra["C"]), float(ra["C_err"]), float(rb["C"]), float(rb["C_err"]))
        lines.append(
            f"| C from {ra['fit']} (w/delta) | {a:.4f} +- {ea:.4f} | {b:.4f} +- {eb:.4f} "
            f"| {z_score(b, eb, a, ea):+.2f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", type=Path, nargs="+", required=True, help="directories of campaign A")
    ap.add_argument("--b", type=Path, nargs="+", required=True, help="directories of campaign B")
    ap.add_argument("--label-a", default="A")
    ap.add_argument("--label-b", default="B")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    text = report(args.a, args.b, args.label_a, args.label_b)
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
