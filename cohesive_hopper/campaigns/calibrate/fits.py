"""Each candidate's fits and the profile over a: Eq. 1 per phi_c against Table 1, chi2_T1 + chi2_T2,
the estimate of a (and of the F_c factor), the profile table."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...analysis import ProfileEstimate, binomial_deviance, profile_minimum, sigmoid
from ...analysis.table_fits import (
    PhiFit,
    combined_minimum,
    table1,
    table1_chi2,
)
from ...model.params import Interactions
from .candidates import Candidate


@dataclass(frozen=True)
class CandidateResult:
    """The fits of one candidate: Eq. 1 per phi_c, chi2_T1, chi2_T2 and their sum."""

    candidate: Candidate
    fits: list[PhiFit]
    chi2_t1: float
    chi2: float
    dof_t1: int
    #: binomial deviance of the trial outcomes against Table 1's own Eq. 1 (all points)
    deviance_t1: float = math.nan
    #: points in that deviance
    points: int = 0


def analyse(
    outcomes: Mapping[Candidate, Mapping[tuple[float, float], tuple[int, int]]],
    scale: float = 1.0,
    t2_weight: float = 1.0,
    reading: str = "equilibrium",
    base: Interactions | None = None,
) -> tuple[list[CandidateResult], ProfileEstimate, ProfileEstimate | None]:
    """Fit every candidate and profile chi2 over a (and over F_c when several factors ran).

    Args:
        outcomes: candidate -> {(phi_c unscaled, g_s): (clogs, trials)}.
        scale: the g scale of the run (quick mode), applied to Table 1.
        t2_weight: factor on chi2_T2: 1 / Birge ratio^2 (:func:`birge_ratio`) to inflate
            Table 2's rounding errors to the model's reach, 0 for the Table 1 part alone.
        reading, base: the F_c reading and base interactions of chi2_T2 (as in :func:`plan`).

    Returns:
        (per-candidate results, estimate of a, estimate of the F_c factor or None).
        With kT set by Table 2 (one factor, 1, per a) and ``t2_weight`` > 0, the estimate of a
        is :func:`combined_minimum` (chi2_T2 exact between the grid points); otherwise a
        parabola through the lowest grid points of the profile (:func:`profile_minimum`).
        A failed Eq. 1 fit makes that candidate's chi2 infinite (reported, not hidden).
    """
    paper = table1(scale)
    results: list[CandidateResult] = []
    for cand, pts in outcomes.items():
        # the binomial likelihood of the outcomes under Table 1's sigmoids, against the
        # saturated model: what the trials say of the paper's Eq. 1 without a fit of their own
        keys = sorted(pts)
        kk = np.array([pts[q][0] for q in keys], float)
        nn = np.array([pts[q][1] for q in keys], float)
        pp = np.array([sigmoid(np.array(g), paper[phi][0], paper[phi][2]) for phi, g in keys])
        dev = binomial_deviance(kk, nn, np.clip(pp, 1e-300, 1.0 - 1e-16))
        fits = []
        for phi in sorted({p for p, _ in pts}):
            gs = sorted(g for p, g in pts if p == phi)
            k = np.array([pts[(phi, g)][0] for g in gs])
            n = np.array([pts[(phi, g)][1] for g in gs])
            f = table1_chi2(np.array(gs), k, n, paper[phi])
            fits.append(dataclasses.replace(f, phi_c=phi))
        c1 = (
            float(sum(f.chi2 for f in fits)) if all(np.isfinite(f.chi2) for f in fits) else math.inf
        )
        total = c1 + t2_weight * cand.chi2_t2
        results.append(CandidateResult(cand, fits, c1, total, 2 * len(fits), dev, len(keys)))
    # profile over the force factor at each a, then over a
    by_a: dict[float, list[CandidateResult]] = {}
    for r in results:
        by_a.setdefault(r.candidate.a, []).append(r)
    prof_a, prof_c = [], []
    fac_est = None
    for a, rs in sorted(by_a.items()):
        if len(rs) >= 3:
            est = profile_minimum([r.candidate.factor for r in rs], [r.chi2 for r in rs])
            prof_c.append(est.chi2_min if est.bracketed else min(r.chi2 for r in rs))
        else:
            prof_c.append(min(r.chi2 for r in rs))
        prof_a.append(a)
    table_kt = all(len(rs) == 1 and rs[0].candidate.factor == 1.0 for rs in by_a.values())
    if table_kt and t2_weight > 0:
        t1 = [by_a[a][0].chi2_t1 for a in prof_a]
        a_est = combined_minimum(prof_a, t1, t2_weight, reading, base)
    else:
        a_est = profile_minimum(prof_a, prof_c)
    if any(len(rs) >= 3 for rs in by_a.values()):
        best_a = min(by_a, key=lambda a: min(r.chi2 for r in by_a[a]))
        rs = by_a[best_a]
        fac_est = profile_minimum([r.candidate.factor for r in rs], [r.chi2 for r in rs])
    return results, a_est, fac_est


def profile_table(results: Sequence[CandidateResult]) -> list[dict[str, Any]]:
    """One row per candidate (a, kT, F_c factor, chi2 parts, Eq. 1 fits per phi_c)."""
    rows = []
    for r in sorted(results, key=lambda r: (r.candidate.a, r.candidate.factor)):
        row: dict[str, Any] = {
            "a": r.candidate.a,
            "kT": r.candidate.kT,
            "F_c_factor": r.candidate.factor,
            "chi2_T2": r.candidate.chi2_t2,
            "chi2_T1": r.chi2_t1,
            "dof_T1": r.dof_t1,
            "chi2": r.chi2,
            "deviance_T1": r.deviance_t1,
            "points": r.points,
        }
        for f in r.fits:
            tag = f"{f.phi_c:g}"
            row.update(
                {
                    f"g0[{tag}]": f.g0,
                    f"g0_err[{tag}]": f.g0_err,
                    f"b[{tag}]": f.b,
                    f"b_err[{tag}]": f.b_err,
                }
            )
        rows.append(row)
    return rows


def table1_estimate(results: Sequence[CandidateResult]) -> ProfileEstimate:
    """Minimum over a of the Table 1 part alone (kT set by Table 2; F_c factor 1).

    A parabola in log a through the lowest grid points (:func:`profile_minimum`): what Table 1
    alone says of a, to set beside Table 2's own minimum (:func:`table2_minimum`)."""
    rs = sorted((r for r in results if r.candidate.factor == 1.0), key=lambda r: r.candidate.a)
    return profile_minimum([r.candidate.a for r in rs], [r.chi2_t1 for r in rs])
