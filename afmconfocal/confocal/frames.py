"""Per-frame pipeline: sphere, surface, far field, depth, contact lines, fold, flags.

Coordinates in results: ``x`` from the first column centre, ``z`` actual (axial
scale applied) and *downward* from the first row centre (after orienting the
frame air-side up), m. Heights (contact lines) are upward from the far-field
surface, m (negative below it).

Modes: ``"fast"`` (column-wise sub-pixel surface, 150 RANSAC trials, the fold
detector's geometric estimate) and ``"precise"`` (the marching-squares contour,
which follows overhangs and folds back on itself, for the sphere fit and in the
result; 600 trials). The far field (each frame's ``z∞ + C/r`` fit, or a given
pre-contact reference level, :mod:`.reference`) and the fold search use the column
surface in both; the fold's mouth is placed on the undisturbed surface (the fitted sphere
inside the contact, the free surface extrapolated from beyond the mouth outside). Slits
closed against the probe's wall, which show no dark line of their own, are candidates per
side (:mod:`.wall_slit`); the stack analysis keeps the leading one where it persists.
Accuracy and timing in ``docs/benchmarks.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from afmconfocal.confocal.folds import FoldResult, detect_fold
from afmconfocal.confocal.sphere import (
    CircleFit,
    fit_axial_ratio,
    fit_circle_geometric,
    ransac_circle,
)
from afmconfocal.confocal.surface import (
    FarField,
    column_surface,
    contour_surface,
    far_field_level,
    normalise_frame,
    orient_air_top,
)
from afmconfocal.confocal.wall_slit import detect_wall_slit

__all__ = ["FrameResult", "analyse_frame", "fill_nonfinite", "FLAGS", "DEFAULT_RADIUS_M"]

#: Radius assumed for the consensus step when none is given (the paper's probe), m.
DEFAULT_RADIUS_M = 8.5e-6
#: Quality flags and their meaning.
FLAGS = {
    "no_sphere": "no sphere found (no depressed arc deeper than 0.1 µm)",
    "sphere_at_edge": "the contact arc or the sphere centre reaches the image edge",
    "saturated": "more than 0.5 % of the pixels at the maximum value",
    "low_signal": "PDMS signal-to-noise below 3",
    "no_surface": "no PDMS surface found",
    "far_field_fallback": "too little free surface for the 1/r far-field fit (mean used)",
    "axial_scale_mismatch": "free-radius fits disagree with the known radius (stack level)",
    "off_track": "the frame's own sphere fit departs from the stack-level track (stack level)",
    "nonfinite_pixels": "NaN or inf pixels, filled from their finite neighbours",
    "isolated_fold": "a dark line no neighbouring frame shows (noise; not reported, stack "
                     "level)",
}


def fill_nonfinite(frame: np.ndarray) -> tuple[np.ndarray, int]:
    """A frame whose NaN / inf pixels are filled from their finite neighbours.

    Each non-finite pixel takes the mean of the finite pixels in the smallest square
    window (3, 7, 15, ... pixels) that holds any, so one bad pixel cannot spread
    through the filters and statistics of the analysis. Returns the frame (the input
    itself when all pixels are finite) and the number of pixels filled.
    """
    if not np.issubdtype(frame.dtype, np.floating):
        return frame, 0
    bad = ~np.isfinite(frame)
    n_bad = int(np.count_nonzero(bad))
    if not n_bad:
        return frame, 0
    from scipy.ndimage import uniform_filter

    out = np.where(bad, 0.0, frame).astype(float)
    if n_bad == frame.size:
        return out, n_bad
    weight = (~bad).astype(float)
    todo, size = bad.copy(), 3
    while todo.any():
        num = uniform_filter(np.where(bad, 0.0, out), size, mode="nearest")
        den = uniform_filter(weight, size, mode="nearest")
        ok = todo & (den > 1e-12)
        out[ok] = num[ok] / den[ok]
        todo &= ~ok
        size = 2 * size + 1
    return out, n_bad


@dataclass(frozen=True)
class FrameResult:
    """Everything measured in one frame (SI units; see the module docstring).

    ``wall_slits`` are the slits closed along the sphere's wall on its +x and −x side
    (:func:`afmconfocal.confocal.wall_slit.detect_wall_slit`), candidates only: the stack
    analysis (:func:`afmconfocal.confocal.pipeline.apply_wall_slits`) makes the leading
    one the frame's ``fold`` where no dark line was found and the slit persists.
    """

    frame: int
    center_x_m: float = float("nan")
    center_z_m: float = float("nan")
    radius_m: float = float("nan")
    radius_free_m: float = float("nan")
    axial_ratio: float = float("nan")
    depth_m: float = float("nan")
    far_field_z_m: float = float("nan")
    contact_lead_height_m: float = float("nan")
    contact_trail_height_m: float = float("nan")
    contact_lead_x_m: float = float("nan")
    contact_trail_x_m: float = float("nan")
    fold: FoldResult = field(default_factory=FoldResult)
    fold_side: str = ""
    fold_under_probe: bool = False
    wall_slits: tuple[FoldResult, FoldResult] = (FoldResult(), FoldResult())
    snr: float = float("nan")
    flags: tuple[str, ...] = ()
    flipped: bool = False
    surface_x_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    surface_z_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contour_x_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    contour_z_m: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _saturated(frame: np.ndarray, saturation: float | None) -> bool:
    top = saturation if saturation is not None else (
        np.iinfo(frame.dtype).max if np.issubdtype(frame.dtype, np.integer) else np.inf)
    hit = np.count_nonzero(frame >= top) if np.isfinite(top) else 0
    if not hit and np.issubdtype(frame.dtype, np.integer):
        mx = frame.max()      # clipped below the dtype maximum (e.g. 12-bit data)
        hit = np.count_nonzero(frame == mx) if mx > 0 else 0
        if hit < 0.005 * frame.size or np.count_nonzero(frame == mx - 1) > hit:
            hit = 0
    return hit >= 0.005 * frame.size


def _edge_sigma(norm: np.ndarray, rows: np.ndarray, use: np.ndarray) -> float:
    """Gaussian width (rows) of the surface edge from the slope at the 0.5 crossing."""
    nz = norm.shape[0]
    cols = np.nonzero(use & np.isfinite(rows) & (rows > 1) & (rows < nz - 2))[0]
    if cols.size < 5:
        return 2.0
    k = np.floor(rows[cols]).astype(int)
    slope = (norm[k + 2, cols] - norm[k - 1, cols]) / 3.0
    slope = slope[slope > 0]
    if slope.size < 5:
        return 2.0
    return float(1.0 / (np.median(slope) * np.sqrt(2 * np.pi)))


def _contact_edges(xs, zs, fit: CircleFit, tol: float):
    """Walk out from the bottom until the surface leaves the circle by ``tol``."""
    zc_circ = fit.zc + np.sqrt(np.clip(fit.radius ** 2 - (xs - fit.xc) ** 2, 0, None))
    off = np.abs(zs - zc_circ) > tol
    off |= ~np.isfinite(zs) | (np.abs(xs - fit.xc) >= fit.radius)
    i0 = int(np.argmin(np.abs(xs - fit.xc)))
    right = np.nonzero(off[i0:])[0]
    left = np.nonzero(off[: i0 + 1][::-1])[0]
    ir = i0 + (right[0] - 1 if right.size else len(xs) - 1 - i0)
    il = i0 - (left[0] - 1 if left.size else i0)
    return il, ir, zc_circ


def analyse_frame(frame: np.ndarray, index: int, *, dx_m: float, dz_m: float,
                  axial_scale: float, radius_m: float | None, mode: str = "fast",
                  lead_sign: int = 1, saturation: float | None = None,
                  min_depth_m: float = 0.1e-6, rng: np.random.Generator | None = None,
                  rim_thickness_m: float = 0.0, psf_sigma_x_m: float = 0.13e-6,
                  fold_refine: bool = False, reference_z_m: float | None = None,
                  skin_thickness_m: float = 0.0) -> FrameResult:
    """Analyse one x-z frame.

    Parameters
    ----------
    frame : ndarray, shape (z, x)
        Raw frame.
    index : int
        Frame number (for the result).
    dx_m, dz_m : float
        Pixel size and nominal z step, m.
    axial_scale : float
        Actual / nominal z.
    radius_m : float or None
        Known probe radius, m (fixed-R fit); None: free radius.
    mode : {"fast", "precise"}
    lead_sign : {1, -1}
        Direction of the leading edge along +x / −x.
    saturation : float, optional
        Detector maximum (default: the dtype maximum, or a clipped plateau).
    min_depth_m : float, default 0.1 µm
        Shallower arcs are reported as ``no_sphere``.
    rng : numpy.random.Generator, optional
        For RANSAC (default seeded per frame: deterministic).
    rim_thickness_m : float, default 0
        Thickness of a bright reflective rim inside the sphere's outline, m: the PDMS
        then meets the rim's inner side, so the arc is fitted with ``R − t``.
    psf_sigma_x_m : float, default 0.13 µm
        Lateral PSF (Gaussian σ), m; with the axial blur measured on the surface edge
        it sets the line model of the optional fold model fit (``fold_refine``).
    fold_refine : bool, default False
        Fit a blurred, tapered segment model to folds under the probe
        (:mod:`afmconfocal.confocal.fold_refine`). Off in both modes: since the mouth
        is placed on the undisturbed surface (:func:`.folds.detect_fold`) the fit
        sized fewer folds within 0.3 µm than the detector (docs/benchmarks.md).
    reference_z_m : float, optional
        Undeformed surface level from pre-contact frames (actual z downward, air on
        top, m; :func:`afmconfocal.confocal.reference.reference_level`): the depth is
        measured from it instead of the far-field fit of this frame.
    skin_thickness_m : float, default 0
        Unlabelled skin on the PDMS surface (no dye within this distance of any face), m.
        A closed slit is then a dye-free band of two skins that ends one skin beyond the
        slit's tip (:func:`.folds.detect_fold`, ``skin_m``); 0: a line closing to a cusp
        (``tip_taper_m``), the synthetic stacks' model.

    Returns
    -------
    FrameResult
    """
    flags: list[str] = []
    frame, n_bad = fill_nonfinite(np.asarray(frame))
    if n_bad:
        flags.append("nonfinite_pixels")
    if _saturated(frame, saturation):
        flags.append("saturated")
    img, flipped = orient_air_top(frame)
    dz_act = dz_m * axial_scale
    norm, _, lev = normalise_frame(img, dz_act)
    if not np.isfinite(lev.snr) or lev.snr < 3:
        flags.append("low_signal")
    nz, nx = norm.shape
    rows = column_surface(norm, min_run=max(2, int(round(1.0e-6 / dz_act))))
    xs = np.arange(nx) * dx_m
    zs = rows * dz_act
    if np.isfinite(zs).sum() < 10:
        return FrameResult(index, flags=tuple(flags + ["no_surface", "no_sphere"]),
                           snr=lev.snr, flipped=flipped)
    rng = rng if rng is not None else np.random.default_rng(index)
    R0 = radius_m if radius_m is not None else DEFAULT_RADIUS_M
    # seed: the deepest part of the (smoothed) surface
    k = max(3, int(round(2e-6 / dx_m)) | 1)
    zsm = np.convolve(np.where(np.isfinite(zs), zs, np.nanmedian(zs)), np.ones(k) / k, "same")
    edge = max(1, k // 2)
    x0 = xs[edge + int(np.argmax(zsm[edge:-edge]))] if nx > 2 * edge + 1 else xs[nx // 2]
    cont_x = cont_z = np.zeros(0)
    if mode == "precise":
        cont = contour_surface(norm)
        px, pz = cont[:, 1] * dx_m, cont[:, 0] * dz_act
        cont_x, cont_z = px, pz
        n_trials = 600
    else:
        px, pz = xs, zs
        n_trials = 150
    win = np.isfinite(pz) & (np.abs(px - x0) < 0.95 * R0)
    rel = 1.0 / lev.snr if np.isfinite(lev.snr) and lev.snr > 0 else 0.3
    thr = float(np.clip(1.5 * rel * dz_act, 0.08e-6, 0.3e-6))
    r_arc = None if radius_m is None else radius_m - rim_thickness_m
    fit = ransac_circle(px[win], pz[win], radius=r_arc, threshold=thr, n_trials=n_trials,
                        rng=rng)
    if fit and radius_m is None and not (0.3 * R0 < fit.radius < 4 * R0):
        fit = CircleFit(False, message="implausible radius")
    if fit and r_arc is not None:
        # keep the central cap (Hertz contact radius): just outside the contact line the
        # free surface stays within the threshold of the circle and pulls it down
        outer = np.abs(xs - fit.xc) > 0.8 * fit.radius
        d0 = fit.bottom_z - (np.nanmedian(zs[outer]) if np.isfinite(zs[outer]).any() else np.nan)
        if np.isfinite(d0) and d0 > 0:
            wx, wz = px[win], pz[win]
            sel = fit.inliers & (np.abs(wx - fit.xc) <= max(np.sqrt(r_arc * d0), 1e-6))
            if sel.sum() >= 8:
                _, zc, _, rms = fit_circle_geometric(wx[sel], wz[sel], fit.xc, fit.zc, r_arc)
                # x stays from the full arc (its steep flanks fix it; the pull-down of the
                # continuing free surface is symmetric), the height from the central cap
                fit = dataclasses.replace(fit, zc=zc, rms=rms)
    if fit and rim_thickness_m:
        fit = dataclasses.replace(fit, radius=fit.radius + rim_thickness_m)
    free_r = float("nan")
    axial_ratio = float("nan")
    if fit and radius_m is not None:
        outer = np.abs(xs - fit.xc) > 0.8 * fit.radius
        d0 = fit.bottom_z - (np.nanmedian(zs[outer]) if np.isfinite(zs[outer]).any() else np.nan)
        if np.isfinite(d0) and d0 > 0:
            cap = win & (np.abs(px - fit.xc) <= 0.9 * np.sqrt(fit.radius * d0))
            axial_ratio = fit_axial_ratio(px[cap], pz[cap], fit.radius - rim_thickness_m,
                                          fit.xc, fit.zc)
    if fit:
        wx = px[win]
        lo, hi = np.percentile(wx[fit.inliers], (10, 90))
        sel = win.copy()
        sel[win] = fit.inliers & (wx >= lo) & (wx <= hi)
        if sel.sum() >= 6:
            free_r = fit_circle_geometric(px[sel], pz[sel], fit.xc, fit.zc, fit.radius,
                                          fix_radius=False)[2] + rim_thickness_m
    if not fit:
        flags.append("no_sphere")
        return FrameResult(index, flags=tuple(flags), snr=lev.snr, flipped=flipped,
                           surface_x_m=xs, surface_z_m=zs, contour_x_m=cont_x,
                           contour_z_m=cont_z)
    il, ir, _ = _contact_edges(xs, zs, fit, max(2 * thr, 0.1e-6))
    outer = np.abs(xs - fit.xc) > 0.8 * fit.radius
    d0 = fit.bottom_z - (np.nanmedian(zs[outer]) if np.isfinite(zs[outer]).any() else np.nan)
    a_geom = np.sqrt(max(2 * fit.radius * d0 - d0 * d0, 0.0)) if np.isfinite(d0) else 0.0
    a = max(0.5 * (xs[ir] - xs[il]), a_geom, 1e-6)
    a_h = np.sqrt(fit.radius * d0) if np.isfinite(d0) and d0 > 0 else None
    if reference_z_m is not None:
        ff = FarField(float(reference_z_m), 0.0, 0, "reference")
    else:
        ff = far_field_level(xs, zs, fit.xc, a, r_min_m=1.3 * a, hertz_a_m=a_h,
                             radius_m=fit.radius)
    if ff.method not in ("1/r", "reference"):
        flags.append("far_field_fallback")
    far = np.abs(xs - fit.xc) > max(2 * a, a + 2e-6)
    depth = fit.bottom_z - ff.z_inf_m
    if not np.isfinite(depth) or depth < min_depth_m:
        flags.append("no_sphere")
    margin = 2 * dx_m
    if (fit.xc < 0 or fit.xc > xs[-1] or xs[il] <= margin or xs[ir] >= xs[-1] - margin
            or fit.xc - 0.5 * R0 < 0 or fit.xc + 0.5 * R0 > xs[-1]
            or min(x0 - xs[0], xs[-1] - x0) < 1e-6 + edge * dx_m):
        flags.append("sphere_at_edge")
    circ = lambda x: fit.zc + np.sqrt(max(fit.radius ** 2 - (x - fit.xc) ** 2, 0.0))  # noqa: E731
    h_right, h_left = ff.z_inf_m - circ(xs[ir]), ff.z_inf_m - circ(xs[il])
    lead_h, trail_h = (h_right, h_left) if lead_sign >= 0 else (h_left, h_right)
    lead_x, trail_x = (xs[ir], xs[il]) if lead_sign >= 0 else (xs[il], xs[ir])
    fold = FoldResult()
    wall = (FoldResult(), FoldResult())
    a_hz = float(np.sqrt(fit.radius * max(depth, 0.0)))
    if "no_sphere" not in flags:
        a_hz = float(np.sqrt(fit.radius * max(depth, 0.0)))
        kw: dict = {"circle_m": (fit.xc, fit.zc, fit.radius), "contact_half_m": a_hz,
                    "blur_sigma_z_m": _edge_sigma(norm, rows, far) * dz_act,
                    "blur_sigma_x_m": float(np.hypot(psf_sigma_x_m, dx_m)),
                    "skin_m": float(skin_thickness_m)}
        if fold_refine:
            kw |= {"refine": True, "tip_taper_m": 0.25e-6,
                   # under the probe: within the Hertz contact radius sqrt(R d) (the
                   # measured contact edges stop at a fold's mouth)
                   "contact_x_m": (fit.xc - a_hz + 0.6e-6, fit.xc + a_hz - 0.6e-6)}
        fold = detect_fold(norm, rows, dx_m, dz_act, fit.xc, **kw)
        # slits closed along the sphere's wall on either side (the stack decides which
        # side leads and whether the slit persists: pipeline.apply_wall_slits)
        wall = tuple(detect_wall_slit(norm, dx_m, dz_act, (fit.xc, fit.zc, fit.radius), s)
                     for s in (1, -1))
    side = ""
    under = False
    if fold.detected:
        side = "lead" if (fold.mouth_x_m - fit.xc) * lead_sign > -a else "trail"
        under = bool(abs(fold.mouth_x_m - fit.xc) < a_hz - 0.8e-6)
    return FrameResult(index, center_x_m=fit.xc, center_z_m=fit.zc, radius_m=fit.radius,
                       radius_free_m=free_r, axial_ratio=axial_ratio, depth_m=float(depth),
                       far_field_z_m=ff.z_inf_m,
                       contact_lead_height_m=float(lead_h), contact_trail_height_m=float(trail_h),
                       contact_lead_x_m=float(lead_x), contact_trail_x_m=float(trail_x),
                       fold=fold, fold_side=side, fold_under_probe=under, wall_slits=wall,
                       snr=lev.snr,
                       flags=tuple(flags),
                       flipped=flipped, surface_x_m=xs, surface_z_m=zs, contour_x_m=cont_x,
                       contour_z_m=cont_z)
