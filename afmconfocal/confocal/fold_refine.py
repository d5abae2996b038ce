"""Model fit of a fold's self-contact line (the ``precise`` mode's fold size).

The detector's geometric estimate of a short inclined line is biased by the
anisotropic blur (the axial PSF smears the line's end along z, turning the line
towards the vertical and pushing the tip down). Here the line is fitted directly:
in isotropic pixels below the surface,

    I(x, z) = B(x, z) · (1 − c · (S ⊛ G)(x, z)),   B = Φ((z − s(x)) / σz),

with ``S`` a segment of width ``w`` from the mouth on the (median) surface
``s(x)`` at angle θ and length L, ``G`` the anisotropic Gaussian blur (σx, σz)
and ``B`` the blurred surface edge. Free: mouth column, θ, L, c (least squares,
:func:`scipy.optimize.least_squares`).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.optimize import least_squares
from scipy.special import ndtr

__all__ = ["refine_line"]


def _segment(rr: np.ndarray, cc: np.ndarray, r0: float, c0: float, ur: float, uc: float,
             length: float, half_w: float, taper: float = 0.0) -> np.ndarray:
    pr, pc = rr - r0, cc - c0
    s_raw = pr * ur + pc * uc
    s = np.clip(s_raw, 0, length)
    dist = np.hypot(pr - s * ur, pc - s * uc)
    if taper > 0:
        # cusp: the slit closes as (distance from the tip)^(3/2) and ends at the tip
        hw = half_w * np.clip((length - s) / taper, 0.0, 1.0) ** 1.5
        along = np.clip(length - s_raw + 0.5, 0.0, 1.0)
        # anti-aliased edges (one subpixel wide) keep the model smooth in its parameters
        return np.clip(hw - dist + 0.5, 0.0, 1.0) * along
    return np.clip(half_w - dist + 0.5, 0.0, 1.0)


def refine_line(iso: np.ndarray, surf: np.ndarray, mouth_col: float, ur: float, uc: float,
                length_px: float, *, sigma_z_px: float, sigma_x_px: float,
                width_px: float = 2.0, supersample: int = 2, mouth_surf: np.ndarray | None = None,
                tip_taper_px: float = 0.0
                ) -> tuple[float, float, float, float, float, float] | None:
    """Fit the line model; returns ``(mouth_row, mouth_col, ur, uc, length_px, cost)`` or None.

    Parameters
    ----------
    iso : ndarray
        Normalised frame region in isotropic pixels (1 = PDMS plateau).
    surf : ndarray
        Median-filtered surface row per column of ``iso``.
    mouth_col, ur, uc, length_px : float
        Start values (mouth column; unit direction into the PDMS, rows / columns;
        length in pixels).
    sigma_z_px, sigma_x_px : float
        Total blur (PSF and smoothing) of ``iso`` along rows and columns, px.
    width_px : float, default 2
        Assumed line width (the contrast ``c`` absorbs the difference), px.
    supersample : int, default 2
        Rendering subsampling per pixel.
    mouth_surf : ndarray, optional
        Surface the mouth is placed on (default ``surf``); e.g. the undisturbed
        surface (the sphere inside the contact, the free surface extrapolated from
        beyond the mouth outside it).
    tip_taper_px : float, default 0
        Length over which the model line closes to zero width at its tip
        (``(u / taper)^{3/2}`` at a distance u from the tip: the cusp of a
        self-contact slit), px; 0: a constant-width band with a round end.
    """
    ms = surf if mouth_surf is None else mouth_surf
    n_r, n_c = iso.shape
    theta0 = float(np.arctan2(uc, ur))
    tip_r = np.interp(mouth_col, np.arange(n_c), ms) + length_px * ur
    tip_c = mouth_col + length_px * uc
    pad_r, pad_c = 3 * sigma_z_px + 3, 3 * sigma_x_px + 4
    m_r = float(np.interp(mouth_col, np.arange(n_c), surf))
    r_lo = int(max(0, np.floor(min(m_r, tip_r) - pad_r)))
    r_hi = int(min(n_r, np.ceil(max(m_r, tip_r) + pad_r + 0.5 * length_px)))
    c_lo = int(max(0, np.floor(min(mouth_col, tip_c) - pad_c - 0.3 * length_px)))
    c_hi = int(min(n_c, np.ceil(max(mouth_col, tip_c) + pad_c + 0.3 * length_px)))
    if r_hi - r_lo < 6 or c_hi - c_lo < 6:
        return None
    data = iso[r_lo:r_hi, c_lo:c_hi].astype(np.float64)
    rows = np.arange(r_lo, r_hi, dtype=float)[:, None]
    s_cols = surf[c_lo:c_hi][None, :]
    below = (rows - s_cols) > 1.0
    if below.sum() < 20:
        return None
    bg = ndtr((rows - s_cols) / max(sigma_z_px, 0.5))
    k = supersample
    sub = (np.arange(k) + 0.5) / k - 0.5
    rs = (np.arange(r_lo, r_hi)[:, None] + sub[None, :]).reshape(-1)
    cs = (np.arange(c_lo, c_hi)[:, None] + sub[None, :]).reshape(-1)
    RR, CC = np.meshgrid(rs, cs, indexing="ij")

    def model(p: np.ndarray) -> np.ndarray:
        dm, th, length, c = p
        mc = mouth_col + dm
        mr = float(np.interp(mc, np.arange(n_c), ms))
        seg = _segment(RR, CC, mr, mc, np.cos(th), np.sin(th), length, width_px / 2,
                       tip_taper_px)
        seg = gaussian_filter(seg, (sigma_z_px * k, sigma_x_px * k), mode="constant")
        seg = seg.reshape(r_hi - r_lo, k, c_hi - c_lo, k).mean(axis=(1, 3))
        return bg * (1 - c * seg)

    def resid(p: np.ndarray) -> np.ndarray:
        return (data - model(p))[below]

    p0 = np.array([0.0, theta0, max(length_px, 2.0), 0.6])
    shift = 3.0 + 0.3 * length_px
    lo = [max(c_lo - mouth_col, -shift), theta0 - 0.6, max(1.0, 0.5 * length_px), 0.0]
    hi = [min(c_hi - 1 - mouth_col, shift), theta0 + 0.6, 1.5 * length_px + 4.0, 1.5]
    p0 = np.clip(p0, np.array(lo) + 1e-6, np.array(hi) - 1e-6)
    try:
        sol = least_squares(resid, p0, bounds=(lo, hi), diff_step=1e-3, max_nfev=80)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not sol.success or 2 * sol.cost >= float(np.sum(resid(p0) ** 2)):
        return None
    dm, th, length, c = sol.x
    mc = mouth_col + dm
    if c < 0.05:
        return None
    mr = float(np.interp(mc, np.arange(n_c), ms))
    return mr, float(mc), float(np.cos(th)), float(np.sin(th)), float(length), float(sol.cost)
