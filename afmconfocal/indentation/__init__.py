"""Young's modulus from the approach of force curves and force maps (SI units).

``fit_indentation(curve, radius_m=R)`` returns an
:class:`~afmconfocal.indentation.fit.IndentationFit` (E, its standard error, the
contact point, the largest indentation, the RMS residual, flags);
``fit_curves(curves, ...)`` fits many curves at once (force maps, QI);
``modulus_map`` arranges the results on the map grid. The force laws (Hertz paraboloid,
exact Sneddon sphere, cone, flat punch, the Dimitriadis bottom-effect correction, JKR)
are in :mod:`afmconfocal.indentation.models`; ``fit_jkr_approach`` fits E, W and the
contact point to an adhesive (jump-in) approach.
"""

from afmconfocal.indentation.curve import approach_arrays, fit_curves, fit_indentation
from afmconfocal.indentation.fit import (
    FLAGS,
    IndentationError,
    IndentationFit,
    IndentationOptions,
    band_contact_points,
    fit_approaches,
    fit_indentation_arrays,
)
from afmconfocal.indentation.jkr_fit import JKRApproachFit, fit_jkr_approach
from afmconfocal.indentation.maps import ModulusMap, modulus_map
from afmconfocal.indentation.models import MODELS, Geometry

__all__ = [
    "FLAGS",
    "MODELS",
    "Geometry",
    "IndentationError",
    "IndentationFit",
    "IndentationOptions",
    "JKRApproachFit",
    "ModulusMap",
    "approach_arrays",
    "band_contact_points",
    "fit_approaches",
    "fit_curves",
    "fit_indentation",
    "fit_indentation_arrays",
    "fit_jkr_approach",
    "modulus_map",
]
