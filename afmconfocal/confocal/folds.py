"""Self-contacting folds: detection and size (length of the self-contact line).

In bulk-dyed PDMS the self-contact segment of a fold shows as a thin dark line
running from the fold's mouth at the surface into the PDMS (a residual gap or dye
depletion). Per frame, in a region of interest around the sphere:

1. resample the normalised frame to isotropic pixels (actual z);
2. dark-line response: grey closing with a disk about 1 µm wide minus the image
   (black top-hat), in units of the local PDMS plateau;
3. keep PDMS pixels (below the surface, at most ``max_depth_m`` deep);
   hysteresis between ``low_sigma`` and ``high_sigma`` times the robust
   spread of the response in the PDMS; keep components attached to the surface;
4. per component: the principal axis; the mouth is where the axis meets the
   surface (median-filtered so the mouth's notch does not shorten the line);
   the tip is where the response profile along the axis falls below half of its
   plateau (half-maximum of a blurred line end lies at the end);
5. fold size = mouth-to-tip distance along the line, m.

Validated on synthetic folds only (see ``docs/benchmarks.md``): a line about
0.5 µm wide with 90 % contrast is found at SNR 4-16; thin (0.1 µm), inclined,
low-contrast lines are not. Check the overlays; what a lab traces by hand as
"fold size" must be settled on real annotated frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import map_coordinates, median_filter

__all__ = ["FoldResult", "detect_fold"]


@dataclass(frozen=True)
class FoldResult:
    """A fold found (or not) in one frame; coordinates in m, z downward (frame axes).

    Attributes
    ----------
    detected : bool
    length_m : float
        Mouth-to-tip length along the self-contact line (NaN when none).
    mouth_x_m, mouth_z_m, tip_x_m, tip_z_m : float
    angle_deg : float
        Angle of the line from the vertical (positive: tip towards +x).
    contrast : float
        Median dark-line contrast along the line (fraction of the plateau).
    score : float
        Contrast over the noise of the response.
    """

    detected: bool = False
    length_m: float = float("nan")
    mouth_x_m: float = float("nan")
    mouth_z_m: float = float("nan")
    tip_x_m: float = float("nan")
    tip_z_m: float = float("nan")
    angle_deg: float = float("nan")
    contrast: float = float("nan")
    score: float = 0.0


def _tip_along(resp: np.ndarray, r0: float, c0: float, ur: float, uc: float, step: float,
               s_max: float) -> tuple[np.ndarray, np.ndarray]:
    s = np.arange(0.0, s_max, step)
    off = np.array([-1.0, 0.0, 1.0])
    rr = r0 + s[:, None] * ur + off[None, :] * (-uc)
    cc = c0 + s[:, None] * uc + off[None, :] * ur
    prof = map_coordinates(resp, [rr.ravel(), cc.ravel()], order=1, mode="constant", cval=0.0)
    return s, prof.reshape(rr.shape).mean(axis=1)


def detect_fold(norm: np.ndarray, surface_rows: np.ndarray, dx_m: float, dz_act_m: float,
                xc_m: float, *, half_width_m: float = 12e-6, max_depth_m: float = 8e-6,
                line_width_m: float = 2.0e-6, low_sigma: float = 3.0, high_sigma: float = 6.0,
                min_length_m: float = 0.6e-6, min_contrast: float = 0.12) -> FoldResult:
    """Find the longest dark self-contact line attached to the surface near the sphere.

    Parameters
    ----------
    norm : ndarray, shape (z, x)
        Normalised, smoothed frame, air on top (see ``surface.normalise_frame``).
    surface_rows : ndarray, shape (x,)
        Surface row per column (``surface.column_surface``).
    dx_m, dz_act_m : float
        Column spacing and actual row spacing, m.
    xc_m : float
        Sphere centre x, m (the search spans ``xc ± half_width_m``).
    half_width_m, max_depth_m : float
        Search region, m.
    line_width_m : float, default 2 µm
        Structuring element of the closing (wider than the line), m.
    low_sigma, high_sigma : float
        Hysteresis thresholds in robust sd of the response.
    min_length_m : float, default 0.6 µm
        Shorter lines are not reported.
    min_contrast : float, default 0.12
        Minimum high threshold, fraction of the plateau.

    Returns
    -------
    FoldResult
    """
    nz, nx = norm.shape
    c0 = max(0, int(np.floor((xc_m - half_width_m) / dx_m)))
    c1 = min(nx, int(np.ceil((xc_m + half_width_m) / dx_m)) + 1)
    surf = surface_rows[c0:c1]
    if c1 - c0 < 8 or not np.isfinite(surf).any():
        return FoldResult()
    surf = np.where(np.isfinite(surf), surf, np.nanmedian(surf))
    r0 = max(0, int(np.floor(surf.min())) - 3)
    r1 = min(nz, int(np.ceil(surf.max() + max_depth_m / dz_act_m)) + 2)
    roi = norm[r0:r1, c0:c1]
    k = dz_act_m / dx_m                                  # resample rows to dx
    n_rows = max(2, int(round((r1 - r0) * k)))
    iso = cv2.resize(roi, (c1 - c0, n_rows), interpolation=cv2.INTER_LINEAR)
    row_scale = (r1 - r0) / n_rows                       # original rows per iso row
    surf_iso = (surf - r0 + 0.5) / row_scale - 0.5
    ksz = max(3, int(round(line_width_m / dx_m)) | 1)
    se = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (ksz, ksz))
    resp = cv2.morphologyEx(iso, cv2.MORPH_CLOSE, se) - iso
    depth = np.arange(n_rows)[:, None] - surf_iso[None, :]
    pdms = (depth > 0.5) & (depth < max_depth_m / dx_m)
    ref = resp[(depth > 2e-6 / dx_m) & pdms]
    if ref.size < 20:
        return FoldResult()
    med = float(np.median(ref))
    sd = float(1.4826 * np.median(np.abs(ref - med))) + 1e-6
    hi = max(med + high_sigma * sd, min_contrast)
    lo = max(med + low_sigma * sd, 0.5 * min_contrast)
    weak = (resp > lo) & pdms
    n_lab, lab = cv2.connectedComponents(weak.astype(np.uint8), connectivity=8)
    if n_lab <= 1:
        return FoldResult()
    strong_lab = np.unique(lab[(resp > hi) & pdms])
    near = np.unique(lab[weak & (depth < 0.8e-6 / dx_m)])
    cand = np.intersect1d(strong_lab, near)
    cand = cand[cand > 0]
    best = FoldResult()
    surf_med = median_filter(surf_iso, size=max(3, int(round(1.5e-6 / dx_m)) | 1), mode="nearest")
    for lbl in cand:
        rr, cc = np.nonzero(lab == lbl)
        if rr.size < 4:
            continue
        pts = np.column_stack([rr, cc]).astype(float)
        mean = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
        ur, uc = vt[0]
        if ur < 0:
            ur, uc = -ur, -uc                            # point into the PDMS
        if ur < 0.2:                                     # lying along the surface: not a fold
            continue
        # mouth: walk back along the axis until it meets the (median) surface
        t = np.arange(-40.0, 40.0, 0.25)
        pr, pc = mean[0] + t * ur, mean[1] + t * uc
        inside = (pc >= 0) & (pc <= len(surf_med) - 1)
        if not inside.any():
            continue
        s_at = np.interp(pc, np.arange(len(surf_med)), surf_med)
        above = inside & (pr <= s_at)
        if not above.any():
            continue
        t_m = t[np.nonzero(above)[0].max()]
        mr, mc = mean[0] + t_m * ur, mean[1] + t_m * uc
        s, prof = _tip_along(resp, mr, mc, ur, uc, 0.25, max_depth_m / dx_m)
        span = (pts - [mr, mc]) @ np.array([ur, uc])
        core = (s > 0.5) & (s < max(1.0, 0.7 * span.max()))
        if not core.any():
            continue
        plateau = float(np.median(prof[core]))
        if plateau < lo:
            continue
        j_max = int(np.argmax(np.where(s <= span.max(), prof, -np.inf)))
        below = np.nonzero((prof < 0.5 * plateau) & (s > s[j_max]))[0]
        if below.size:
            j = below[0]
            s_tip = s[j - 1] + (prof[j - 1] - 0.5 * plateau) / (prof[j - 1] - prof[j] + 1e-12) * (
                s[j] - s[j - 1])
        else:
            s_tip = s[-1]
        length = float(s_tip * dx_m)
        score = (plateau - med) / sd
        if length >= min_length_m and score > best.score:
            mx, mz = (c0 + mc) * dx_m, (r0 - 0.5 + (mr + 0.5) * row_scale) * dz_act_m
            tx, tz = mx + s_tip * uc * dx_m, mz + s_tip * ur * dx_m
            best = FoldResult(True, length, mx, mz, tx, tz, float(np.degrees(np.arctan2(uc, ur))),
                              plateau, float(score))
    return best
