"""The scenes of an interface for each measured test, run into the store, and read back.

An interface (σ_max, δ_f) and a lateral test give one scene
(:func:`afmconfocal.simulate.scene_from_lateral` at the fit's level, the fit's ``scene``
tables merged in); the store keeps each result under the scene's hash, so a scene is never
simulated twice, by this fit, a resumed one, or another run on the same store.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.fit.config import FitConfig
from afmconfocal.fit.measurement import Measurements
from afmconfocal.fit.objective import SimOutcome
from afmconfocal.simulate.scenes import Effects, merge_scene, scene_from_lateral
from afmconfocal.simulate.store import SceneStore, scene_hash

__all__ = ["scenes_for", "run", "outcome", "rounded"]


def rounded(x: float, digits: int = 4) -> float:
    """``x`` to ``digits`` significant digits (an interface's scenes hash the same however
    the search arrived at it)."""
    return float(f"{x:.{digits - 1}e}")


def scenes_for(meas: Measurements, sigma_max: float, delta_f: float, cfg: FitConfig
               ) -> list[dict]:
    """One validated scene per lateral test of ``meas`` for the interface."""
    eff = Effects(sigma_max=sigma_max, delta_f=delta_f)
    out = []
    for m in meas.lateral:
        row = {"d_over_R": round(m.d_over_R, 4), "v_m_per_s": rounded(m.v_m_per_s),
               "x_peak_m": rounded(m.x_peak_m, 2), "file": m.name}
        sc = scene_from_lateral(row, effects=eff, level=cfg.level, radius=meas.radius_m)
        sc = merge_scene(sc, cfg.scene, source="[fit_interface] scene")
        sc["meta"]["fit_test"] = m.name
        out.append(sc)
    return out


def run(scenes: list[dict], store_root: Path, cfg: FitConfig):
    """Simulate what the store lacks (fem or the stand-in); a SweepReport."""
    if cfg.simulator == "standin":
        from afmconfocal.fit.standin import run_standin

        return run_standin(scenes, store_root, jobs=cfg.jobs)
    from afmconfocal.simulate import run_scenes

    return run_scenes(scenes, store_root, jobs=cfg.jobs)


def outcome(store: SceneStore, scene: dict) -> SimOutcome:
    """The stored result of ``scene`` for the comparison (``ok`` False: failed or absent)."""
    h = scene_hash(scene)
    nan = float("nan")
    failed = SimOutcome(np.zeros(0), np.zeros(0), nan, nan, False, nan, ok=False)
    if not store.done(h):
        return failed
    s = store.summary(h)
    if s.get("success") is False or s.get("F_peak_N") is None:
        return failed
    try:
        hist = pd.read_csv(store.path(h) / "history.csv", usecols=["x_m", "F_lateral_N"])
    except (OSError, ValueError):
        return failed
    slide = hist.x_m.to_numpy(float) > 0
    size = s.get("fold_size_at_peak_m")
    return SimOutcome(hist.x_m.to_numpy(float)[slide], hist.F_lateral_N.to_numpy(float)[slide],
                      float(s["F_peak_N"]), float(s["x_peak_m"]),
                      bool(s.get("fold_before_peak", False)),
                      float(size) if size is not None else nan)
