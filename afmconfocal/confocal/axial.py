"""Axial scaling of confocal z (refractive-index mismatch) and its self-calibration.

Focusing from air (n1 = 1.0) into PDMS (n2 ≈ 1.41) compresses the image along z:
an actual distance inside the sample is ``f`` times the nominal stage / galvo
step, with ``f > 1`` (the "fishtank" effect; Huygens does not correct it).

Formulas (``NA`` the objective's numerical aperture):

* paraxial (Carlsson 1991; Hell et al. 1993): ``f = n2 / n1``;
* Lyakin, the shallow-depth limit of Loginov et al. 2024 (Optica,
  doi:10.1364/OPTICA.520595; hoogenboom-group/SF):
  ``f = sqrt(4 (n2² − n1²) + (n1 + sqrt(n1² − NA²))²) / (n1 + sqrt(n1² − NA²))``;
* Loginov critical value: ``f = (n1 − sqrt(n1² − NA²)) / (n2 − sqrt(n2² − NA²))``;
* Diel et al. 2020 ray median: ``f = tan(asin(NA / 2n1)) / tan(asin(NA / 2n2))``;
* Visser 1992 marginal ray: ``f = sqrt((n2² − NA²) / (n1² − NA²))`` (too high at high NA).

**Default**: Lyakin with n2 = 1.41 (Sylgard 184), n1 = 1.0 and NA = 0.85 (a 40×/0.85
air objective): ``f = 1.642``. Expect ±10 %: calibrate with the probe.

**Self-calibration**: a circle of radius R imaged with an assumed factor
``f_a`` while the true one is ``f_t`` is an ellipse ``(x − xc)² + k² (z − zc)² = R²``
with ``k = f_t / f_a``, whose curvature radius at the bottom is ``R f_t / f_a``;
so ``f_t ≈ f_a R_fit / R`` with ``R_fit = k R`` from the ellipse fit to the cap
(or, less exactly, a free-radius circle fit) (:func:`calibrate_axial_scale`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.util.robust import robust_std

__all__ = ["axial_scale_factor", "calibrate_axial_scale", "AxialCalibration",
           "DEFAULT_AXIAL_SCALE", "N_PDMS", "DEFAULT_NA", "AXIAL_METHODS"]

#: Refractive index of Sylgard 184 PDMS.
N_PDMS = 1.41
#: Numerical aperture assumed by default (40×/0.85 air objective).
DEFAULT_NA = 0.85
#: Methods accepted by :func:`axial_scale_factor`.
AXIAL_METHODS = ("paraxial", "lyakin", "loginov_critical", "diel_median", "visser")


def axial_scale_factor(na: float = DEFAULT_NA, n_sample: float = N_PDMS,
                       n_immersion: float = 1.0, method: str = "lyakin") -> float:
    """Axial scale factor ``f`` = actual / nominal z distance inside the sample.

    Parameters
    ----------
    na : float, default 0.85
        Numerical aperture of the objective (must be < ``n_immersion``).
    n_sample : float, default 1.41
        Refractive index of the sample (PDMS).
    n_immersion : float, default 1.0
        Refractive index of the immersion medium (air).
    method : str, default "lyakin"
        One of :data:`AXIAL_METHODS` (formulas in the module docstring).

    Returns
    -------
    float
    """
    n1, n2 = float(n_immersion), float(n_sample)
    if method == "paraxial":
        return n2 / n1
    if not 0 < na < n1:
        raise ValueError(f"NA {na} must be in (0, n_immersion = {n1})")
    root1 = np.sqrt(n1 * n1 - na * na)
    if method == "lyakin":
        return float(np.sqrt(4 * (n2 * n2 - n1 * n1) + (n1 + root1) ** 2) / (n1 + root1))
    if method == "loginov_critical":
        return float((n1 - root1) / (n2 - np.sqrt(n2 * n2 - na * na)))
    if method == "diel_median":
        return float(np.tan(np.arcsin(na / (2 * n1))) / np.tan(np.arcsin(na / (2 * n2))))
    if method == "visser":
        return float(np.sqrt((n2 * n2 - na * na) / (n1 * n1 - na * na)))
    raise ValueError(f"unknown axial scaling method {method!r}; known: {AXIAL_METHODS}")


#: Default axial scale factor (Lyakin, NA 0.85, PDMS n = 1.41): 1.642.
DEFAULT_AXIAL_SCALE = axial_scale_factor()


@dataclass(frozen=True)
class AxialCalibration:
    """Result of :func:`calibrate_axial_scale`.

    Attributes
    ----------
    assumed : float
        The factor the stack was analysed with.
    estimated : float
        ``assumed · median(R_fit) / R``.
    spread : float
        Robust relative scatter of the per-frame estimates (MAD · 1.4826 / median).
    n_frames : int
        Frames that contributed.
    mismatch : bool
        ``|estimated / assumed − 1| > tolerance``: the assumed factor is wrong.
    tolerance : float
        The relative tolerance used.
    """

    assumed: float
    estimated: float
    spread: float
    n_frames: int
    mismatch: bool
    tolerance: float


def calibrate_axial_scale(radius_fit_m: np.ndarray, radius_m: float, assumed: float,
                          *, tolerance: float = 0.08) -> AxialCalibration:
    """Estimate the axial scale factor from free-radius sphere fits.

    Parameters
    ----------
    radius_fit_m : array_like
        Bottom curvature radius of the imaged cap, one per frame, m (NaN ignored):
        ``k · R`` from :func:`afmconfocal.confocal.sphere.fit_axial_ratio` (what the
        pipeline uses) or a free-radius circle fit to the central cap.
    radius_m : float
        The probe's known radius, m.
    assumed : float
        Axial scale factor used for the fits.
    tolerance : float, default 0.08
        Relative difference above which ``mismatch`` is set. On synthetic stacks
        (d/R = 0.4, SNR 8) the ellipse estimate runs 2-3 % low with a 3-5 %
        frame-to-frame scatter, so a tighter tolerance raises false alarms.

    Returns
    -------
    AxialCalibration
    """
    r = np.asarray(radius_fit_m, float)
    r = r[np.isfinite(r) & (r > 0)]
    if r.size == 0:
        return AxialCalibration(assumed, float("nan"), float("nan"), 0, False, tolerance)
    est = assumed * r / radius_m
    med = float(np.median(est))
    spread = robust_std(est, med) / med if r.size > 1 else float("nan")
    return AxialCalibration(assumed=float(assumed), estimated=med, spread=spread,
                            n_frames=int(r.size), mismatch=bool(abs(med / assumed - 1) > tolerance),
                            tolerance=tolerance)
