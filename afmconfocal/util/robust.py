"""Robust statistics shared by the analyses: the scaled median absolute deviation."""

from __future__ import annotations

import numpy as np

__all__ = ["MAD_TO_SIGMA", "robust_std"]

#: 1 / Φ⁻¹(3/4): the MAD of a normal sample times this is its standard deviation.
MAD_TO_SIGMA = 1.4826


def robust_std(x: np.ndarray, center: float | None = None) -> float:
    """Robust standard deviation ``1.4826 · median(|x − center|)`` (same unit as ``x``).

    Parameters
    ----------
    x : array_like
        Samples (finite; filter NaN before calling).
    center : float, optional
        The centre; default the median of ``x``. Pass ``0.0`` for residuals of a fit.

    Returns
    -------
    float
        NaN for an empty ``x``.
    """
    a = np.asarray(x, dtype=float)
    if a.size == 0:
        return float("nan")
    c = np.median(a) if center is None else center
    return float(MAD_TO_SIGMA * np.median(np.abs(a - c)))
