"""Fit a non-negative Prony series to G'(ω), G''(ω) or G(t) by variable projection.

:func:`fit_prony` returns a :class:`PronyFit` carrying the series, its fit
statistics, the number-of-modes scan, the parameter covariance (for uncertainty
bands of G(t), G'(ω), G''(ω), see :mod:`afmconfocal.rheology.bands`) and
warnings for everything that is only an extrapolation.

Method (see ``reference/prony.md``): weighted residuals, relative by default
(``(model - data)/data``) or ``1/σ``; G'' ≤ 0 rows are dropped from the loss
residuals; all moduli ≥ 0 by NNLS (G∞ = 0 allowed: liquids); ln τ optimised
within ``[0.02/ω_max, 50/ω_min]`` (for G(t): ``[t_min/5, 50 t_max]``); N chosen by
BIC (or AIC, or the smallest N reaching a given noise level) and near-duplicate
modes (τ ratio < 1.25) merged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from afmconfocal.rheology._threads import single_blas_thread
from afmconfocal.rheology.prony import PronySeries
from afmconfocal.rheology.tables import FrequencySweep, RelaxationData
from afmconfocal.rheology.varpro import Problem, Solution, merge_close, solve_fixed

__all__ = ["PronyFit", "PronyFitError", "fit_prony", "build_problem"]

FloatArray = NDArray[np.float64]


class PronyFitError(ValueError):
    """The data cannot support a Prony fit (too few points, bad options)."""


@dataclass(frozen=True)
class PronyFit:
    """Result of :func:`fit_prony`: the series and its diagnostics (SI units)."""

    series: PronySeries
    data: FrequencySweep | RelaxationData
    weights: str
    criterion: str
    rms_rel: dict[str, float]
    rss: float
    aic: float
    bic: float
    n_residuals: int
    n_parameters: int
    tau_bounds_s: tuple[float, float]
    scan: tuple[dict[str, float | int], ...]
    param_names: tuple[str, ...]
    cov_log: FloatArray
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    dropped_rows: tuple[int, ...] = ()
    elapsed_s: float = 0.0
    residuals: dict[str, FloatArray] = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        """Number of modes of the final series."""
        return self.series.n_modes

    @property
    def domain(self) -> str:
        """``"frequency"`` or ``"time"``."""
        return "frequency" if isinstance(self.data, FrequencySweep) else "time"


def build_problem(
    data: FrequencySweep | RelaxationData,
    *,
    weights: str = "relative",
    plateau: bool = True,
    tau_bounds_s: tuple[float, float] | None = None,
    floor_Pa: float = 0.0,
) -> tuple[Problem, tuple[int, ...]]:
    """Weighted, scaled least-squares problem for ``data``; also the dropped G'' rows."""
    if weights not in ("relative", "sigma"):
        raise PronyFitError(f"weights must be 'relative' or 'sigma', not {weights!r}")
    if isinstance(data, FrequencySweep):
        x, domain = data.omega_rad_s, "frequency"
        y = np.concatenate([data.G_storage_Pa, data.G_loss_Pa])
        sig = None if data.sigma_storage_Pa is None or data.sigma_loss_Pa is None else \
            np.concatenate([data.sigma_storage_Pa, data.sigma_loss_Pa])
        dropped = tuple(int(i) for i in np.flatnonzero(data.G_loss_Pa <= 0))
        rows = np.concatenate([np.ones(x.size, bool), data.G_loss_Pa > 0])
        lo, hi = 0.02 / x.max(), 50.0 / x.min()
    else:
        x, domain = data.t_s, "time"
        y, sig, dropped = data.G_Pa, data.sigma_Pa, ()
        rows = np.ones(x.size, bool)
        lo, hi = x.min() / 5.0, 50.0 * x.max()
    finite = np.all(np.isfinite(y)) and np.all(np.isfinite(x))
    if not finite or np.any(x <= 0) or np.any(y[:x.size] <= 0):
        raise PronyFitError(f"{data.source or 'data'}: frequencies/times and G' or G(t) must be "
                            "finite and positive")
    if weights == "sigma":
        if sig is None:
            raise PronyFitError(f"{data.source}: weights='sigma' but the table has no σ columns")
        if np.any(sig[rows] <= 0):
            raise PronyFitError(f"{data.source}: σ must be positive")
    if tau_bounds_s is not None:
        lo, hi = map(float, tau_bounds_s)
        if not 0 < lo < hi:
            raise PronyFitError(f"tau bounds must satisfy 0 < lo < hi, got {tau_bounds_s}")
    scale = float(np.median(np.abs(y[rows])))
    ys = y / scale
    if weights == "sigma":
        w = scale / sig[rows]
    else:
        w = 1.0 / np.sqrt(ys[rows] ** 2 + (floor_Pa / scale) ** 2)
    p = Problem(x=np.asarray(x, float), domain=domain, y=ys, w=w, rows=rows, scale=scale,
                plateau=plateau, z_lo=float(np.log(lo)), z_hi=float(np.log(hi)))
    return p, dropped


def _criteria(rss: float, m: int, k: int) -> tuple[float, float]:
    ll = m * np.log(max(rss, 1e-300) / m)
    return float(ll + 2 * k), float(ll + k * np.log(m))


def _rms(p: Problem, sol: Solution) -> dict[str, float]:
    a = p.design(sol.tau)
    r = (a @ sol.c - p.target) / p.w / p.y[p.rows]  # relative residual per usable row
    if p.domain == "frequency":
        n = p.x.size
        idx = np.flatnonzero(p.rows)
        s, lo = r[idx < n], r[idx >= n]
        return {"storage": float(np.sqrt(np.mean(s**2))),
                "loss": float(np.sqrt(np.mean(lo**2))) if lo.size else float("nan")}
    return {"relaxation": float(np.sqrt(np.mean(r**2)))}


def fit_prony(
    data: FrequencySweep | RelaxationData,
    *,
    modes: int | str = "auto",
    criterion: str = "bic",
    noise_rel: float | None = None,
    weights: str = "relative",
    plateau: bool = True,
    tau_bounds_s: tuple[float, float] | None = None,
    max_modes: int | None = None,
    merge_ratio: float = 1.25,
    floor_Pa: float = 0.0,
    seed: int = 0,
) -> PronyFit:
    """Fit a non-negative Prony series by variable projection.

    Parameters
    ----------
    data : FrequencySweep or RelaxationData
        SI data from :func:`afmconfocal.rheology.read_rheology`.
    modes : "auto" or int
        Number of modes N, or ``"auto"`` to choose it by ``criterion``.
    criterion : {"bic", "aic", "noise"}
        For ``modes="auto"``: smallest BIC or AIC, or (``"noise"``) the smallest N
        whose RMS relative residual is at most ``1.1 * noise_rel``.
    noise_rel : float, optional
        Relative noise level, required for ``criterion="noise"``.
    weights : {"relative", "sigma"}
        Relative residuals, or residuals divided by the table's σ columns.
    plateau : bool
        Fit G∞ (≥ 0); ``False`` forces G∞ = 0.
    tau_bounds_s : (float, float), optional
        Override the identifiable τ window.
    max_modes : int, optional
        Upper limit of the N scan (default: ``min(n_ω/4, 1.5 per decade + 2, 30)``).
    merge_ratio : float
        Merge neighbouring modes with τ ratio below this.
    floor_Pa : float
        Absolute noise floor added in quadrature to relative weights (noisy G'' near 0).
    seed : int
        Seed of the random multistarts (the fit is deterministic for a seed).

    Returns
    -------
    PronyFit
    """
    with single_blas_thread():
        return _fit(data, modes=modes, criterion=criterion, noise_rel=noise_rel,
                    weights=weights, plateau=plateau, tau_bounds_s=tau_bounds_s,
                    max_modes=max_modes, merge_ratio=merge_ratio, floor_Pa=floor_Pa, seed=seed)


def _fit(
    data: FrequencySweep | RelaxationData, *, modes: int | str, criterion: str,
    noise_rel: float | None, weights: str, plateau: bool,
    tau_bounds_s: tuple[float, float] | None, max_modes: int | None, merge_ratio: float,
    floor_Pa: float, seed: int,
) -> PronyFit:
    """:func:`fit_prony` without the BLAS-thread limit (same arguments)."""
    from afmconfocal.rheology.diagnostics import covariance, fit_warnings

    t0 = time.perf_counter()
    n_points = data.n
    if n_points < 3:
        raise PronyFitError(
            f"{data.source or 'data'}: {n_points} point(s); a Prony fit needs at least 3"
        )
    p, dropped = build_problem(data, weights=weights, plateau=plateau,
                               tau_bounds_s=tau_bounds_s, floor_Pa=floor_Pa)
    if criterion not in ("bic", "aic", "noise"):
        raise PronyFitError(f"criterion must be bic, aic or noise, not {criterion!r}")
    if criterion == "noise" and not noise_rel:
        raise PronyFitError("criterion='noise' needs noise_rel")
    decades = (p.z_hi - p.z_lo) / np.log(10.0)
    data_span = float(p.x.max() / p.x.min())
    k_max = (p.m - 2 - int(plateau)) // 2  # keep at least one residual degree of freedom
    if modes == "auto":
        n_max = max_modes or int(min(max(n_points // 4, 1), np.ceil(1.5 * decades) + 2, 30))
        n_max = max(1, min(n_max, k_max))
        n_min = int(min(max(1, np.floor(0.5 * np.log10(data_span))), n_max))
        targets = range(n_min, n_max + 1)
    else:
        n_fixed = int(modes)
        if n_fixed < 0 or n_fixed > k_max:
            raise PronyFitError(f"modes={n_fixed}: must be between 0 and {k_max} for {p.m} "
                                "usable values")
        targets = range(min(1, n_fixed), n_fixed + 1)
    rng = np.random.default_rng(seed)
    scan: list[dict[str, float | int]] = []
    sols: dict[int, Solution] = {}
    prev: Solution | None = None
    best_n, stall, best_score = None, 0, np.inf
    for n in targets:
        small = n <= 8
        sol = solve_fixed(p, n, prev, rng, n_random=2 if small or prev is None else 0,
                          n_insert=2 if small else 1, max_nfev=200 if small else 100)
        prev = sol
        sols[n] = sol
        aic, bic = _criteria(sol.rss, p.m, sol.k)
        rms = _rms(p, sol)
        scan.append({"n_modes": n, "n_active": int(sol.tau.size), "rss": sol.rss,
                     "aic": aic, "bic": bic, **{f"rms_rel_{k}": v for k, v in rms.items()}})
        if modes != "auto":
            continue
        score = {"aic": aic, "bic": bic}.get(criterion)
        if criterion == "noise":
            if max(rms.values()) <= 1.1 * float(noise_rel):
                best_n = n
                break
            continue
        if best_n is None or score < best_score:
            best_score = score
            best_n, stall = n, 0
        else:
            stall += 1
            if stall >= 3:
                break
    if modes == "auto":
        if best_n is None:  # noise level never reached
            best_n = min(sols, key=lambda n: sols[n].rss)
        chosen = sols[best_n]
    else:
        chosen = sols[int(modes)]
    sol = merge_close(p, chosen, merge_ratio)
    off = 1 if plateau else 0
    series = PronySeries(G_inf_Pa=float(sol.c[0] * p.scale) if plateau else 0.0,
                         G_Pa=sol.c[off:] * p.scale, tau_s=sol.tau)
    aic, bic = _criteria(sol.rss, p.m, sol.k)
    names, cov = covariance(p, series, sol.rss)
    rms = _rms(p, sol)
    a = p.design(sol.tau)
    rel = (a @ sol.c - p.target) / p.w / p.y[p.rows]
    full = np.full(p.rows.size, np.nan)
    full[p.rows] = rel
    if p.domain == "frequency":
        n = p.x.size
        resid = {"storage": full[:n], "loss": full[n:]}
    else:
        resid = {"relaxation": full}
    warns, notes = fit_warnings(data, series, p, rms, dropped, cov, names)
    return PronyFit(
        series=series, data=data, weights=weights, criterion=criterion if modes == "auto"
        else "fixed", rms_rel=rms, rss=sol.rss, aic=aic, bic=bic, n_residuals=p.m,
        n_parameters=sol.k, tau_bounds_s=(float(np.exp(p.z_lo)), float(np.exp(p.z_hi))),
        scan=tuple(scan), param_names=names, cov_log=cov, warnings=tuple(warns),
        notes=tuple(notes), dropped_rows=dropped, elapsed_s=time.perf_counter() - t0,
        residuals=resid,
    )
