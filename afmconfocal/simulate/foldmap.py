"""The fold / no-fold boundary in the (σ_max, W_ad) plane, traced by bisection.

For each adhesion energy W_ad the interfacial strength σ_max is bisected
between a value that does not fold and one that does (δ_f = 2·W_ad/σ_max), so
``n`` steps locate the boundary to ``(hi − lo)/2ⁿ`` with ``n + 2`` simulations
per W_ad instead of a full grid. Every W_ad advances one step at a time, so the
scenes of a step run in parallel; all results go to the scene store, so a
rerun (or a refinement with more steps) reuses them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.simulate.engine import run_scenes
from afmconfocal.simulate.scenes import PAPER, SLIDE_DISTANCE, Effects, make_scene, merge_scene
from afmconfocal.simulate.store import scene_hash

__all__ = ["fold_map"]


def _scene(W: float, sigma: float, base: dict) -> dict:
    eff = Effects(prony=base.get("prony"), sigma_max=float(sigma), delta_f=2 * W / sigma,
                  stiffness=float(base.get("stiffness", PAPER["stiffness"])))
    name = f"W{W * 1e3:g}mJ_s{sigma / 1e3:g}kPa"
    sc = make_scene(d_over_R=float(base.get("d_over_R", PAPER["d_over_R"])),
                    v=float(base.get("v", PAPER["slide_speed"])),
                    effects=eff, level=base.get("level", "fast"),
                    slide_distance=float(base.get("slide_distance", SLIDE_DISTANCE)), name=name)
    return merge_scene(sc, base.get("scene") or {}, source=f"fold map scene {name}")


def fold_map(W_values: Sequence[float], store_root: str | Path, *, sigma_lo: float = 1e3,
             sigma_hi: float = 12e3, steps: int = 4, base: dict | None = None,
             jobs: int = 1, scheduler: str | None = None,
             folded: Callable[[dict], bool] | None = None) -> pd.DataFrame:
    """Bisect σ_max for each W_ad; returns every evaluated point and the boundary.

    Parameters
    ----------
    W_values : sequence of float
        Adhesion energies, J/m².
    sigma_lo, sigma_hi : float
        Bracket of σ_max, Pa: ``sigma_lo`` is expected not to fold, ``sigma_hi`` to fold.
    steps : int
        Bisection steps after the two bracket runs.
    base : dict, optional
        ``d_over_R``, ``v`` (m/s), ``level``, ``slide_distance`` (m), ``prony`` (path),
        ``scene`` (fem tables merged into every scene, e.g. ``solver``, ``damping``).
    folded : callable, optional
        ``folded(summary) -> bool``; default ``summary["fold_detected"]``.

    Returns
    -------
    DataFrame
        Columns ``W_ad_J_m2``, ``sigma_max_Pa``, ``delta_f_m``, ``fold_detected``,
        ``F_peak_N``, ``scene_hash``, ``step``, and ``boundary_sigma_Pa`` (the midpoint of
        the final bracket; NaN where the bracket does not straddle the boundary).
    """
    base = base or {}
    folded = folded or (lambda s: bool(s.get("fold_detected", False)))
    W = [float(w) for w in W_values]
    lo = dict.fromkeys(W, float(sigma_lo))
    hi = dict.fromkeys(W, float(sigma_hi))
    rows: list[dict] = []

    def evaluate(pairs: list[tuple[float, float]], step: int) -> dict[tuple, bool]:
        scenes = [_scene(w, s, base) for w, s in pairs]
        rep = run_scenes(scenes, store_root, jobs=jobs, scheduler=scheduler)
        out = {}
        for (w, s), sc in zip(pairs, scenes, strict=True):
            h = scene_hash(sc)
            summ = rep.summaries.get(h)
            f = None if summ is None else folded(summ)
            out[(w, s)] = f
            rows.append({"W_ad_J_m2": w, "sigma_max_Pa": s, "delta_f_m": 2 * w / s,
                         "fold_detected": f, "F_peak_N": None if summ is None
                         else summ.get("F_peak_N"), "scene_hash": h, "step": step})
        return out

    ends = evaluate([(w, lo[w]) for w in W] + [(w, hi[w]) for w in W], 0)
    valid = {w: ends[(w, lo[w])] is False and ends[(w, hi[w])] is True for w in W}
    for step in range(1, steps + 1):
        active = [w for w in W if valid[w]]
        if not active:
            break
        mids = [(w, 0.5 * (lo[w] + hi[w])) for w in active]
        res = evaluate(mids, step)
        for w, s in mids:
            if res[(w, s)] is None:
                valid[w] = False
            elif res[(w, s)]:
                hi[w] = s
            else:
                lo[w] = s
    df = pd.DataFrame(rows)
    df["boundary_sigma_Pa"] = df["W_ad_J_m2"].map(
        {w: (0.5 * (lo[w] + hi[w]) if valid[w] else np.nan) for w in W})
    return df
