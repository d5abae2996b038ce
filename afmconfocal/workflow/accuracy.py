"""The report's "accuracy and cost" section, and the guards on what a level can claim.

* the level table (:mod:`afmconfocal.simulate.levels`: errors against the converged
  reference, spread over mesh shifts, wall time, DOFs, Newton iterations, whether the
  level classifies folds) and a plot of error against wall time (the frontier) with the
  report's level(s) marked;
* the report's simulated values with the mesh uncertainty of their level (the spread of
  the reference ensembles over mesh shifts);
* for scenes outside the reference set, the error estimated from one scene rerun at the
  next finer level (:func:`check_at_finer_level`);
* :func:`fold_claim` and :func:`peak_reached`: a fold outcome only from a level that
  classifies folds (else :data:`~afmconfocal.simulate.levels.NOT_RESOLVED`), a peak only
  where the run passed it.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.simulate.levels import NOT_RESOLVED, Level, level_data, levels, resolves_folds

__all__ = ["LevelCheck", "AccuracyData", "level_table", "fold_claim", "falls_after_maximum",
           "peak_reached", "guard_fold_columns", "uncertainty_table", "check_at_finer_level",
           "finer_level", "section_html", "NOT_RESOLVED"]


@dataclass(frozen=True)
class LevelCheck:
    """One scene rerun at the next finer level: the estimated error of the report's level
    for scenes outside the reference set (SI units)."""

    scene: str
    level: str
    finer: str
    F_peak_N: float | None
    F_peak_finer_N: float | None
    x_peak_m: float | None
    x_peak_finer_m: float | None
    peak_reached: bool
    peak_reached_finer: bool
    fold: bool | None
    fold_finer: bool | None
    wall_time_s: float | None
    wall_time_finer_s: float | None

    def rows(self) -> pd.DataFrame:
        def rel(a, b):
            return None if a is None or b is None or b == 0 else 100 * (a / b - 1)

        return pd.DataFrame([{
            "scene": self.scene, "level": self.level, "rerun at": self.finer,
            "F_peak (nN)": _nN(self.F_peak_N), "F_peak finer (nN)": _nN(self.F_peak_finer_N),
            "F_peak difference (%)": rel(self.F_peak_N, self.F_peak_finer_N),
            "x_peak (µm)": _um(self.x_peak_m), "x_peak finer (µm)": _um(self.x_peak_finer_m),
            "x_peak difference (%)": rel(self.x_peak_m, self.x_peak_finer_m),
            "peak reached (level / finer)": f"{_yes(self.peak_reached)} / "
                                            f"{_yes(self.peak_reached_finer)}",
            "fold before peak (level / finer)": f"{_fold(self.fold)} / {_fold(self.fold_finer)}",
            "wall time (s) (level / finer)": f"{_s(self.wall_time_s)} / "
                                             f"{_s(self.wall_time_finer_s)}"}]).fillna(np.nan)


@dataclass
class AccuracyData:
    """What the section needs beyond the simulated scenes: the levels the report used,
    why (``level = "auto"``), and the finer-level rerun."""

    used: tuple[str, ...] = ()
    choice: str | None = None
    check: LevelCheck | None = None
    check_note: str = ""


def _nN(v):
    return None if v is None else 1e9 * v


def _um(v):
    return None if v is None else 1e6 * v


def _s(v):
    return "–" if v is None else f"{v:.0f}"


def _yes(b) -> str:
    return "yes" if b else "no"


def _fold(b) -> str:
    return NOT_RESOLVED if b is None else _yes(b)


def falls_after_maximum(force_N: np.ndarray, drop: float = 0.1) -> bool:
    """True when F_L(x) passed its maximum: after it the force falls at least ``drop``
    (fraction of the maximum) below it; a curve still at its maximum at the end of the
    slide has not reached its peak (:func:`peak_reached` adds fem's own stop rule)."""
    f = np.asarray(force_N, float)
    if f.size < 3 or not np.isfinite(f).any():
        return False
    i = int(np.nanargmax(f))
    after = f[i + 1:]
    return bool(after.size and np.nanmin(after) < (1 - drop) * f[i])


def peak_reached(summary: Mapping, x_m: np.ndarray | Sequence[float] | None = None,
                 force_N: np.ndarray | Sequence[float] | None = None) -> bool:
    """Whether a run passed its F_L maximum (else its F_peak is a lower bound, not a peak):
    fem stopped it because F_L fell 25 % below the peak (``loading.stop = "peak"``), its
    F_L(x) (``force_N`` over ``x_m``) falls clearly after the maximum
    (:func:`falls_after_maximum`), or the maximum lies before
    95 % of the slide travelled."""
    xp = summary.get("x_peak_m")
    if xp is None:
        return False
    if "below its peak" in str(summary.get("message", "")):
        return True
    if force_N is not None and falls_after_maximum(force_N):
        return True
    x = np.asarray(x_m if x_m is not None else [], dtype=float)
    end = float(np.max(x)) if x.size else summary.get("x_end_m")
    return end is not None and float(xp) < 0.95 * float(end)


def fold_claim(meta: Mapping, value):
    """``value`` (a fold outcome or size) where the scene's level classifies folds, else
    :data:`NOT_RESOLVED`."""
    return value if resolves_folds(meta) else NOT_RESOLVED


_FOLD_COLUMNS = ("fold_detected", "fold_before_peak", "fold_nucleation_x_m",
                 "fold_size_at_peak_m", "fold_size_max_m")


def guard_fold_columns(df: pd.DataFrame | None, *, for_plot: bool = False
                       ) -> pd.DataFrame | None:
    """A copy of a table with a ``surface_element_m`` column (the mesh convergence table)
    whose fold columns read :data:`NOT_RESOLVED` (``for_plot``: NaN) on rows whose mesh
    cannot classify folds."""
    if df is None or "surface_element_m" not in df:
        return df
    out = df.copy()
    bad = ~out.surface_element_m.map(lambda h: resolves_folds({"surface_element_m": h}))
    for col in _FOLD_COLUMNS:
        if col in out:
            if for_plot:  # no fold: size 0 where the mesh can see folds, NaN where not
                out[col] = out[col].astype(float)
                if col.startswith("fold_size"):
                    out[col] = out[col].fillna(0.0)
                out.loc[bad, col] = np.nan
            else:
                out[col] = out[col].astype(object)
                out.loc[bad, col] = NOT_RESOLVED
    return out


def level_table(table: Mapping[str, Level] | None = None) -> pd.DataFrame:
    """The levels with their measured errors and costs (display units)."""
    rows = []
    for name, lv in (table or levels()).items():
        e, sp, c = lv.errors, lv.spread, lv.cost

        def pct(d, k):
            return None if d.get(k) is None else 100 * d[k]

        rows.append({
            "level": name, "surface element (µm)": lv.surface_element_m * 1e6,
            "runs per scene": lv.runs,
            "classifies folds": _yes(lv.classifies_folds),
            "F_peak error (%)": pct(e, "F_peak"), "x_peak error (%)": pct(e, "x_peak"),
            "fold size error (µm)": _um(e.get("fold_size_m")),
            "F_peak spread over shifts (± %)": pct(sp, "F_peak"),
            "wall time (s)": c.get("wall_time_s"), "DOFs": c.get("dofs"),
            "Newton iterations": c.get("newton_iterations"), "evidence": lv.evidence,
            # how the claims held on the check scenes outside the reference set
            "check scenes passed": (f"{lv.checked['passed']:g} of {lv.checked['scenes']:g}"
                                    if lv.checked.get("scenes") else None),
            "F_peak error on check scenes, largest (%)": pct(lv.checked, "F_peak_max"),
            "guarantee": lv.guarantee})
    return pd.DataFrame(rows)


def fig_frontier(path: Path, used: Sequence[str] = (),
                 table: Mapping[str, Level] | None = None) -> Path | None:
    """F_peak error against wall time of every measured level; ``used`` marked."""
    from afmconfocal.util.figures import _pyplot, save_figure

    pts = [(n, lv.cost.get("wall_time_s"), lv.errors.get("F_peak"), lv.classifies_folds)
           for n, lv in (table or levels()).items()]
    pts = [p for p in pts if p[1] is not None and p[2] is not None]
    if not pts:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    order = sorted(pts, key=lambda p: p[1])
    ax.plot([p[1] for p in order], [100 * p[2] for p in order], "-", color="0.6", lw=0.8)
    for n, t, err, folds in pts:
        mine = n in used
        ax.plot(t, 100 * err, "*" if mine else ("o" if folds else "s"), ms=14 if mine else 7,
                color="C3" if mine else "C0", mfc="C3" if mine else ("C0" if folds else "none"))
        ax.annotate(n + (" (this report)" if mine else ""), (t, 100 * err), fontsize=7,
                    xytext=(5, 4), textcoords="offset points")
    ax.set_xscale("log")
    from matplotlib.ticker import FuncFormatter, NullFormatter

    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    times = [p[1] for p in pts]
    ax.set_xlim(min(times) / 1.4, max(times) * 2.6)  # room for the last point's name
    ax.set_ylim(bottom=0)
    ax.set_xlabel("wall time per reference scene (s, shared machine)")
    ax.set_ylabel("worst F_peak error (%)")
    ax.set_title("filled: classifies folds; open: does not", fontsize=7)
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.15, top=0.9)
    return save_figure(fig, path)


def uncertainty_table(simulated: Sequence) -> pd.DataFrame | None:
    """The report's simulated values with their level's spread over mesh shifts."""
    if not simulated:
        return None
    lv = levels()
    rows = []
    for s in simulated:
        sm, meta = s.summary, s.meta
        L = lv.get(meta.get("level"))
        spread = None if L is None else L.spread.get("F_peak")
        xspread = None if L is None else L.spread.get("x_peak")
        if sm.get("ensemble"):  # an ensemble scene: the spread of its own runs
            spread = sm["ensemble"].get("F_peak_spread")
            xspread = sm["ensemble"].get("x_peak_spread")
        reached = peak_reached(sm, s.x_m)
        fp, xp = sm.get("F_peak_N"), sm.get("x_peak_m")
        rows.append({
            "scene": s.label, "level": meta.get("level"),
            "peak reached": _yes(reached),
            "F_peak (nN)": _nN(fp) if reached else None,
            "F_L max, no peak (nN, lower bound)": None if reached else _nN(fp),
            "± mesh (nN)": None if spread is None or fp is None else 1e9 * spread * fp,
            "x_peak (µm)": _um(xp) if reached else None,
            "± mesh (µm)": None if xspread is None or xp is None or not reached
            else 1e6 * xspread * xp,
            "fold before peak": _fold(bool(sm.get("fold_before_peak"))
                                      if resolves_folds(meta) else None)})
    return pd.DataFrame(rows).fillna(np.nan)


def finer_level(name: str) -> str | None:
    """The next level with a finer mesh than ``name`` (None: it is the finest)."""
    lv = levels()
    h = lv[name].surface_element_m
    finer = [(v.surface_element_m, n) for n, v in lv.items() if v.surface_element_m < h]
    return max(finer)[1] if finer else None


def check_at_finer_level(scene: dict, summary: Mapping, store_root: str | Path, *,
                         jobs: int = 1) -> tuple[LevelCheck | None, str]:
    """Rerun ``scene`` at the next finer level (in the store: reused next time).

    Returns
    -------
    (LevelCheck or None, str)
        The comparison, and a sentence saying what was done (or why not).
    """
    from afmconfocal.simulate import run_scenes, with_level
    from afmconfocal.simulate.store import SceneStore, scene_hash

    name = scene.get("meta", {}).get("level")
    if name not in levels():
        return None, "no finer-level estimate: the scene has no named level"
    finer = finer_level(name)
    label = scene.get("meta", {}).get("name", "")
    if finer is None:
        return None, f"no finer-level estimate: {name} is the finest level"
    fine = with_level(scene, finer)
    rep = run_scenes([fine], store_root, jobs=jobs)
    h = scene_hash(fine)
    if h not in rep.summaries:
        return None, (f"the rerun of {label} at {finer} failed: "
                      f"{'; '.join(rep.failed.values())}")
    fs = rep.summaries[h]
    store = SceneStore(store_root)
    x_fine = _slide_x(store.path(h))
    x_here = _slide_x(store.path(scene_hash(scene)))

    def fold(meta, sm):
        return bool(sm.get("fold_before_peak")) if resolves_folds(meta) else None

    chk = LevelCheck(
        scene=label, level=name, finer=finer, F_peak_N=summary.get("F_peak_N"),
        F_peak_finer_N=fs.get("F_peak_N"), x_peak_m=summary.get("x_peak_m"),
        x_peak_finer_m=fs.get("x_peak_m"),
        peak_reached=peak_reached(summary, x_here), peak_reached_finer=peak_reached(fs, x_fine),
        fold=fold(scene["meta"], summary), fold_finer=fold(fine["meta"], fs),
        wall_time_s=summary.get("wall_time_s"), wall_time_finer_s=fs.get("wall_time_s"))
    return chk, (f"error estimated from one scene ({label}) rerun at the next finer level "
                 f"({finer}): this report's scenes are outside the reference set")


def _slide_x(run_dir: Path) -> np.ndarray:
    try:
        hist = pd.read_csv(run_dir / "history.csv", usecols=["x_m"])
    except (OSError, ValueError):
        return np.array([])
    return hist.x_m.to_numpy(float)


def section_html(simulated: Sequence, acc: AccuracyData | None, out: Path, *, img, table
                 ) -> str:
    """The "Accuracy and cost" section of a report (figures written into ``out``; ``img``
    and ``table`` are the report's HTML helpers for a figure and a titled table)."""
    _img, _table = img, table
    acc = acc or AccuracyData()
    used = tuple(dict.fromkeys([*acc.used, *(s.meta.get("level") for s in simulated
                                             if s.meta.get("level"))]))
    lv = levels()
    d = level_data()
    parts = ["<h2>Accuracy and cost</h2>"]
    if used:
        def says(u: str) -> str:
            if u not in lv:
                return u
            if lv[u].classifies_folds:
                return f"{u} (classifies folds)"
            return f"{u} (does not classify folds: its fold outcomes read “{NOT_RESOLVED}”)"

        parts.append("<p>" + html.escape("This report's level(s): " + ", ".join(
            map(says, used))) + "</p>")
    if acc.choice:
        parts.append(f"<p>{html.escape('level = “auto”: ' + acc.choice)}</p>")
    prov = d.get("measured", {})
    if prov:
        parts.append("<p>" + html.escape(
            f"Errors against the reference set ({prov.get('reference', '')}), measured "
            f"{prov.get('date', '')} on {prov.get('machine', '')}; command: "
            f"{prov.get('command', '')}. {prov.get('note', '')}") + "</p>")
    parts.append(_table(level_table(), "Accuracy levels: error against the converged "
                                       "reference, and cost"))
    parts.append(_img(fig_frontier(out / "accuracy_frontier.png", used),
                      "Worst F_peak error against wall time per level (the frontier); "
                      "star: this report's level"))
    parts.append(_table(uncertainty_table(simulated),
                        "Simulated values with the mesh uncertainty of their level "
                        "(spread over mesh shifts of the reference ensembles)"))
    if acc.check is not None:
        parts.append(_table(acc.check.rows(), "Estimated error of this report's level "
                                              "(one scene rerun at the next finer level)"))
    if acc.check_note:
        parts.append(f"<p>{html.escape(acc.check_note)}</p>")
    return "\n".join(p for p in parts if p)
