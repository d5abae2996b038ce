"""Uncertainty and warnings of a Prony fit.

The covariance of the log-parameters ``p = [ln G∞, ln Gᵢ, ln τᵢ]`` is the
Gauss–Newton estimate ``s² (JᵀJ)⁺`` with ``s² = RSS/(m - k)``; bands of G(t),
G'(ω), G''(ω) and the interval of G₀ follow by the delta method, as
log-normal intervals (so they stay positive). Individual modes are often not
identifiable, yet G(t) and the in-window G', G'' are: report those.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from afmconfocal.rheology.prony import PronySeries, design_matrix, dlntau_design_matrix
from afmconfocal.rheology.tables import FrequencySweep, RelaxationData
from afmconfocal.rheology.varpro import Problem

__all__ = ["covariance", "gradient", "band", "G0_interval", "fit_warnings", "residuals_by_decade"]

FloatArray = NDArray[np.float64]
Z95 = 1.959963984540054


def _params(series: PronySeries) -> tuple[tuple[str, ...], bool]:
    has_inf = series.G_inf_Pa > 0
    names = (["ln_G_inf"] if has_inf else []) + [f"ln_G_{i + 1}" for i in range(series.n_modes)] \
        + [f"ln_tau_{i + 1}" for i in range(series.n_modes)]
    return tuple(names), has_inf


def gradient(series: PronySeries, quantity: str, x: ArrayLike) -> FloatArray:
    """∂q/∂p of ``quantity`` ("relaxation", "storage", "loss", "G0") in Pa per log-parameter.

    Rows follow ``x`` (times or frequencies; ignored for G0), columns the
    parameter names of :func:`covariance`.
    """
    _, has_inf = _params(series)
    g, tau = series.G_Pa, series.tau_s
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if quantity == "G0":
        cols = ([[series.G_inf_Pa]] if has_inf else []) + [g[None, :], np.zeros((1, g.size))]
        return np.hstack([np.asarray(c, float).reshape(1, -1) for c in cols])
    if quantity == "relaxation":
        a = design_matrix(tau, t_s=x, plateau=True)
        d = dlntau_design_matrix(tau, t_s=x)
    else:
        n = x.size
        sl = slice(0, n) if quantity == "storage" else slice(n, 2 * n)
        a = design_matrix(tau, omega_rad_s=x, plateau=True)[sl]
        d = dlntau_design_matrix(tau, omega_rad_s=x)[sl]
    parts = ([a[:, :1] * series.G_inf_Pa] if has_inf else []) + [a[:, 1:] * g, d * g]
    return np.hstack(parts)


def covariance(p: Problem, series: PronySeries, rss: float) -> tuple[tuple[str, ...], FloatArray]:
    """Names and covariance of the log-parameters from the weighted residual Jacobian."""
    names, has_inf = _params(series)
    if not names:
        return names, np.zeros((0, 0))
    a = p.design(series.tau_s)
    d = p.ddesign(series.tau_s)
    off = 1 if p.plateau else 0
    cols = ([a[:, :1] * series.G_inf_Pa] if has_inf else []) + \
        [a[:, off:] * series.G_Pa, d * series.G_Pa]
    jac = np.hstack(cols) / p.scale
    dof = max(p.m - len(names), 1)
    s2 = rss / dof
    return names, s2 * np.linalg.pinv(jac.T @ jac, rcond=1e-12, hermitian=True)


def band(
    series: PronySeries, cov_log: FloatArray, quantity: str, x: ArrayLike, level: float = 0.95
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value and lower/upper band of G(t) ("relaxation"), G' ("storage") or G'' ("loss").

    ``cov_log`` is :attr:`PronyFit.cov_log` (log-parameters, as :func:`covariance`).

    Returns
    -------
    value, lower, upper : ndarray
        In Pa, log-normal delta-method interval at ``level`` (two-sided).
    """
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + level / 2))
    s = series
    value = {"relaxation": s.relaxation, "storage": s.storage, "loss": s.loss}[quantity](x)
    if cov_log.size == 0:
        return value, value.copy(), value.copy()
    grad = gradient(s, quantity, x)
    sd = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", grad, cov_log, grad), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(value > 0, sd / value, 0.0)
    return value, value * np.exp(-z * rel), value * np.exp(z * rel)


def G0_interval(series: PronySeries, cov: FloatArray, level: float = 0.95) -> tuple[float, float]:
    """Log-normal interval of the instantaneous modulus G₀ (Pa)."""
    from scipy.stats import norm

    g0 = series.G0_Pa
    if cov.size == 0 or g0 <= 0:
        return g0, g0
    grad = gradient(series, "G0", [0.0])
    rel = float(np.sqrt(max(float((grad @ cov @ grad.T)[0, 0]), 0.0))) / g0
    z = float(norm.ppf(0.5 + level / 2))
    return g0 * float(np.exp(-z * rel)), g0 * float(np.exp(z * rel))


def residuals_by_decade(x: FloatArray, resid: FloatArray) -> list[dict[str, float]]:
    """RMS of relative residuals per decade of ``x`` (NaN entries ignored)."""
    out = []
    lx = np.floor(np.log10(x))
    for d in np.unique(lx):
        r = resid[(lx == d) & np.isfinite(resid)]
        if r.size:
            out.append({"decade_start": float(10.0**d), "n": float(r.size),
                        "rms_rel": float(np.sqrt(np.mean(r**2)))})
    return out


def _fmt(v: float, unit: str) -> str:
    return f"{v:.4g} {unit}"


def fit_warnings(
    data: FrequencySweep | RelaxationData,
    series: PronySeries,
    p: Problem,
    rms: dict[str, float],
    dropped: tuple[int, ...],
    cov: FloatArray,
    names: tuple[str, ...],
) -> tuple[list[str], list[str]]:
    """Warnings (extrapolations, poor fits, dropped rows) and informational notes."""
    warns: list[str] = []
    notes = list(data.notes)
    if dropped:
        rows = ", ".join(str(i + 1) for i in dropped[:10]) + (" ..." if len(dropped) > 10 else "")
        warns.append(f"{len(dropped)} row(s) with G'' <= 0 left out of the loss residuals "
                     f"(data rows {rows})")
    if series.n_modes == 0:
        warns.append("no relaxation modes: the data are fitted by a constant modulus")
        return warns, notes
    tau, g = series.tau_s, series.G_Pa
    if isinstance(data, FrequencySweep):
        fast, slow = 1.0 / data.omega_rad_s.max(), 1.0 / data.omega_rad_s.min()
        where_fast = f"its loss peak 1/τ = {1 / tau[0]:.4g} rad/s lies above ω_max = " \
            f"{1 / fast:.4g} rad/s"
        where_slow = f"its loss peak 1/τ = {1 / tau[-1]:.4g} rad/s lies below ω_min = " \
            f"{1 / slow:.4g} rad/s"
    else:
        fast, slow = data.t_s.min(), data.t_s.max()
        where_fast = f"τ < t_min = {fast:.4g} s"
        where_slow = f"τ > t_max = {slow:.4g} s"
    if tau[0] < fast:
        lo, hi = G0_interval(series, cov)
        warns.append(
            f"G0 = {_fmt(series.G0_Pa, 'Pa')} (95 % {lo:.4g}-{hi:.4g} Pa) is an extrapolation: "
            f"the fastest mode (τ = {tau[0]:.4g} s, G = {g[0]:.4g} Pa) is faster than the data "
            f"({where_fast}); G(t) for t < {fast:.3g} s is extrapolated")
    if tau[-1] > slow:
        what = "G∞" if series.G_inf_Pa > 0 else "the terminal (liquid) relaxation"
        warns.append(
            f"{what} is partly an extrapolation: the slowest mode (τ = {tau[-1]:.4g} s, "
            f"G = {g[-1]:.4g} Pa) is slower than the data ({where_slow}); G(t) for "
            f"t > {slow:.3g} s is extrapolated")
    eps = 1e-4
    z = np.log(tau)
    if z[0] - p.z_lo < eps or p.z_hi - z[-1] < eps:
        warns.append("a relaxation time sits on the bound of the identifiable window "
                     f"[{np.exp(p.z_lo):.3g}, {np.exp(p.z_hi):.3g}] s")
    worst = max(rms.values())
    if worst > 0.10:
        parts = ", ".join(f"{k} {100 * v:.3g} %" for k, v in rms.items())
        warns.append(f"large RMS relative residual ({parts}): the data are not described by a "
                     "Prony series within their noise (check Kramers-Kronig consistency, shifts "
                     "of a master curve, or instrument limits)")
    if series.G_inf_Pa <= 0 and isinstance(data, FrequencySweep):
        notes.append("G∞ = 0: liquid-like (no equilibrium modulus)")
    if cov.size:
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        poor = [n[5:] for n, s in zip(names, sd, strict=True) if n.startswith("ln_G_") and
                n != "ln_G_inf" and s > 1.0]
        if poor:
            notes.append(f"mode(s) {', '.join(poor)} poorly identified (s.d. of ln G > 1): "
                         "trust G(t), G', G'' and their bands rather than single modes")
    return warns, notes
