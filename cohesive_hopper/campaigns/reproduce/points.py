"""What a target runs and what its trials say point by point: the paper's points of fig2, fig3
and supp (:func:`plan`), and one row per point from the stored trials (:func:`collect`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...analysis import mean_sem, poisson_error, simulation_delta_over_d, wilson_interval
from ...model import data
from ...model.params import Params
from ..campaign import QUICK_SCALE, QUICK_SCENE, preset_scene
from ..store import ResultStore
from ..sweep import expand_grid

TARGETS = ("fig2", "fig3", "supp")
PHI_C = (7.5e-5, 1e-4, 1.5e-4, 2e-4)
#: opening widths of fig3 / supp (w/d), 1.75 to 6 as in the paper (which ran 51 points)
W_OVER_D = (1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5, 6.0)
QUICK_TRIALS = 8
QUICK_PHI_C = PHI_C
QUICK_W_OVER_D = (2.0, 2.5, 3.0, 4.0)
PAPER_C_SIM = (0.690, 0.004)


@dataclass(frozen=True)
class Plan:
    """What a target runs: base parameters, explicit points, trials, and notes for the report."""

    target: str
    base: Params
    points: list[dict[str, Any]]
    trials: int
    quick: bool
    scale: float
    notes: list[str] = field(default_factory=list)


def plan(
    target: str,
    trials: int | None = None,
    quick: bool = False,
    preset: str = "paper",
    overrides: Mapping[str, Any] | None = None,
) -> Plan:
    """The points of ``target`` (see module doc); ``trials`` defaults to 100 (8 if quick).

    ``overrides`` (names as in :meth:`Params.updated`, e.g. ``{"numerics.dt": 2.5}``) are set
    on the preset after the quick scene, for every point; the points' own w/d, phi_c and g_s
    win over them.
    """
    if target not in TARGETS:
        raise ValueError(f"target must be one of {', '.join(TARGETS)}; got {target!r}")
    if trials is None:
        trials = QUICK_TRIALS if quick else 100
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    base, scale = preset_scene(preset, quick)
    notes: list[str] = []
    if quick:
        notes.append(
            "QUICK MODE: reduced scene, not the paper's: "
            + ", ".join(f"{k} = {v}" for k, v in QUICK_SCENE.items())
            + f"; g_s and phi_c multiplied by {QUICK_SCALE:g} (delta 5-19 % above the paper's); "
            f"{trials} trials per point. Differences from the paper are expected "
            f"and say nothing about the model."
        )
    if overrides:
        base = base.updated(dict(overrides))
        notes.append(
            "numerics and parameters set on the preset: "
            + ", ".join(f"{k} = {v}" for k, v in overrides.items())
        )
    points: list[dict[str, Any]] = []
    if target == "fig2":
        t2 = data.load("table2_simulation")
        for phi in PHI_C:
            gs = t2["g_s"][np.isclose(t2["phi_c"], phi)]
            for g in sorted(float(x) for x in gs):
                points.append({"w_over_d": 3.0, "phi_c": phi * scale, "g_s": g * scale})
    else:
        phis = QUICK_PHI_C if quick else PHI_C
        ws = QUICK_W_OVER_D if quick else W_OVER_D
        for phi in phis:
            for w in ws:
                points.append({"w_over_d": w, "phi_c": phi * scale, "g_s": 0.01 * scale})
    return Plan(
        target=target,
        base=base,
        points=points,
        trials=trials,
        quick=quick,
        scale=scale,
        notes=notes,
    )


def collect(store: ResultStore, pl: Plan, backend: str) -> list[dict[str, Any]]:
    """One row per point of ``pl`` from the stored trials with index < ``pl.trials``.

    Columns: the point's w_over_d, phi_c, g_s, phi_c_paper and g_s_paper (unscaled), delta/d and
    w/delta (equilibrium reading), trials, clogs, timeouts, P_c (of the trials that ended:
    clogs / (trials - timeouts)), its Poisson error and Wilson 68 % interval, and the mean
    avalanche size <s> (s = N for a hopper that emptied) with its standard error.
    """
    rows = []
    for pt in expand_grid(pl.base, pl.points):
        res = [t.result for t in store.trials(pt.key, backend) if t.trial < pl.trials]
        p = pt.params
        d_over_d = simulation_delta_over_d(p)
        ended = [r for r in res if r.status != "timeout"]
        k, n = sum(r.clogged for r in ended), len(ended)
        row: dict[str, Any] = {
            "w_over_d": p.hopper.w_over_d,
            "phi_c": p.interactions.phi_c,
            "g_s": p.gravity.g_s,
            "phi_c_paper": p.interactions.phi_c / pl.scale,
            "g_s_paper": p.gravity.g_s / pl.scale,
            "N": p.droplets.n,
            "delta_over_d": d_over_d,
            "w_over_delta": p.hopper.w_over_d / d_over_d,
            "trials": len(res),
            "timeouts": len(res) - n,
            "clogs": k,
        }
        if n:
            lo, hi = wilson_interval(k, n)
            ms = mean_sem(np.array([r.avalanche for r in ended], float))
            row.update(
                P_c=k / n,
                P_c_err=float(poisson_error(k, n)),
                P_c_lo=float(lo),
                P_c_hi=float(hi),
                s_mean=ms.mean,
                s_sem=ms.sem,
            )
        else:
            row.update(
                P_c=math.nan,
                P_c_err=math.nan,
                P_c_lo=math.nan,
                P_c_hi=math.nan,
                s_mean=math.nan,
                s_sem=math.nan,
            )
        rows.append(row)
    return rows
