"""Self-contacting folds: detection and size (length of the self-contact line).

In bulk-dyed PDMS the self-contact segment of a fold shows as a thin dark line
running from the fold's mouth at the surface into the PDMS (a residual gap or dye
depletion). Per frame, in a region of interest around the sphere:

1. resample the normalised frame to isotropic pixels (actual z);
2. dark-line response: the largest Hessian eigenvalue at the line's scale
   (scale-normalised, about the line contrast in units of the local plateau);
3. keep PDMS pixels (below the surface, at most ``max_depth_m`` deep);
   hysteresis between ``low_sigma`` and ``high_sigma`` times the robust
   spread of the response in the PDMS; keep components attached to the surface;
4. per component: the axis from per-row centroids; with the fitted sphere
   (``circle_m``) the mouth is where the column surface leaves the undisturbed
   surface (the sphere inside the contact, the extrapolated free surface outside)
   and the axis runs from it through the line; the tip is the end of a blurred
   cusp-ended line fitted to the image deficit along the axis. Without the sphere:
   the axis meets the opened column surface, the tip at the half-maximum of the
   response along it;
5. fold size = mouth-to-tip distance along the line, m, summed over the lines that
   share the fold's mouth region (the slits of a multi-branch fold; :func:`_branches`),
   and over the ridges near its mouth that pass only the low level (the weaker slit of
   a Λ, whose valley the stronger one's flattens: :func:`_weak_branches`).
   With an unlabelled skin stated (``skin_m``) the line is the dye-free band of the
   slit's two skins and its tip lies one skin short of the band's end.

Slits closed against the probe's wall (a thin PDMS flap between slit and probe, no
dark line of their own) are found by :mod:`afmconfocal.confocal.wall_slit`.

Validated on synthetic folds only (see ``docs/benchmarks.md``): a line about
0.5 µm wide with 90 % contrast, closing to a cusp over its last 0.25 µm, is found
at SNR 8-16 (folds ≥ 1 µm) and sized within 0.3 µm for ~95 % of them at SNR 8;
thin (0.1 µm), inclined, low-contrast lines are not found. Check the overlays;
what a lab traces by hand as "fold size" (and how a real slit ends) must be
settled on real annotated frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import grey_opening, map_coordinates

from afmconfocal.confocal.fold_refine import refine_line
from afmconfocal.util.robust import robust_std

__all__ = ["FoldResult", "detect_fold", "dark_line_response"]


@dataclass(frozen=True)
class FoldResult:
    """A fold found (or not) in one frame; coordinates in m, z downward (frame axes).

    Attributes
    ----------
    detected : bool
    length_m : float
        Fold size: mouth-to-tip length along the self-contact line, summed over the
        fold's branches (slits sharing its mouth; NaN when none), m.
    mouth_x_m, mouth_z_m, tip_x_m, tip_z_m : float
    angle_deg : float
        Angle of the line from the vertical (positive: tip towards +x).
    contrast : float
        Median dark-line contrast along the line (fraction of the plateau).
    score : float
        Contrast over the noise of the response.
    kind : str
        ``"line"``: a dark line in the PDMS (:func:`detect_fold`); ``"wall"``: a slit
        closed along the sphere's wall, seen as a bump of its outline
        (:func:`afmconfocal.confocal.wall_slit.detect_wall_slit`; ``contrast`` is then the
        bump's height, m).
    n_branches : int
        Number of slits summed in ``length_m`` (mouth, tip, angle and contrast are the
        strongest one's).
    longest_m : float
        Length of the longest branch, m.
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
    kind: str = "line"
    n_branches: int = 1
    longest_m: float = float("nan")


def dark_line_response(image: np.ndarray, sigma_px: float) -> np.ndarray:
    """Scale-normalised dark-line (valley) strength: ``σ² · max(λ_max, 0)`` of the Hessian.

    A dark line of the right width gives about its contrast (fraction of the plateau);
    edges and bright structures give little.
    """
    g = cv2.GaussianBlur(np.asarray(image, np.float32), (0, 0), sigma_px)
    # 3×3 Sobel second-derivative kernels all carry a factor 4
    hxx = cv2.Sobel(g, cv2.CV_32F, 2, 0, ksize=3) / 4.0
    hzz = cv2.Sobel(g, cv2.CV_32F, 0, 2, ksize=3) / 4.0
    hxz = cv2.Sobel(g, cv2.CV_32F, 1, 1, ksize=3) / 4.0
    half = 0.5 * (hxx + hzz)
    lam = half + np.sqrt(0.25 * (hxx - hzz) ** 2 + hxz * hxz)
    return np.maximum(lam, 0) * (2.0 * sigma_px * sigma_px)


def _line_direction(rr: np.ndarray, cc: np.ndarray, w: np.ndarray, trim_px: float = 3.0,
                    trim_top_px: float | None = None, trim_bottom_px: float | None = None
                    ) -> tuple[float, float]:
    """Unit direction (into the PDMS) of a blurred line from its per-row centroids.

    The axial PSF elongates the blob along z, so its principal axis is biased
    towards the vertical; the weighted centroid of each row (or column, for
    flat lines) is not shifted by a blur symmetric in z, so a straight-line fit
    through the centroids gives an unbiased slope, away from the ends: near the
    mouth the response leans towards the dark sphere and air, and below the tip
    the axial blur continues the line straight down. ``trim_top_px`` and
    ``trim_bottom_px`` (default ``trim_px``) rows are left out at the two ends of a
    steep line when at least three rows remain.
    """
    top = trim_px if trim_top_px is None else trim_top_px
    bottom = trim_px if trim_bottom_px is None else trim_bottom_px

    def fit(a: np.ndarray, b: np.ndarray, t0: float, t1: float) -> float:
        trim = (a >= a.min() + t0) & (a <= a.max() - t1)
        if np.unique(a[trim]).size >= 3:   # the blurred ends pull the slope to the axis
            a, b, ww = a[trim], b[trim], w[trim]
        else:
            ww = w
        keys, inv = np.unique(a, return_inverse=True)
        sw = np.bincount(inv, ww)
        cb = np.bincount(inv, ww * b) / sw
        if keys.size < 2:
            return 0.0
        return float(np.polyfit(keys.astype(float), cb, 1, w=np.sqrt(sw))[0])

    beta = fit(rr, cc, top, bottom)                       # d col / d row
    if abs(beta) <= 1:
        v = np.array([1.0, beta])
    else:
        v = np.array([fit(cc, rr, trim_px, trim_px), 1.0])  # d row / d col
    v /= np.hypot(*v)
    if v[0] < 0:
        v = -v
    return float(v[0]), float(v[1])


def _profile_tip(resp: np.ndarray, pts: np.ndarray, mr: float, mc: float, ur: float, uc: float,
                 s_max: float) -> tuple[float, float] | None:
    """Tip of the line along the axis from the mouth ``(mr, mc)``: where the response
    profile falls below half of its plateau (75th percentile over the component's span)
    after its maximum; returns ``(s_tip, plateau)`` in iso px, or None."""
    s, prof = _tip_along(resp, mr, mc, ur, uc, 0.25, s_max)
    span = (pts - [mr, mc]) @ np.array([ur, uc])
    core = (s >= max(span.min(), 0.0)) & (s <= span.max())
    if core.sum() < 2:
        return None
    plateau = float(np.percentile(prof[core], 75))
    j_max = int(np.argmax(np.where(s <= span.max(), prof, -np.inf)))
    below = np.nonzero((prof < 0.5 * plateau) & (s > s[j_max]))[0]
    if below.size:
        j = below[0]
        s_tip = s[j - 1] + (prof[j - 1] - 0.5 * plateau) / (prof[j - 1] - prof[j] + 1e-12) * (
            s[j] - s[j - 1])
    else:
        s_tip = s[-1]
    return float(s_tip), plateau


def _cusp_end(s: np.ndarray, prof: np.ndarray, sigma: float, s_guess: float, s_from: float,
              taper: float, cap: float = 0.0, local_level: bool = False) -> float | None:
    """Tip ``L`` of a blurred cusp-ended line fitted to a deficit profile along it.

    Model (the line runs up through the mouth at ``s = 0``): ``A · T(s − L)``, with
    ``T = G_σ ⊛ f`` and ``f(u) = min(1, −u / taper)^{3/2}`` for ``u ≤ 0``, 0 beyond
    the tip (the slit's width, to which a line narrower than the PSF owes its
    deficit; zero at the tip), ``G_σ`` the blur along the line. A by linear least
    squares for each L on a 0.1 px grid, over ``s_from ≤ s ≤ L + cap + 3σ``; None when
    it fails. The half-maximum of the profile lies at the end of a line only when the
    line is much longer than the blur along it (σ ≈ 0.55 µm at 30° from the vertical
    here): half the peak of a 1.2 µm line lies 0.2-0.4 µm beyond its tip.

    ``cap > 0`` (px): the line is instead the dye-free band of the two unlabelled skins
    (thickness ``cap``) on the slit's closed faces. The band keeps its width ``2·cap`` to
    the slit's tip ``L`` and ends in the skin around the tip, a half disk of radius
    ``cap``: ``f(u) = 1`` for ``u ≤ 0``, ``sqrt(1 − (u / cap)²)`` for ``0 < u < cap`` (the
    chord's share of the band's width: a band narrower than the blur across it darkens
    its centre in proportion to its width), 0 beyond; ``taper`` is not used. ``L`` is
    then the slit's tip, not the dark band's end (``cap`` further).

    ``local_level`` (:func:`detect_fold` sets it with the skin model, ``cap > 0``): the
    PDMS around the slit's end has a deficit of its own (the frame is normalised to one
    plateau per column, measured 2-4 µm below the surface; next to the probe the blurred
    sphere, the surface's axial tail and the attenuation leave the PDMS below it, about
    0.07 of the plateau along fem's slits). It is measured where the model is flat at
    zero, ``3σ`` to ``6σ`` beyond the band's end at the half-maximum guess (``s_guess +
    cap``; the median, ≥ 3 samples), and taken off the profile before the fit. Fitted as
    zero, that level pulls the fitted end out (0.1-0.2 µm on fem's single slits). The cusp
    model (``cap = 0``, the synthetic renderer's slits) is fitted without it, as validated.
    """
    if sigma <= 0 or s.size < 5 or not np.isfinite(s_guess):
        return None
    # template T(u) on a fine grid (px)
    du = 0.05
    u = np.arange(-6 * sigma - taper - 2.0, 6 * sigma + cap + 2.0, du)
    if cap > 0:
        f = np.where(u <= 0, 1.0, np.sqrt(np.clip(1.0 - (u / cap) ** 2, 0.0, None)))
    elif taper > 0:
        f = np.clip(-u / taper, 0.0, 1.0) ** 1.5
    else:
        f = (u <= 0).astype(float)
    k = np.arange(-int(np.ceil(4 * sigma / du)), int(np.ceil(4 * sigma / du)) + 1) * du
    ker = np.exp(-0.5 * (k / sigma) ** 2)
    t_u = np.convolve(f, ker / ker.sum(), "same")
    t_u[u < -4 * sigma - taper] = 1.0              # the line continues (no edge effect)
    lengths = np.arange(max(1.0, 0.4 * s_guess - cap), 1.3 * s_guess + 2.0, 0.1)
    m = np.interp(s[None, :] - lengths[:, None], u, t_u, left=1.0, right=0.0)
    use = (s[None, :] >= s_from) & (s[None, :] <= lengths[:, None] + cap + 3 * sigma)
    n_use = use.sum(axis=1)
    mm = np.where(use, m, 0.0)
    level = 0.0
    if local_level:
        far = (s >= s_guess + cap + 3 * sigma) & (s <= s_guess + cap + 6 * sigma)
        if far.sum() >= 3:
            level = float(np.median(prof[far]))
    y = np.where(use, prof[None, :] - level, 0.0)
    a = (mm * y).sum(axis=1) / np.maximum((mm * mm).sum(axis=1), 1e-12)
    cost = np.where(use, (y - a[:, None] * mm) ** 2, 0.0).sum(axis=1) / np.maximum(n_use, 1)
    cost = np.where(n_use >= 4, cost, np.inf)
    if not np.isfinite(cost).any():
        return None
    return float(lengths[int(np.argmin(cost))])


def _tip_along(resp: np.ndarray, r0: float, c0: float, ur: float, uc: float, step: float,
               s_max: float, half_width: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    s = np.arange(0.0, s_max, step)
    off = np.arange(-half_width, half_width + 0.5, 1.0)
    rr = r0 + s[:, None] * ur + off[None, :] * (-uc)
    cc = c0 + s[:, None] * uc + off[None, :] * ur
    prof = map_coordinates(resp, [rr.ravel(), cc.ravel()], order=1, mode="constant", cval=0.0)
    return s, prof.reshape(rr.shape).mean(axis=1)


def _undisturbed_surface(surf_iso: np.ndarray, surf_med: np.ndarray, mouth_col: float, c0: int,
                         r0: int, row_scale: float, dx_m: float, dz_act_m: float,
                         circle_m: tuple[float, float, float], contact_half_m: float,
                         window_m: tuple[float, float], side: float = 0.0,
                         robust_m: float = 0.1e-6) -> np.ndarray:
    """The surface a fold's mouth lies on, in iso rows per column of the fold ROI.

    Inside the contact (``|x − xc| ≤ contact_half_m``) the PDMS surface is the
    sphere: the circle. Outside, between the contact and ``window_m[0]`` beyond
    the mouth estimate ``mouth_col``, a straight line fitted to the column surface
    ``surf_iso`` over ``window_m`` beyond the mouth (on the side ``side``, default
    away from the sphere; points more than ``robust_m`` below the line are dropped
    and the line refitted: the notch and the line lie below the free surface);
    elsewhere ``surf_med``. The dark line, the notch and the flap between
    fold and probe pull the column surface down at the mouth itself.
    """
    xc, zc, R = circle_m
    n = surf_med.size
    x = (c0 + np.arange(n)) * dx_m
    out = surf_med.astype(float).copy()
    inside = np.abs(x - xc) <= contact_half_m
    zcirc = zc + np.sqrt(np.clip(R * R - (x - xc) ** 2, 0.0, None))
    out[inside] = (zcirc[inside] / dz_act_m - r0 + 0.5) / row_scale - 0.5
    mx = (c0 + mouth_col) * dx_m
    side = side or (1.0 if mx >= xc else -1.0)
    rel = (x - mx) * side
    use = (rel >= window_m[0]) & (rel <= window_m[1]) & np.isfinite(surf_iso)
    if use.sum() >= 4:
        xu, zu = x[use], surf_iso[use]
        keep = np.ones(xu.size, bool)
        for _ in range(3):
            # the fold's notch and line lie *below* the free surface: drop points deeper
            # than the fit (rows increase downwards) and refit
            slope, icpt = np.polyfit(xu[keep], zu[keep], 1)
            res = zu - (icpt + slope * xu)
            new = res < max(robust_m / dx_m, 1.5 * float(np.std(res[keep])))
            if new.sum() < 4 or (new == keep).all():
                break
            keep = new
        fill = ~inside & (rel < window_m[0]) & (rel > -window_m[1])
        out[fill] = icpt + slope * x[fill]
    return out


def _free_surface_mouth(surf_iso: np.ndarray, mouth_surf: np.ndarray, mouth_col: float, c0: int,
                        dx_m: float, circle_m: tuple[float, float, float],
                        contact_half_m: float, dip_m: float, window_m: tuple[float, float],
                        side: float = 0.0, reach_m: float = 2.0e-6
                        ) -> tuple[float, float] | None:
    """Mouth of a fold outside the contact: where the free surface ends.

    Walking from ``window_m[1]`` beyond the mouth estimate towards the sphere, the
    first column where the column surface ``surf_iso`` lies more than ``dip_m``
    below the undisturbed surface ``mouth_surf`` (3-column mean, linearly
    interpolated): there the notch and the dark line take over. Returns
    ``(row, col)`` on ``mouth_surf`` or None.
    """
    xc = circle_m[0]
    n = surf_iso.size
    x = (c0 + np.arange(n)) * dx_m
    mx = (c0 + mouth_col) * dx_m
    side = side or (1.0 if mx >= xc else -1.0)
    res = surf_iso - mouth_surf
    res = np.convolve(np.where(np.isfinite(res), res, 0.0), np.ones(3) / 3, "same")
    start = int(np.clip(np.rint(mouth_col + side * window_m[1] / dx_m), 0, n - 1))
    stop = int(np.clip(np.rint(mouth_col - side * reach_m / dx_m), 0, n - 1))
    idx = np.arange(start, stop - int(side), -int(side))
    if idx.size < 3:
        return None
    thr = dip_m / dx_m                      # iso rows are dx_m apart
    over = np.nonzero(res[idx] > thr)[0]
    if over.size == 0 or over[0] == 0:
        return None
    j1, j0 = idx[over[0]], idx[over[0] - 1]
    f = (thr - res[j0]) / (res[j1] - res[j0] + 1e-12)
    col = float(j0 + f * (j1 - j0))
    if abs(x[0] + col * dx_m - mx) > reach_m:
        return None
    return float(np.interp(col, np.arange(n), mouth_surf)), col


def _walk_to_surface(mean: np.ndarray, ur: float, uc: float, surface: np.ndarray
                     ) -> tuple[float, float] | None:
    """Deepest point of the line's axis through ``mean`` that lies above ``surface``."""
    t = np.arange(-40.0, 40.0, 0.25)
    pr, pc = mean[0] + t * ur, mean[1] + t * uc
    inside = (pc >= 0) & (pc <= len(surface) - 1)
    if not inside.any():
        return None
    s_at = np.interp(pc, np.arange(len(surface)), surface)
    above = inside & (pr <= s_at)
    if not above.any():
        return None
    t_m = t[np.nonzero(above)[0].max()]
    return float(mean[0] + t_m * ur), float(mean[1] + t_m * uc)


def detect_fold(norm: np.ndarray, surface_rows: np.ndarray, dx_m: float, dz_act_m: float,
                xc_m: float, *, half_width_m: float = 12e-6, max_depth_m: float = 8e-6,
                line_sigma_m: float = 0.3e-6, low_sigma: float = 3.0, high_sigma: float = 5.0,
                min_length_m: float = 0.6e-6, min_contrast: float = 0.12,
                attach_m: float = 2.5e-6, mouth_median_m: float = 2e-6,
                min_score: float = 3.5, refine: bool = False, blur_sigma_z_m: float = 0.6e-6,
                blur_sigma_x_m: float = 0.24e-6,
                contact_x_m: tuple[float, float] = (np.inf, -np.inf),
                circle_m: tuple[float, float, float] | None = None,
                contact_half_m: float = 0.0, refine_all: bool = False,
                tip_taper_m: float = 0.25e-6, free_window_m: tuple[float, float] = (0.6e-6, 2.5e-6),
                mouth_dip_m: float = 0.35e-6, tip_from_m: float = 0.5e-6,
                branch_mouth_m: float = 2.5e-6, branch_tip_m: float = 0.8e-6,
                skin_m: float = 0.0, weak_branches: bool = True) -> FoldResult:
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
    line_sigma_m : float, default 0.3 µm
        Scale of the Hessian dark-line filter (about the blurred line's half-width), m.
    low_sigma, high_sigma : float
        Hysteresis thresholds in robust sd of the response.
    min_length_m : float, default 0.6 µm
        Shorter lines are not reported.
    min_contrast : float, default 0.12
        Minimum high threshold, fraction of the plateau.
    min_score : float, default 3.5
        Minimum line contrast over the response's robust sd.
    refine : bool, default False
        Fit a blurred-segment model to the line (:mod:`.fold_refine`, the ``precise``
        mode): corrects the bias the anisotropic blur gives short inclined lines.
    blur_sigma_z_m, blur_sigma_x_m : float
        Total blur of ``norm`` along z (actual) and x, m (for ``refine``).
    contact_x_m : (float, float)
        Contact edges, m: ``refine`` is applied to folds whose mouth lies between
        them (under the probe). At the leading edge a thin PDMS flap between fold and
        probe hides the free surface the model places the mouth on, and the fit is
        worse there than the detector's estimate (docs/benchmarks.md).
    mouth_median_m : float, default 2 µm
        Width of the grey opening that removes the fold's open mouth from the
        column surface (the surface the mouth is placed on), m.
    attach_m : float, default 2.5 µm
        A line must come this close to the surface. Near the mouth, next to the dark
        sphere and air, the line merges with the dark region the closing cannot fill,
        so only its deeper part is seen; the mouth is found by extending its axis.
    circle_m : (float, float, float), optional
        Fitted sphere ``(xc, zc, R)`` in frame coordinates (z downward), m. With it
        the mouth is placed on the *undisturbed* surface and the tip is fitted (the
        ``fast`` and ``precise`` modes; without it the detector's geometric estimate
        on the opened column surface, which put the mouth 0.3-0.7 µm down the line):

        * undisturbed surface: the sphere inside the contact (``|x − xc| ≤
          contact_half_m``: there the PDMS surface is the sphere), outside it the
          free surface extrapolated by a straight line fitted (robustly, see
          ``_undisturbed_surface``) to the column surface ``free_window_m`` beyond
          the mouth; the dark line, the notch and the flap between fold and probe
          pull the column surface down at the mouth itself;
        * mouth: walking from beyond the mouth towards the line, the first column
          whose surface lies more than ``mouth_dip_m`` below the undisturbed
          surface; the axis then runs from the mouth through the line's centroid
          (three passes). The Hessian blob of a short inclined line is smeared
          along z by the axial PSF, so its own axis is 15-20° too vertical;
        * tip: a blurred cusp-ended line (:func:`_cusp_end`; blur from
          ``blur_sigma_z_m``, ``blur_sigma_x_m``, the slit closing over
          ``tip_taper_m``) fitted to the image deficit along the axis from
          ``tip_from_m`` below the mouth.
    contact_half_m : float
        Contact half-width for ``circle_m``, m.
    free_window_m : (float, float), default (0.6, 2.5) µm
        Distances beyond the mouth of the free-surface columns, m.
    mouth_dip_m : float, default 0.35 µm
        Depth below the undisturbed surface that marks the mouth, m.
    tip_from_m : float, default 0.5 µm
        The tip model is fitted from this far below the mouth (above it the surface
        edge adds to the deficit), m.
    tip_taper_m : float, default 0.25 µm
        Length over which the slit is assumed to close to zero width at its tip
        (width ∝ distance^{3/2}, a cusp), m: the visible end of the dark line lies
        short of the tip by about half of it. Sub-resolution, so an assumption,
        the one the synthetic stacks make (:mod:`afmconfocal.synth.confocal_render`).
    refine_all : bool, default False
        With ``refine``, fit the line model to every fold, not only under the probe.
    branch_mouth_m, branch_tip_m : float, default 2.5 µm, 0.8 µm
        Multi-branch folds (two slits from one mouth with a tongue of PDMS between them,
        "Λ"): every other line that passes the detection on its own, whose mouth lies
        within ``branch_mouth_m`` of the strongest line's (the second slit of a Λ meets the
        surface down the probe's wall, 1.5-2 µm from the first) and whose tip lies more than
        ``branch_tip_m`` from every branch's tip, adds its length to the fold size (the
        sum of the slits, like half the contour of the closed stretch); m.
    skin_m : float, default 0
        Unlabelled skin on every face, m. With ``skin_m > 0`` a closed slit is the dye-free
        band of its two faces' skins, ``2·skin_m`` wide to the slit's tip and ending in
        the skin around the tip (a half disk of radius ``skin_m``): the tip model is that
        band's end (:func:`_cusp_end`, ``cap``) instead of the cusp, and the size runs
        to the slit's tip, ``skin_m`` short of the band's end, and the fit is made above
        the PDMS's local deficit level beyond the end (:func:`_cusp_end`,
        ``local_level``). 0: the cusp (``tip_taper_m``).
    weak_branches : bool, default True
        With ``circle_m``: the other slits of a multi-slit fold whose ridges pass only the
        low hysteresis level (:func:`_weak_branches`: a component of the low-level mask
        within ``branch_mouth_m`` of the fold's mouth, running into the PDMS, ≥
        ``min_length_m`` long, its tip fitted from the fold's mouth and more than
        ``branch_tip_m`` from the counted tips) add their length; False: only lines that
        pass the detection on their own (:func:`_branches`).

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
    resp = dark_line_response(iso, line_sigma_m / dx_m)
    # narrow dips of the column surface (the fold's open mouth) are removed by a grey
    # opening (narrow maxima of the row coordinate go; wide caps and kinks stay):
    # the open part then counts as PDMS with a strong dark-line response
    surf_med = grey_opening(surf_iso, size=max(3, int(round(mouth_median_m / dx_m)) | 1),
                            mode="nearest")
    depth = np.arange(n_rows)[:, None] - surf_med[None, :]
    pdms = (depth > 0.3e-6 / dx_m) & (depth < max_depth_m / dx_m)
    ref = resp[(depth > 2e-6 / dx_m) & pdms]
    if ref.size < 20:
        return FoldResult()
    med = float(np.median(ref))
    sd = robust_std(ref, med) + 1e-6
    hi = max(med + high_sigma * sd, min_contrast)
    lo = max(med + low_sigma * sd, 0.5 * min_contrast)
    weak = (resp > lo) & pdms
    n_lab, lab = cv2.connectedComponents(weak.astype(np.uint8), connectivity=8)
    if n_lab <= 1:
        return FoldResult()
    strong_lab = np.unique(lab[(resp > hi) & pdms])
    near = np.unique(lab[weak & (depth < attach_m / dx_m)])
    cand = np.intersect1d(strong_lab, near)
    cand = cand[cand > 0]
    found: list[FoldResult] = []

    def blur_px(ur: float, uc: float) -> float:
        """The PSF's blur along the unit direction (ur, uc), iso px."""
        return float(np.sqrt(blur_sigma_z_m ** 2 * ur * ur
                             + blur_sigma_x_m ** 2 * uc * uc)) / dx_m

    iso_mouths: list[tuple[float, float, float, float, int]] = []
    for lbl in cand:
        rr, cc = np.nonzero(lab == lbl)
        if rr.size < 4:
            continue
        pts = np.column_stack([rr, cc]).astype(float)
        w = resp[rr, cc].astype(float)
        mean = (pts * w[:, None]).sum(axis=0) / w.sum()
        ur, uc = _line_direction(rr, cc, w)
        if ur < 0.2:                                     # lying along the surface: not a fold
            continue
        # mouth: walk back along the axis until it meets the (median) surface
        m0 = _walk_to_surface(mean, ur, uc, surf_med)
        if m0 is None:
            continue
        mr, mc = m0
        geo0 = (mr, mc, ur, uc)
        mouth_surf = surf_med
        if circle_m is not None:
            # the mouth on the undisturbed surface; the undisturbed surface beyond it lies
            # on the side the line leans away from
            mx0 = (c0 + mc) * dx_m - circle_m[0]
            lean = -1.0 if uc > 0 else 1.0
            if abs(mx0) > contact_half_m - 0.5e-6:
                # near or outside the contact: away from the sphere, unless the line
                # clearly leans away from it (a fold at the trailing edge folding outwards)
                away = lean if (abs(uc) > 0.2 and lean * mx0 < 0) else (float(np.sign(mx0))
                                                                         or 1.0)
            else:
                away = lean
            for _ in range(3):
                mouth_surf = _undisturbed_surface(surf_iso, surf_med, mc, c0, r0, row_scale,
                                                  dx_m, dz_act_m, circle_m, contact_half_m,
                                                  free_window_m, away)
                m1 = _walk_to_surface(mean, ur, uc, mouth_surf)
                if m1 is not None:
                    mr, mc = m1
                m2 = _free_surface_mouth(surf_iso, mouth_surf, mc, c0, dx_m, circle_m,
                                         contact_half_m, mouth_dip_m, free_window_m, away)
                if m2 is None:
                    break
                moved = abs(m2[1] - mc)
                mr, mc = m2
                v = mean - np.array([mr, mc])
                if v[0] > 0:
                    ur, uc = (float(q) for q in v / np.hypot(*v))
                if moved < 0.5:
                    break
        # detection on the detector's own axis
        t0 = _profile_tip(resp, pts, *geo0, max_depth_m / dx_m)
        if t0 is None or t0[1] < lo:
            continue
        plateau = t0[1]
        tip = None
        if circle_m is not None:
            # the tip along the refined axis, from the image deficit (linear in the line's
            # darkness, unlike the Hessian response whose end the axial blur drags down):
            # half-maximum first, then the blurred cusp model
            t1 = _profile_tip(1.0 - iso, pts, mr, mc, ur, uc, max_depth_m / dx_m)
            if t1 is not None and t1[0] >= max_depth_m / dx_m - 1.0:
                t1 = None     # the deficit never falls (a faint line over attenuated PDMS)
            if t1 is not None:
                sp, dp = _tip_along(1.0 - iso, mr, mc, ur, uc, 0.25, max_depth_m / dx_m)
                end = _cusp_end(sp, dp, blur_px(ur, uc), t1[0], tip_from_m / dx_m,
                                tip_taper_m / dx_m, skin_m / dx_m, local_level=skin_m > 0)
                tip = (end if end is not None else t1[0], plateau)
        if tip is None:
            # the tip found on the detector's axis, seen from the (moved) mouth
            v = np.array([geo0[0] + t0[0] * geo0[2] - mr, geo0[1] + t0[0] * geo0[3] - mc])
            if v[0] <= 0:
                continue
            ur, uc = (float(q) for q in v / np.hypot(*v))
            tip = (float(np.hypot(*v)), plateau)
        s_tip = tip[0]
        score = (plateau - med) / sd
        mouth_x = (c0 + mc) * dx_m
        if refine and score >= min_score and (refine_all
                                              or contact_x_m[0] < mouth_x < contact_x_m[1]):
            out = refine_line(iso, surf_med, mc, ur, uc, s_tip,
                              sigma_z_px=blur_sigma_z_m / dx_m, sigma_x_px=blur_sigma_x_m / dx_m,
                              mouth_surf=mouth_surf, tip_taper_px=tip_taper_m / dx_m)
            if out is not None:
                mr, mc, ur, uc, s_tip, _ = out
        length = float(s_tip * dx_m)
        if length >= min_length_m and score >= min_score:
            mx, mz = (c0 + mc) * dx_m, (r0 - 0.5 + (mr + 0.5) * row_scale) * dz_act_m
            tx, tz = mx + s_tip * uc * dx_m, mz + s_tip * ur * dx_m
            found.append(FoldResult(True, length, mx, mz, tx, tz,
                                    float(np.degrees(np.arctan2(uc, ur))), plateau,
                                    float(score), longest_m=length))
            iso_mouths.append((mr, mc, mr + s_tip * ur, mc + s_tip * uc, int(lbl)))
    if weak_branches and circle_m is not None and found:
        k = int(np.argmax([f.score for f in found]))
        mr, mc, tr_, tc_, lbl0 = iso_mouths[k]
        used = {m[4] for m in iso_mouths}
        extra = _weak_branches(lab, n_lab, used, resp, 1.0 - iso, mr, mc, (tr_, tc_),
                               reach_px=branch_mouth_m / dx_m, tip_px=branch_tip_m / dx_m,
                               min_px=min_length_m / dx_m, from_px=tip_from_m / dx_m,
                               taper_px=tip_taper_m / dx_m, cap_px=skin_m / dx_m,
                               s_max=max_depth_m / dx_m, sigma=blur_px)
        if extra:
            f = found[k]
            found[k] = dataclasses.replace(
                f, length_m=f.length_m + float(sum(extra)) * dx_m,
                n_branches=f.n_branches + len(extra),
                longest_m=max(f.longest_m, max(extra) * dx_m))
    return _branches(found, branch_mouth_m, branch_tip_m)


def _weak_branches(lab: np.ndarray, n_lab: int, used: set[int], resp: np.ndarray,
                   deficit: np.ndarray, mr: float, mc: float, tip: tuple[float, float], *,
                   reach_px: float, tip_px: float, min_px: float, from_px: float,
                   taper_px: float, cap_px: float, s_max: float, sigma) -> list[float]:
    """Lengths (iso px) of the other slits of a multi-slit fold whose dark ridges pass only
    the low hysteresis level.

    Two slits leaving one mouth (a Λ, or slits side by side) lie 0.5-1.5 µm apart: at the
    dark-line filter's scale their two valleys flatten each other's curvature, so the
    weaker one often stays below the high level that a fold's line must reach on its own.
    Here every other component of the low-level mask whose nearest pixel lies within
    ``reach_px`` of the fold's mouth ``(mr, mc)`` (iso px), which runs into the PDMS
    (its axis from the mouth through its response-weighted centroid at most 70° from the
    vertical) and spans ≥ ``min_px`` along that axis, is a second slit of the same mouth:
    its tip is fitted to the image deficit along that axis as the line's
    (:func:`_cusp_end`, the same skin or cusp model), and it counts when that tip lies
    more than ``tip_px`` from the line's tip and from the tips already counted.
    """
    out: list[float] = []
    tips = [np.asarray(tip, float)]
    for lbl in range(1, n_lab):
        if lbl in used:
            continue
        rr, cc = np.nonzero(lab == lbl)
        if rr.size < 6:
            continue
        d = np.hypot(rr - mr, cc - mc)
        if d.min() > reach_px:
            continue
        w = resp[rr, cc].astype(float)
        cen = np.array([(rr * w).sum(), (cc * w).sum()]) / w.sum()
        v = cen - np.array([mr, mc])
        if v[0] <= 0 or v[0] / np.hypot(*v) < np.cos(np.radians(70.0)):
            continue
        ur, uc = (float(q) for q in v / np.hypot(*v))
        span = (np.column_stack([rr, cc]) - [mr, mc]) @ np.array([ur, uc])
        if span.max() - max(span.min(), 0.0) < min_px:
            continue
        pts = np.column_stack([rr, cc]).astype(float)
        t1 = _profile_tip(deficit, pts, mr, mc, ur, uc, s_max)
        if t1 is None or t1[0] >= s_max - 1.0:
            continue
        sp, dp = _tip_along(deficit, mr, mc, ur, uc, 0.25, s_max)
        end = _cusp_end(sp, dp, sigma(ur, uc), t1[0], from_px, taper_px, cap_px,
                        local_level=cap_px > 0)
        L = end if end is not None else t1[0]
        t = np.array([mr + L * ur, mc + L * uc])
        if L < min_px or min(np.hypot(*(t - q)) for q in tips) <= tip_px:
            continue
        tips.append(t)
        out.append(float(L))
    return out


def _branches(found: list[FoldResult], mouth_m: float, tip_m: float) -> FoldResult:
    """The strongest line, its length summed with the other lines of the same fold.

    Lines in order of score; a line joins the fold when its mouth lies within
    ``mouth_m`` of the strongest line's mouth and its tip more than ``tip_m`` from the
    tips of the lines already in it (a second slit, not the same one seen twice).
    """
    if not found:
        return FoldResult()
    found = sorted(found, key=lambda f: -f.score)
    best = found[0]
    tips = [(best.tip_x_m, best.tip_z_m)]
    total, longest, n = best.length_m, best.longest_m, best.n_branches
    for f in found[1:]:
        if np.hypot(f.mouth_x_m - best.mouth_x_m, f.mouth_z_m - best.mouth_z_m) > mouth_m:
            continue
        if min(np.hypot(f.tip_x_m - x, f.tip_z_m - z) for x, z in tips) <= tip_m:
            continue
        tips.append((f.tip_x_m, f.tip_z_m))
        total += f.length_m
        longest = max(longest, f.longest_m)
        n += f.n_branches
    return dataclasses.replace(best, length_m=total, n_branches=n, longest_m=longest)
