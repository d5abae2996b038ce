"""JKR fit of an adhesive approach: E, the work of adhesion W and the contact point.

After the jump-in the probe follows the stable JKR branch (displacement control), so the
approach force is F = b for δ ≤ 0 and F = F_JKR(δ; E, W) for δ > 0
(:func:`afmconfocal.indentation.models.jkr_force`), δ = z_c − z, z = h + F/k the tip
position (measured force). E, W, z_c and b are fitted with
:func:`scipy.optimize.least_squares` (one curve at a time: the jump makes the model
discontinuous in z_c, so the start z_c is the baseline-band contact, which for a jump-in
is the last free point). The baseline line is removed first as in
:func:`~afmconfocal.indentation.fit.fit_approaches`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from afmconfocal.indentation.fit import IndentationError, _baselines
from afmconfocal.indentation.models import Geometry, jkr_force
from afmconfocal.indentation.models import force as elastic_force

__all__ = ["JKRApproachFit", "fit_jkr_approach"]


@dataclass(frozen=True)
class JKRApproachFit:
    """Result of :func:`fit_jkr_approach` (SI units; NaN where not fitted).

    Attributes
    ----------
    E_Pa, E_err_Pa : float
        Young's modulus and its standard error, Pa.
    W_J_m2, W_err_J_m2 : float
        Work of adhesion and its standard error, J/m².
    contact_point_m : float
        Tip position of the undeformed surface, m.
    indentation_max_m : float
        Largest indentation of the approach, m.
    fit_rms_N : float
        RMS residual, N.
    n_points : int
        Points fitted.
    flags : tuple of str
        ``no_contact``, ``fit_failed``.
    """

    E_Pa: float
    E_err_Pa: float
    W_J_m2: float
    W_err_J_m2: float
    contact_point_m: float
    indentation_max_m: float
    fit_rms_N: float
    n_points: int
    flags: tuple[str, ...] = ()


def fit_jkr_approach(height_m: np.ndarray, force_N: np.ndarray, *, spring_constant: float,
                     radius_m: float, poisson_ratio: float = 0.5,
                     threshold_sigma: float = 5.0) -> JKRApproachFit:
    """Fit E, W and the contact point to an adhesive approach (see the module docstring).

    Parameters
    ----------
    height_m, force_N : array
        Measured height (m, far → near) and force (N) of the approach.
    spring_constant : float
        N/m.
    radius_m : float
        Probe radius R, m.
    poisson_ratio : float
        Sample ν (E = E*(1 − ν²)).
    threshold_sigma : float
        Baseline band half-width in noise σ.

    Raises
    ------
    IndentationError
        Non-positive spring constant or radius, or mismatched arrays.
    """
    h = np.asarray(height_m, dtype=float).ravel()
    f = np.asarray(force_N, dtype=float).ravel()
    if h.size != f.size:
        raise IndentationError(f"height has {h.size} points, force {f.size}")
    if not (spring_constant > 0 and radius_m > 0):
        raise IndentationError(f"spring constant ({spring_constant!r} N/m) and radius "
                               f"({radius_m!r} m) must be positive")
    ok = np.isfinite(h) & np.isfinite(f)
    h, f = h[ok], f[ok]
    nan = float("nan")
    if h.size < 10:
        return JKRApproachFit(nan, nan, nan, nan, nan, nan, nan, int(h.size), ("no_contact",))
    s, o, r, nz, ic, _, _ = _baselines(h[None], f[None], np.ones((1, h.size), bool),
                                       threshold_sigma)
    if ic[0] < 0:
        return JKRApproachFit(nan, nan, nan, nan, nan, nan, nan, 0, ("no_contact",))
    fc = f - o[0] - s[0] * (h - r[0])
    z = h + fc / spring_constant
    i0 = max(int(ic[0]) - 1, 0)
    cp0 = float(z[i0])
    nu, R = poisson_ratio, radius_m
    # starts: W from the jump-in depth (F(δ→0) ≈ −(8/9)·1.5πWR), E from the largest load
    f_jump = float(np.min(fc[i0:])) if i0 < fc.size else 0.0
    W0 = max(-f_jump / (0.9 * 1.5 * np.pi * R), 1e-5)
    dmax = max(cp0 - float(z.min()), 1e-9)
    E0 = max(float(fc.max()) / float(elastic_force(np.array([dmax]), 1.0, Geometry("hertz", R),
                                                   nu)[0]), 10.0)
    fs = max(float(np.max(np.abs(fc))), 1e-15)

    def resid(p):
        E, W = E0 * np.exp(p[0]), W0 * np.exp(p[1])
        cp, b = cp0 + p[2] * dmax, p[3] * fs
        d = cp - z
        model = np.full_like(d, b)
        c = d > 0
        model[c] = b + jkr_force(d[c], E, W, radius=R, nu=nu)
        return (fc - model) / fs

    # the jump makes the cost piecewise in z_c: start from the band point and from the
    # tip positions around the jump, keep the lowest cost
    starts = sorted({(float(z[j]) - cp0) / dmax for j in range(max(i0 - 2, 0),
                                                               min(i0 + 3, z.size))})
    sol = None
    for c0 in starts:
        try:
            trial = least_squares(resid, np.array([0.0, 0.0, c0, 0.0]),
                                  x_scale=np.array([0.1, 0.1, 0.01, 0.01]), max_nfev=2000)
        except (ValueError, FloatingPointError):  # pragma: no cover - defensive
            continue
        if sol is None or trial.cost < sol.cost:
            sol = trial
    if sol is None:  # pragma: no cover - defensive
        return JKRApproachFit(nan, nan, nan, nan, cp0, nan, nan, int(h.size), ("fit_failed",))
    E, W = E0 * np.exp(sol.x[0]), W0 * np.exp(sol.x[1])
    J = sol.jac
    dof = max(h.size - 4, 1)
    with np.errstate(all="ignore"):
        cov = np.linalg.pinv(J.T @ J) * (2 * sol.cost / dof)
    e_err, w_err = E * np.sqrt(max(cov[0, 0], 0.0)), W * np.sqrt(max(cov[1, 1], 0.0))
    flags = () if sol.success else ("fit_failed",)
    cp = float(cp0 + sol.x[2] * dmax)
    return JKRApproachFit(float(E), float(e_err), float(W), float(w_err), cp,
                          max(cp - float(z.min()), 0.0),
                          float(np.sqrt(2 * sol.cost / h.size) * fs), int(h.size), flags)
