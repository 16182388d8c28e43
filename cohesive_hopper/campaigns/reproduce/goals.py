"""The goals of a reproduction: fig2's and fig3's fits against the paper's numbers, each within
``k`` combined standard errors (``goals.md`` of ``cohesive-hopper reproduce all``)."""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..store import atomic_write
from .points import PAPER_C_SIM


def goal_check(
    fig2_fits: Sequence[Mapping[str, Any]], fig3_fits: Sequence[Mapping[str, Any]], k: float = 2.0
) -> tuple[list[str], bool]:
    """The goals of a calibration's out-of-sample check, as report lines, and whether all hold.

    Goals: g0 and b of Eq. 1 within ``k`` combined standard errors of Supplemental Table 1 at
    every phi_c (fig2's fits, rows as in ``fig2_fits.csv``); C of Eq. 6 from P_c(w/delta)
    within ``k`` combined errors of the paper's 0.690 +- 0.004; and Eq. 5 for <s> with the same
    C: the <s> fit's C within ``k`` combined errors of the P_c fit's (fig3's fits, rows as in
    ``fig3_fits.csv``, delta in units of d). Combined error: sqrt(err_model^2 + err_paper^2).
    """

    def f(row: Mapping[str, Any], key: str) -> float:
        return float(row[key])

    lines = [
        "| quantity | phi_c | this run | paper | difference [combined s.e.] | within |",
        "|---|---|---|---|---|---|",
    ]

    def add(name: str, phi: str, v: float, e: float, p: float, pe: float) -> bool:
        z = (v - p) / math.hypot(e, pe) if math.isfinite(v) and math.isfinite(e) else math.nan
        ok = bool(abs(z) <= k)  # a failed fit (NaN) is not within
        lines.append(
            f"| {name} | {phi} | {v:.4g} +- {e:.2g} | {p:.4g} +- {pe:.2g} | {z:+.1f} | "
            f"{'yes' if ok else 'no'} |"
        )
        return ok

    n = {}
    for name in ("g0", "b"):
        n[name] = sum(
            add(
                name,
                f"{f(row, 'phi_c_paper'):g}",
                f(row, name),
                f(row, name + "_err"),
                f(row, "paper_" + name),
                f(row, "paper_" + name + "_err"),
            )
            for row in sorted(fig2_fits, key=lambda r: f(r, "phi_c_paper"))
        )
    d_rows = [r for r in fig3_fits if "units of d" in str(r["x"])]
    pc = next(r for r in d_rows if r["fit"] == "P_c")
    sm = next(r for r in d_rows if r["fit"] == "s")
    ok_c = add("C from P_c (Eq. 6)", "all", f(pc, "C"), f(pc, "C_err"), *PAPER_C_SIM)
    ok_s = add(
        "C from <s> (Eq. 5), against C from P_c",
        "all",
        f(sm, "C"),
        f(sm, "C_err"),
        f(pc, "C"),
        f(pc, "C_err"),
    )
    ng = len(fig2_fits)
    ok_all = n["g0"] == ng and n["b"] == ng and ok_c and ok_s
    lines += [
        "",
        f"g0 within {k:g} s.e.: {n['g0']} of {ng}; b: {n['b']} of {ng}; "
        f"<s> fit chi2/dof = {f(sm, 'statistic'):.0f} / {int(f(sm, 'dof'))}; "
        f"all goals {'met' if ok_all else 'not met'}",
    ]
    return lines, ok_all


def write_goals(out: str | os.PathLike[str], k: float = 2.0) -> tuple[Path, bool]:
    """Write ``goals.md`` into a reproduction folder holding fig2's and fig3's fits CSVs.

    The table of :func:`goal_check` (Eq. 1's g0 and b per phi_c, C of Eq. 6 and Eq. 5 against
    the paper); returns (path, whether all goals are met)."""
    outp = Path(out)
    rows = {}
    for t in ("fig2", "fig3"):
        with open(outp / f"{t}_fits.csv", newline="") as fh:
            rows[t] = list(csv.DictReader(fh))
    lines, ok = goal_check(rows["fig2"], rows["fig3"], k)
    path = outp / "goals.md"
    head = [
        "# The reproduction against the paper's numbers",
        "",
        f"Goal: every number within {k:g} combined standard errors of the paper's "
        "(Supplemental Table 1; Fig. 3b's C = 0.690 +- 0.004; Eq. 5 with the C of Eq. 6).",
        "",
    ]
    text = "\n".join(head + lines) + "\n"
    atomic_write(path, lambda fh: fh.write(text))
    return path, ok
