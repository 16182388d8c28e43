"""The paper's own numbers checked against each other: its tables and its master curve, with no
trial of ours (every fig2 and fig3 report carries these lines)."""

from __future__ import annotations

import math

import numpy as np

from ...analysis import master_pc
from ...model import data
from .points import PAPER_C_SIM


def table2_delta2g(phi_c: float) -> float:
    """delta^2 g_s of Supplemental Table 2 at ``phi_c`` (delta in units of d): the mean over the
    table's entries at that phi_c, constant among them within 1.5 %."""
    t2 = data.load("table2_simulation")
    sel = np.isclose(t2["phi_c"], phi_c)
    return float(np.mean(t2["delta"][sel] ** 2 * t2["g_s"][sel]))


def published_check() -> list[str]:
    """Report lines: are the paper's tables consistent with each other, and under which unit?

    At g = g0 (Supp. Table 1) P_c = 1/2. Supp. Table 2 gives delta(g) with delta^2 g constant per
    phi_c, hence delta at g0; the master curve (C = 0.690, N = 190) then predicts P_c at
    x = w/delta for w/d = 3 under the two readings of delta's unit. Only numbers printed in the
    paper enter.
    """
    t1 = data.load("table1_simulation")
    out = [
        "| phi_c | g0 (Table 1) | delta/d at g0 (Table 2) | x = (w/d)/(delta/d) | P_c(x), "
        "Eq. 6 | x if delta is in units of R | P_c there |",
        "|---|---|---|---|---|---|---|",
    ]
    for phi, g0 in zip(t1["phi_c"], t1["g0"], strict=True):
        d = math.sqrt(table2_delta2g(phi) / g0)
        x = 3.0 / d
        out.append(
            f"| {phi:g} | {g0:g} | {d:.3f} | {x:.3f} | "
            f"{float(master_pc(x, PAPER_C_SIM[0])):.2f} | {2 * x:.3f} | "
            f"{float(master_pc(2 * x, PAPER_C_SIM[0])):.1e} |"
        )
    return out


def master_curve_sigmoid(
    delta2g: float, C: float = PAPER_C_SIM[0], w_over_d: float = 3.0, N: float = 190.0
) -> tuple[float, float]:
    """(g0, b) of Eq. 1 that the master curve (Eq. 6 with Eq. 5) implies at a fixed opening.

    With cohesion delta^2 g = ``delta2g`` constant (Supplemental Table 2, delta in units of d),
    x = w/delta = (w/d) sqrt(g / delta2g), and Eq. 6 reads P_c(g) = 1 - exp(-N / s(x)),
    s = exp(C (x^2 - 1)) - 1. P_c = 1/2 at s0 = N / ln 2, so x0^2 = 1 + ln(1 + s0) / C and
    g0 = delta2g x0^2 / (w/d)^2. Eq. 1's slope at g0 is -1 / (4 b); matching it gives
    b / g0 = s0^2 / (2 N C x0^2 (1 + s0)), the same at every cohesion strength (0.114 for
    C = 0.690, N = 190): a master curve in w/delta fixes the relative width of Fig. 2's sigmoids.
    """
    s0 = N / math.log(2.0)
    x02 = 1.0 + math.log1p(s0) / C
    g0 = delta2g * x02 / w_over_d**2
    return g0, g0 * s0**2 / (2.0 * N * C * x02 * (1.0 + s0))


def master_curve_table1(C: float = PAPER_C_SIM[0], w_over_d: float = 3.0) -> list[str]:
    """Report lines: Supplemental Table 1 beside the g0 and b its own master curve implies.

    delta^2 g per phi_c from :func:`table2_delta2g`; (g0, b) from :func:`master_curve_sigmoid`;
    the differences are in Table 1's errors."""
    t1 = data.load("table1_simulation")
    out = [
        f"| phi_c | g0, Table 1 | g0, Eq. 6 (C = {C:g}) | difference [s.e.] | b, Table 1 | "
        "b, Eq. 6 | difference [s.e.] | b/g0, Table 1 | b/g0, Eq. 6 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for phi, g0, ge, b, be in zip(
        t1["phi_c"], t1["g0"], t1["g0_err"], t1["b"], t1["b_err"], strict=True
    ):
        g0m, bm = master_curve_sigmoid(table2_delta2g(phi), C, w_over_d)
        out.append(
            f"| {phi:g} | {g0:.4g} +- {ge:.1g} | {g0m:.4g} | {(g0m - g0) / ge:+.1f} | "
            f"{b:.2g} +- {be:.1g} | {bm:.3g} | {(bm - b) / be:+.1f} | {b / g0:.3f} | "
            f"{bm / g0m:.3f} |"
        )
    return out
