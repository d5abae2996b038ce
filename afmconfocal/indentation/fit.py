"""Young's modulus and contact point from approach curves, fitted for many curves at once.

Steps (SI units; heights decrease towards the sample, JPK convention):

1. Baseline: the line F = o + s·h of the far approach is fitted and the contact found by
   the project's baseline-band rule (:func:`afmconfocal.adhesion.baseline.fit_baseline`,
   :func:`afmconfocal.adhesion.contact.find_contact`: two passes, far 30 % then up to
   80 % of the contact index, band 5σ, 5 points), vectorised over curves here.
2. Tip position z = h + F/k; indentation δ = z_c − z for the contact point z_c.
3. Fit ``F = b + E/(1 − ν²)·G(z_c − z)`` (:mod:`afmconfocal.indentation.models`) to the
   approach in the fit range, E, z_c (unless fixed by the baseline-band rule), the force
   offset b (unless fixed at 0) and, with ``baseline="tilt"``, a residual baseline tilt
   s·(h − h̄) free (so the tilt's uncertainty enters the standard error of E), by
   Levenberg–Marquardt on all curves at once: one batched 4 × 4 normal-equation solve per
   iteration, Jacobian in closed form (dF/dδ = 2aE/(1 − ν²)). Points before the contact
   are fitted too (δ < 0: F = b + s·(h − h̄)).
4. Standard errors from the covariance (JᵀJ)⁻¹·SSR/(n − p); ``fit_rms_N`` is the RMS
   residual.

The fit range is the whole approach, or limited by indentation depth (``max_depth_m``,
re-selected from the fitted contact point until it no longer changes), by force
(``max_force_N``: the approach up to the first point above it) or by tip position
(``tip_range_m``, absolute, as nanite's ``range_x``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from afmconfocal.indentation.models import MODELS, Geometry, shape_function
from afmconfocal.util.robust import MAD_TO_SIGMA

__all__ = ["IndentationOptions", "IndentationFit", "IndentationError", "FLAGS",
           "fit_indentation_arrays", "fit_approaches", "band_contact_points"]

#: Flags a fit can carry, with their meaning.
FLAGS = {
    "nan_removed": "non-finite points were dropped",
    "no_contact": "the approach force never rises above the baseline band; not fitted",
    "short_baseline": "fewer than 20 non-contact points; offset-only baseline",
    "not_converged": "the fit stopped at the iteration limit",
    "fit_unreliable": "E not positive, relative error above 30 %, or contact point outside "
                      "the data",
    "deep_indentation": "Hertz paraboloid beyond δ = 0.3 R (the exact sphere is ~3 % softer "
                        "in force there; use model='sneddon_sphere')",
    "too_few_points": "fewer than 10 points in the fit range",
    "retract_adhesion": "(batch) the retract pulls off beyond 5σ and 10 % of the load "
                        "(tethers, dwell adhesion); the approach fit is unaffected",
}


class IndentationError(ValueError):
    """Input that cannot be fitted (missing calibration, channel, bad option)."""


@dataclass(frozen=True)
class IndentationOptions:
    """Every setting of an indentation fit (one place for the defaults; SI units).

    Attributes
    ----------
    model : str
        ``hertz`` (paraboloid), ``sneddon_sphere`` (exact), ``cone``, ``flat_punch``.
    radius_m : float
        Tip / sphere / punch radius, m.
    half_angle_rad : float
        Cone half-opening angle, rad.
    poisson_ratio : float
        Sample Poisson ratio ν (0.5: incompressible elastomer).
    thickness_m : float or None
        Layer thickness for the bottom-effect correction (sphere models), m.
    bonded : bool
        The layer is bonded to its rigid substrate.
    max_depth_m, max_force_N : float or None
        Fit range limits: indentation depth (m) or force (N).
    tip_range_m : tuple of float or None
        Absolute tip-position range (lo, hi) fitted, m.
    baseline : {"tilt", "offset", "none"}
        Correction applied before the fit: the fitted baseline line, its offset only,
        or none (raw force; the free offset b then takes the baseline).
    fit_offset : bool
        Fit a force offset b (else b = 0).
    contact_point : {"fit", "threshold"}
        Fit the contact point with E, or fix it by the baseline-band rule (the last
        approach point inside the 5σ band before the contact).
    initial_contact_point_m : float or None
        Start value of the contact point (tip position, m) instead of the band rule.
    weight_cp_m : float
        Linear down-weighting of residuals within this distance of the contact point, m
        (nanite's ``weight_cp``; 0: none).
    tip : {"model", "measured"}
        Tip position z = h + F/k with the model force F (the measured height carries the
        abscissa, so force noise does not enter it: no errors-in-variables bias when the
        sample is as stiff as the lever), or with the measured force (nanite, JPK).
    threshold_sigma : float
        Half-width of the baseline band, in baseline noise σ.
    max_iter : int
        Levenberg–Marquardt iterations.
    """

    model: str = "hertz"
    radius_m: float = float("nan")
    half_angle_rad: float = float("nan")
    poisson_ratio: float = 0.5
    thickness_m: float | None = None
    bonded: bool = True
    max_depth_m: float | None = None
    max_force_N: float | None = None
    tip_range_m: tuple[float, float] | None = None
    baseline: str = "tilt"
    fit_offset: bool = True
    contact_point: str = "fit"
    initial_contact_point_m: float | None = None
    weight_cp_m: float = 0.0
    tip: str = "model"
    threshold_sigma: float = 5.0
    max_iter: int = 200

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise IndentationError(f"unknown indentation model {self.model!r}; known: "
                                   f"{', '.join(MODELS)}")
        if not (0 <= self.poisson_ratio < 1 and self.poisson_ratio <= 0.5):
            raise IndentationError(f"poisson_ratio must be in [0, 0.5], got "
                                   f"{self.poisson_ratio!r}")
        if self.baseline not in ("tilt", "offset", "none"):
            raise IndentationError(f"baseline must be 'tilt', 'offset' or 'none', got "
                                   f"{self.baseline!r}")
        if self.contact_point not in ("fit", "threshold"):
            raise IndentationError(f"contact_point must be 'fit' or 'threshold', got "
                                   f"{self.contact_point!r}")
        for name in ("max_depth_m", "max_force_N"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise IndentationError(f"{name} must be positive, got {v!r}")
        if self.tip_range_m is not None and not (len(self.tip_range_m) == 2
                                                 and self.tip_range_m[0] < self.tip_range_m[1]):
            raise IndentationError(f"tip_range_m must be (lo, hi) with lo < hi, got "
                                   f"{self.tip_range_m!r}")
        if self.tip not in ("model", "measured"):
            raise IndentationError(f"tip must be 'model' or 'measured', got {self.tip!r}")
        if self.weight_cp_m < 0:
            raise IndentationError(f"weight_cp_m must be ≥ 0, got {self.weight_cp_m!r}")
        try:
            self.geometry()
        except ValueError as exc:
            raise IndentationError(str(exc)) from None

    def geometry(self) -> Geometry:
        """The model's :class:`~afmconfocal.indentation.models.Geometry`."""
        return Geometry(self.model, float(self.radius_m), float(self.half_angle_rad),
                        self.thickness_m, self.bonded)


@dataclass(frozen=True)
class IndentationFit:
    """Result of one approach-curve fit (SI units; NaN where not fitted).

    Attributes
    ----------
    E_Pa, E_err_Pa : float
        Young's modulus and its standard error, Pa.
    contact_point_m, contact_point_err_m : float
        Contact point (tip position z = h + F/k of the undeformed surface) and its
        standard error, m.
    indentation_max_m : float
        Largest indentation in the fitted range, m.
    model : str
        Model key.
    fit_rms_N : float
        RMS residual of the fit, N.
    offset_N : float
        Fitted force offset b, N.
    baseline_slope_N_per_m, baseline_noise_N : float
        Baseline tilt (N/m) and noise (N) of the approach.
    n_points : int
        Points fitted.
    iterations : int
        Levenberg–Marquardt iterations used.
    poisson_ratio, radius_m : float
        Inputs.
    flags : tuple of str
        Keys of :data:`FLAGS`.
    """

    E_Pa: float
    E_err_Pa: float
    contact_point_m: float
    contact_point_err_m: float
    indentation_max_m: float
    model: str
    fit_rms_N: float
    offset_N: float
    baseline_slope_N_per_m: float
    baseline_noise_N: float
    n_points: int
    iterations: int
    poisson_ratio: float
    radius_m: float
    flags: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Fitted, converged and reliable."""
        return np.isfinite(self.E_Pa) and not {"no_contact", "fit_unreliable",
                                               "too_few_points"} & set(self.flags)

    def as_row(self) -> dict[str, object]:
        """A flat CSV row (``flags`` ``;``-joined)."""
        row = asdict(self)
        row["flags"] = ";".join(self.flags)
        return row


# ----------------------------------------------------------------------------- baseline


def _pad(arrays: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    n = len(arrays)
    m = max((a.size for a in arrays), default=0)
    out = np.full((n, m), np.nan)
    valid = np.zeros((n, m), bool)
    for i, a in enumerate(arrays):
        out[i, : a.size] = a
        valid[i, : a.size] = True
    return out, valid


def _rowmedian(a: np.ndarray) -> np.ndarray:
    """Median of each row ignoring NaN (NaN for an empty row); a fast ``nanmedian(axis=1)``."""
    s = np.sort(a, axis=1)  # NaN sort last
    n = np.sum(~np.isnan(a), axis=1)
    lo = np.clip((n - 1) // 2, 0, None)[:, None]
    hi = np.clip(n // 2, 0, a.shape[1] - 1)[:, None]
    med = 0.5 * (np.take_along_axis(s, lo, 1) + np.take_along_axis(s, hi, 1))[:, 0]
    return np.where(n > 0, med, np.nan)


def _line(h, f, sel, tilt):
    """Batched least-squares line f = o + s(h − ref) over the points ``sel`` (n, m)."""
    nw = sel.sum(1)
    hs = np.where(sel, h, 0.0)
    fs = np.where(sel, f, 0.0)
    ref = hs.sum(1) / np.maximum(nw, 1)
    hc = np.where(sel, h - ref[:, None], 0.0)
    shh = (hc * hc).sum(1)
    use = tilt & (nw >= 3) & (shh > 0)
    slope = np.where(use, (hc * fs).sum(1) / np.where(shh > 0, shh, 1.0), 0.0)
    med = _rowmedian(np.where(sel, f, np.nan)) if (~use).any() else 0.0
    offset = np.where(use, fs.sum(1) / np.maximum(nw, 1), med)
    resid = np.where(sel, f - offset[:, None] - slope[:, None] * (h - ref[:, None]), np.nan)
    dev = np.abs(resid - _rowmedian(resid)[:, None])
    noise = MAD_TO_SIGMA * _rowmedian(dev)
    return slope, offset, ref, noise


def _contact(fc, valid, thr, min_run=5):
    """Vectorised :func:`afmconfocal.adhesion.contact.find_contact` (−1: no contact)."""
    n, m = fc.shape
    f = np.where(valid, fc, -np.inf)
    i_max = np.argmax(f, axis=1)
    fmax = f[np.arange(n), i_max]
    idx = np.arange(m)[None, :]
    outside = valid & (np.abs(fc) > thr[:, None]) & (idx <= i_max[:, None])
    run = np.minimum(min_run, outside.sum(1))
    cs = np.concatenate([np.zeros((n, 1), int), np.cumsum(outside, axis=1)], axis=1)
    # run of `run` out-of-band points ending at i  <=>  cs[i+1] - cs[i+1-run] == run
    start = np.clip(idx + 1 - run[:, None], 0, None)
    ok = (cs[:, 1:] - np.take_along_axis(cs, start, axis=1) == run[:, None]) \
        & (idx + 1 - run[:, None] >= 0) & outside
    first = np.where(ok.any(1), np.argmax(ok, axis=1), i_max)
    ic = first - run + 1
    return np.where((fmax > thr) & (run > 0), ic, -1), i_max


def _baselines(h, f, valid, sigma):
    """Two-pass baseline and contact index per curve (see the module docstring)."""
    n, m = h.shape
    idx = np.arange(m)[None, :]
    nv = valid.sum(1)
    n1 = np.maximum((0.3 * nv).astype(int), 3)
    sel = valid & (idx < n1[:, None])
    slope, off, ref, noise = _line(h, f, sel, np.ones(n, bool))
    dnoise = MAD_TO_SIGMA * _rowmedian(np.abs(np.diff(np.where(valid, f, np.nan), axis=1))) \
        / np.sqrt(2)
    noise = np.where(noise > 0, noise, dnoise)
    fc = f - off[:, None] - slope[:, None] * (h - ref[:, None])
    thr = sigma * np.maximum(noise, 1e-15)
    ic, _ = _contact(fc, valid, thr)
    found = ic >= 0
    n2 = (0.8 * ic).astype(int)
    long = found & (n2 >= 20)
    short = found & ~long
    lim = np.where(long, n2, np.maximum(ic, 1))
    sel2 = valid & (idx < lim[:, None])
    s2, o2, r2, nz2 = _line(h, f, sel2, long)
    slope = np.where(found, s2, slope)
    off = np.where(found, o2, off)
    ref = np.where(found, r2, ref)
    noise = np.where(found & (nz2 > 0), nz2, noise)
    fc = f - off[:, None] - slope[:, None] * (h - ref[:, None])
    thr = sigma * np.maximum(noise, 1e-15)
    ic, i_max = _contact(fc, valid, thr)
    return slope, off, ref, noise, ic, i_max, short


# ----------------------------------------------------------------------------- the fit


def _evaluate(p, z, f, mask, geom, nu, wcp, free, scale, hrel, lever=None, jac=True):
    """Weighted residuals (n, m) and their Jacobian in scaled parameters (n, m, 4).

    Parameters p = (E*, z_c, b, s): the model is F = b + s·(h − h̄) + E*·G(δ); ``hrel`` is
    h − h̄ (the residual baseline tilt s is fitted with the rest when ``baseline="tilt"``,
    so its uncertainty enters the standard error of E).

    ``lever = (h, 1/k)``: the tip position uses the model force, z = h + F/k, so F solves
    F = E*·G(z_c − h − F/k) (Newton; φ(F) is concave and increasing, so the iterates
    approach the root from below); otherwise z is the measured tip position.
    """
    Es = p[:, 0:1] * scale[:, 0:1]
    cp = p[:, 1:2] * scale[:, 1:2]
    b = p[:, 2:3] * scale[:, 2:3]
    tilt = p[:, 3:4] * scale[:, 3:4] * hrel
    # the contact part only (δ > 0 there; elsewhere the model is the offset b)
    ref = z if lever is None else lever[0]
    rows, cols = np.nonzero(mask & (ref < cp))
    Es_c, cp_c = Es[rows, 0], cp[rows, 0]
    if lever is None:
        G, dG = shape_function(cp_c - z[rows, cols], geom, nu)
        model_c = Es_c * G
        dE_c, dcp_c = G, Es_c * dG
    else:
        h, kinv = lever
        kinv_c = kinv[rows, 0]
        gap = cp_c - h[rows, cols]
        fmax = gap / kinv_c
        # start at the measured force (within noise of the root; from above, one step
        # lands below the root, then the iterates rise monotonically to it)
        F = np.clip(f[rows, cols] - b[rows, 0] - tilt[rows, cols], 0.0, fmax)
        for _ in range(60):
            G, dG = shape_function(gap - F * kinv_c, geom, nu)
            step = (F - Es_c * G) / (1 + Es_c * dG * kinv_c)
            F = np.clip(F - step, 0.0, fmax)
            if np.all(np.abs(step) <= 1e-12 * np.maximum(np.abs(F), 1e-30)):
                break
        G, dG = shape_function(gap - F * kinv_c, geom, nu)
        den = 1 + Es_c * dG * kinv_c
        model_c = F
        dE_c, dcp_c = G / den, Es_c * dG / den
    r0 = np.where(mask, f - b - tilt, 0.0)
    r0[rows, cols] -= model_c
    if wcp > 0:
        u = np.abs(z - cp) / wcp
        w = np.minimum(u, 1.0)
        dw = np.where(mask & (u < 1.0), -np.sign(z - cp) / wcp, 0.0)
        r = w * r0
    else:
        w, dw = None, None
        r = r0
    if not jac:
        return r, None
    J = np.zeros(r.shape + (4,))
    wc = 1.0 if w is None else w[rows, cols]
    J[rows, cols, 0] = -wc * dE_c * (scale[rows, 0] * free[0])
    J[rows, cols, 1] = -wc * dcp_c * (scale[rows, 1] * free[1])
    if dw is not None:
        J[..., 1] += dw * r0 * (scale[:, 1:2] * free[1])
    wm = np.where(mask, -(1.0 if w is None else w), 0.0)
    J[..., 2] = wm * (scale[:, 2:3] * free[2])
    J[..., 3] = wm * hrel * (scale[:, 3:4] * free[3])
    return r, J


def _lm(p, z, f, mask, geom, nu, wcp, free, scale, hrel, max_iter, lever=None):
    """Batched Levenberg–Marquardt (Marquardt scaling); returns p, iterations, converged."""
    n = p.shape[0]
    lam = np.full(n, 1e-3)
    r, J = _evaluate(p, z, f, mask, geom, nu, wcp, free, scale, hrel, lever)
    ssr = (r * r).sum(1)
    active = np.ones(n, bool)
    iters = np.zeros(n, int)
    eye = np.eye(p.shape[1])
    fixed = np.diag((~free.astype(bool)).astype(float))
    for _ in range(max_iter):
        if not active.any():
            break
        a = np.flatnonzero(active)
        Ja, ra = J[a], r[a]
        JaT = Ja.transpose(0, 2, 1)
        A = JaT @ Ja
        g = (JaT @ ra[..., None])[..., 0]
        D = np.einsum("nii->ni", A)
        D = np.where(D > 0, D, 1.0)
        M = A + lam[a, None, None] * D[:, :, None] * eye + fixed
        try:
            step = -np.linalg.solve(M, g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            step = -np.stack([np.linalg.lstsq(Mi, gi, rcond=None)[0] for Mi, gi in zip(M, g,
                                                                                       strict=True)])
        trial = p[a] + step
        trial[:, 0] = np.maximum(trial[:, 0], 1e-9)  # E stays positive
        lv = None if lever is None else (lever[0][a], lever[1][a])
        rt, Jt = _evaluate(trial, z[a], f[a], mask[a], geom, nu, wcp, free, scale[a],
                           hrel[a], lv)
        st = (rt * rt).sum(1)
        better = st < ssr[a]
        iters[a] += 1
        acc = a[better]
        gain = np.where(better, (ssr[a] - st) / np.maximum(ssr[a], 1e-300), 0.0)
        p[acc], r[acc], J[acc], ssr[acc] = trial[better], rt[better], Jt[better], st[better]
        lam[acc] = np.maximum(lam[acc] / 10, 1e-12)
        rej = a[~better]
        lam[rej] *= 10
        small = np.abs(step).max(1) < 1e-10
        done = (better & (gain < 1e-13)) | small | (lam[a] > 1e12)
        active[a[done]] = False
    A = J.transpose(0, 2, 1) @ J + fixed
    return p, ssr, A, iters, ~active


def _prepare(heights, forces, k, opts):
    hs, fs, flags = [], [], []
    for h, f in zip(heights, forces, strict=True):
        h = np.asarray(h, dtype=float).ravel()
        f = np.asarray(f, dtype=float).ravel()
        if h.size != f.size:
            raise IndentationError(f"height has {h.size} points, force {f.size}")
        ok = np.isfinite(h) & np.isfinite(f)
        flags.append(["nan_removed"] if not ok.all() else [])
        hs.append(h[ok])
        fs.append(f[ok])
    h, valid = _pad(hs)
    f, _ = _pad(fs)
    kk = np.broadcast_to(np.asarray(k, dtype=float), (len(hs),)).copy()
    if not np.all(np.isfinite(kk) & (kk > 0)):
        raise IndentationError(f"spring constant missing or not positive: {k!r} N/m")
    return h, f, valid, kk, flags


def fit_approaches(heights: Sequence[np.ndarray], forces: Sequence[np.ndarray],
                   spring_constants: float | Sequence[float], options: IndentationOptions,
                   *, initial_contact_points_m: Sequence[float] | None = None
                   ) -> list[IndentationFit]:
    """Fit many approach curves at once (one batched Levenberg–Marquardt).

    Parameters
    ----------
    heights : sequence of array
        Measured height of each approach, m, in time order (far → near, decreasing).
    forces : sequence of array
        Force of each approach (vDeflection × k), N.
    spring_constants : float or sequence of float
        Cantilever spring constant(s), N/m.
    options : IndentationOptions
        Model, probe, range and contact-point rule.
    initial_contact_points_m : sequence of float, optional
        Start value of the contact point per curve (tip position, m); overrides
        ``options.initial_contact_point_m`` and the baseline-band rule.

    Returns
    -------
    list of IndentationFit
        One per curve, in order; curves without contact carry ``no_contact`` and NaN.

    Raises
    ------
    IndentationError
        Mismatched arrays or a missing / non-positive spring constant.
    """
    o = options
    geom = o.geometry()
    nu = o.poisson_ratio
    h, f, valid, k, flags = _prepare(heights, forces, spring_constants, o)
    n, m = h.shape
    if n == 0:
        return []
    slope, off, ref, noise, ic, i_max, short = _baselines(h, f, valid, o.threshold_sigma)
    line = off[:, None] + slope[:, None] * (h - ref[:, None])
    fc_det = f - line
    if o.baseline == "tilt":
        fc = fc_det
    elif o.baseline == "offset":
        pre = valid & (np.arange(m)[None, :] < np.maximum(ic, 1)[:, None])
        fc = f - _rowmedian(np.where(pre, f, np.nan))[:, None]
    else:
        fc = f
    fc = np.where(valid, fc, 0.0)
    z = np.where(valid, h + fc / k[:, None], np.inf)
    rows = np.arange(n)
    i0 = np.clip(ic - 1, 0, None)
    cp_band = z[rows, i0]
    if initial_contact_points_m is not None or o.initial_contact_point_m is not None:
        start = (initial_contact_points_m if initial_contact_points_m is not None
                 else o.initial_contact_point_m)
        cp0 = np.broadcast_to(np.asarray(start, dtype=float), (n,)).copy()
        found = np.isfinite(cp0)
    else:
        cp0 = cp_band
        found = ic >= 0
    if o.contact_point == "threshold":
        found &= ic >= 0
        cp0 = np.where(ic >= 0, cp_band, cp0)
    idx = np.arange(m)[None, :]
    base = valid.copy()
    if o.tip_range_m is not None:
        base &= (z >= o.tip_range_m[0]) & (z <= o.tip_range_m[1])
    if o.max_force_N is not None:
        above = valid & (fc > o.max_force_N)
        first = np.where(above.any(1), np.argmax(above, axis=1), m)
        base &= idx < first[:, None]
    free = np.array([1.0, 1.0 if o.contact_point == "fit" else 0.0,
                     1.0 if o.fit_offset else 0.0, 1.0 if o.baseline == "tilt" else 0.0])
    # starting E and b: linear least squares at the starting contact point
    zs = np.where(valid, z, 0.0)
    mask = base & (zs >= cp0[:, None] - o.max_depth_m) if o.max_depth_m else base.copy()
    mask &= found[:, None]
    G0, _ = shape_function(np.where(mask, cp0[:, None] - zs, 0.0), geom, nu)
    nw = np.maximum(mask.sum(1), 1)
    if o.fit_offset:
        gm = (G0 * mask).sum(1) / nw
        fm = (fc * mask).sum(1) / nw
        sgg = (((G0 - gm[:, None]) ** 2) * mask).sum(1)
        es0 = ((G0 - gm[:, None]) * (fc - fm[:, None]) * mask).sum(1) / np.where(sgg > 0, sgg, 1)
        b0 = fm - es0 * gm
    else:
        sgg = (G0 * G0 * mask).sum(1)
        es0 = (G0 * fc * mask).sum(1) / np.where(sgg > 0, sgg, 1)
        b0 = np.zeros(n)
    fmax = np.where(valid, np.abs(fc), 0.0).max(1)
    gmax = G0.max(1)
    fallback = fmax / np.where(gmax > 0, gmax, np.inf)
    es0 = np.where((es0 > 0) & np.isfinite(es0), es0, np.where(fallback > 0, fallback, 1e3))
    dmask = np.where(mask, cp0[:, None] - zs, 0.0).max(1)
    depth_scale = np.where(np.isfinite(dmask) & (dmask > 1e-9), dmask, 1e-6)
    fscale = np.where(fmax > 0, fmax, 1e-9)
    with np.errstate(invalid="ignore"):
        hspan = np.where(valid, h, -np.inf).max(1) - np.where(valid, h, np.inf).min(1)
    hspan = np.where(np.isfinite(hspan) & (hspan > 0), hspan, 1e-6)
    scale = np.stack([es0, depth_scale, fscale, fscale / hspan], axis=1)
    p = np.stack([np.ones(n), cp0 / depth_scale, b0 / fscale, np.zeros(n)], axis=1)
    hmean = np.where(valid, h, 0.0).sum(1) / np.maximum(valid.sum(1), 1)
    hrel = np.where(valid, h - hmean[:, None], 0.0)
    p = np.where(found[:, None], p, 0.0)
    iters_total = np.zeros(n, int)
    fit = found & (mask.sum(1) >= 10)
    conv = np.zeros(n, bool)
    ssr = np.full(n, np.nan)
    A = np.tile(np.eye(4), (n, 1, 1))
    zf = np.where(valid, z, np.inf)
    hf = np.where(valid, h, np.inf)
    sel = np.flatnonzero(fit)
    for _ in range(8 if o.max_depth_m else 1):
        if sel.size == 0:
            break
        lever = None if o.tip == "measured" else (hf[sel], 1 / k[sel, None])
        ps, ss, As, it, cv = _lm(p[sel].copy(), zf[sel], fc[sel], mask[sel], geom, nu,
                                 o.weight_cp_m, free, scale[sel], hrel[sel], o.max_iter, lever)
        p[sel], ssr[sel], A[sel], conv[sel] = ps, ss, As, cv
        iters_total[sel] += it
        if not o.max_depth_m:
            break
        cp = p[:, 1] * scale[:, 1]
        new = base & (zs >= cp[:, None] - o.max_depth_m) & fit[:, None]
        changed = np.flatnonzero((new != mask).any(1) & fit)
        mask = new
        sel = changed
    nfit = mask.sum(1)
    nfree = free.sum()
    dof = np.maximum(nfit - nfree, 1)
    with np.errstate(all="ignore"):
        cov = np.linalg.inv(A) * (ssr / dof)[:, None, None]
    var = np.einsum("nii->ni", cov) * scale**2 * free[None, :]
    es = p[:, 0] * scale[:, 0]
    cp = p[:, 1] * scale[:, 1]
    b = p[:, 2] * scale[:, 2]
    fac = 1 - nu**2
    out = []
    zmin = np.where(valid, z, np.inf).min(1)
    zmax = np.where(valid, z, -np.inf).max(1)
    for i in range(n):
        fl = list(flags[i])
        if short[i] and ic[i] >= 0:
            fl.append("short_baseline")
        nan = float("nan")
        common = dict(model=o.model,
                      baseline_slope_N_per_m=float(slope[i] + p[i, 3] * scale[i, 3]),
                      baseline_noise_N=float(noise[i]), poisson_ratio=nu,
                      radius_m=float(o.radius_m))
        if not found[i]:
            out.append(IndentationFit(nan, nan, nan, nan, nan, fit_rms_N=nan, offset_N=nan,
                                      n_points=0, iterations=0,
                                      flags=tuple(fl + ["no_contact"]), **common))
            continue
        if not fit[i]:
            out.append(IndentationFit(nan, nan, float(cp0[i]), nan, nan, fit_rms_N=nan,
                                      offset_N=nan, n_points=int(nfit[i]), iterations=0,
                                      flags=tuple(fl + ["too_few_points"]), **common))
            continue
        E = float(es[i] * fac)
        E_err = float(np.sqrt(max(var[i, 0], 0.0)) * fac)
        cp_err = float(np.sqrt(max(var[i, 1], 0.0)))
        dmax = float(np.nanmax(np.where(mask[i], cp[i] - z[i], np.nan)))
        if not conv[i]:
            fl.append("not_converged")
        if not (E > 0 and E_err < 0.3 * E and zmin[i] <= cp[i] <= zmax[i]):
            fl.append("fit_unreliable")
        if o.model == "hertz" and dmax > 0.3 * o.radius_m:
            fl.append("deep_indentation")
        out.append(IndentationFit(E, E_err, float(cp[i]), cp_err, max(dmax, 0.0),
                                  fit_rms_N=float(np.sqrt(ssr[i] / max(nfit[i], 1))),
                                  offset_N=float(b[i]), n_points=int(nfit[i]),
                                  iterations=int(iters_total[i]), flags=tuple(fl), **common))
    return out


def band_contact_points(heights: Sequence[np.ndarray], forces: Sequence[np.ndarray],
                        spring_constants: float | Sequence[float], *,
                        threshold_sigma: float = 5.0) -> np.ndarray:
    """Contact points by the baseline-band rule, for many approaches at once.

    The tip position z = h + F/k (measured force) of the last approach point inside the
    ±``threshold_sigma``·σ baseline band before the contact (the rule of
    :func:`afmconfocal.adhesion.contact.find_contact` after the two-pass baseline), m;
    NaN for a curve without contact.
    """
    h, f, valid, k, _ = _prepare(heights, forces, spring_constants, None)
    if h.shape[0] == 0:
        return np.empty(0)
    *_, ic, _, _ = _baselines(h, f, valid, threshold_sigma)
    i0 = np.clip(ic - 1, 0, None)
    rows = np.arange(h.shape[0])
    z = h[rows, i0] + f[rows, i0] / k
    return np.where(ic >= 0, z, np.nan)


def fit_indentation_arrays(height_m: np.ndarray, force_N: np.ndarray, *,
                           spring_constant: float, options: IndentationOptions | None = None,
                           **option_values) -> IndentationFit:
    """Fit one approach curve (see :func:`fit_approaches`).

    Parameters
    ----------
    height_m, force_N : array
        Measured height (m, time order far → near) and force (N) of the approach.
    spring_constant : float
        Cantilever spring constant, N/m.
    options : IndentationOptions, optional
        All settings; or give them as keywords (``radius_m=…, model=…``).

    Returns
    -------
    IndentationFit
    """
    options = resolve_options(options, option_values)
    return fit_approaches([height_m], [force_N], spring_constant, options)[0]


def resolve_options(options: IndentationOptions | None, option_values: dict
                    ) -> IndentationOptions:
    """``options``, or options made of the keywords ``option_values`` (not both)."""
    if options is None:
        return IndentationOptions(**option_values)
    if option_values:
        raise IndentationError("give either options or option keywords, not both")
    return options
