"""Stack-level tracking of the sphere: one smooth trajectory through the per-frame fits.

In these experiments the probe is held by the AFM while the stage drags the
substrate, so in the image the sphere centre and the indentation depth are
constant or change smoothly (rest, then a drift at constant velocity, a slow
probe drift); each frame's own fit scatters about that trajectory by its noise
(~0.04 µm in x at SNR 8 on short arcs). :func:`track_series` fits a piecewise-linear
trajectory with few kinks by **L1 trend filtering with an L1 data term**:

.. math::

    \\min_y \\; \\sum_i w_i |x_i - y_i| + \\lambda \\sum_i |y_{i-1} - 2 y_i + y_{i+1}|

(a linear programme, :func:`scipy.optimize.linprog` with HiGHS). The L1 data term
makes it robust to outlier frames (a failed fit does not drag the track), the L1
penalty on second differences allows sudden changes of velocity (the start of a
drag) without the bias a moving average or a global polynomial gives at a kink;
a constant or linear trajectory is recovered exactly when the data allow. λ is
dimensionless (both terms scale with the data); the default 30 makes a kink
worth it when it reduces the residuals over ~√30 ≈ 5-6 frames on each side (20
let the track follow 10-15 noisy frames at the end of a stack 0.06 µm off; 30 kept
every frame of nine 150-frame drag stacks at SNR 8 within 0.045 µm in x,
docs/benchmarks.md).

Frames whose own value departs from the track by more than ``k`` robust standard
deviations (and more than an absolute floor) are flagged ``off_track`` by
:func:`track_frames`; their per-frame values stay available.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

from afmconfocal.util.robust import robust_std

__all__ = ["track_series", "TrackedSeries", "DEFAULT_TRACK_LAMBDA"]

#: Default kink penalty λ of :func:`track_series` (dimensionless).
DEFAULT_TRACK_LAMBDA = 30.0


@dataclass(frozen=True)
class TrackedSeries:
    """Result of :func:`track_series`.

    Attributes
    ----------
    value : ndarray
        Tracked value per frame (NaN only when no frame had a value).
    residual : ndarray
        Per-frame value minus the track (NaN where the frame had no value).
    scale : float
        Robust standard deviation of the residuals (1.4826 · MAD).
    off_track : ndarray of bool
        ``|residual| > max(k · scale, floor)``.
    """

    value: np.ndarray
    residual: np.ndarray
    scale: float
    off_track: np.ndarray


def _trend_l1(x: np.ndarray, ok: np.ndarray, lam: float, w: np.ndarray | None = None
              ) -> np.ndarray:
    """Solve the L1-L1 trend filter on frames ``0..n-1`` (data where ``ok``, weights ``w``)."""
    n = x.size
    idx = np.nonzero(ok)[0]
    m = idx.size
    if n < 3:
        y = np.full(n, np.median(x[ok]))
        return y
    # scale for conditioning
    x0 = float(np.median(x[ok]))
    s = float(np.median(np.abs(x[ok] - x0))) or float(np.abs(x[ok]).max()) or 1.0
    xd = (x[ok] - x0) / s
    nk = n - 2
    # variables: y (n, free) | r+ (m) | r- (m) | k+ (nk) | k- (nk)
    nv = n + 2 * m + 2 * nk
    wd = np.ones(m) if w is None else np.asarray(w, float)[idx]
    c = np.concatenate([np.zeros(n), wd, wd, np.full(2 * nk, lam)])
    rows_d = sparse.csr_matrix((np.ones(m), (np.arange(m), idx)), shape=(m, n))
    eye_m = sparse.identity(m, format="csr")
    a_data = sparse.hstack([rows_d, eye_m, -eye_m, sparse.csr_matrix((m, 2 * nk))])
    d2 = sparse.diags([np.ones(nk), -2 * np.ones(nk), np.ones(nk)], [0, 1, 2], shape=(nk, n))
    eye_k = sparse.identity(nk, format="csr")
    a_kink = sparse.hstack([d2, sparse.csr_matrix((nk, 2 * m)), -eye_k, eye_k])
    a_eq = sparse.vstack([a_data, a_kink]).tocsc()
    b_eq = np.concatenate([xd, np.zeros(nk)])
    bounds = [(None, None)] * n + [(0, None)] * (nv - n)
    res = linprog(c, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if not res.success:
        # fall back to a robust constant
        return np.full(n, x0)
    return x0 + s * res.x[:n]


def track_series(values: np.ndarray, *, lam: float = DEFAULT_TRACK_LAMBDA, k_sigma: float = 4.0,
                 floor: float = 0.0, valid: np.ndarray | None = None,
                 weights: np.ndarray | None = None) -> TrackedSeries:
    """Robust piecewise-linear track of a per-frame series (see the module docstring).

    Parameters
    ----------
    values : ndarray, shape (n,)
        Per-frame values in frame order (NaN: no value); frames equally spaced.
    lam : float, default :data:`DEFAULT_TRACK_LAMBDA`
        Kink penalty λ; larger = fewer changes of slope.
    k_sigma : float, default 4
        Frames beyond ``k_sigma`` robust sd of the residuals are ``off_track``.
    floor : float, default 0
        Minimum departure for ``off_track`` (same unit as ``values``).
    valid : ndarray of bool, optional
        Frames allowed to inform the track (default: all finite values).
    weights : ndarray, optional
        Per-frame weights of the data term (default 1), e.g. lower for frames whose
        fit is known to be less reliable.

    Returns
    -------
    TrackedSeries
    """
    x = np.asarray(values, float)
    n = x.size
    ok = np.isfinite(x) if valid is None else (np.asarray(valid, bool) & np.isfinite(x))
    if not ok.any():
        nan = np.full(n, np.nan)
        return TrackedSeries(nan, nan.copy(), float("nan"), np.zeros(n, bool))
    if ok.sum() < 3:
        y = np.full(n, float(np.median(x[ok])))
    else:
        y = _trend_l1(x, ok, lam, weights)
    resid = np.where(np.isfinite(x), x - y, np.nan)
    r_ok = resid[ok]
    scale = robust_std(r_ok) if r_ok.size else np.nan
    thr = max(k_sigma * scale, floor) if np.isfinite(scale) else np.inf
    off = np.isfinite(resid) & (np.abs(resid) > thr)
    return TrackedSeries(y, resid, scale, off)
