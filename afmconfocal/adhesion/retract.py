"""Retract-curve features: pull-off, detachment, zero-force crossing, work of separation.

All functions take a retract ordered in time (near → far, height increasing),
with the baseline-corrected force (N) and the measured height (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.adhesion.baseline import robust_noise

__all__ = ["PullOff", "find_pull_off", "zero_force_height", "work_of_separation"]


@dataclass(frozen=True)
class PullOff:
    """The pull-off point and detachment of one retract curve.

    Attributes
    ----------
    index : int
        Index of the force minimum.
    force_N : float
        Pull-off force F_ad (positive), N: minimum of a quartic F(h) fitted to the
        points within ``depth``·F_ad of the minimum (the raw minimum when the fit
        is not usable).
    force_raw_N : float
        −min(F), N.
    height_m : float
        Measured height at the pull-off (minimum of the fitted polynomial), m.
    refined : bool
        Whether the polynomial minimum was used.
    detached : bool
        The force returns to the baseline and stays there before the end of the range.
    last_attached_index : int
        Last index below the baseline band (−threshold) after the minimum.
    tail_offset_N : float
        Median force of the detached far tail, N (0 when attached).
    """

    index: int
    force_N: float
    force_raw_N: float
    height_m: float
    refined: bool
    detached: bool
    last_attached_index: int
    tail_offset_N: float = 0.0


def find_pull_off(height_m: np.ndarray, force_N: np.ndarray, *, threshold_N: float,
                  depth: float = 0.1, tail_fraction: float = 0.03) -> PullOff:
    """Locate the pull-off and decide whether the probe detached.

    Parameters
    ----------
    height_m, force_N : array
        Retract measured height (m) and baseline-corrected force (N).
    threshold_N : float
        Half-width of the baseline band, N.
    depth : float
        Fit window: the contiguous points within ``depth·F_ad`` of the minimum.
    tail_fraction : float
        Fraction of the retract (at least 5 points) at its far end that must be
        back at the baseline for the probe to count as detached.

    Returns
    -------
    PullOff
    """
    h = np.asarray(height_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    n = f.size
    i = int(np.argmin(f))
    f_raw = -float(f[i])
    force, hv, refined = f_raw, float(h[i]), False
    # fit window chosen on a smoothed force (choosing it on the noisy force would favour
    # noise-low points and bias F_ad up), cut where the raw force jumps off
    fs = _smooth(f, max(5, (n // 100) | 1))
    i_s = int(np.argmin(fs))
    depth_s = max(-float(fs[i_s]), 0.0)
    lim = fs[i_s] + depth * depth_s
    jump = fs[i_s] + 0.5 * depth_s
    lo, hi = i_s, i_s
    while lo > 0 and fs[lo - 1] <= lim and f[lo - 1] <= jump:
        lo -= 1
    while hi < n - 1 and fs[hi + 1] <= lim and f[hi + 1] <= jump:
        hi += 1
    if hi - lo >= 6 and np.ptp(h[lo:hi + 1]) > 0:
        # quartic (quadratic for short windows) in a scaled height, minimum on a fine grid:
        # the minimum of F(h) is asymmetric, a parabola over the window is biased
        ref, half = h[i_s], 0.5 * float(np.ptp(h[lo:hi + 1]))
        x = (h[lo:hi + 1] - ref) / half
        coef = np.polyfit(x, f[lo:hi + 1], 4 if hi - lo >= 15 else 2)
        xs = np.linspace(x.min(), x.max(), 2001)
        ys = np.polyval(coef, xs)
        j = int(np.argmin(ys))
        if 0 < j < xs.size - 1:
            force, hv, refined = -float(ys[j]), float(ref + xs[j] * half), True
    # detachment: after the minimum, the far tail of the retract is back at the baseline,
    # or flat (a constant drag offset) and well above the minimum
    n_tail = max(5, int(tail_fraction * n))
    tail = f[-n_tail:]
    offset = float(np.median(tail))
    thr = max(threshold_N, 5.0 * robust_noise(tail))
    depth_n = max(f_raw, 0.0)
    ht = h[-n_tail:]
    change = float(np.polyfit(ht - ht.mean(), tail, 1)[0] * np.ptp(ht)) if np.ptp(ht) > 0 else 0.0
    flat = abs(change) <= max(2.0 * thr, 0.05 * depth_n)
    detached = bool(i < n - n_tail and (abs(offset) <= thr
                                        or (flat and abs(offset) <= 0.6 * depth_n)))
    if not detached:
        offset = 0.0
    below = np.flatnonzero(f[i:] - offset < -thr)
    last = i + int(below[-1]) if below.size else i
    return PullOff(i, force, f_raw, hv, refined, detached, last, offset)


def _smooth(f: np.ndarray, width: int) -> np.ndarray:
    """Running mean over ``width`` points (shrinking at the ends)."""
    if f.size < width:
        return f.copy()
    c = np.concatenate([[0.0], np.cumsum(f)])
    half = width // 2
    lo = np.clip(np.arange(f.size) - half, 0, f.size)
    hi = np.clip(np.arange(f.size) + half + 1, 0, f.size)
    return (c[hi] - c[lo]) / (hi - lo)


def zero_force_height(height_m: np.ndarray, force_N: np.ndarray, *, end: int,
                      band_N: float) -> tuple[float, int] | None:
    """Height of the last zero-force crossing (F ≥ 0 → F < 0) of the retract before ``end``.

    A line F(h) is fitted to the contiguous points around the crossing with
    |F| ≤ ``band_N`` (linear interpolation when fewer than 4 points).

    Returns
    -------
    (float, int) or None
        The crossing height (m) and the index of the last point with F ≥ 0;
        None when the force does not cross zero before ``end``.
    """
    h = np.asarray(height_m, dtype=float)
    f = np.asarray(force_N, dtype=float)
    seg = f[: end + 1]
    idx = np.flatnonzero((seg[:-1] >= 0) & (seg[1:] < 0))
    if idx.size == 0:
        return None
    j = int(idx[-1])
    lo, hi = j, j + 1
    while lo > 0 and abs(f[lo - 1]) <= band_N:
        lo -= 1
    while hi < end and abs(f[hi + 1]) <= band_N:
        hi += 1
    if hi - lo >= 3 and np.ptp(h[lo:hi + 1]) > 0:
        slope, icpt = np.polyfit(h[lo:hi + 1] - h[j], f[lo:hi + 1], 1)
        if slope < 0:
            x = -icpt / slope
            if h[lo] - h[j] <= x <= h[hi] - h[j]:
                return float(h[j] + x), j
    t = f[j] / (f[j] - f[j + 1])
    return float(h[j] + t * (h[j + 1] - h[j])), j


def work_of_separation(tip_m: np.ndarray, force_N: np.ndarray, *, start_tip_m: float,
                       start: int, stop: int) -> float:
    """−∫F dz under the zero-force line on the tip axis, J.

    Trapezoids from the zero crossing (``start_tip_m``, F = 0) through points
    ``start + 1 … stop`` (the last attached point; the jump-off itself is not
    included), with F clipped to ≤ 0.
    """
    z = np.concatenate([[start_tip_m], np.asarray(tip_m, dtype=float)[start + 1: stop + 1]])
    f = np.concatenate([[0.0], np.minimum(np.asarray(force_N, dtype=float)[start + 1: stop + 1],
                                          0.0)])
    if z.size < 2:
        return 0.0
    return float(-np.trapezoid(f, z))
