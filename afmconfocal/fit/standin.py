"""A cheap analytic stand-in for fem's lateral test, for testing and demonstrating the fit.

:func:`standin_outcome` maps (σ_max, δ_f, d/R) to F_L(x), F_peak, x_peak and the fold at the
peak, with the trends of fem's runs on the 80 × 30 µm substrate (docs/notes/virtual.md):
F_peak ∝ σ_max^1.22 δ_f^0.3 (d/R)^0.52 (439 nN at 2.5 kPa, 2 µm, d/R 0.4),
x_peak = F_peak / k + δ_f with k ∝ √(d/R) (0.167 N/m at d/R 0.4), and a fold at the peak
when σ_max exceeds σ_c = 5 kPa (0.4 / (d/R))^0.5 (2 µm / δ_f)^0.2, of size
2 µm (σ_max / σ_c − 1). It is not physics, only a landscape of the right shape.

:func:`run_standin` is :func:`afmconfocal.simulate.run_scenes` for it: each scene's result
goes into the same store (``summary.json``, ``history.csv``, ``scene.json`` under the
scene's hash, written atomically under the scene's lock), a scene already there is not
evaluated again, and every evaluation appends its hash to ``STORE/.standin-log`` (so a
test can count them). ``AFMCONFOCAL_STANDIN_DELAY_S`` (tests only) makes each evaluation
sleep that long.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from afmconfocal.simulate.engine import SweepReport
from afmconfocal.simulate.store import SceneStore, scene_hash

__all__ = ["standin_outcome", "run_standin", "standin_measurements", "LOG"]

LOG = ".standin-log"


def standin_outcome(sigma_max: float, delta_f: float, d_over_R: float, *, n: int = 400
                    ) -> dict:
    """The stand-in's lateral test: ``x_m``, ``F_lateral_N`` arrays and the summary keys
    ``F_peak_N``, ``x_peak_m``, ``fold_before_peak``, ``fold_size_at_peak_m``."""
    F_peak = 439e-9 * (sigma_max / 2.5e3) ** 1.22 * (delta_f / 2e-6) ** 0.3 * (
        d_over_R / 0.4) ** 0.52
    k = 0.167 * np.sqrt(d_over_R / 0.4)
    x_peak = F_peak / k + delta_f
    sigma_c = 5e3 * (0.4 / d_over_R) ** 0.5 * (2e-6 / delta_f) ** 0.2
    fold = bool(sigma_max > sigma_c)
    x = np.linspace(0.0, 1.3 * x_peak, n)
    u = x / x_peak
    F = np.where(u <= 1, F_peak * u * (2 - u), F_peak * (1 - 2 * (u - 1) ** 2))
    return {"x_m": x, "F_lateral_N": F, "F_peak_N": float(F_peak), "x_peak_m": float(x_peak),
            "fold_before_peak": fold,
            "fold_size_at_peak_m": float(2e-6 * (sigma_max / sigma_c - 1)) if fold else 0.0}


def _evaluate(scene: dict, store: SceneStore, h: str) -> dict:
    itf = scene.get("interface") or {}
    radius = float(scene["geometry"]["radius"])
    out = standin_outcome(float(itf.get("sigma_max", 1.0)), float(itf.get("delta_f", 2e-6)),
                          float(scene["loading"]["depth"]) / radius)
    delay = float(os.environ.get("AFMCONFOCAL_STANDIN_DELAY_S", "0") or 0)
    if delay > 0:
        time.sleep(delay)
    tmp = store.tmpdir(h)
    try:
        rows = ["x_m,F_lateral_N"] + [f"{a:.9g},{b:.9g}" for a, b in
                                      zip(out.pop("x_m"), out.pop("F_lateral_N"), strict=True)]
        (tmp / "history.csv").write_text("\n".join(rows) + "\n")
        (tmp / "scene.json").write_text(json.dumps(scene, indent=1, sort_keys=True,
                                                   default=str) + "\n")
        summary = {**out, "success": True, "message": "stand-in", "scene_hash": h,
                   "meta": scene.get("meta", {}), "simulator": "standin"}
        (tmp / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
        store.commit(h, tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    with open(store.root / LOG, "a") as fh:
        fh.write(h + "\n")
    return summary


def run_standin(scenes: list[dict], store_root: str | Path, *, jobs: int = 1,
                **_ignored) -> SweepReport:
    """Evaluate the scenes not yet in the store with the stand-in (in this process)."""
    t0 = time.perf_counter()
    store = SceneStore(store_root)
    store.clean_stale()
    rep = SweepReport()
    for sc in scenes:
        h = scene_hash(sc)
        rep.hashes.append(h)
        if h in rep.summaries:
            continue
        if store.done(h):
            rep.summaries[h] = store.summary(h)
            rep.reused += 1
            continue
        with store.lock(h):
            if store.done(h):
                rep.summaries[h] = store.summary(h)
                rep.reused += 1
                continue
            rep.summaries[h] = _evaluate(sc, store, h)
            rep.simulated += 1
    rep.wall_time_s = time.perf_counter() - t0
    return rep


def standin_measurements(sigma_max: float, delta_f: float, d_over_R=(0.4, 0.25), *,
                         noise_N: float = 1e-9, seed: int = 0, stack: bool = True,
                         pull_off: bool | None = True, max_points: int = 100,
                         radius_m: float = 8.5e-6):
    """Measurements of the stand-in's tests at a truth interface (noise ``noise_N`` on each
    of ~2000 points of F_L(x) per test; ``stack`` False: no fold outcome; ``pull_off``
    None: no pull-off, False: not reached, W_ad then half the truth)."""
    from afmconfocal.fit.measurement import LateralMeasurement, Measurements, PullOff, bin_curve

    rng = np.random.default_rng(seed)
    tests = []
    for dr in d_over_R:
        o = standin_outcome(sigma_max, delta_f, dr, n=2000)
        f = o["F_lateral_N"] + noise_N * rng.standard_normal(o["x_m"].size)
        bx, bf, bs = bin_curve(o["x_m"], f, noise_N, o["x_peak_m"], max_points)
        tests.append(LateralMeasurement(
            name=f"standin_dR{dr:g}", d_over_R=float(dr), v_m_per_s=1e-6, x_m=tuple(bx),
            force_N=tuple(bf), sigma_N=tuple(bs), F_peak_N=o["F_peak_N"],
            x_peak_m=o["x_peak_m"], noise_N=noise_N,
            fold=o["fold_before_peak"] if stack else None,
            fold_size_m=(o["fold_size_at_peak_m"] if o["fold_before_peak"] else None)
            if stack else None))
    W = 0.5 * sigma_max * delta_f
    po = None if pull_off is None else (PullOff(W, True) if pull_off else PullOff(W / 2, False))
    return Measurements(tuple(tests), po, radius_m, "stand-in")
