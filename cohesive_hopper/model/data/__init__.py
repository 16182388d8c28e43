"""The paper's supplemental tables as data files, so the published numbers can be refitted.

Hoggarth, Illing, Weeks, Dalnoki-Veress, "Clogging of cohesive particles in a two-dimensional
hopper", Supplemental Tables 1-3, transcribed as printed:

========================  ==================================================================
name                      columns
========================  ==================================================================
``table1_experiment``     C_m_mM, g0, g0_err, b, b_err [m s^-2]; Eq. 1 fits; b of 108 mM is
                          not given (NaN)
``table1_simulation``     phi_c, g0, g0_err, b, b_err [simulation units]
``table2_experiment``     C_m_mM, g_e [m s^-2], delta_um [micrometre]
``table2_simulation``     phi_c, g_s, delta (in units of the droplet diameter d, see
                          :mod:`cohesive_hopper.model.cohesion`)
``table3_experiment``     C_m_mM, C, C_err (the table's "C for Eq. 5")
``table3_simulation``     phi_c, C, C_err
``master_curve``          side, C, C_err, N, alpha: the master-curve fits of the main text
                          (C = 0.76 +- 0.01 experiment, 0.690 +- 0.004 simulation)
========================  ==================================================================

Notes on the printed tables: Table 2 lists the third experimental concentration as 71 mM where
Table 1 has 75 mM; and the simulation column of Table 3 repeats, within rounding, the g0 column
of Table 1 (7.7e-3 ... 18.8e-3 against 8.0e-3 ... 19.0e-3), so it is probably not a value of
the master-curve constant C. Both are kept as printed.
"""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np

TABLES = (
    "table1_experiment",
    "table1_simulation",
    "table2_experiment",
    "table2_simulation",
    "table3_experiment",
    "table3_simulation",
    "master_curve",
)


def load(name: str) -> dict[str, np.ndarray]:
    """One table as {column: array}; numeric columns as float arrays (blank cells NaN).

    Args:
        name: one of :data:`TABLES`.

    Raises:
        ValueError: unknown table name.
    """
    if name not in TABLES:
        raise ValueError(f"table must be one of {', '.join(TABLES)}; got {name!r}")
    text = resources.files(__name__).joinpath(f"{name}.csv").read_text()
    rows = list(csv.reader(text.splitlines()))
    head, body = rows[0], [r for r in rows[1:] if r]
    out: dict[str, np.ndarray] = {}
    for j, col in enumerate(head):
        vals = [r[j] for r in body]
        try:
            out[col] = np.array([float(v) if v != "" else np.nan for v in vals])
        except ValueError:
            out[col] = np.array(vals)
    return out
