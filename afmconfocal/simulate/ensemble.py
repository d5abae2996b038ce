"""Ensemble scenes: one scene run at several mesh shifts and stated by the median.

Where a scene folds before its peak, which path its fold takes through the nodes moves F_peak
by several per cent from one mesh position to the next, at every element size
(``docs/notes/levels.md``). An ensemble level (``levels.json``: ``precise_ensemble``) runs
the scene once per mesh shift and states the median, which moves less.

A scene is an ensemble where ``meta.ensemble_shifts`` lists the shifts (fractions of an
element; :func:`afmconfocal.simulate.scenes.make_scene` sets it from the level).
:func:`members` gives its runs, each the scene with ``mesh.shift`` = shift × surface element
(ordinary scenes, stored under their own hashes); :func:`combine` writes the ensemble's own
store entry from theirs (:func:`afmconfocal.simulate.engine.run_scenes` does both).
"""

from __future__ import annotations

import copy
import shutil
import statistics
from collections.abc import Sequence
from pathlib import Path

from afmconfocal.simulate.store import SceneStore, scene_hash, write_entry

__all__ = ["members", "combine", "is_ensemble", "MEDIAN_KEYS", "SUM_KEYS"]

#: Summary values stated as the median over the runs
MEDIAN_KEYS = ("F_peak_N", "x_peak_m")
#: Summary values summed over the runs (what the ensemble cost)
SUM_KEYS = ("wall_time_s", "increments", "newton_iterations", "cutbacks")


def is_ensemble(scene: dict) -> bool:
    """Whether ``scene`` is an ensemble (``meta.ensemble_shifts`` given)."""
    return bool(scene.get("meta", {}).get("ensemble_shifts"))


def members(scene: dict) -> list[dict]:
    """The runs of an ensemble scene: one copy per shift, its ``mesh.shift`` moved by
    shift × surface element (m; not for shift 0), with ``meta.ensemble_member`` (the
    shift, elements) in place of ``meta.ensemble_shifts``."""
    shifts = scene["meta"]["ensemble_shifts"]
    h = float(scene["mesh"]["surface_element"])
    out = []
    for s in shifts:
        m = copy.deepcopy(scene)
        if s:  # shift 0 is the plain scene (its hash too: a run already stored is reused)
            m["mesh"]["shift"] = float(m["mesh"].get("shift", 0.0)) + float(s) * h
        m["meta"].pop("ensemble_shifts")
        m["meta"]["ensemble_member"] = float(s)
        out.append(m)
    return out


def _representative(summaries: Sequence[dict]) -> int:
    """The run whose F_peak is nearest the median (the first of a tie)."""
    F = [s.get("F_peak_N") for s in summaries]
    if any(f is None for f in F):
        return 0
    med = statistics.median(F)
    return min(range(len(F)), key=lambda i: (abs(F[i] - med), i))


def _spread(values: Sequence[float | None]) -> float | None:
    """Half the range over the median (None where a value is missing or the median 0)."""
    if any(v is None for v in values) or not statistics.median(values):
        return None
    return (max(values) - min(values)) / 2 / statistics.median(values)


def combine(store: SceneStore, scene: dict, member_hashes: Sequence[str]) -> dict:
    """Write the ensemble ``scene``'s store entry from its finished runs; its summary.

    The summary is the representative run's (nearest the median F_peak), with
    :data:`MEDIAN_KEYS` the medians over the runs, :data:`SUM_KEYS` their sums,
    ``fold_before_peak`` true only where every run folds before its peak (mixed: the
    representative's, with ``ensemble.fold_unanimous`` false), ``success`` only where
    every run succeeded, and ``ensemble``: the shifts, each run's hash, F_peak, x_peak and
    fold outcome, the spreads of F_peak and x_peak (half the range over the median) and which run's
    history and result the entry holds. Written atomically, under the store's lock.
    """
    h = scene_hash(scene)
    runs = [dict(store.summary(m)) for m in member_hashes]
    i = _representative(runs)
    out = dict(runs[i])
    for key in MEDIAN_KEYS:
        vals = [r.get(key) for r in runs]
        out[key] = None if any(v is None for v in vals) else statistics.median(vals)
    for key in SUM_KEYS:
        vals = [r.get(key) for r in runs]
        if all(isinstance(v, (int, float)) for v in vals):
            out[key] = sum(vals)
    folds = [bool(r.get("fold_before_peak")) for r in runs]
    if len(set(folds)) == 1:
        out["fold_before_peak"] = folds[0]
    F, X = [r.get("F_peak_N") for r in runs], [r.get("x_peak_m") for r in runs]
    out["success"] = all(r.get("success", True) for r in runs)
    if not out["success"]:
        out["message"] = "; ".join(f"run at shift {s:g}: {r.get('message', '')}"
                                   for s, r in zip(scene["meta"]["ensemble_shifts"], runs,
                                                   strict=True)
                                   if r.get("success") is False)
    out["ensemble"] = {
        "shifts": list(scene["meta"]["ensemble_shifts"]), "runs": list(member_hashes),
        "F_peak_N": F, "x_peak_m": X,
        "fold_before_peak": folds, "fold_unanimous": len(set(folds)) == 1,
        "F_peak_spread": _spread(F), "x_peak_spread": _spread(X),
        "history_of": member_hashes[i]}
    src = store.path(member_hashes[i])

    def write(tmp: Path) -> dict:
        for name in ("history.csv", "result.h5"):
            if (src / name).is_file():
                shutil.copy2(src / name, tmp / name)
        return write_entry(tmp, scene, out, h)

    return store.fill(h, write)[0]
