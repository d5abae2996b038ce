"""Join confocal frame times with a lateral test's force record, and label Fig. 2 states.

The force record is plain arrays (time, lateral stage position, lateral force),
e.g. from a JPK lateral segment. Frame times and the force clock must share an
origin; ``time_offset_s`` is added to the frame times to align them (e.g. the
trigger delay).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["sync_frames", "label_states", "STATE_NAMES"]

#: The numbered states of the paper's Fig. 2.
STATE_NAMES = {
    1: "in contact, at rest before the motion",
    2: "a fold forms (first frame with a fold)",
    3: "the moment before the fold releases (last frame of the first fold)",
    4: "first frame after the fold releases",
    5: "unfolded state (second frame after the release)",
}


def sync_frames(frame_times_s: np.ndarray, t_s: np.ndarray, x_m: np.ndarray, F_L_N: np.ndarray,
                frames: pd.DataFrame | None = None, *, time_offset_s: float = 0.0,
                exposure_s: float | None = None) -> pd.DataFrame:
    """One row per frame: frame, t, stage x and lateral force at the frame, d, fold size.

    Parameters
    ----------
    frame_times_s : array_like, shape (n,)
        Frame start times, s.
    t_s, x_m, F_L_N : array_like, shape (m,)
        Force record: time (s, increasing), lateral position (m), lateral force (N).
    frames : pandas.DataFrame, optional
        Per-frame table of :func:`afmconfocal.confocal.analyse_stack` (``depth_m``,
        ``fold_detected``, ``fold_size_m``, ``flags`` are copied).
    time_offset_s : float, default 0
        Added to the frame times.
    exposure_s : float, optional
        Average x and F over ``[t, t + exposure_s]`` (the frame's acquisition)
        instead of sampling at ``t``.

    Returns
    -------
    pandas.DataFrame
        Columns ``frame, t_s, x_m, F_L_N, depth_m, fold_detected, fold_size_m``
        (+ ``flags``); NaN where a frame lies outside the force record.
    """
    ft = np.asarray(frame_times_s, float) + time_offset_s
    t = np.asarray(t_s, float)
    x = np.asarray(x_m, float)
    F = np.asarray(F_L_N, float)
    if not (t.shape == x.shape == F.shape):
        raise ValueError("t_s, x_m and F_L_N must have the same shape")
    order = np.argsort(t)
    t, x, F = t[order], x[order], F[order]

    def at(v: np.ndarray) -> np.ndarray:
        if t.size == 0:
            return np.full(ft.shape, np.nan)
        if exposure_s:
            out = np.full(ft.shape, np.nan)
            for i, t0 in enumerate(ft):
                sel = (t >= t0) & (t <= t0 + exposure_s)
                out[i] = v[sel].mean() if sel.any() else np.interp(t0, t, v)
        else:
            out = np.interp(ft, t, v)
        out[(ft < t[0]) | (ft > t[-1])] = np.nan
        return out

    df = pd.DataFrame({"frame": np.arange(ft.size), "t_s": ft, "x_m": at(x), "F_L_N": at(F)})
    if frames is not None and len(frames):
        keep = [c for c in ("depth_m", "fold_detected", "fold_size_m", "flags") if c in frames]
        df = df.merge(frames[["frame", *keep]], on="frame", how="left")
    else:
        df["depth_m"] = np.nan
        df["fold_detected"] = False
        df["fold_size_m"] = 0.0
    return df


def label_states(table: pd.DataFrame, *, rest_tolerance_m: float = 50e-9) -> pd.DataFrame:
    """Add a ``state`` column (1-5 as in Fig. 2, 0 elsewhere) to a synced table.

    State 1 is the last frame before the stage moves by more than
    ``rest_tolerance_m``; 2 the first frame with a fold after that; 3 the last
    frame of that fold; 4 and 5 the two frames after it. Without a fold only
    state 1 and, at the peak of ``F_L_N``, state 3 (the peak force) are set.
    """
    out = table.copy()
    state = np.zeros(len(out), int)
    x = out["x_m"].to_numpy(float)
    moving = np.abs(x - x[np.isfinite(x)][0]) > rest_tolerance_m if np.isfinite(x).any() else (
        np.zeros(len(out), bool))
    start = int(np.argmax(moving)) if moving.any() else len(out)
    if start > 0:
        state[start - 1] = 1
    fold = out["fold_detected"].fillna(False).to_numpy(bool)
    after = np.nonzero(fold & (np.arange(len(out)) >= start))[0]
    if after.size:
        i2 = after[0]
        state[i2] = 2
        end = i2
        while end + 1 < len(out) and fold[end + 1]:
            end += 1
        if end > i2:
            state[end] = 3
        for k, s in ((end + 1, 4), (end + 2, 5)):
            if k < len(out):
                state[k] = s
    elif "F_L_N" in out and np.isfinite(out["F_L_N"]).any():
        state[int(np.nanargmax(np.abs(out["F_L_N"].to_numpy(float))))] = 3
    out["state"] = state
    return out
