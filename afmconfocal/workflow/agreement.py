"""Measured against simulated, in numbers: one row per lateral test with a scene.

For every analysed lateral test that a scene was simulated for (``SimulatedCurve.measured``
names the test's file), :func:`agreement_table` gives

* F_peak measured and simulated and the error of the simulation, %;
* x_peak measured and simulated and their difference, µm;
* the RMS difference of F_L(x) up to the measured peak (the simulated curve interpolated
  at the measured positions), nN and % of the measured F_peak;
* the fold outcome, measured by the confocal stack matched to the test (:func:`stack_for`)
  against the simulated one (fem's ``fold_before_peak``), and the fold size at the peak,
  measured against simulated (fem's ``fold_size_at_peak_m``), µm;
* whether the scene reached its static-friction peak
  (:func:`afmconfocal.workflow.accuracy.peak_reached`). A scene that did not is marked
  ``peak not reached``: its F_peak and x_peak are left empty (the largest force of a slide
  that ends before the peak is a lower bound, not a peak).

**The measured fold outcome.** The stack matched to a test is the one whose name, less an
instrument word (``_confocal`` / ``_lateral``, see :func:`match_key`), equals the test's
name less its own, in the same folder (the virtual lab's ``NAME_lateral.jpk-force`` and
``NAME_confocal.tif``). Its frames are placed on the slide by assuming the microscope was
triggered at the start of the slide (frame 0 at the end of the dwell; the virtual lab's
convention): travel of frame i = (t_i − t_0) · v, v the stage speed of the lateral test.
A fold was measured before the peak when at least :data:`MIN_FOLD_FRAMES` frame at or before
the measured x_peak has ``fold_detected``; its measured size is that of the last such frame.

**Agreement.** A row agrees when |F_peak error| ≤ ``F_peak_rel``, |Δx_peak| ≤ ``x_peak_m``
(:class:`Tolerance`) and the fold outcomes are equal (where a stack was matched). The
default tolerance is the virtual lab's recovery target of the analysis (F_peak 3 %, x_peak
0.3 µm): the sample's files were recorded from fem runs of the very scenes the pipeline
simulates, so the simulation's mesh error is not in this comparison, only the
measurement's (d/R, v and G measured, noise, drift, the lateral calibration).

Display units in the table: nN, µm, % (the unit in each header); file names relative to
the data folder.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.workflow.accuracy import peak_reached

__all__ = ["Tolerance", "TOLERANCE", "MIN_FOLD_FRAMES", "agreement_table", "match_key",
           "measured_fold", "stack_for"]

#: Frames with a detected fold needed (at or before the peak) for a measured fold.
MIN_FOLD_FRAMES = 1
#: Instrument words stripped from a file stem to match a stack with its lateral test.
_WORDS = ("_confocal", "_lateral", "_stack", "_afm")


@dataclass(frozen=True)
class Tolerance:
    """How close measured and simulated must be to agree.

    Attributes
    ----------
    F_peak_rel : float
        |F_peak simulated / measured − 1|.
    x_peak_m : float
        |x_peak simulated − measured|, m.
    """

    F_peak_rel: float = 0.03
    x_peak_m: float = 0.3e-6


TOLERANCE = Tolerance()


def match_key(path: str | Path) -> tuple[str, str]:
    """(folder, stem less instrument words) of a file: the key that pairs a stack with its
    lateral test (``a/X_confocal.tif`` and ``a/X_lateral.jpk-force`` give ``("a", "X")``)."""
    p = Path(path)
    low = p.name.lower()
    stem = next((p.name[: -len(x)] for x in (".ome.tiff", ".ome.tif") if low.endswith(x)),
                p.stem)  # names may hold dots (d/R 0.4)
    for w in _WORDS:
        if stem.endswith(w):
            stem = stem[: -len(w)]
    return str(p.parent), stem


def stack_for(lateral_file: str | Path, stacks: Sequence[str | Path]) -> str | None:
    """The stack matched to a lateral test (:func:`match_key`), or None."""
    key = match_key(lateral_file)
    hits = [str(s) for s in stacks if match_key(s) == key]
    return hits[0] if len(hits) == 1 else None


def measured_fold(frames: pd.DataFrame, speed_m_per_s: float, x_peak_m: float
                  ) -> tuple[bool | None, float | None, int]:
    """The fold measured before the peak from a stack's per-frame table.

    Returns
    -------
    (bool or None, float or None, int)
        Fold before the peak (None: no frame at or before it), the fold size of the last
        fold frame at or before the peak (m; 0 without a fold), and the frames judged.
    """
    if frames is None or len(frames) == 0 or not np.isfinite(speed_m_per_s):
        return None, None, 0
    t = frames["t_s"].to_numpy(float)
    travel = (t - t[0]) * float(speed_m_per_s)
    before = travel <= float(x_peak_m) + 1e-9
    if not before.any():
        return None, None, 0
    det = frames["fold_detected"].to_numpy(bool) & before
    fold = int(det.sum()) >= MIN_FOLD_FRAMES
    size = float(frames["fold_size_m"].to_numpy(float)[np.flatnonzero(det)[-1]]) if fold else 0.0
    return fold, size, int(before.sum())


def _rms(xm: np.ndarray, fm: np.ndarray, xs: np.ndarray, fs: np.ndarray, x_peak: float
         ) -> float:
    sel = (xm >= 0) & (xm <= x_peak) & np.isfinite(fm)
    if sel.sum() < 3 or xs.size < 2:
        return float("nan")
    order = np.argsort(xs)
    sim = np.interp(xm[sel], xs[order], fs[order])
    return float(np.sqrt(np.mean((fm[sel] - sim) ** 2)))


def _rel(file: str, data: Path | None) -> str:
    p = Path(file)
    if data is not None:
        try:
            return p.resolve().relative_to(Path(data).resolve()).as_posix()
        except ValueError:
            pass
    return p.name


def agreement_table(lateral: Mapping[tuple[str, int], object], simulated: Sequence,
                    stacks: Mapping[str, pd.DataFrame] | None = None, *,
                    data: str | Path | None = None,
                    tolerance: Tolerance = TOLERANCE) -> pd.DataFrame | None:
    """One row per (lateral test, simulated scene made for it); None when there is none.

    Parameters
    ----------
    lateral : mapping of (file, curve) to LateralResult
        The batch's analysed lateral tests (``x_m``, ``force_N``, ``F_peak_N``,
        ``x_peak_m``, ``speed_m_per_s``, ``flags``).
    simulated : sequence of SimulatedCurve
        Scenes; ``measured`` is the file name of the test each was made for.
    stacks : mapping of str to DataFrame, optional
        Per-frame tables of the batch's confocal stacks, by file.
    data : str or Path, optional
        The data folder (file names in the table are relative to it).
    tolerance : Tolerance
        What counts as agreement.
    """
    stacks = dict(stacks or {})
    rows = []
    for (file, curve), r in lateral.items():
        sims = [s for s in simulated if s.measured == Path(file).name]
        for s in sims:
            sm = s.summary
            xs, fs = np.asarray(s.x_m, float), np.asarray(s.force_N, float)
            reached = peak_reached(sm, xs, fs)
            meas_peak = "ends_before_peak" not in tuple(getattr(r, "flags", ()))
            Fm, xm = float(r.F_peak_N), float(r.x_peak_m)
            Fs = float(sm["F_peak_N"]) if reached and sm.get("F_peak_N") is not None else None
            xps = float(sm["x_peak_m"]) if reached and sm.get("x_peak_m") is not None else None
            rms = _rms(np.asarray(r.x_m, float), np.asarray(r.force_N, float), xs, fs, xm)
            sim_fold = sm.get("fold_before_peak")
            stack = stack_for(file, list(stacks))
            m_fold, m_size, n_frames = (measured_fold(stacks[stack], r.speed_m_per_s, xm)
                                        if stack is not None else (None, None, 0))
            err = None if Fs is None or not meas_peak else 100 * (Fs / Fm - 1)
            dx = None if xps is None or not meas_peak else xps - xm
            fold_same = None if m_fold is None or sim_fold is None else m_fold == bool(sim_fold)
            status = ("peak not reached (simulated)" if not reached else
                      "peak not reached (measured)" if not meas_peak else "peak reached")
            agrees = (None if err is None else
                      abs(err) <= 100 * tolerance.F_peak_rel
                      and abs(dx) <= tolerance.x_peak_m and fold_same is not False)
            rows.append({
                "file": _rel(file, data) + (f" [{curve}]" if curve else ""),
                "scene": s.label, "status": status,
                "F_peak measured (nN)": Fm * 1e9,
                "F_peak simulated (nN)": None if Fs is None else Fs * 1e9,
                "F_peak error (%)": err,
                "x_peak measured (µm)": xm * 1e6,
                "x_peak simulated (µm)": None if xps is None else xps * 1e6,
                "x_peak difference (µm)": None if dx is None else dx * 1e6,
                "RMS ΔF_L to the peak (nN)": rms * 1e9,
                "RMS ΔF_L to the peak (% of F_peak)": 100 * rms / Fm if Fm else None,
                "stack": "" if stack is None else _rel(stack, data),
                "frames to the peak": n_frames,
                "fold measured": m_fold, "fold simulated": sim_fold,
                "fold outcome agrees": fold_same,
                "fold size measured (µm)": None if m_size is None else m_size * 1e6,
                "fold size simulated (µm)": (None if sm.get("fold_size_at_peak_m") is None
                                             else float(sm["fold_size_at_peak_m"]) * 1e6),
                "agrees": agrees})
    return pd.DataFrame(rows) if rows else None
