"""What the P_c(N) target runs and what its trials say point by point: the scan and the sigmoids
(:func:`plan`), the stored trials of every point (:func:`collect`) and one row per point
(:func:`point_rows`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...analysis import (
    Avalanches,
    avalanches,
    mean_sem,
    poisson_error,
    simulation_delta_over_d,
    wilson_interval,
)
from ...model.checks import check_int
from ...model.params import Params
from ..campaign import preset_scene
from ..store import ResultStore
from ..sweep import expand_grid

W_OVER_D = 3.0
PHI_C = 1e-4
#: droplets of the scan; Eq. 6's N
SIZES = (95, 190, 380, 760)
#: effective gravity of the scan: the standard point and the tail point of Fig. 2
SCAN_G = (0.01, 0.015)
#: Fig. 2's g_s at phi_c = 1e-4 (Supplemental Table 2, right)
SIGMOID_G = (0.0075, 0.009, 0.01, 0.015, 0.02, 0.03)
#: sizes at which the whole sigmoid is run (the paper's N and the largest of the scan)
SIGMOID_SIZES = (190, 760)
SCAN_TRIALS = 200
SIGMOID_TRIALS = 100
#: droplets left [lo, hi) of the late window: the peak of the hazard at N = 190 (20-38 left)
LATE = (20, 40)
#: bins of droplets left (and of droplets discharged); the reference size of the fraction bins
LEFT_EDGES = (1.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0, 640.0, 1280.0, 2560.0, math.inf)
REFERENCE_N = 190
#: bins of the fraction left L / N: those of LEFT_EDGES at N = 190, up to the whole hopper
FRACTION_EDGES = (0.0, *(e / REFERENCE_N for e in LEFT_EDGES[1:6]), 1.0 + 1e-12)
DISCHARGED_EDGES = (0.0, *LEFT_EDGES[1:])
#: the reduced scene: sizes, trials and late window of ``quick``
QUICK_SIZES = (8, 16, 32)
QUICK_SIGMOID_SIZES = (16, 32)
QUICK_TRIALS = 8
MODELS = (
    ("left", LEFT_EDGES, "droplets left L"),
    ("fraction", FRACTION_EDGES, "fraction left L / N"),
    ("discharged", DISCHARGED_EDGES, "droplets discharged k - 1"),
)


@dataclass(frozen=True)
class SizePlan:
    """What the target runs: base parameters, groups of (points, trials), and report notes."""

    base: Params
    groups: list[tuple[list[dict[str, Any]], int]]
    sizes: tuple[int, ...]
    sigmoid_sizes: tuple[int, ...]
    scale: float
    quick: bool
    notes: list[str] = field(default_factory=list)


def plan(
    trials: int | None = None,
    quick: bool = False,
    preset: str = "fast",
    overrides: Mapping[str, Any] | None = None,
    sizes: Sequence[int] | None = None,
    sigmoid_trials: int | None = None,
) -> SizePlan:
    """The points of the target (module doc).

    Args:
        trials: trials per scan point (default :data:`SCAN_TRIALS`, 8 if quick); the sigmoid
            points the scan does not hold get half as many (at least 1).
        quick: the reduced scene of :mod:`cohesive_hopper.campaigns.reproduce`.
        preset: the numerics (``fast``: the campaign's; the paper's RK4 at 0.1 t0 costs 1000x).
        overrides: parameters set on the preset for every point (not n, g_s, phi_c, w_over_d).
        sizes: droplets of the scan (default :data:`SIZES`); the sigmoids run at N = 190 (or
            the smallest size) and at the largest.
        sigmoid_trials: trials per sigmoid point that the scan does not hold (default half the
            scan's, at least 1); the sigmoid at the largest N costs most of the target.
    """
    if trials is not None:
        trials = check_int("trials", trials, 1, 1_000_000)
    if sizes is None:
        sizes = QUICK_SIZES if quick else SIZES
    sizes = tuple(sorted({check_int("sizes", s, 2, 100_000) for s in sizes}))
    if len(sizes) < 2:
        raise ValueError(f"sizes must hold at least two different N, got {sizes!r}")
    base, scale = preset_scene(preset, quick)
    notes: list[str] = []
    if quick:
        notes.append(
            "QUICK MODE: the reduced scene of the fig2/fig3 targets (N = "
            + ", ".join(map(str, sizes))
            + f", g_s and phi_c multiplied by {scale:g}): it tests the machinery; its numbers "
            "say nothing about the model."
        )
    if overrides:
        bad = sorted(set(overrides) & {"n", "droplets.n", "g_s", "phi_c", "w_over_d"})
        if bad:
            raise ValueError(f"--set cannot change {', '.join(bad)}: the points set them")
        base = base.updated(dict(overrides))
        notes.append(
            "parameters set on the preset: " + ", ".join(f"{k} = {v}" for k, v in overrides.items())
        )
    scan_trials = trials or (QUICK_TRIALS if quick else SCAN_TRIALS)
    if sigmoid_trials is not None:
        sig_trials = check_int("sigmoid_trials", sigmoid_trials, 1, 1_000_000)
    else:
        sig_trials = max(1, scan_trials // 2)
    if quick:
        sig_sizes = tuple(s for s in QUICK_SIGMOID_SIZES if s in sizes) or (sizes[0], sizes[-1])
    else:
        sig_sizes = (REFERENCE_N if REFERENCE_N in sizes else sizes[0], sizes[-1])

    def point(n: int, g: float) -> dict[str, Any]:
        return {"n": n, "w_over_d": W_OVER_D, "phi_c": PHI_C * scale, "g_s": g * scale}

    scan = [point(n, g) for g in SCAN_G for n in sizes]
    extra = [point(n, g) for n in sig_sizes for g in SIGMOID_G if g not in SCAN_G]
    return SizePlan(
        base=base,
        groups=[(scan, scan_trials), (extra, sig_trials)],
        sizes=sizes,
        sigmoid_sizes=sig_sizes,
        scale=scale,
        quick=quick,
        notes=notes,
    )


@dataclass(frozen=True)
class PointTrials:
    """The stored trials of one point: its parameters, the trials that ended, the timeouts."""

    n: int
    g_s: float
    params: Params
    av: Avalanches | None
    trials: int
    timeouts: int


def collect(store: ResultStore, pl: SizePlan, backend: str) -> list[PointTrials]:
    """The trials of every point of ``pl`` (index below the group's trial count)."""
    out = []
    for pts, trials in pl.groups:
        for pt in expand_grid(pl.base, pts):
            res = [t.result for t in store.trials(pt.key, backend) if t.trial < trials]
            ended = [r for r in res if r.status != "timeout"]
            n = pt.params.droplets.n
            av = (
                avalanches(
                    np.array([r.avalanche for r in ended]), np.array([r.clogged for r in ended]), n
                )
                if ended
                else None
            )
            out.append(
                PointTrials(
                    n, pt.params.gravity.g_s, pt.params, av, len(res), len(res) - len(ended)
                )
            )
    return sorted(out, key=lambda p: (p.g_s, p.n))


def point_rows(points: list[PointTrials], scale: float) -> list[dict[str, Any]]:
    """One row per point: counts, P_c with its Poisson error and Wilson 68 % interval, <s>."""
    rows = []
    for p in points:
        d = simulation_delta_over_d(p.params)
        row: dict[str, Any] = {
            "N": p.n,
            "g_s": p.g_s,
            "g_s_paper": p.g_s / scale,
            "phi_c": p.params.interactions.phi_c,
            "w_over_d": p.params.hopper.w_over_d,
            "w_over_delta": p.params.hopper.w_over_d / d,
            "trials": p.trials,
            "timeouts": p.timeouts,
            "clogs": int(p.av.clogged.sum()) if p.av else 0,
        }
        if p.av is not None:
            k, m = int(p.av.clogged.sum()), p.av.s.size
            lo, hi = wilson_interval(k, m)
            ms = mean_sem(p.av.s.astype(float))
            row.update(
                P_c=k / m,
                P_c_err=float(poisson_error(k, m)),
                P_c_lo=float(lo),
                P_c_hi=float(hi),
                s_mean=ms.mean,
                s_sem=ms.sem,
            )
        else:
            row.update(P_c=math.nan, P_c_err=math.nan, P_c_lo=math.nan, P_c_hi=math.nan)
            row.update(s_mean=math.nan, s_sem=math.nan)
        rows.append(row)
    return rows
