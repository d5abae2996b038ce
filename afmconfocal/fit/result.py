"""The answer of a fit: the best interface, its confidence region, what the data identify.

**Confidence region.** The surrogate of the misfit J
(:func:`afmconfocal.fit.search.surrogate`: the misfit of the surrogate's predicted
observables) on a 121 × 121 grid of the log square; the region is {J ≤ J_min + Δ}, J_min
the smallest
misfit of an evaluated interface and Δ = χ²₂(confidence) (5.99 at 95 %): J is a sum of
squared normalised residuals, so this is the likelihood-ratio region of the two
parameters. When J_min exceeds its degrees of freedom ν (the residuals: per test the curve,
F_peak, x_peak and, with a stack, the fold; the pull-off; less the 2 parameters), the
residuals are larger than their stated uncertainties, and Δ is scaled by J_min / ν (the
Birge ratio of least squares; ``scale_region``), said in the statements. Each
parameter's interval is the region's extent along it (its profile);
W_ad = σ_max δ_f / 2 likewise.

**Identification.** A parameter whose region reaches an edge of the search range is bounded
on one side only (``upper bound``: the region reaches the low edge; ``lower bound``: the
high edge) or not at all (both edges: ``not identified``); otherwise ``point``. When
σ_max and δ_f are each bounded over a span of more than 2× while W_ad is bounded
3× tighter, the region is a ridge of equal W_ad, said in :attr:`FitResult.statements`.

**JSON** (``fit_interface.json``, schema :data:`RESULT_SCHEMA`; SI units)::

    {"schema": "afmconfocal.fit-interface/1",
     "best": {"sigma_max_Pa", "delta_f_m", "W_ad_J_m2", "misfit", "terms", "index"},
     "surrogate_minimum": {"sigma_max_Pa", "delta_f_m", "W_ad_J_m2", "misfit"},
     "region": {"confidence", "delta_misfit", "threshold", "scale", "dof",
                "sigma_max_Pa": [lo, hi], "delta_f_m": [lo, hi], "W_ad_J_m2": [lo, hi]},
     "identified": {"sigma_max": "point" | "upper bound" | "lower bound" | "not identified",
                    "delta_f": ..., "W_ad": ...},
     "statements": [str, ...],
     "evaluations": [{"index", "sigma_max_Pa", "delta_f_m", "W_ad_J_m2", "misfit",
                      "terms": {"curve", "peak", "x_peak", "fold", "W_ad"},
                      "scene_hashes": [...], "phase": "initial" | "sequential",
                      "new_scenes"}, ...],
     "simulations": scenes used (evaluations × tests), "simulated": run by this call,
     "reused": found in the store, "failed": {hash: message},
     "wall_time_s", "stopped": "budget" | ..., "config": {FitConfig fields},
     "tests": [{"name", "d_over_R", "v_m_per_s", "F_peak_N", "x_peak_m", "peak_reached",
                "fold", "fold_size_m", "stack"}, ...],
     "pull_off": {"W_ad_J_m2", "reached", "curves", "spread_J_m2"} | null,
     "grid": {"sigma_max_Pa": [...], "delta_f_m": [...], "misfit": [[...]]}}

``grid.misfit[i][j]`` is the surrogate at ``delta_f_m[i]``, ``sigma_max_Pa[j]``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from afmconfocal.fit.config import FitConfig
from afmconfocal.fit.measurement import Measurements
from afmconfocal.fit.search import Evaluation, SearchLog, Space, surrogate

__all__ = ["FitResult", "make_result", "RESULT_SCHEMA", "load_result_json", "dof"]

RESULT_SCHEMA = "afmconfocal.fit-interface/1"
GRID = 121


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


@dataclass
class FitResult:
    """A finished fit (SI units; see the module docstring)."""

    best: Evaluation
    evaluations: list[Evaluation]
    config: FitConfig
    measurements: Measurements
    sigma_axis: np.ndarray
    delta_axis: np.ndarray
    grid: np.ndarray
    threshold: float
    delta_misfit: float
    intervals: dict[str, tuple[float, float]]
    identified: dict[str, str]
    statements: list[str]
    surrogate_minimum: dict
    simulated: int = 0
    reused: int = 0
    failed: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    stopped: str = ""
    scale: float = 1.0
    dof: int = 0

    @property
    def simulations(self) -> int:
        """Scenes the fit used (each interface: one per test)."""
        return sum(len(e.hashes) for e in self.evaluations)

    def contains(self, sigma_max: float, delta_f: float) -> bool:
        """True when (σ_max, δ_f) lies in the confidence region (the surrogate there)."""
        space = Space(self.config.sigma_max, self.config.delta_f)
        u = space.to_unit([[sigma_max, delta_f]])
        if np.any(u < 0) or np.any(u > 1):
            return False
        return bool(surrogate(space, self.evaluations, self.measurements, self.config)(u)[0]
                    <= self.threshold)

    def to_dict(self) -> dict:
        b = self.best
        return _clean({
            "schema": RESULT_SCHEMA,
            "best": {"sigma_max_Pa": b.sigma_max_Pa, "delta_f_m": b.delta_f_m,
                     "W_ad_J_m2": b.W_ad_J_m2, "misfit": b.misfit, "terms": b.terms,
                     "index": b.index},
            "surrogate_minimum": self.surrogate_minimum,
            "region": {"confidence": self.config.confidence, "delta_misfit": self.delta_misfit,
                       "threshold": self.threshold, "scale": self.scale, "dof": self.dof,
                       **{k: list(v) for k, v in self.intervals.items()}},
            "identified": self.identified, "statements": self.statements,
            "evaluations": [e.to_dict() for e in self.evaluations],
            "simulations": self.simulations, "simulated": self.simulated,
            "reused": self.reused, "failed": self.failed, "wall_time_s": self.wall_time_s,
            "stopped": self.stopped, "config": self.config.to_dict(),
            "tests": [{k: getattr(m, k) for k in ("name", "d_over_R", "v_m_per_s", "F_peak_N",
                                                  "x_peak_m", "peak_reached", "fold",
                                                  "fold_size_m", "stack")}
                      for m in self.measurements.lateral],
            "pull_off": (None if self.measurements.pull_off is None else
                         vars(self.measurements.pull_off)),
            "grid": {"sigma_max_Pa": self.sigma_axis.tolist(),
                     "delta_f_m": self.delta_axis.tolist(), "misfit": self.grid.tolist()},
        })

    def save(self, path: str | Path) -> Path:
        from afmconfocal.util.atomic import write_text

        return write_text(Path(path), json.dumps(self.to_dict(), indent=1) + "\n")


def load_result_json(path: str | Path) -> dict:
    """A saved result (a dict in the schema above); ValueError for another schema."""
    d = json.loads(Path(path).read_text())
    if d.get("schema") != RESULT_SCHEMA:
        raise ValueError(f"{path}: not {RESULT_SCHEMA}")
    return d


def _kind(mask_axis: np.ndarray) -> str:
    """What a region's projection on one axis says (True where the region reaches)."""
    lo, hi = bool(mask_axis[0]), bool(mask_axis[-1])
    return {(False, False): "point", (True, False): "upper bound",
            (False, True): "lower bound", (True, True): "not identified"}[(lo, hi)]


def make_result(meas: Measurements, cfg: FitConfig, log: SearchLog) -> FitResult:
    """The answer from a search's evaluations (see the module docstring)."""
    evals = log.evaluations
    ok = [e for e in evals if np.isfinite(e.misfit)]
    if not ok:
        raise ValueError("every simulation of the fit failed; see 'failed' in the log: "
                         + "; ".join(f"{h}: {m}" for h, m in list(log.failed.items())[:3]))
    best = min(ok, key=lambda e: e.misfit)
    space = Space(cfg.sigma_max, cfg.delta_f)
    u = np.linspace(0, 1, GRID)
    U, V = np.meshgrid(u, u)  # rows: δ_f, columns: σ_max
    f = surrogate(space, evals, meas, cfg)
    J = f(np.column_stack([U.ravel(), V.ravel()])).reshape(GRID, GRID)
    sig_ax = space.to_params(np.column_stack([u, np.zeros(GRID)]))[:, 0]
    del_ax = space.to_params(np.column_stack([np.zeros(GRID), u]))[:, 1]
    nu = dof(meas, cfg)
    scale = max(1.0, best.misfit / nu) if cfg.scale_region and nu > 0 else 1.0
    dm = float(chi2.ppf(cfg.confidence, 2)) * scale
    thr = best.misfit + dm
    region = J <= thr
    i, j = np.unravel_index(int(np.argmin(J)), J.shape)
    smin = {"sigma_max_Pa": float(sig_ax[j]), "delta_f_m": float(del_ax[i]),
            "W_ad_J_m2": 0.5 * float(sig_ax[j] * del_ax[i]), "misfit": float(J[i, j])}
    if not region.any():  # the surrogate overshoots everywhere: the best point alone
        region[np.argmin(np.abs(del_ax - best.delta_f_m)),
               np.argmin(np.abs(sig_ax - best.sigma_max_Pa))] = True
    S, D = np.meshgrid(sig_ax, del_ax)
    W = 0.5 * S * D
    iv = {"sigma_max_Pa": (float(S[region].min()), float(S[region].max())),
          "delta_f_m": (float(D[region].min()), float(D[region].max())),
          "W_ad_J_m2": (float(W[region].min()), float(W[region].max()))}
    ident = {"sigma_max": _kind(region.any(axis=0)), "delta_f": _kind(region.any(axis=1))}
    W_lo_edge = bool(region[0, 0])
    W_hi_edge = bool(region[-1, -1])
    ident["W_ad"] = _kind(np.array([W_lo_edge, W_hi_edge]))
    st = _statements(meas, iv, ident, cfg)
    if scale > 1:
        st.append(f"the least misfit {best.misfit:.3g} exceeds its {nu} degrees of freedom: "
                  f"the residuals are larger than their stated uncertainties (model error "
                  f"underestimated?); the region is widened {scale:.2f}×")
    return FitResult(best, list(evals), cfg, meas, sig_ax, del_ax, J, thr, dm, iv, ident, st,
                     smin, log.simulated, log.reused, dict(log.failed), log.wall_time_s,
                     log.stopped, scale, nu)


def dof(meas: Measurements, cfg: FitConfig) -> int:
    """Residuals of the misfit with a weight, less the 2 parameters."""
    w = cfg.weights
    n = 0
    for m in meas.lateral:
        n += sum(w.get(k, 1.0) > 0 for k in ("curve", "peak", "x_peak"))
        n += int(m.fold is not None and w.get("fold", 1.0) > 0)
    n += int(meas.pull_off is not None and w.get("W_ad", 1.0) > 0)
    return max(n - 2, 0)


def _span(iv: tuple[float, float]) -> float:
    return iv[1] / iv[0]


def _statements(meas: Measurements, iv: dict, ident: dict, cfg: FitConfig) -> list[str]:
    pc = f"{100 * cfg.confidence:.0f} %"
    units = {"sigma_max": ("σ_max", "sigma_max_Pa", 1e-3, "kPa"),
             "delta_f": ("δ_f", "delta_f_m", 1e6, "µm"),
             "W_ad": ("W_ad", "W_ad_J_m2", 1e3, "mJ/m²")}
    out = []
    for key, (sym, ik, scale, unit) in units.items():
        lo, hi = (scale * v for v in iv[ik])
        kind = ident[key]
        if kind == "point":
            out.append(f"{sym} identified: {lo:.3g}–{hi:.3g} {unit} ({pc} region)")
        elif kind == "upper bound":
            out.append(f"{sym} bounded from above only: {sym} ≤ {hi:.3g} {unit} ({pc}); the "
                       "data do not bound it from below within the search range")
        elif kind == "lower bound":
            out.append(f"{sym} bounded from below only: {sym} ≥ {lo:.3g} {unit} ({pc}); the "
                       "data do not bound it from above within the search range")
        else:
            out.append(f"{sym} not identified by the data within the search range")
    if (_span(iv["sigma_max_Pa"]) > 2 and _span(iv["delta_f_m"]) > 2
            and np.log(_span(iv["W_ad_J_m2"])) < np.log(min(_span(iv["sigma_max_Pa"]),
                                                            _span(iv["delta_f_m"]))) / 3):
        out.append("the region is a ridge of equal W_ad = σ_max δ_f / 2: the data fix W_ad, "
                   "not σ_max and δ_f separately")
    folds = [m.fold for m in meas.lateral if m.fold is not None]
    if folds and not any(folds):
        out.append("no fold at the peak in any confocal stack: the fold outcome bounds σ_max "
                   "from above only")
    if not folds:
        out.append("no confocal stack paired with a lateral test: no fold outcome in the fit")
    if meas.pull_off is None:
        out.append("no pull-off curve: W_ad only from the lateral tests")
    elif not meas.pull_off.reached:
        out.append("pull-off not reached: W_ad from the normal curves is a lower bound")
    return out
