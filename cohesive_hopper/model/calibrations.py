"""Named depletion calibrations: which (a, kT) and which reading of F_c a scene uses.

The paper gives neither the micelle radius a nor kT; a calibration is a named choice of both
(and of the force that F_c means), recorded in every stored trial's parameters
(``Interactions.calibration``), so stores of different calibrations never mix. The physics that
uses them is in :mod:`cohesive_hopper.model.cohesion`; this module holds only the data, so that the
parameter dataclasses can check a name without importing the physics.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the named calibration of the defaults
DEFAULT_CALIBRATION = "table2-diameter-equilibrium"


@dataclass(frozen=True)
class Calibration:
    """A named depletion calibration.

    Attributes:
        name: registry key.
        a: micelle radius [R].
        kT: thermal energy [force * length].
        reading: which force F_c is (``"equilibrium"`` or ``"pulloff"``, see module doc).
        delta_unit: unit of the paper's tabulated delta this calibration matches (``"d"``).
        source: where the numbers come from.
    """

    name: str
    a: float
    kT: float
    reading: str
    delta_unit: str
    source: str


#: named calibrations; ``interactions.calibration`` takes one of these names or ``"custom"``
CALIBRATIONS: dict[str, Calibration] = {
    DEFAULT_CALIBRATION: Calibration(
        name=DEFAULT_CALIBRATION,
        a=0.046,
        kT=0.42,
        reading="equilibrium",
        delta_unit="d",
        source=(
            "Supplemental Table 2 (right) read in units of the diameter d, F_c the depletion "
            "force at the equilibrium overlap of a free pair: delta within 0.6 % at all four "
            "phi_c (a = 0.04598, kT = 0.4206 rounded). The range a is fixed only weakly (by the "
            "9 % curvature of delta against phi_c)."
        ),
    ),
    "table2-fit-diameter-equilibrium": Calibration(
        name="table2-fit-diameter-equilibrium",
        a=0.0488,
        kT=0.4765,
        reading="equilibrium",
        delta_unit="d",
        source=(
            "The least-squares fit of the 19 deltas of Supplemental Table 2 (right) against "
            "their rounding error (three significant figures), diameter reading, equilibrium "
            "F_c: a = 0.0488 +- 0.0006 R, kT = 0.477, chi2 = 14.7 for 17 degrees of freedom "
            "(the default gives 567); cohesive_hopper.campaigns.calibrate.table2_minimum. Table 1 "
            "is not used: not a calibration of the clogging."
        ),
    ),
}
