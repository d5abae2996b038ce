"""Normal adhesion of colloidal-probe force curves (JKR, DMT, Maugis; SI units).

``analyse_adhesion(curve, radius=R)`` returns an :class:`AdhesionResult`:
pull-off force, work of adhesion W_ad (lower bound when the probe is still
attached at the end of the retract), two-point and fitted JKR moduli, work of
separation, Tabor/Maugis parameters and the regime, with ``flags``.
``analyse_adhesion_arrays`` does the same on plain arrays. Closed forms are in
:mod:`afmconfocal.adhesion.jkr`.
"""

from afmconfocal.adhesion import jkr
from afmconfocal.adhesion.analysis import (
    FLAGS,
    AdhesionError,
    AdhesionResult,
    analyse_adhesion_arrays,
)
from afmconfocal.adhesion.contact import HEIGHT_PRIORITY, select_height_channel, tip_position
from afmconfocal.adhesion.curve import analyse_adhesion, approach_and_retract

__all__ = [
    "analyse_adhesion",
    "analyse_adhesion_arrays",
    "approach_and_retract",
    "AdhesionResult",
    "AdhesionError",
    "FLAGS",
    "HEIGHT_PRIORITY",
    "select_height_channel",
    "tip_position",
    "jkr",
]
