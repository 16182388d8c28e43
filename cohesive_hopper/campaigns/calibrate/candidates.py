"""What a calibration runs: the candidates (a, kT) with kT set by Table 2 (and factors on F_c),
at Fig. 2's points (:func:`plan`), and what their stored trials say (:func:`collect`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ...analysis.table_fits import (
    custom_interactions,
    kT_from_table2,
    table2,
    table2_chi2,
)
from ...model.checks import check_choice, check_int, check_real
from ...model.cohesion import READINGS, cohesion_force, kT_for_force
from ...model.params import Params
from ..campaign import QUICK_SCALE, QUICK_SCENE, preset_scene
from ..store import ResultStore
from ..sweep import expand_grid

A_GRID = (0.01, 0.02, 0.046, 0.1, 0.2)
#: default factors on F_c for ``kt="free"``
FORCE_FACTORS = (0.55, 0.75, 1.0)
KT_MODES = ("table", "free")
QUICK_A_GRID = (0.046, 0.1)
QUICK_TRIALS = 12


@dataclass(frozen=True)
class Candidate:
    """One (a, kT) the calibration runs trials at.

    Attributes:
        a: micelle radius [R]; kT: thermal energy [force * length].
        factor: F_c over Table 2's F_c at this a (1 for ``kt="table"``).
        chi2_t2: chi2_T2 of this (a, kT).
    """

    a: float
    kT: float
    factor: float
    chi2_t2: float

    def changes(self) -> dict[str, Any]:
        """The parameter changes of this candidate (names as in :meth:`Params.updated`)."""
        return {"interactions.a": self.a, "kT": self.kT, "calibration": "custom"}


@dataclass(frozen=True)
class CalibrationPlan:
    """What a calibration runs: base parameters, candidates, Fig. 2's points, trials."""

    base: Params
    candidates: list[Candidate]
    fig2: list[tuple[float, float]]
    trials: int
    quick: bool
    scale: float
    kt: str
    reading: str
    notes: list[str] = field(default_factory=list)

    def points(self) -> list[dict[str, Any]]:
        """Every sweep point: candidates x Fig. 2's (phi_c, g_s), scaled in quick mode."""
        out = []
        for c in self.candidates:
            for phi, g in self.fig2:
                pt = dict(c.changes())
                pt.update({"w_over_d": 3.0, "phi_c": phi * self.scale, "g_s": g * self.scale})
                out.append(pt)
        return out


def plan(
    a_values: Sequence[float] | None = None,
    kt: str = "table",
    force_factors: Sequence[float] = FORCE_FACTORS,
    trials: int | None = None,
    quick: bool = False,
    preset: str = "fast",
    reading: str = "equilibrium",
    overrides: Mapping[str, Any] | None = None,
) -> CalibrationPlan:
    """The candidates and points of a calibration (validated before any work).

    Args:
        a_values: micelle radii [R] (default :data:`A_GRID`, :data:`QUICK_A_GRID` if quick).
        kt: ``"table"`` (kT from Table 2 at each a) or ``"free"`` (also F_c x ``force_factors``).
        force_factors: factors on F_c for ``kt="free"``.
        trials: trials per point (default 100, :data:`QUICK_TRIALS` if quick).
        quick: the reduced scene (module doc).
        preset: parameter preset of the trials.
        reading: which pair force F_c is (:data:`cohesive_hopper.model.cohesion.READINGS`).
        overrides: parameters set on the preset for every point.
    """
    check_choice("kt", kt, KT_MODES)
    check_choice("reading", reading, READINGS)
    if a_values is None:
        a_values = QUICK_A_GRID if quick else A_GRID
    a_values = [check_real("a", a, 0.0, 0.5, lo_open=True) for a in a_values]
    if not a_values:
        raise ValueError("a_values must hold at least one micelle radius")
    factors = (
        [check_real("force factor", f, 0.05, 5.0) for f in force_factors] if kt == "free" else [1.0]
    )
    if not factors:
        raise ValueError("force_factors must hold at least one factor")
    if trials is None:
        trials = QUICK_TRIALS if quick else 100
    trials = check_int("trials", trials, 1, None)
    base, scale = preset_scene(preset, quick)
    notes: list[str] = []
    if quick:
        notes.append(
            "QUICK MODE: this is NOT the calibration. Reduced scene ("
            + ", ".join(f"{k} = {v}" for k, v in QUICK_SCENE.items())
            + f"), g_s and phi_c x {QUICK_SCALE:g} and the paper's g0 and b scaled with them, "
            f"{trials} trials per point: it exercises the machinery only."
        )
    if overrides:
        base = base.updated(dict(overrides))
        notes.append("set on the preset: " + ", ".join(f"{k} = {v}" for k, v in overrides.items()))
    cands: list[Candidate] = []
    for a in sorted(set(a_values)):
        kT0, _ = kT_from_table2(a, reading, base.interactions)
        f0 = cohesion_force(custom_interactions(base.interactions, a, kT0, 1e-4), reading=reading)
        for fac in factors:
            kT = (
                kT0
                if fac == 1.0
                else kT_for_force(
                    custom_interactions(base.interactions, a, kT0, 1e-4),
                    a,
                    fac * f0,
                    reading=reading,
                )
            )
            cands.append(Candidate(a, kT, fac, table2_chi2(a, kT, reading, base.interactions)))
    phi, g, _, _ = table2()
    fig2 = sorted(zip(phi.tolist(), g.tolist(), strict=True))
    pl = CalibrationPlan(base, cands, fig2, trials, quick, scale, kt, reading, notes)
    expand_grid(base, pl.points())  # every point valid before any work
    return pl


def collect(store: ResultStore, pl: CalibrationPlan, backend: str) -> dict:
    """candidate -> {(phi_c, g_s): (clogs, trials ended)} from the stored trials of ``pl``."""
    out: dict[Candidate, dict[tuple[float, float], tuple[int, int]]] = {}
    pts = expand_grid(pl.base, pl.points())
    i = 0
    for cand in pl.candidates:
        d: dict[tuple[float, float], tuple[int, int]] = {}
        for phi, _ in pl.fig2:
            pt = pts[i]
            i += 1
            res = [t.result for t in store.trials(pt.key, backend) if t.trial < pl.trials]
            ended = [r for r in res if r.status != "timeout"]
            g = pt.params.gravity.g_s
            d[(phi, g)] = (sum(r.clogged for r in ended), len(ended))
        out[cand] = d
    return out
