"""Force baseline with tilt correction (nanite-style ``correct_force_slope``).

A line F = offset + slope·h is fitted to the far, non-contact part of the
approach (force vs measured height) and subtracted from every segment, so
the baseline is flat and at zero force. The noise of the baseline is
estimated robustly (MAD of the residuals).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.util.robust import robust_std

__all__ = ["Baseline", "fit_baseline", "correct_force_slope", "robust_noise"]


@dataclass(frozen=True)
class Baseline:
    """A baseline line fit.

    Attributes
    ----------
    slope_N_per_m : float
        Tilt dF/dh, N/m.
    offset_N : float
        Force at h = ``ref_height_m``, N.
    ref_height_m : float
        Reference height of the line, m.
    noise_N : float
        Robust standard deviation of the residuals, N.
    n_points : int
        Points used in the fit.
    height_range_m : tuple of float
        (min, max) height of the fitted region, m.
    """

    slope_N_per_m: float
    offset_N: float
    ref_height_m: float
    noise_N: float
    n_points: int
    height_range_m: tuple[float, float]

    def __call__(self, height_m: np.ndarray) -> np.ndarray:
        """Baseline force at ``height_m``, N."""
        return self.offset_N + self.slope_N_per_m * (np.asarray(height_m) - self.ref_height_m)


def robust_noise(residual: np.ndarray) -> float:
    """Robust standard deviation 1.4826·MAD of ``residual`` (same unit; NaN when empty)."""
    return robust_std(residual)


def fit_baseline(height_m: np.ndarray, force_N: np.ndarray, *, tilt: bool = True) -> Baseline:
    """Fit the baseline line to a non-contact region.

    Parameters
    ----------
    height_m : array
        Measured height of the region, m.
    force_N : array
        Force of the region, N.
    tilt : bool
        Fit a slope (True) or only a constant offset (False, also used for
        fewer than 3 points or a region without height spread).

    Returns
    -------
    Baseline
    """
    h = np.asarray(height_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    if h.size == 0:
        raise ValueError("baseline region is empty")
    ref = float(np.mean(h))
    slope = 0.0
    if tilt and h.size >= 3 and np.ptp(h) > 0:
        slope, offset = np.polyfit(h - ref, f, 1)
    else:
        offset = float(np.median(f))
    resid = f - (offset + slope * (h - ref))
    return Baseline(float(slope), float(offset), ref, robust_noise(resid), int(h.size),
                    (float(h.min()), float(h.max())))


def correct_force_slope(height_m: np.ndarray, force_N: np.ndarray, baseline: Baseline
                        ) -> np.ndarray:
    """Subtract the baseline line from a force array, N."""
    return np.asarray(force_N, dtype=float) - baseline(height_m)
