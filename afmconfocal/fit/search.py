"""Surrogate-assisted search of (log σ_max, log δ_f): a space-filling start, then a
sequential design on a radial-basis-function surrogate of the misfit.

* Start: :attr:`FitConfig.n_initial` interfaces of a scrambled Halton sequence
  (:class:`scipy.stats.qmc.Halton`, seeded) in the unit square of the log ranges.
* Each step: a thin-plate-spline :class:`scipy.interpolate.RBFInterpolator` (degree-1
  polynomial tail) over the interfaces evaluated so far of the *simulated observables*
  (F_L at the measured points, log F_peak, log x_peak, the fold outcome and size:
  :func:`afmconfocal.fit.objective.features`), from whose prediction the surrogate misfit
  follows by the objective itself (:func:`~afmconfocal.fit.objective.misfit_features`;
  the observables are smooth in the log parameters where the misfit, a sum of squares,
  is steep); candidates are Gaussian
  perturbations of the best interface (radius cycling 0.2, 0.1, 0.05, 0.02 of the range)
  and a Sobol sample of the square; :attr:`FitConfig.batch` of them are picked by the
  stochastic-RBF rule of Regis & Shoemaker (2007): the minimum of
  w · (scaled surrogate value) + (1 − w) · (scaled closeness to the evaluated points),
  w cycling 0.3, 0.5, 0.8, 0.95, the points of one step kept apart.
* Each interface is rounded to 4 significant digits before its scenes are made, and an
  interface already evaluated is never proposed again; its scenes are looked up in the
  store before anything is simulated.

The proposals are a function of the seed and of the evaluations so far (the random
generator of a step is seeded by the seed and the step's evaluation count), so a fit that
was killed and started again replays its earlier steps from the store, simulating
nothing, and continues as the uninterrupted fit would have.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.stats import qmc

from afmconfocal.fit.config import FitConfig
from afmconfocal.fit.measurement import Measurements
from afmconfocal.fit.objective import misfit, misfit_features
from afmconfocal.fit.simulator import outcome, rounded, run, scenes_for
from afmconfocal.simulate.store import SceneStore, scene_hash

__all__ = ["Evaluation", "SearchLog", "search", "Space", "surrogate"]

_RADII = (0.2, 0.1, 0.05, 0.02)
_WEIGHTS = (0.3, 0.5, 0.8, 0.95)


@dataclass(frozen=True)
class Space:
    """The search square: unit coordinates ↔ (σ_max Pa, δ_f m) through log10."""

    sigma_max: tuple[float, float]
    delta_f: tuple[float, float]

    @property
    def lo(self) -> np.ndarray:
        return np.log10([self.sigma_max[0], self.delta_f[0]])

    @property
    def hi(self) -> np.ndarray:
        return np.log10([self.sigma_max[1], self.delta_f[1]])

    def to_params(self, u: np.ndarray) -> np.ndarray:
        """(…, 2) unit coordinates → (σ_max, δ_f)."""
        return 10 ** (self.lo + np.asarray(u) * (self.hi - self.lo))

    def to_unit(self, p: np.ndarray) -> np.ndarray:
        return (np.log10(np.asarray(p, float)) - self.lo) / (self.hi - self.lo)


@dataclass(frozen=True)
class Evaluation:
    """One interface evaluated: its misfit and terms, its scenes' hashes (SI units)."""

    index: int
    sigma_max_Pa: float
    delta_f_m: float
    misfit: float
    terms: dict
    hashes: tuple[str, ...]
    phase: str
    new_scenes: int
    features: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False,
                                 compare=False)

    @property
    def W_ad_J_m2(self) -> float:
        return 0.5 * self.sigma_max_Pa * self.delta_f_m

    def to_dict(self) -> dict:
        return {"index": self.index, "sigma_max_Pa": self.sigma_max_Pa,
                "delta_f_m": self.delta_f_m, "W_ad_J_m2": self.W_ad_J_m2,
                "misfit": None if not np.isfinite(self.misfit) else self.misfit,
                "terms": {k: (None if not np.isfinite(v) else v) for k, v in
                          self.terms.items()},
                "scene_hashes": list(self.hashes), "phase": self.phase,
                "new_scenes": self.new_scenes}


@dataclass
class SearchLog:
    """What :func:`search` did."""

    evaluations: list[Evaluation] = field(default_factory=list)
    simulated: int = 0
    reused: int = 0
    failed: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    stopped: str = ""


def _filled(y: np.ndarray) -> np.ndarray:
    """Misfits with a failed simulation (NaN) set to the worst one."""
    ok = np.isfinite(y)
    return np.where(ok, y, np.max(y[ok]) if ok.any() else 1.0)


def surrogate(space: Space, evals: list[Evaluation], meas: Measurements, cfg: FitConfig
              ) -> Callable[[np.ndarray], np.ndarray]:
    """The misfit surrogate: unit coordinates (n, 2) → misfit (n,) (see the module
    docstring; interfaces whose simulation failed are left out of it)."""
    ok = [e for e in evals if np.isfinite(e.misfit) and np.isfinite(e.features).all()]
    if not ok:
        raise ValueError("no successful simulation to build a surrogate on")
    X = space.to_unit([[e.sigma_max_Pa, e.delta_f_m] for e in ok])
    Y = np.array([e.features for e in ok])
    degree = 1 if len(ok) >= 3 else 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rbf = RBFInterpolator(X, Y, kernel="thin_plate_spline", degree=degree,
                              smoothing=1e-9)

    def f(u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(np.asarray(u, float))
        out = np.empty(len(u))
        for a in range(0, len(u), 4096):  # bounded memory on a fine grid
            p = space.to_params(u[a:a + 4096])
            out[a:a + 4096] = misfit_features(meas, rbf(u[a:a + 4096]), p[:, 0], p[:, 1],
                                              cfg)[0]
        return out

    return f


def _propose(space: Space, evals: list[Evaluation], q: int, meas: Measurements,
             cfg: FitConfig) -> np.ndarray:
    """``q`` unit-square points for the next step (see the module docstring)."""
    rng = np.random.default_rng([cfg.seed, len(evals)])
    step = len(evals)
    f = surrogate(space, evals, meas, cfg)
    X = space.to_unit([[e.sigma_max_Pa, e.delta_f_m] for e in evals])
    y = _filled(np.array([e.misfit for e in evals]))
    best = X[int(np.argmin(y))]
    radius = _RADII[step % len(_RADII)]
    local = np.clip(best + radius * rng.standard_normal((600, 2)), 0.0, 1.0)
    glob = qmc.Sobol(2, scramble=True, seed=rng).random(256)
    cand = np.vstack([local, glob])
    s = np.log1p(np.maximum(f(cand), 0.0))  # the misfit spans decades
    s = (s - s.min()) / max(s.max() - s.min(), 1e-300)
    picked: list[np.ndarray] = []
    for j in range(q):
        w = _WEIGHTS[(step + j) % len(_WEIGHTS)]
        ref = np.vstack([X, *picked]) if picked else X
        d = np.min(np.linalg.norm(cand[:, None, :] - ref[None, :, :], axis=2), axis=1)
        dsc = (d.max() - d) / max(d.max() - d.min(), 1e-300)
        score = w * s + (1 - w) * dsc
        score[d < 2e-3] = np.inf
        k = int(np.argmin(score))
        if not np.isfinite(score[k]):
            break
        picked.append(cand[k])
    return np.array(picked)


def _key(sigma: float, delta: float) -> tuple[float, float]:
    return rounded(sigma), rounded(delta)


def search(meas: Measurements, store_root: str | Path, cfg: FitConfig, *,
           on_step: Callable[[SearchLog], None] | None = None) -> SearchLog:
    """Evaluate interfaces until the budget (scenes) is spent; see the module docstring.

    ``on_step(log)`` is called after each step (the initial design is one step).
    """
    t0 = time.perf_counter()
    store = SceneStore(store_root)
    space = Space(cfg.sigma_max, cfg.delta_f)
    n_tests = len(meas.lateral)
    n_total = max(1, cfg.budget // n_tests)
    log = SearchLog()
    seen: set[tuple[float, float]] = set()

    def evaluate(units: np.ndarray, phase: str) -> int:
        todo = []
        for u in units:
            sigma, delta = (rounded(float(v)) for v in space.to_params(u))
            if _key(sigma, delta) in seen or len(log.evaluations) + len(todo) >= n_total:
                continue
            seen.add(_key(sigma, delta))
            todo.append((sigma, delta, scenes_for(meas, sigma, delta, cfg)))
        if not todo:
            return 0
        allsc = [sc for _, _, scs in todo for sc in scs]
        before = {scene_hash(sc): store.done(scene_hash(sc)) for sc in allsc}
        rep = run(allsc, store.root, cfg)
        log.simulated += rep.simulated
        log.reused += rep.reused
        log.failed.update(rep.failed)
        for sigma, delta, scs in todo:
            outs = [outcome(store, sc) for sc in scs]
            J, terms, feats = misfit(meas, outs, sigma, delta, cfg)
            hs = tuple(scene_hash(sc) for sc in scs)
            log.evaluations.append(Evaluation(len(log.evaluations), sigma, delta, J, terms,
                                              hs, phase, sum(not before[h] for h in hs),
                                              feats))
        if on_step is not None:
            on_step(log)
        return len(todo)

    n0 = min(cfg.n_initial, n_total)
    halton = qmc.Halton(2, scramble=True, seed=cfg.seed)
    evaluate(halton.random(n0), "initial")
    stalls = 0
    while len(log.evaluations) < n_total:
        q = min(cfg.batch, n_total - len(log.evaluations))
        if not any(np.isfinite(e.misfit) for e in log.evaluations):  # nothing to model yet
            got = evaluate(halton.random(q), "initial")
        else:
            got = evaluate(_propose(space, log.evaluations, q, meas, cfg), "sequential")
        stalls = 0 if got else stalls + 1
        if stalls >= 3:
            log.stopped = "no new interface to propose"
            break
    else:
        log.stopped = "budget"
    log.wall_time_s = time.perf_counter() - t0
    return log
