"""P_c(N): clogging against the number of droplets, the paper's Eq. 6 tested beyond N = 190.

Target ``pcn`` of ``cohesive-hopper reproduce`` (:func:`reproduce_pcn`). The paper ran N = 190
droplets only, yet its Eq. 6, P_c(N) = 1 - exp(-N / <s>), is a statement about N: with a clog
hazard per droplet h that does not change during the discharge, avalanche sizes are geometric,
<s> = (1 - h) / h, and a hopper of N droplets empties with probability (1 - h)^N. The hazard
measured at N = 190 is not constant (``docs/reproduction.md``): it rises as the hopper empties
and peaks when 20-38 droplets are left. This target asks what N does to it.

Points (w/d = 3, phi_c = 1e-4, the standard scene of Fig. 2):

* the *scan*: N = 95, 190, 380, 760 (:data:`SIZES`) at g_s = 0.01 and at the tail point 0.015,
  200 trials each;
* the *sigmoids*: Fig. 2's six g_s at phi_c = 1e-4 (0.0075 ... 0.03) at N = 190 and at the
  largest N of the scan (:data:`SIGMOID_SIZES`), 100 trials at the points the scan does not
  hold, so Eq. 1's width b can be set beside Supplemental Table 1's at both sizes.

The analysis (:func:`analyse`):

* the life table of the hazard per droplet at every point, against droplets left;
* where the hazard depends on: three models of one hazard per bin shared by every N, binned in
  droplets left L, in the fraction left L / N, or in droplets discharged k - 1, fitted to the
  trials of all N at one g_s by binomial likelihood (:func:`analysis.binned_hazard`) and
  compared by AIC; each is also tested against its per-N twin (likelihood ratio). The bins of
  L and of L / N coincide at N = 190 (:data:`LEFT_EDGES`, :data:`FRACTION_EDGES`), so the two
  models differ only in how the N = 190 structure carries to other N;
* the late window: the hazard with 20 <= L < 40 droplets left (where N = 190 peaks) and with
  20 / 190 <= L / N < 40 / 190, each over the bulk hazard (L >= 40) of the same trials;
* Eq. 6: the bulk hazard h_b (exposures with L >= 40: the discharge before the late window)
  gives <s> = (1 - h_b) / h_b and P_c = 1 - exp(-N / <s>), per N and pooled over N, set beside
  the measured P_c(N); and the P_c(N) that the shared hazard-of-L model implies,
  1 - prod_L (1 - h(L));
* Eq. 1 at each sigmoid size, b beside Table 1's.

``quick=True`` runs the reduced scene of :mod:`cohesive_hopper.campaigns.reproduce` at N = 8, 16,
32 with 8 trials per point: it tests the machinery, and its report says so.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .._version import __version__
from ..analysis import (
    Avalanches,
    FitError,
    FitResult,
    avalanches,
    binned_hazard,
    fit_sigmoid,
    mean_sem,
    poisson_error,
    simulation_delta_over_d,
    wilson_interval,
    z_score,
)
from ..model import data
from ..model.checks import check_int
from ..model.params import Params
from .campaign import (
    Reproduction,
    fmt,
    prepare_out,
    preset_scene,
    pyplot,
    save_png,
    wilson_bars,
    write_csv,
)
from .run_config import RunConfig, as_run_config
from .store import ResultStore, atomic_write
from .sweep import SweepSummary, expand_grid, run_sweep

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
_LABELS = {name: label for name, _, label in MODELS}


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


# -- collecting -------------------------------------------------------------------------------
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


# -- analyses ---------------------------------------------------------------------------------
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


def _scan(points: list[PointTrials], pl: SizePlan, g: float) -> list[PointTrials]:
    return [p for p in points if math.isclose(p.g_s, g) and p.n in pl.sizes and p.av is not None]


def bulk_hazard(av: Avalanches, late: float = LATE[1]) -> tuple[float, float, float, float]:
    """(h, se, clogs, exposures) over the exposures with at least ``late`` droplets left."""
    hz = binned_hazard([av], "left", [late, math.inf])
    X, E = float(hz.exposures.sum()), float(hz.events.sum())
    if X == 0:
        return math.nan, math.nan, E, X
    h = E / X
    se = math.sqrt(h * (1 - h) / X) if 0 < h < 1 else math.nan
    return h, se, E, X


def eq6(h: float, se: float, n: int) -> tuple[float, float]:
    """Eq. 6 from a constant hazard: P_c = 1 - exp(-N / <s>), <s> = (1 - h) / h, with the
    delta-method error from the error ``se`` of h."""
    if not math.isfinite(h):
        return math.nan, math.nan
    if not (0 < h < 1):
        return (0.0 if h == 0 else 1.0), math.nan
    x = n * h / (1 - h)
    return -math.expm1(-x), math.exp(-x) * n * se / (1 - h) ** 2


def analyse(points: list[PointTrials], pl: SizePlan) -> tuple[list[dict], list[str], dict]:
    """Hazard models, late window, Eq. 6 and the sigmoids; returns (fit rows, report lines,
    plot data)."""
    fits: list[dict[str, Any]] = []
    lines: list[str] = []
    plot: dict[str, Any] = {"scan": {}, "sigmoids": {}, "scale": pl.scale}
    comparable = not pl.quick
    for g0 in SCAN_G:
        g = g0 * pl.scale
        scan = _scan(points, pl, g)
        if len(scan) < 2:
            continue
        avs = [p.av for p in scan]
        assert all(a is not None for a in avs)
        lines += ["", f"### g_s = {g0:g}" + (f" (x {pl.scale:g})" if pl.scale != 1 else ""), ""]
        # 1. which coordinate the hazard follows
        lines += [
            "Hazard models fitted to the trials of every N at once (binomial likelihood over "
            "droplet exposures): one hazard per bin shared by all N, against one per N and bin "
            "(likelihood-ratio p). Lower AIC is better; a difference above 10 is decisive.",
            "",
            "| hazard depends on | bins | shared: AIC | per N: AIC | LR p (shared vs per N) |",
            "|---|---|---|---|---|",
        ]
        models = {}
        for name, edges, label in MODELS:
            sh = binned_hazard(avs, name, edges, shared=True)
            own = binned_hazard(avs, name, edges, shared=False)
            lr = max(0.0, 2 * (own.loglik - sh.loglik))
            dof = own.params - sh.params
            p = float(stats.chi2.sf(lr, dof)) if dof > 0 else math.nan
            models[name] = (sh, own, p)
            lines.append(
                f"| {label} | {sh.params} | {sh.aic:.1f} | {own.aic:.1f} | "
                f"{p:.2g} ({lr:.1f} on {dof} dof) |"
            )
            fits.append(
                {
                    "kind": "hazard_model",
                    "g_s": g,
                    "model": name,
                    "bins": sh.params,
                    "aic_shared": sh.aic,
                    "aic_per_n": own.aic,
                    "lr": lr,
                    "lr_dof": dof,
                    "lr_p": p,
                }
            )
        best = min(models, key=lambda k: models[k][0].aic)
        others = sorted(models[k][0].aic - models[best][0].aic for k in models if k != best)
        lines += [
            "",
            f"Best shared model: the hazard as a function of **{_LABELS[best]}**, by "
            f"{others[0]:.1f} AIC units over the next.",
        ]
        # the life table of every N, in bins of droplets left
        own = models["left"][1]
        lines += [
            "",
            "Life tables: clog hazard per droplet in bins of droplets left L, per N (clogs / "
            "droplet exposures in the bin; blank: no droplet reached the bin).",
            "",
            "| L | " + " | ".join(f"N = {n}" for n in own.n) + " |",
            "|---|" + "---|" * len(own.n),
        ]
        for j in range(len(own.edges) - 1):
            if not own.exposures[:, j].any():
                continue
            lo_e, hi_e = own.edges[j], own.edges[j + 1]
            span = f"{lo_e:.0f}+" if not np.isfinite(hi_e) else f"{lo_e:.0f}-{hi_e - 1:.0f}"
            cells = []
            for i, n in enumerate(own.n):
                X, E = own.exposures[i, j], own.events[i, j]
                cells.append(f"{E / X:.2g} ({E:.0f}/{X:.0f})" if X else "")
                if X:
                    fits.append(
                        {
                            "kind": "life_table",
                            "g_s": g,
                            "N": int(n),
                            "left_lo": float(lo_e),
                            "left_hi": float(hi_e),
                            "exposures": float(X),
                            "events": float(E),
                            "hazard": float(E / X),
                        }
                    )
            lines.append(f"| {span} | " + " | ".join(cells) + " |")
        # 2. the late window
        lines += [
            "",
            f"Late window: the hazard with {LATE[0]} <= L < {LATE[1]} droplets left (where N = "
            f"{REFERENCE_N} peaks) and with the same fraction of N, each over the bulk hazard "
            f"(L >= {LATE[1]}) of the same trials; 95 % intervals (exact Poisson for the "
            "windows).",
            "",
            "| N | bulk hazard (L >= 40) | fixed number: 20 <= L < 40 | ratio | same fraction: "
            "L / N in [0.105, 0.21) | ratio |",
            "|---|---|---|---|---|---|",
        ]
        fr = (LATE[0] / REFERENCE_N, LATE[1] / REFERENCE_N)
        for p in scan:
            hb, hse, _, _ = bulk_hazard(p.av)
            wl = binned_hazard([p.av], "left", LATE)
            wf = binned_hazard([p.av], "fraction", fr)
            cells = [f"| {p.n} | {fmt(hb, hse)} |"]
            row: dict[str, Any] = {"kind": "late_window", "g_s": g, "N": p.n, "bulk": hb}
            for key, w in (("number", wl), ("fraction", wf)):
                X, E = float(w.exposures.sum()), float(w.events.sum())
                if X == 0:
                    cells.append(" no exposure | - |")
                    row.update({f"{key}_hazard": math.nan, f"{key}_events": 0})
                    continue
                ratio = (
                    f"{E / X / hb:.1f} [{w.hazard_lo[0] / hb:.1f}, {w.hazard_hi[0] / hb:.1f}]"
                    if hb and np.isfinite(hb)
                    else "n/a"
                )
                cells.append(
                    f" {E / X:.3g} [{w.hazard_lo[0]:.2g}, {w.hazard_hi[0]:.2g}] ({int(E)} in "
                    f"{int(X)}) | {ratio} |"
                )
                row.update(
                    {
                        f"{key}_hazard": E / X,
                        f"{key}_lo": float(w.hazard_lo[0]),
                        f"{key}_hi": float(w.hazard_hi[0]),
                        f"{key}_events": int(E),
                        f"{key}_exposures": int(X),
                    }
                )
            lines.append("".join(cells))
            fits.append(row)
        # 3. Eq. 6 from the bulk hazard, per N and pooled; and from the shared hazard of L
        pooled = binned_hazard(avs, "left", [LATE[1], math.inf])
        Xp, Ep = float(pooled.exposures.sum()), float(pooled.events.sum())
        hp = Ep / Xp if Xp else math.nan
        hp_se = math.sqrt(hp * (1 - hp) / Xp) if Xp and 0 < hp < 1 else math.nan
        sh_left = models["left"][0]
        lines += [
            "",
            f"Eq. 6, P_c(N) = 1 - exp(-N / <s>), with <s> = (1 - h_b) / h_b from the bulk hazard "
            f"(L >= {LATE[1]}): of the same N, and pooled over every N (h_b = {fmt(hp, hp_se)}, "
            f"<s> = {fmt((1 - hp) / hp if hp else math.nan)}); and the P_c(N) of the shared "
            "hazard of droplets left, 1 - prod_L (1 - h(L)). Differences in standard errors "
            "(measured and predicted errors combined; the shared h(L) has the measured error "
            "only, and it is fitted to these trials).",
            "",
            "| N | P_c measured | <s> of the bulk (same N) | Eq. 6, same N | z | Eq. 6, pooled "
            "bulk | z | shared h(L) | z |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        curve = []
        for p in scan:
            k, m = int(p.av.clogged.sum()), p.av.s.size
            pc, pc_err = k / m, math.sqrt(max(k / m * (1 - k / m), 0.25 / m) / m)
            hb, hse, _, _ = bulk_hazard(p.av)
            e_same = eq6(hb, hse, p.n)
            e_pool = eq6(hp, hp_se, p.n)
            # the shared hazard of L: survival of every exposure L = 1 ... N
            L = np.arange(1, p.n + 1)
            b = np.searchsorted(sh_left.edges, L, side="right") - 1
            hL = np.nan_to_num(sh_left.hazard[b])
            pc_l = float(-np.expm1(np.sum(np.log1p(-np.clip(hL, 0, 1 - 1e-16)))))

            def z(pred: tuple[float, float], pc: float = pc, err: float = pc_err) -> float:
                return z_score(pc, err, pred[0], pred[1] if np.isfinite(pred[1]) else 0.0)

            s_b = (1 - hb) / hb if hb and np.isfinite(hb) else math.nan
            zs = [z(e) if np.isfinite(e[0]) else math.nan for e in (e_same, e_pool, (pc_l, 0.0))]
            lines.append(
                f"| {p.n} | {pc:.3f} +- {pc_err:.3f} | {fmt(s_b)} | {fmt(*e_same)} | "
                f"{zs[0]:+.1f} | {fmt(*e_pool)} | {zs[1]:+.1f} | {pc_l:.3f} | {zs[2]:+.1f} |"
            )
            fits.append(
                {
                    "kind": "eq6",
                    "g_s": g,
                    "N": p.n,
                    "P_c": pc,
                    "P_c_err": pc_err,
                    "bulk_hazard": hb,
                    "bulk_hazard_err": hse,
                    "s_bulk": s_b,
                    "eq6_same_n": e_same[0],
                    "eq6_same_n_err": e_same[1],
                    "eq6_pooled": e_pool[0],
                    "eq6_pooled_err": e_pool[1],
                    "shared_left": pc_l,
                }
            )
            curve.append((p.n, pc, p, e_same, e_pool, pc_l))
        plot["scan"][g0] = {"points": curve, "models": models, "pooled": (hp, hp_se)}
    # 4. the sigmoids
    t1 = data.load("table1_simulation")
    sel = np.isclose(t1["phi_c"], PHI_C)
    ref_b = (float(t1["b"][sel][0]) * pl.scale, float(t1["b_err"][sel][0]) * pl.scale)
    ref_g0 = (float(t1["g0"][sel][0]) * pl.scale, float(t1["g0_err"][sel][0]) * pl.scale)
    lines += [
        "",
        "### Eq. 1 at each size (phi_c = 1e-4, Fig. 2's six g_s)",
        "",
        "| N | g0 | b | b - Table 1 (s.e.) | deviance / dof |",
        "|---|---|---|---|---|",
    ]
    sig: dict[int, FitResult | None] = {}
    for n in pl.sigmoid_sizes:
        pts = [p for p in points if p.n == n and p.av is not None]
        g = np.array([p.g_s for p in pts])
        k = np.array([int(p.av.clogged.sum()) for p in pts])
        m = np.array([p.av.s.size for p in pts])
        fit: FitResult | None
        try:
            fit = fit_sigmoid(g, k, m)
        except (FitError, ValueError):
            fit = None
        sig[n] = fit
        plot["sigmoids"][n] = (g, fit)
        if fit is None:
            lines.append(f"| {n} | no fit | no fit | n/a | n/a |")
            continue
        g0v, bv = fit["g0"], fit["b"]
        zb = z_score(bv[0], bv[1], *ref_b)
        lines.append(
            f"| {n} | {fmt(*g0v)} | {fmt(*bv)} | {'(' if not comparable else ''}{zb:+.1f}"
            f"{')' if not comparable else ''} | {fit.statistic:.1f} / {fit.dof} |"
        )
        fits.append(
            {
                "kind": "sigmoid",
                "N": n,
                "g0": g0v[0],
                "g0_err": g0v[1],
                "b": bv[0],
                "b_err": bv[1],
                "paper_b": ref_b[0],
                "paper_b_err": ref_b[1],
                "paper_g0": ref_g0[0],
                "deviance": fit.statistic,
                "dof": fit.dof,
            }
        )
    lines.append(
        f"\nSupplemental Table 1 at phi_c = 1e-4 (N = 190): g0 = {fmt(*ref_g0)}, b = {fmt(*ref_b)}."
    )
    done = [n for n in pl.sigmoid_sizes if sig.get(n) is not None]
    if len(done) == 2:
        a, b = (sig[n]["b"] for n in done)
        lines.append(
            f"b at N = {done[1]} against N = {done[0]}: {z_score(b[0], b[1], a[0], a[1]):+.1f} "
            f"standard errors; its distance to Table 1's b: {abs(b[0] - ref_b[0]):.2g} against "
            f"{abs(a[0] - ref_b[0]):.2g}."
        )
    return fits, lines, plot


# -- the figure -------------------------------------------------------------------------------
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


# -- the driver -------------------------------------------------------------------------------
def reproduce_pcn(
    out: str | os.PathLike[str],
    trials: int | None = None,
    quick: bool = False,
    *,
    preset: str = "fast",
    command: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    sizes: Sequence[int] | None = None,
    run: RunConfig | None = None,
) -> Reproduction:
    """Run (or resume) the P_c(N) sweep into ``out``, analyse, draw and write the report.

    Arguments as :func:`cohesive_hopper.campaigns.reproduce.reproduce`, and ``sizes``
    (:func:`plan`). Writes ``pcn_points.csv``, ``pcn_fits.csv``, ``pcn.png`` and ``pcn_report.md``
    beside the shared store ``results.sqlite`` (or ``run.store``).
    """
    run = as_run_config(run)
    pl = plan(trials, quick, preset, overrides, sizes)
    backend = run.resolved_backend
    outp = prepare_out(out, "pcn_report.md")
    run = run.with_default_store(outp / "results.sqlite")
    db_path = run.store
    t0 = time.perf_counter()
    ran = skipped = n_points = n_trials = clogged = timeouts = 0
    summary: SweepSummary | None = None
    # the cheap scan first: its points are what the analysis needs most
    for pts, trials_g in pl.groups:
        if not pts:
            continue
        summary = run_sweep(pl.base, pts, trials_g, run=run)
        ran += summary.ran
        skipped += summary.skipped
        n_points += summary.points
        n_trials += summary.trials
        clogged += summary.clogged
        timeouts += summary.timeouts
    assert summary is not None
    summary = SweepSummary(
        store=str(db_path),
        points=n_points,
        trials=n_trials,
        skipped=skipped,
        ran=ran,
        clogged=clogged,
        wall_time=time.perf_counter() - t0,
        timeouts=timeouts,
    )
    with ResultStore(db_path, readonly=True) as db:
        points = collect(db, pl, backend)
    rows = point_rows(points, pl.scale)
    fits, lines, pdata = analyse(points, pl)
    points_csv, fits_csv = outp / "pcn_points.csv", outp / "pcn_fits.csv"
    write_csv(points_csv, rows)
    _write_fits(fits_csv, fits)
    fig: Path | None = outp / "pcn.png"
    fig_note = ""
    try:
        plot(rows, pdata, fig)
    except ImportError as e:
        fig, fig_note = None, str(e)
    report = outp / "pcn_report.md"
    _write_report(report, pl, rows, lines, summary, backend, command, fig, fig_note)
    return Reproduction(
        target="pcn",
        report=report,
        points_csv=points_csv,
        fits_csv=fits_csv,
        figure=fig,
        summary=summary,
        timeouts=sum(r["timeouts"] for r in rows),
    )


def _write_fits(path: Path, fits: list[dict[str, Any]]) -> None:
    """The fit rows of every kind in one CSV (the union of their columns)."""
    cols: list[str] = []
    for f in fits:
        cols += [c for c in f if c not in cols]
    write_csv(path, [{c: f.get(c, "") for c in cols} for f in fits])


def _write_report(
    path: Path,
    pl: SizePlan,
    rows: list[dict[str, Any]],
    lines: list[str],
    summary: SweepSummary,
    backend: str,
    command: str | None,
    fig: Path | None,
    fig_note: str,
) -> None:
    b = pl.base
    n_to = sum(r["timeouts"] for r in rows)
    n_all = sum(r["trials"] for r in rows)
    notes = list(pl.notes)
    if n_to:
        notes.append(
            f"WARNING: {n_to} of {n_all} trials timed out (max_time {b.protocol.max_time:g}); "
            "they are left out of P_c and of every hazard (see the timeouts column)."
        )
    txt = ["# P_c(N): clogging against the number of droplets", ""]
    txt += [f"> {n}" for n in notes] + ([""] if notes else [])
    txt += [
        f"- command: `{command}`" if command else "- command: (called from Python)",
        f"- code version {__version__}, backend `{backend}`; w/d = {W_OVER_D:g}, phi_c = "
        f"{PHI_C * pl.scale:g}; integrator {b.numerics.integrator}, dt = {b.numerics.dt:g} t0, "
        f"solver {b.numerics.solver}, clog at max speed < {b.protocol.clog_speed:g} g_s",
        f"- {summary.points} points; this call ran {summary.ran} trials ({summary.skipped} found "
        f"stored) in {summary.wall_time:.0f} s wall time",
        f"- timeouts: {n_to} of {n_all} trials",
        "- hazard per droplet: exposure k is the k-th droplet to leave (or the clog in front of "
        "it); L = N - k + 1 droplets are in the hopper then (cohesive_hopper.analysis.survival)",
    ]
    txt += lines
    txt += [
        "",
        "## Points",
        "",
        "| N | g_s | w/delta | trials | clogs | timeouts | P_c | <s> |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        txt.append(
            f"| {r['N']} | {r['g_s']:.4g} | {r['w_over_delta']:.3f} | {r['trials']} | "
            f"{r['clogs']} | {r['timeouts']} | {fmt(r['P_c'], r['P_c_err'])} | "
            f"{fmt(r['s_mean'], r['s_sem'])} |"
        )
    txt += [
        "",
        "Every table above is in `pcn_fits.csv` (column `kind`), the points in `pcn_points.csv`.",
        "",
        f"Figure: `{fig.name}`" if fig else f"Figure not drawn: {fig_note}",
        "",
    ]
    atomic_write(path, lambda fh: fh.write("\n".join(txt)))
