"""What the campaign targets share: the reduced scene of ``--quick``, the output folder, CSV
tables, numbers with their errors, figures.

Used by the reproduction targets (:mod:`cohesive_hopper.campaigns.reproduce`,
:mod:`cohesive_hopper.campaigns.pcn`) and the calibration
(:mod:`cohesive_hopper.campaigns.calibrate`), so that each starts from the same scene
and writes its files the same way: atomically
(:func:`cohesive_hopper.campaigns.store.atomic_write`), floats in CSV at full precision, a value
with its error in one format.

``quick`` runs a *reduced scene* so a whole campaign finishes in minutes: N = 16 droplets, RK4 at
dt = 2 t0 with 3 Jacobi sweeps, a denser start (fill fraction 0.5), the exit opened at max speed
< 0.1 g_s, a clog at max speed < 1e-5 g_s, and g_s and phi_c both multiplied by
:data:`QUICK_SCALE` (which keeps delta within 5-19 % of the paper's, F_c growing a little faster
than phi_c, while the flow runs 3x faster). Its numbers test the machinery, not the paper.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis import z_score
from ..model import presets
from ..model.params import Params
from .store import atomic_write, check_output_file
from .sweep import SweepSummary

#: the reduced scene of ``quick`` (see module doc)
QUICK_SCENE: dict[str, Any] = {
    "n": 16,
    "numerics.dt": 2.0,
    "solver": "jacobi",
    "sweeps": 3,
    "settle_speed": 0.1,
    "fill_fraction": 0.5,
    "clog_speed": 1e-5,
    "max_time": 5000.0,
    "g_max": 0.2,
}
QUICK_SCALE = 3.0


def preset_scene(preset: str, quick: bool) -> tuple[Params, float]:
    """The base scene of a campaign: the preset, on the reduced scene if ``quick``, and the
    factor its points' g_s and phi_c are scaled by (``QUICK_SCALE`` if quick, else 1)."""
    base = presets.get(preset)
    if not quick:
        return base, 1.0
    return base.updated(QUICK_SCENE), QUICK_SCALE


@dataclass(frozen=True)
class Reproduction:
    """Files written by a reproduction target and the sweep's summary."""

    target: str
    report: Path
    points_csv: Path
    fits_csv: Path
    figure: Path | None
    summary: SweepSummary
    timeouts: int = 0


def prepare_out(out: str | os.PathLike[str], report_name: str) -> Path:
    """The output folder ``out``, created if missing, with a report file that can be written.

    Raises:
        ValueError: before any work, for an ``out`` that is a file, has no parent folder, or
            cannot be written.
    """
    outp = Path(out)
    if outp.exists() and not outp.is_dir():
        raise ValueError(f"--out: {str(outp)!r} is a file; give a folder")
    if not outp.parent.is_dir():
        raise ValueError(f"--out: parent folder {str(outp.parent)!r} does not exist")
    try:
        outp.mkdir(exist_ok=True)
    except OSError as e:
        raise ValueError(f"--out: cannot create folder {str(outp)!r} ({e.strerror})") from None
    # every file of the report is written here at the end: prove now that it can be
    check_output_file(outp / report_name, "--out")
    return outp


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` (dicts with the same keys) as a CSV table, floats at full precision."""
    if not rows:
        return

    def write(fh: Any) -> None:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})

    atomic_write(path, write, newline="")


def fmt(v: float | None, e: float | None = None) -> str:
    """``v +- e`` at 4 and 2 significant digits; ``n/a`` for a missing or non-finite value."""
    if v is None or not np.isfinite(v):
        return "n/a"
    if e is None or not np.isfinite(e):
        return f"{v:.4g}"
    return f"{v:.4g} +- {e:.2g}"


def cmp_row(
    name: str,
    fit: tuple[float, float] | None,
    ref: tuple[float, float] | None,
    note: str = "",
    comparable: bool = True,
) -> str:
    """A report line; ``comparable=False`` puts the difference in parentheses."""
    ours = fmt(*fit) if fit else "no fit"
    paper = fmt(*ref) if ref else "n/a"
    if fit and ref and np.isfinite(fit[1]):
        z = z_score(fit[0], fit[1], ref[0], ref[1])
        # in parentheses: computed, but the two numbers do not describe the same system
        zs = f"{z:+.1f}" if comparable else f"({z:+.1f})"
    else:
        zs = "n/a"
    return f"| {name} | {ours} | {paper} | {zs} | {note} |"


TABLE_HEAD = [
    "| quantity | this run | paper | difference (std. errors) | note |",
    "|---|---|---|---|---|",
]


def wilson_bars(rows: list[dict[str, Any]]) -> np.ndarray:
    """Asymmetric error bars [2, m] of the Wilson 68 % interval (clipped at 0 for rounding)."""
    return np.array(
        [[r["P_c"] - r["P_c_lo"] for r in rows], [r["P_c_hi"] - r["P_c"] for r in rows]]
    ).clip(min=0.0)


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (files only), or an install hint."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise ImportError("figures need matplotlib: pip install cohesive-hopper[plot]") from e
    return plt


def save_png(fig: Any, path: Path, dpi: int = 120) -> None:
    """Write a matplotlib figure to ``path`` atomically and close it (``dpi``: the
    calibration's figure keeps its 110)."""
    plt = pyplot()
    try:
        atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi), mode="wb")
    finally:
        plt.close(fig)
