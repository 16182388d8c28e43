"""The P_c(N) analysis: which coordinate the clog hazard follows (droplets left, the fraction left,
droplets discharged), the late window, Eq. 6 from the bulk hazard, and Eq. 1 at each size."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy import stats

from ...analysis import (
    Avalanches,
    FitError,
    FitResult,
    binned_hazard,
    fit_sigmoid,
    z_score,
)
from ...model import data
from ..campaign import fmt
from .points import (
    LATE,
    MODELS,
    PHI_C,
    REFERENCE_N,
    SCAN_G,
    PointTrials,
    SizePlan,
)

#: model name -> what the hazard depends on, as the report says it
_LABELS = {name: label for name, _, label in MODELS}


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
