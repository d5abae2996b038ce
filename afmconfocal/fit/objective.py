"""The misfit between the measured lateral tests and the simulated scenes of one interface.

Per lateral test *i* (each term a squared, normalised residual, so that the sum is
χ²-like and a confidence region is a level set of it):

* ``curve``: mean over the binned points x_j ≤ x_peak of
  ((F_meas(x_j) − F_sim(x_j)) / σ_j)², σ_j² = (noise / √n_bin)² + (ε F_peak)²; ε is the
  relative model error (:attr:`FitConfig.model_error`); F_sim beyond the end of the
  simulated record is its last value;
* ``peak``: ((F_peak,meas − F_peak,sim) / σ_P)², σ_P² = noise² + (ε F_peak)²;
* ``x_peak``: ((x_peak,meas − x_peak,sim) / σ_x)², σ_x² = x_peak_sigma² + (0.05 x_peak)²;
  when the record ends before the peak, F_peak and x_peak are lower bounds and the two
  terms count only where the simulation's peak is lower / earlier;
* ``fold`` (a confocal stack only): :attr:`FitConfig.fold_penalty` when the fold outcome at
  the peak differs, else, both folded, ((s_meas − s_sim) / σ_s)², σ_s² =
  fold_size_sigma² (the simulation's mesh-shift spread) + fold_size_error² (the confocal
  analysis');
  (a surrogate's fold prediction p between 0 and 1 blends the two cases linearly);

and once for the interface:

* ``W_ad``: ((σ_max δ_f / 2 − W_ad) / (W_ad_error · W_ad))², one-sided (only below) when
  the pull-off was not reached.

The misfit is the weighted sum (:attr:`FitConfig.weights`); a simulation that failed
gives NaN (the search then treats it as the worst point). The misfit is computed from the
simulated observables (:func:`features`), so that the search's surrogate can predict the
smooth observables and compute the misfit from them (:func:`misfit_features`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.fit.config import FitConfig
from afmconfocal.fit.measurement import Measurements

__all__ = ["SimOutcome", "features", "misfit_features", "interface_terms", "misfit"]


@dataclass(frozen=True)
class SimOutcome:
    """What a simulated scene gives for a comparison (SI units).

    ``fold``: a fold nucleated at or before the peak; ``ok`` False: the run failed."""

    x_m: np.ndarray
    force_N: np.ndarray
    F_peak_N: float
    x_peak_m: float
    fold: bool
    fold_size_m: float
    ok: bool = True


def _one_sided(r, below_only: bool):
    r = np.asarray(r, float)
    return np.where(r > 0, r * r, 0.0) if below_only else r * r


def features(meas: Measurements, outcomes: list[SimOutcome]) -> np.ndarray:
    """The simulated observables the misfit compares, as one vector: per test F_sim at the
    measured points (N), log F_peak, log x_peak, the fold (1/0) and its size (m; 0 without
    a fold). NaN where a simulation failed."""
    parts = []
    for m, s in zip(meas.lateral, outcomes, strict=True):
        n = len(m.x_m)
        if not s.ok or not np.isfinite(s.F_peak_N) or s.F_peak_N <= 0 or s.x_peak_m <= 0:
            parts.append(np.full(n + 4, np.nan))
            continue
        xs, fs = np.asarray(s.x_m, float), np.asarray(s.force_N, float)
        order = np.argsort(xs, kind="stable")
        f_sim = np.interp(np.asarray(m.x_m), xs[order], fs[order]) if xs.size else np.zeros(n)
        size = s.fold_size_m if (s.fold and np.isfinite(s.fold_size_m)) else 0.0
        parts.append(np.concatenate([f_sim, [np.log(s.F_peak_N), np.log(s.x_peak_m),
                                             float(bool(s.fold)), size]]))
    return np.concatenate(parts)


def misfit_features(meas: Measurements, feats: np.ndarray, sigma_max: np.ndarray,
                    delta_f: np.ndarray, cfg: FitConfig) -> tuple[np.ndarray, dict]:
    """Misfits (n,) and their terms (arrays, summed over the tests) of simulated
    observables ``feats`` (n, n_features; rows of :func:`features`, measured or predicted
    by a surrogate; a fold value between 0 and 1 blends the two outcomes)."""
    F = np.atleast_2d(np.asarray(feats, float))
    terms = {k: np.zeros(len(F)) for k in ("curve", "peak", "x_peak", "fold")}
    i = 0
    for m in meas.lateral:
        n = len(m.x_m)
        f_sim = F[:, i:i + n]
        logF, logx, fold, size = (F[:, i + n + k] for k in range(4))
        i += n + 4
        model = cfg.model_error * abs(m.F_peak_N)
        sig2 = np.asarray(m.sigma_N) ** 2 + model ** 2
        terms["curve"] += np.mean((np.asarray(m.force_N) - f_sim) ** 2 / sig2, axis=1)
        sp = np.sqrt(m.noise_N ** 2 + model ** 2)
        sx = np.hypot(cfg.x_peak_sigma, 0.05 * m.x_peak_m)
        lower = not m.peak_reached  # a lower bound: only a simulated peak below it counts
        terms["peak"] += _one_sided((m.F_peak_N - np.exp(logF)) / sp, lower)
        terms["x_peak"] += _one_sided((m.x_peak_m - np.exp(logx)) / sx, lower)
        if m.fold is not None:
            p = np.clip(fold, 0.0, 1.0)
            if m.fold:
                ss = np.hypot(cfg.fold_size_sigma, cfg.fold_size_error)
                size_t = 0.0 if m.fold_size_m is None else ((m.fold_size_m - size) / ss) ** 2
                terms["fold"] += (1 - p) * cfg.fold_penalty + p * size_t
            else:
                terms["fold"] += p * cfg.fold_penalty
    terms["W_ad"] = interface_terms(meas, np.asarray(sigma_max, float),
                                    np.asarray(delta_f, float), cfg)["W_ad"]
    total = sum(cfg.weights.get(k, 1.0) * v for k, v in terms.items())
    return np.asarray(total, float), terms


def interface_terms(meas: Measurements, sigma_max, delta_f, cfg: FitConfig) -> dict:
    """The pull-off term of an interface (0 without a pull-off)."""
    po = meas.pull_off
    W = 0.5 * np.asarray(sigma_max, float) * np.asarray(delta_f, float)
    if po is None:
        return {"W_ad": np.zeros_like(W)}
    r = (po.W_ad_J_m2 - W) / (cfg.W_ad_error * po.W_ad_J_m2)
    return {"W_ad": _one_sided(r, not po.reached)}


def misfit(meas: Measurements, outcomes: list[SimOutcome], sigma_max: float, delta_f: float,
           cfg: FitConfig) -> tuple[float, dict[str, float], np.ndarray]:
    """The weighted misfit of one interface, its terms summed over the tests, and its
    :func:`features` (NaN misfit when a simulation failed)."""
    f = features(meas, outcomes)
    J, terms = misfit_features(meas, f[None, :], np.array([sigma_max]), np.array([delta_f]),
                               cfg)
    return float(J[0]), {k: float(v[0]) for k, v in terms.items()}, f
