"""Full nonlinear JKR fit of a retract branch (exact closed form δ(F)).

The tip positions z of the retract from the maximum load down to the pull-off
are fitted with z(F) = z_c − δ(F; E*, W), δ(F) from
a³ = (R/K)[F + 3πWR + √(6πWRF + (3πWR)²)], δ = a²/R − √(2πWa/E*)
(:func:`afmconfocal.adhesion.jkr.indentation_from_force`), free E*, W and the
surface position z_c, with :func:`scipy.optimize.least_squares`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from afmconfocal.adhesion.jkr import indentation_from_force

__all__ = ["JKRFit", "fit_jkr_retract"]


@dataclass(frozen=True)
class JKRFit:
    """Result of :func:`fit_jkr_retract`.

    Attributes
    ----------
    E_star_Pa : float
        Reduced modulus, Pa.
    W_J_m2 : float
        Work of adhesion, J/m².
    surface_m : float
        Tip position of the undeformed surface (δ = 0), m.
    rms_m : float
        RMS residual of the tip position, m.
    n_points : int
        Points fitted.
    success : bool
        The optimiser converged.
    message : str
        Optimiser message.
    """

    E_star_Pa: float
    W_J_m2: float
    surface_m: float
    rms_m: float
    n_points: int
    success: bool
    message: str


def fit_jkr_retract(tip_m: np.ndarray, force_N: np.ndarray, *, radius: float,
                    E_star0: float, W0: float, surface0: float) -> JKRFit:
    """Fit E*, W and the surface position to a retract branch.

    Parameters
    ----------
    tip_m : array
        Tip position z = h + F/k, m (heights decrease towards the sample).
    force_N : array
        Baseline-corrected force, N (from the maximum load down to the pull-off).
    radius : float
        Probe radius, m.
    E_star0, W0, surface0 : float
        Starting values: Pa, J/m², m.

    Returns
    -------
    JKRFit
    """
    z = np.asarray(tip_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    scale = max(float(np.ptp(z)), 1e-12)

    def resid(p: np.ndarray) -> np.ndarray:
        e, w = np.exp(p[0]), np.exp(p[1])
        model = p[2] * scale - indentation_from_force(f, R=radius, E_star=e, W=w)
        return (model - z) / scale

    p0 = np.array([np.log(E_star0), np.log(W0), surface0 / scale])
    try:
        sol = least_squares(resid, p0, method="trf", x_scale=np.array([1.0, 1.0, 0.1]),
                            max_nfev=400)
    except (ValueError, FloatingPointError) as exc:  # pragma: no cover - defensive
        nan = float("nan")
        return JKRFit(nan, nan, nan, nan, int(z.size), False, str(exc))
    rms = float(np.sqrt(np.mean(sol.fun**2)) * scale)
    return JKRFit(float(np.exp(sol.x[0])), float(np.exp(sol.x[1])), float(sol.x[2] * scale),
                  rms, int(z.size), bool(sol.success), str(sol.message))
