"""Folds closed against the probe's wall: a bulge of the sphere's dark outline.

A fold that opens at the leading contact line and runs down along the sphere's wall
(fem's 1-1.5 µm folds at a 0.5 µm surface mesh) leaves a thin flap of PDMS between the
slit and the probe. With an unlabelled skin on every face the flap and the slit are
dark, and the point-spread function merges them with the dark sphere: the image shows
no separate dark line, only the sphere's outline standing further out along the
stretch of wall where the slit lies. Elsewhere in the contact the dye boundary follows
the sphere (one skin out, which the fixed-radius sphere fit absorbs); above the contact
line the outline leaves the sphere for good (air between surface and probe).

Per frame, on the leading side, for angles θ from the bottom of the sphere
(``edge_excess``): the radial distance beyond the fitted circle at which the
normalised image first rises above half the plateau. A slit is a bump of that excess
(``detect_wall_slit``): a local maximum at least ``min_excess_m`` above the excess at
the bottom of the contact and ``min_prominence_m`` above the lowest excess between it
and the contact line (the excess at the contact line itself rises monotonically from
the bottom's level into the air: no bump). Its length is the arc of wall over which
the excess stays above half the bump's height above the baseline (its ends interpolated
between the 1° samples), less the blur of the outline along the wall; mouth and tip at those
crossings.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import map_coordinates, uniform_filter1d
from scipy.signal import find_peaks

from afmconfocal.confocal.folds import FoldResult

__all__ = ["edge_excess", "detect_wall_slit"]


def edge_excess(norm: np.ndarray, dx_m: float, dz_act_m: float,
                circle_m: tuple[float, float, float], side: int, *,
                angles_deg: np.ndarray | None = None, inner_m: float = 0.5e-6,
                outer_m: float = 2.5e-6, step_m: float = 0.02e-6, hold_m: float = 0.06e-6,
                level: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Radial excess of the dark outline beyond the fitted circle, per angle, m.

    Parameters
    ----------
    norm : ndarray, shape (z, x)
        Normalised frame, air on top (0 in air, 1 on the PDMS plateau).
    dx_m, dz_act_m : float
        Column spacing and actual row spacing, m.
    circle_m : (float, float, float)
        Fitted sphere ``(xc, zc, R)`` in frame coordinates (z downward), m.
    side : {1, -1}
        Side of the sphere (+x or −x) to scan.
    angles_deg : ndarray, optional
        Angles from the sphere's bottom, degrees (default 0-85° every 1°).
    inner_m, outer_m, step_m : float
        Radial samples from ``R − inner_m`` to ``R + outer_m`` every ``step_m``, m.
    hold_m : float
        The image must stay above ``level`` over this radial distance (noise), m.
    level : float
        Fraction of the plateau that marks the dye boundary.

    Returns
    -------
    angles_deg, excess_m : ndarray
        ``excess_m`` is NaN where the ray leaves the frame or never reaches the level.
    """
    xc, zc, R = circle_m
    ang = np.arange(0.0, 85.5, 1.0) if angles_deg is None else np.asarray(angles_deg, float)
    rr = np.arange(-inner_m, outer_m + 0.5 * step_m, step_m)
    th = np.radians(ang)[:, None]
    px = (xc + side * (R + rr[None, :]) * np.sin(th)) / dx_m
    pz = (zc + (R + rr[None, :]) * np.cos(th)) / dz_act_m
    nz, nx = norm.shape
    inside = (px >= 0) & (px <= nx - 1) & (pz >= 0) & (pz <= nz - 1)
    v = map_coordinates(norm, [pz.ravel(), px.ravel()], order=1, mode="nearest").reshape(px.shape)
    hold = max(1, int(round(hold_m / step_m)))
    above = v > level
    # above the level for `hold` consecutive samples (a noise spike does not end the outline)
    run = np.ones_like(above)
    for j in range(hold):
        run[:, : above.shape[1] - j] &= above[:, j:]
        run[:, above.shape[1] - j:] = False
    first = np.where(run.any(axis=1), np.argmax(run, axis=1), -1)
    out = np.where(first >= 0, rr[np.clip(first, 0, None)], np.nan)
    # rays leaving the frame before the crossing are unknown
    idx = np.clip(first, 0, rr.size - 1)
    ok = inside[np.arange(ang.size), idx] & (first >= 0)
    return ang, np.where(ok, out, np.nan)


def detect_wall_slit(norm: np.ndarray, dx_m: float, dz_act_m: float,
                     circle_m: tuple[float, float, float], side: int, *,
                     min_excess_m: float = 0.3e-6, min_prominence_m: float = 0.15e-6,
                     air_m: float = 1.0e-6, base_deg: float = 15.0, smooth_deg: float = 3.0,
                     blur_m: float = 0.5e-6, min_length_m: float = 0.6e-6,
                     min_angle_deg: float = 10.0) -> FoldResult:
    """A fold closed along the sphere's wall on side ``side`` (see the module docstring).

    Parameters
    ----------
    norm, dx_m, dz_act_m, circle_m, side
        As :func:`edge_excess`.
    min_excess_m : float, default 0.3 µm
        The bump's top above the baseline (median excess over the bottom ``base_deg``), m:
        more than a skin (the flap and the far face's skin of the slit).
    min_prominence_m : float, default 0.15 µm
        The bump's top above the lowest excess between it and the contact line, m.
    air_m : float, default 1 µm
        Excess beyond which the outline is air (the contact line); the scan stops at the
        first angle from which the excess stays beyond it.
    base_deg, smooth_deg : float
        Baseline span from the bottom and the running-mean width of the excess, degrees.
    blur_m : float, default 0.5 µm
        Width (full width at half maximum) the blur gives the outline's bump along the wall
        at a point-like slit, m; subtracted in quadrature from the bump's width.
    min_length_m : float, default 0.6 µm
        Shorter slits are not reported.
    min_angle_deg : float, default 10°
        Bumps closer to the bottom are not considered (the contact's centre).

    Returns
    -------
    FoldResult
        Mouth at the bump's end towards the contact line, tip at its end towards the
        bottom (both on the outline), ``length_m`` the arc between them, ``contrast`` the
        bump's height (m), ``score`` its prominence over ``min_prominence_m``.
    """
    xc, zc, R = circle_m
    ang, e = edge_excess(norm, dx_m, dz_act_m, circle_m, side)
    if not np.isfinite(e).any():
        return FoldResult()
    base_sel = (ang <= base_deg) & np.isfinite(e)
    if base_sel.sum() < 3:
        return FoldResult()
    base = float(np.median(e[base_sel]))
    # stop at the contact line: the first angle from which the outline is air (or unknown)
    # for good; a slit next to the wall may stand out by more than air_m before it
    air = ~np.isfinite(e) | (e > base + air_m)
    good = np.flip(np.logical_and.accumulate(np.flip(air)))
    n = int(np.argmax(good)) if good.any() else e.size
    if n < 5:
        return FoldResult()
    k = max(1, int(round(smooth_deg / max(ang[1] - ang[0], 1e-9))))
    es = uniform_filter1d(e[:n], k, mode="nearest")
    # the truncated profile ends at the air level, so a peak's prominence is its height
    # over the lowest point between it and the contact line (or the bottom, if higher)
    prof = np.concatenate([es, [base + air_m]])
    peaks, props = find_peaks(prof, prominence=min_prominence_m)
    best = FoldResult()
    for p, prom in zip(peaks, props["prominences"], strict=True):
        if ang[p] < min_angle_deg or p >= n:
            continue
        height = es[p] - base
        if height < min_excess_m:
            continue
        half = base + 0.5 * height
        lo = p
        while lo > 0 and es[lo - 1] >= half:
            lo -= 1
        hi = p
        # towards the contact line: to half height or to the lowest point before it
        j_min = p + int(np.argmin(es[p:n]))
        while hi < j_min and es[hi + 1] >= half:
            hi += 1
        # the half-height crossings, linearly between the samples either side (a whole
        # sample step is R·1° = 0.15 µm of wall); an end without a crossing (the bottom,
        # or the lowest point before the contact line) lies half a step beyond its sample
        step = ang[1] - ang[0]
        a_lo = (ang[lo] - step * (es[lo] - half) / max(es[lo] - es[lo - 1], 1e-12)
                if lo > 0 else ang[lo] - 0.5 * step)
        a_hi = (ang[hi] + step * (es[hi] - half) / max(es[hi] - es[hi + 1], 1e-12)
                if hi < j_min and es[hi + 1] < half else ang[hi] + 0.5 * step)
        width = np.radians(a_hi - a_lo) * R
        length = float(np.sqrt(max(width * width - blur_m * blur_m, 0.0)))
        score = float(prom / min_prominence_m)
        if length < min_length_m or score <= best.score:
            continue
        r_out = R + float(es[p])
        t_hi, t_lo = np.radians(a_hi), np.radians(a_lo)
        mx, mz = xc + side * r_out * np.sin(t_hi), zc + r_out * np.cos(t_hi)
        tx, tz = xc + side * r_out * np.sin(t_lo), zc + r_out * np.cos(t_lo)
        best = FoldResult(True, length, mx, mz, tx, tz,
                          float(np.degrees(np.arctan2(tx - mx, tz - mz))), float(height), score,
                          "wall", longest_m=length)
    return best
