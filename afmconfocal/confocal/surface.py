"""Substrate surface in an x-z frame: levels, sub-pixel contour and the far-field level.

The frame is first smoothed (Gaussian, σ ≈ 1 px) and normalised column by column
to ``N = (I − b) / (P(x) − b)``, with ``b`` the air / sphere background and
``P(x)`` the *local* PDMS plateau 2–4 µm below the surface (a deep or global level
is biased by depth attenuation and bleaching by ~0.7 px). The surface is the
``N = 0.5`` iso-line:

* :func:`column_surface` (fast): the first crossing from the air side in each
  column that is followed by at least ``min_run`` PDMS rows (so a thin bright
  reflective rim is skipped), linearly interpolated; single-valued;
* :func:`contour_surface` (precise): marching squares
  (:func:`skimage.measure.find_contours`), which follows overhangs and folds
  back on itself.

:func:`far_field_level` fits ``z = z∞ + C / r`` (z downward, r from the sphere axis)
to the free surface at ``r > 2a``: on a thick substrate the depression decays as
1/r, and the field-of-view edge used as reference underestimates d (by ~0.2 µm
at d = 2 µm).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import median_filter

from afmconfocal.util.robust import robust_std

__all__ = ["normalise_frame", "column_surface", "contour_surface", "far_field_level",
           "FarField", "Levels", "orient_air_top"]


@dataclass(frozen=True)
class Levels:
    """Intensity levels of a frame (raw units)."""

    background: float
    plateau: np.ndarray      # per column
    noise: float             # sd of single pixels in bulk PDMS
    snr: float               # plateau / noise (median over columns)


def orient_air_top(frame: np.ndarray) -> tuple[np.ndarray, bool]:
    """Flip the frame so the dark air / probe side is on top; returns ``(frame, flipped)``."""
    n = max(1, frame.shape[0] // 10)
    flipped = bool(np.mean(frame[:n]) > np.mean(frame[-n:]))
    return (frame[::-1] if flipped else frame), flipped


def normalise_frame(frame: np.ndarray, dz_act_m: float, *, sigma_px: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray, Levels]:
    """Smooth and normalise a frame (air on top) column by column.

    Parameters
    ----------
    frame : ndarray, shape (z, x)
        Raw frame.
    dz_act_m : float
        Actual row spacing (nominal step × axial scale), m.
    sigma_px : float, default 1.0
        Gaussian smoothing, px.

    Returns
    -------
    norm : ndarray of float32
        ``(I_s − b) / (P(x) − b)``: 0 in air, 1 on the local PDMS plateau.
    smooth : ndarray of float32
        The smoothed frame.
    levels : Levels
    """
    raw = np.asarray(frame, np.float32)
    sm = cv2.GaussianBlur(raw, (0, 0), sigma_px) if sigma_px > 0 else raw
    lo, hi = np.percentile(sm, (2, 98))
    thr = 0.5 * (lo + hi)
    below = sm < thr
    b = float(np.median(sm[below])) if below.any() else float(lo)
    nz, nx = sm.shape
    first = np.where((sm > thr).any(axis=0), np.argmax(sm > thr, axis=0), nz)
    k0 = int(round(2e-6 / dz_act_m))
    k1 = max(k0 + 2, int(round(4e-6 / dz_act_m)))
    rows = first[None, :] + np.arange(k0, k1)[:, None]
    valid = rows < nz
    vals = np.where(valid, sm[np.clip(rows, 0, nz - 1), np.arange(nx)[None, :]], np.nan)
    with np.errstate(all="ignore"):
        plateau = np.nanmedian(np.where(valid.any(axis=0)[None, :], vals, hi), axis=0)
    plateau = np.where(np.isfinite(plateau), plateau, hi)
    plateau = median_filter(plateau, size=min(nx, 15), mode="nearest")
    # depth attenuation: extrapolate the plateau from 3 µm (band centre) to the surface
    # with the decay between the 2-4 and 4-6 µm bands (a 5 % drop over 3 µm biases
    # the half level by ~0.04 µm towards the air)
    rows2 = rows + (k1 - k0)
    ok2 = (rows2 < nz).all(axis=0) & valid.all(axis=0)
    if ok2.sum() >= 5:
        deep = np.median(sm[rows2[:, ok2], np.arange(nx)[None, ok2]], axis=0)
        near = np.median(sm[rows[:, ok2], np.arange(nx)[None, ok2]], axis=0)
        ratio = float(np.median((near - lo) / np.maximum(deep - lo, 1e-6)))
        if 1.0 < ratio < 1.5:
            plateau = lo + (plateau - lo) * ratio ** ((k0 + k1) / (2.0 * (k1 - k0)))
    plateau = np.maximum(plateau, b + 1e-6 * max(1.0, abs(b)) + 1e-3)
    rv = np.where(valid, raw[np.clip(rows, 0, nz - 1), np.arange(nx)[None, :]], np.nan)
    with np.errstate(all="ignore"):
        noise = float(np.nanmedian(np.nanstd(rv, axis=0))) if valid.any() else float("nan")
    snr = float(np.median(plateau - b) / noise) if noise and np.isfinite(noise) else float("nan")
    norm = ((sm - b) / (plateau - b)[None, :]).astype(np.float32)
    return norm, sm, Levels(background=b, plateau=plateau, noise=noise, snr=snr)


def column_surface(norm: np.ndarray, *, min_run: int = 3, level: float = 0.5) -> np.ndarray:
    """Sub-pixel surface row per column (NaN where there is no PDMS).

    Parameters
    ----------
    norm : ndarray, shape (z, x)
        Normalised frame, air on top.
    min_run : int, default 3
        Rows at or above ``level`` that must follow the crossing.
    level : float, default 0.5
        Iso-level.

    Returns
    -------
    ndarray of float, shape (x,)
        Row coordinate of the crossing (row centres at integers).
    """
    nz, nx = norm.shape
    m = (norm >= level).astype(np.int32)
    cs = np.vstack([np.zeros((1, nx), np.int32), np.cumsum(m, axis=0)])
    run = max(1, min(min_run, nz))
    full = (cs[run:] - cs[:-run]) == run          # rows k..k+run-1 all PDMS
    has = full.any(axis=0)
    k = np.argmax(full, axis=0)
    cols = np.arange(nx)
    km1 = np.clip(k - 1, 0, nz - 1)
    v0, v1 = norm[km1, cols], norm[k, cols]
    with np.errstate(all="ignore"):
        frac = np.clip((level - v0) / (v1 - v0), 0, 1)
    row = np.where(k > 0, km1 + frac, 0.0)
    return np.where(has, row, np.nan)


def contour_surface(norm: np.ndarray, *, level: float = 0.5) -> np.ndarray:
    """Longest ``level`` iso-contour (marching squares) as ``(n, 2)`` (row, col) points."""
    from skimage.measure import find_contours

    contours = find_contours(norm, level)
    if not contours:
        return np.empty((0, 2))
    return max(contours, key=len)


@dataclass(frozen=True)
class FarField:
    """Far-field surface level from :func:`far_field_level`."""

    z_inf_m: float           # level at r → ∞ (z downward), m
    c_m2: float              # 1/r coefficient, m²
    n_points: int
    method: str              # "1/r", "mean" or "none"


def _tail_basis(r: np.ndarray, a_h: float | None, radius: float | None) -> np.ndarray:
    """``1/r`` or, with a Hertz contact radius, the Hertz outer profile (→ 4a³/(3πR r))."""
    if not a_h or not radius:
        return 1.0 / r
    rr = np.maximum(r, a_h)
    u = ((2 * a_h * a_h - rr * rr) * np.arcsin(a_h / rr) + a_h * np.sqrt(rr * rr - a_h * a_h)
         ) / (np.pi * radius)
    return u / (4 * a_h ** 3 / (3 * np.pi * radius))


def far_field_level(x_m: np.ndarray, z_m: np.ndarray, xc_m: float, a_m: float, *,
                    r_min_m: float | None = None, correct: bool = True,
                    hertz_a_m: float | None = None, radius_m: float | None = None) -> FarField:
    """Fit ``z = z∞ + C / r`` to the free surface far from the contact.

    Parameters
    ----------
    x_m, z_m : ndarray
        Surface points (z downward), m; NaN ignored.
    xc_m : float
        Sphere axis, m.
    a_m : float
        Contact radius, m.
    r_min_m : float, optional
        Smallest distance used; default ``max(2a, a + 2 µm)``.
    correct : bool, default True
        Fit the 1/r tail; False: plain mean (the field-of-view reference).
    hertz_a_m, radius_m : float, optional
        With both, the tail basis is the Hertz outer displacement for contact
        radius ``hertz_a_m`` (exact for a Hertz contact, equal to ``C/r`` far out),
        so the fit can start closer to the contact with less extrapolation.

    Returns
    -------
    FarField
    """
    r = np.abs(np.asarray(x_m, float) - xc_m)
    z = np.asarray(z_m, float)
    r_min = r_min_m if r_min_m is not None else max(2 * a_m, a_m + 2e-6)
    use = np.isfinite(z) & (r > r_min)
    if use.sum() < 5:
        return FarField(float("nan"), float("nan"), int(use.sum()), "none")
    rr, zz = r[use], z[use]
    if not correct or rr.max() / rr.min() < 1.3:
        return FarField(float(np.median(zz)), 0.0, int(use.sum()), "mean")
    keep = np.ones(zz.size, bool)
    g = _tail_basis(rr, hertz_a_m, radius_m)
    for _ in range(2):
        A = np.column_stack([np.ones(keep.sum()), g[keep]])
        coef, *_ = np.linalg.lstsq(A, zz[keep], rcond=None)
        res = zz - (coef[0] + coef[1] * g)
        mad = robust_std(res[keep], 0.0) + 1e-12
        keep = np.abs(res) < 4 * mad
    z_inf, c = float(coef[0]), float(coef[1])
    if c < 0:  # a rising tail is not a far field: use the mean
        return FarField(float(np.median(zz)), 0.0, int(use.sum()), "mean")
    return FarField(z_inf, c, int(keep.sum()), "1/r")
