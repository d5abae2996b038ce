"""Stack-level analysis: every frame, the leading side, axial self-calibration, the table.

:func:`analyse_stack` is the entry point for the CLI and for batch jobs::

    df = analyse_stack("sample_data/confocal_folding.tif", radius=8.5e-6)

The table has one row per frame; the first columns are :data:`FRAME_COLUMNS`
(``frame, t_s, center_x_m, center_z_m, radius_m, depth_m, d_over_R,
fold_detected, fold_size_m, flags``), then diagnostics (free radius, far-field
level, contact-line heights and positions, fold mouth / tip / side / contrast,
SNR, axial scale used and estimated). ``flags`` joins the frame's quality flags
(:data:`afmconfocal.confocal.frames.FLAGS`) with ``|``.

With ``track="smooth"`` (the default in the precise mode) ``center_x_m``,
``center_z_m``, ``depth_m`` and ``d_over_R`` are the stack-level track
(:mod:`afmconfocal.confocal.track`: a robust piecewise-linear trajectory through
the per-frame fits, ~√N less noise when the probe is still or moves smoothly);
each frame's own fit stays in ``center_x_frame_m``, ``center_z_frame_m`` and
``depth_frame_m``, and frames whose own fit departs from the track by more than
4 robust sd (and 0.05 µm) get the flag ``off_track``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from afmconfocal.confocal.axial import DEFAULT_AXIAL_SCALE, AxialCalibration, calibrate_axial_scale
from afmconfocal.confocal.folds import FoldResult
from afmconfocal.confocal.frames import FrameResult, analyse_frame
from afmconfocal.confocal.reference import ReferenceLevel, reference_level
from afmconfocal.confocal.track import DEFAULT_TRACK_LAMBDA, track_series
from afmconfocal.io.stack import Stack, load_stack

__all__ = ["analyse_stack", "analyse_record", "StackAnalysis", "results_table", "FRAME_COLUMNS",
           "fold_size_before_pull_under", "apply_track", "apply_wall_slits", "wall_extension",
           "TRACK_MODES"]

#: Stack-level sphere tracking modes (:func:`apply_track`).
TRACK_MODES = ("none", "smooth", "smooth+folds")

#: Required leading columns of the per-frame table.
FRAME_COLUMNS = ("frame", "t_s", "center_x_m", "center_z_m", "radius_m", "depth_m", "d_over_R",
                 "fold_detected", "fold_size_m", "flags")


@dataclass(frozen=True)
class StackAnalysis:
    """Results of :func:`analyse_record`."""

    table: pd.DataFrame
    frames: list[FrameResult]
    calibration: AxialCalibration | None
    axial_scale: float
    lead_sign: int
    stack: Stack
    reference: ReferenceLevel | None = None


def _lead_sign(results: list[FrameResult], dx_m: float) -> int:
    xc = np.array([r.center_x_m for r in results], float)
    ok = np.isfinite(xc)
    if ok.sum() < 3:
        return 1
    slope = np.polyfit(np.nonzero(ok)[0], xc[ok], 1)[0]
    return -1 if slope * ok.sum() < -0.5 * dx_m else 1


def _swap_sides(r: FrameResult) -> FrameResult:
    side = {"lead": "trail", "trail": "lead"}.get(r.fold_side, r.fold_side)
    return dataclasses.replace(r, contact_lead_height_m=r.contact_trail_height_m,
                               contact_trail_height_m=r.contact_lead_height_m,
                               contact_lead_x_m=r.contact_trail_x_m,
                               contact_trail_x_m=r.contact_lead_x_m, fold_side=side)


def apply_wall_slits(results: list[FrameResult], lead_sign: int, *, persist: int = 1,
                     vote: bool = True, persist_lines: bool = True) -> list[FrameResult]:
    """Frames without a dark-line fold take the leading wall slit, where it persists.

    ``persist_lines`` (stacks of three frames or more): a dark-line fold is kept only when
    one of the ``persist`` frames before or after it has a dark-line fold or a wall-slit
    candidate on either side; otherwise it is dropped and the frame flagged
    ``isolated_fold`` (at SNR 4 the noise makes 1.4-3 µm lines in single frames; a fold
    lasts over frames). A dark-line fold continued up the wall by the leading wall slit
    it leaves from takes that arc too (:func:`wall_extension`).

    A slit closed along the sphere's wall (:mod:`afmconfocal.confocal.wall_slit`) on the
    leading side (``lead_sign`` +1: +x) becomes the frame's fold when the frame has no
    dark-line fold and at least one of the ``persist`` frames before or after it has a
    fold or a leading wall slit: a fold lasts over several frames of a slide, a bump of
    the noisy outline does not (one frame alone, or a stack of one frame, keeps none).
    The dark-line fold takes precedence: along its mouth the outline bulges too.

    The side (``vote``, the default when the stack's leading side was not given): the one
    with more frames of fold evidence (dark-line folds opening on that side of the sphere
    centre, plus wall-slit candidates on it), else ``lead_sign``. The drift of the sphere
    centre that ``lead_sign`` defaults to says nothing when the probe stays in the field
    of view (a stage-scanned stack: the fitted centre wanders by 0.1-0.3 µm as the
    outline changes, either way). ``vote=False``: the ``lead_sign`` side.
    """
    votes = {1: 0, -1: 0}
    for r in results:
        d = r.fold.mouth_x_m - r.center_x_m
        if r.fold.detected and r.fold.kind == "line" and np.isfinite(d) and d != 0:
            votes[1 if d > 0 else -1] += 1
        votes[1] += int(r.wall_slits[0].detected)
        votes[-1] += int(r.wall_slits[1].detected)
    side = lead_sign
    if vote and votes[1] != votes[-1]:
        side = 1 if votes[1] > votes[-1] else -1
    k = 0 if side >= 0 else 1
    label = "lead" if side * lead_sign > 0 else "trail"
    wall = [r.wall_slits[k].detected for r in results]
    line = [r.fold.detected for r in results]
    out = []
    for i, r in enumerate(results):
        w = r.wall_slits[k]
        near = [j for j in range(i - persist, i + persist + 1)
                if j != i and 0 <= j < len(results)]
        if (persist_lines and line[i] and len(results) >= 3
                and not any(line[j] or any(w2.detected for w2 in results[j].wall_slits)
                            for j in near)):
            # a dark line no neighbouring frame shows, not even as a wall slit: noise
            r = dataclasses.replace(r, fold=FoldResult(), fold_side="", fold_under_probe=False,
                                    flags=r.flags + ("isolated_fold",))
            out.append(r)
            continue
        if not line[i] and w.detected and any(wall[j] or line[j] for j in near):
            r = dataclasses.replace(r, fold=w, fold_side=label, fold_under_probe=False)
        elif line[i] and w.detected:
            r = dataclasses.replace(r, fold=wall_extension(r.fold, w, r.center_x_m,
                                                           r.center_z_m, r.radius_m, side))
        out.append(r)
    return out


def _wall_angle(x_m: float, z_m: float, xc_m: float, zc_m: float) -> float:
    """Angle of a point from the sphere's bottom, seen from its centre, rad."""
    return float(np.arctan2(abs(x_m - xc_m), z_m - zc_m))


def wall_extension(line: FoldResult, wall: FoldResult, xc_m: float, zc_m: float,
                   radius_m: float, side: int, *, join_m: float = 0.3e-6) -> FoldResult:
    """A dark-line fold continued up the sphere's wall by the wall slit it leaves from.

    A slit that runs along the probe's wall before it leaves it shows two parts: where
    it has left the wall, a dark line (:func:`.folds.detect_fold`, whose mouth is placed
    where the line's axis meets the sphere or the free surface); along the wall, a bump
    of the sphere's outline (:func:`.wall_slit.detect_wall_slit`). When the line's mouth
    lies on the wall slit's span (its angle from the sphere's bottom between the bump's
    tip and mouth angles, ``join_m`` of wall tolerance) and the bump reaches beyond it
    towards the contact line, the fold is the line plus that arc of wall (``R Δθ``;
    ``kind`` ``"line+wall"``, ``n_branches`` + 1). Otherwise ``line`` unchanged. The line
    must open on the wall slit's side (``side``, +1: +x) of the sphere centre.
    """
    if not (line.detected and wall.detected and line.kind == "line"):
        return line
    if np.sign(line.mouth_x_m - xc_m) != np.sign(side):
        return line
    t_line = _wall_angle(line.mouth_x_m, line.mouth_z_m, xc_m, zc_m)
    t_tip = _wall_angle(wall.tip_x_m, wall.tip_z_m, xc_m, zc_m)
    t_mouth = _wall_angle(wall.mouth_x_m, wall.mouth_z_m, xc_m, zc_m)
    tol = join_m / radius_m
    if not (t_tip - tol <= t_line <= t_mouth):
        return line
    arc = radius_m * (t_mouth - max(t_line, t_tip))
    if not np.isfinite(arc) or arc <= 0:
        return line
    return dataclasses.replace(line, length_m=line.length_m + float(arc), kind="line+wall",
                               n_branches=line.n_branches + 1,
                               mouth_x_m=wall.mouth_x_m, mouth_z_m=wall.mouth_z_m)


def results_table(results: list[FrameResult], times_s: np.ndarray, radius_m: float | None,
                  axial_scale: float, calibration: AxialCalibration | None) -> pd.DataFrame:
    """One row per frame (columns in the module docstring)."""
    rows = []
    for r in results:
        R = radius_m if radius_m is not None else r.radius_m
        flags = list(r.flags)
        if calibration is not None and calibration.mismatch:
            flags.append("axial_scale_mismatch")
        f = r.fold
        rows.append({
            "frame": r.frame, "t_s": float(times_s[r.frame]) if r.frame < len(times_s) else np.nan,
            "center_x_m": r.center_x_m, "center_z_m": r.center_z_m, "radius_m": r.radius_m,
            "depth_m": r.depth_m, "d_over_R": r.depth_m / R if R and np.isfinite(R) else np.nan,
            "fold_detected": bool(f.detected), "fold_size_m": f.length_m if f.detected else 0.0,
            "flags": "|".join(flags),
            "radius_free_m": r.radius_free_m, "axial_ratio": r.axial_ratio,
            "far_field_z_m": r.far_field_z_m,
            "contact_lead_height_m": r.contact_lead_height_m,
            "contact_trail_height_m": r.contact_trail_height_m,
            "contact_lead_x_m": r.contact_lead_x_m, "contact_trail_x_m": r.contact_trail_x_m,
            "fold_side": r.fold_side, "fold_under_probe": r.fold_under_probe,
            "fold_mouth_x_m": f.mouth_x_m, "fold_mouth_z_m": f.mouth_z_m,
            "fold_tip_x_m": f.tip_x_m, "fold_tip_z_m": f.tip_z_m, "fold_angle_deg": f.angle_deg,
            "fold_contrast": f.contrast, "fold_kind": f.kind if f.detected else "",
            "snr": r.snr, "axial_scale": axial_scale,
            "axial_scale_estimate": calibration.estimated if calibration else np.nan,
        })
    df = pd.DataFrame(rows)
    if df.empty:
        df = pd.DataFrame(columns=list(FRAME_COLUMNS))
    return df


def fold_size_before_pull_under(table: pd.DataFrame) -> float:
    """The paper's fold size: the largest size of the first fold while its mouth is still
    outside the contact (before it is pulled under the probe), m; NaN without a fold.

    A fold episode is a run of consecutive frames with ``fold_detected``.
    """
    det = table["fold_detected"].to_numpy(bool) if len(table) else np.zeros(0, bool)
    if not det.any():
        return float("nan")
    i0 = int(np.argmax(det))
    i1 = i0
    while i1 + 1 < det.size and det[i1 + 1]:
        i1 += 1
    ep = table.iloc[i0:i1 + 1]
    out = ep[~ep["fold_under_probe"].astype(bool)]
    return float(out["fold_size_m"].max()) if len(out) else float("nan")


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist(),
                    strict=True))


def apply_track(table: pd.DataFrame, radius_m: float | None, *,
                lam: float = DEFAULT_TRACK_LAMBDA, k_sigma: float = 4.0,
                floor_m: float = 0.05e-6, fold_weight: float = 1.0, track_folds: bool = False,
                min_fold_run: int = 5, fold_lam: float = 1.5) -> pd.DataFrame:
    """Replace the per-frame centre and depth by their stack-level track.

    Parameters
    ----------
    table : DataFrame
        Per-frame table (:func:`results_table`), frames in order, equally spaced.
    radius_m : float or None
        Known radius for ``d_over_R`` (None: the per-frame radius).
    lam : float
        Kink penalty of :func:`afmconfocal.confocal.track.track_series`.
    k_sigma, floor_m : float
        ``off_track`` when a frame's own fit departs from the track by more than
        ``max(k_sigma · robust sd, floor_m)`` in x, z or depth.
    fold_weight : float
        Weight of frames with a detected fold in the track's data term.
    track_folds : bool, default False
        Also track the fold size through each run of consecutive frames with a fold
        (at least ``min_fold_run`` frames): a fold grows, then keeps its size while
        it travels under the probe, so its size is piecewise linear in time; the
        frame's own size stays in ``fold_size_frame_m``. Off by default: on 40-150-frame
        drag stacks at SNR 8 it brings 85-94 % of the frame sizes within 0.3 µm to
        94-100 %, on 20-frame stacks (5-7 frames with a fold) it does not help
        (docs/benchmarks.md).
    min_fold_run : int, default 5
    fold_lam : float, default 1.5
        Kink penalty of the fold-size track (a growth phase of a few frames needs
        kinks to be cheap; 20-30, the sphere's values, cut the corners of 11-frame growth
        phases by up to 1 µm).

    Returns
    -------
    DataFrame
        A copy: ``center_x_m``, ``center_z_m``, ``depth_m``, ``d_over_R`` tracked
        (frames without a sphere keep NaN); the frame's own values in
        ``center_x_frame_m``, ``center_z_frame_m``, ``depth_frame_m``; track
        residuals in ``track_dx_m``, ``track_dz_m``, ``track_dd_m``.
    """
    out = table.copy()
    if out.empty:
        return out
    flags = out["flags"].astype(str)
    have = ~flags.str.contains("no_sphere", regex=False).to_numpy()
    off = np.zeros(len(out), bool)
    w = np.where(out["fold_detected"].to_numpy(bool), fold_weight, 1.0) if (
        "fold_detected" in out) else None
    for col, short in (("center_x_m", "dx"), ("center_z_m", "dz"), ("depth_m", "dd")):
        v = out[col].to_numpy(float)
        tr = track_series(v, lam=lam, k_sigma=k_sigma, floor=floor_m, valid=have, weights=w)
        out[col.replace("_m", "_frame_m")] = v
        out[f"track_{short}_m"] = tr.residual
        out[col] = np.where(have & np.isfinite(tr.value), tr.value, v)
        off |= tr.off_track & have
    if track_folds and "fold_size_m" in out:
        det = out["fold_detected"].to_numpy(bool)
        size = out["fold_size_m"].to_numpy(float)
        out["fold_size_frame_m"] = size
        tracked = size.copy()
        for i0, i1 in _runs(det):
            if i1 - i0 >= min_fold_run:
                tracked[i0:i1] = track_series(size[i0:i1], lam=fold_lam).value
        out["fold_size_m"] = np.where(det, tracked, 0.0)
    R = radius_m if radius_m is not None else out["radius_m"].to_numpy(float)
    out["d_over_R"] = out["depth_m"].to_numpy(float) / R
    out["flags"] = ["|".join([f for f in (s, "off_track" if o else "") if f])
                    for s, o in zip(flags, off, strict=True)]
    return out


def analyse_record(stack: Stack, *, radius: float | None = None, axial_scale: float | None = None,
                   mode: str = "fast", lead_sign: int | None = None,
                   progress: Callable[[Iterable], Iterable] | None = None,
                   track: str | None = None,
                   reference: Stack | np.ndarray | float | None = None,
                   skin_thickness_m: float | None = None) -> StackAnalysis:
    """Analyse every frame of a loaded stack.

    Parameters
    ----------
    stack : Stack
    radius : float, optional
        Known probe radius, m: fixed-radius fits and the axial self-calibration.
    axial_scale : float, optional
        Actual / nominal z; default the stack metadata's ``axial_scale`` or
        :data:`~afmconfocal.confocal.axial.DEFAULT_AXIAL_SCALE` (1.642).
    mode : {"fast", "precise"}
    lead_sign : {1, -1}, optional
        Leading edge towards +x / −x; default from the drift of the sphere centre.
    progress : callable, optional
        Wraps the frame iterator (e.g. ``tqdm``).
    track : {"none", "smooth", "smooth+folds"}, optional
        Stack-level sphere tracking (:func:`apply_track`; ``"smooth+folds"`` also tracks
        the fold size through each fold episode, best on long stacks); default ``"smooth"`` in
        the precise mode, ``"none"`` in the fast mode.
    reference : Stack, ndarray or float, optional
        The undeformed surface the depth is measured from: pre-contact frames of the
        same field of view and focus (a :class:`Stack` or a (n, z, x) / (z, x) array,
        :func:`~afmconfocal.confocal.reference.reference_level`) or the level itself
        (actual z downward from the first row centre, air on top, m). Default: each
        frame's own far-field fit (``z∞ + C/r``, a 3D far field), which needs
        undisturbed free surface in the field of view.
    skin_thickness_m : float, optional
        Unlabelled skin of the PDMS surface (no dye within this distance of a face), m:
        fold sizes then use the dye-free band of a closed slit's two skins
        (:func:`~afmconfocal.confocal.frames.analyse_frame`). Default 0 (no skin: a
        dark line closing to a cusp).

    Returns
    -------
    StackAnalysis
    """
    if mode not in ("fast", "precise"):
        raise ValueError(f"mode must be 'fast' or 'precise', not {mode!r}")
    track = track if track is not None else ("smooth" if mode == "precise" else "none")
    if track not in TRACK_MODES:
        raise ValueError(f"track must be one of {TRACK_MODES}, not {track!r}")
    f = axial_scale if axial_scale is not None else float(
        stack.metadata.get("axial_scale", DEFAULT_AXIAL_SCALE))
    ref = _reference(reference, stack, f)
    skin = _skin(skin_thickness_m)
    it: Iterable[int] = range(stack.n_frames)
    if progress is not None:
        it = progress(it)
    results = [analyse_frame(stack.frames[i], i, dx_m=stack.pixel_size_x_m,
                             dz_m=stack.pixel_size_z_m, axial_scale=f, radius_m=radius,
                             mode=mode, reference_z_m=None if ref is None else ref.z_m,
                             skin_thickness_m=skin)
               for i in it]
    sign = lead_sign if lead_sign is not None else _lead_sign(results, stack.pixel_size_x_m)
    if sign < 0:
        results = [_swap_sides(r) for r in results]
    results = apply_wall_slits(results, sign, vote=lead_sign is None)
    cal = None
    if radius is not None:
        # bottom curvature radius k·R of the ellipse fit (k = f_true / f_assumed)
        good = [r.axial_ratio * radius for r in results if "no_sphere" not in r.flags]
        cal = calibrate_axial_scale(np.array(good, float), radius, f)
    table = results_table(results, stack.frame_times_s, radius, f, cal)
    if track in ("smooth", "smooth+folds"):
        table = apply_track(table, radius, track_folds=track == "smooth+folds")
    return StackAnalysis(table, results, cal, f, sign, stack, ref)


#: Largest surface skin the analysis takes, m (exclusive): the one bound of the library,
#: the CLI's ``--skin-thickness-um`` and a pipeline's ``[confocal] skin_thickness``
MAX_SKIN_M = 2e-6


def _skin(skin_thickness_m: float | None) -> float:
    """The skin thickness of :func:`analyse_record` (None: 0), checked."""
    if skin_thickness_m is None:
        return 0.0
    t = float(skin_thickness_m)
    if not (np.isfinite(t) and 0.0 <= t < MAX_SKIN_M):
        raise ValueError(f"skin_thickness_m must be a finite thickness in [0, 2 µm), m; "
                         f"got {skin_thickness_m!r}")
    return t


def _reference(reference: Stack | np.ndarray | float | None, stack: Stack,
               axial_scale: float) -> ReferenceLevel | None:
    """The reference level of :func:`analyse_record` (None: far-field fits)."""
    if reference is None:
        return None
    if isinstance(reference, Stack):
        if not np.isclose(reference.pixel_size_z_m, stack.pixel_size_z_m, rtol=1e-6):
            raise ValueError(f"reference stack: z step {reference.pixel_size_z_m!r} m differs "
                             f"from the stack's {stack.pixel_size_z_m!r} m")
        reference = reference.frames
    if np.ndim(reference) == 0:
        z = float(reference)
        if not np.isfinite(z):
            raise ValueError(f"reference level must be finite, got {reference!r}")
        return ReferenceLevel(z, 0.0, 0, 0)
    frames = np.asarray(reference)
    if frames.shape[-2:] != stack.frames.shape[-2:]:
        raise ValueError(f"reference frames: shape {frames.shape[-2:]} differs from the "
                         f"stack's frames {stack.frames.shape[-2:]}")
    return reference_level(frames, dz_m=stack.pixel_size_z_m, axial_scale=axial_scale)


def analyse_stack(path: str | Path, *, radius: float | None = None,
                  axial_scale: float | None = None, mode: str = "fast",
                  track: str | None = None,
                  reference: str | Path | Stack | np.ndarray | float | None = None,
                  skin_thickness_m: float | None = None) -> pd.DataFrame:
    """Load a stack file and return the per-frame table.

    Parameters
    ----------
    path : str or Path
        Any format :func:`afmconfocal.io.load_stack` reads.
    radius : float, optional
        Known probe radius, m.
    axial_scale : float, optional
        Actual / nominal z (default 1.642, see :mod:`afmconfocal.confocal.axial`).
    mode : {"fast", "precise"}
    track : {"none", "smooth"}, optional
        Stack-level sphere tracking (default ``"smooth"`` in the precise mode).
    reference : path, Stack, ndarray or float, optional
        Pre-contact reference frames (a stack file or as :func:`analyse_record` takes
        them) or the undeformed surface level, m; default: far-field fits.
    skin_thickness_m : float, optional
        Unlabelled skin of the PDMS surface, m (:func:`analyse_record`); default none.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`FRAME_COLUMNS` first, then diagnostics.

    Raises
    ------
    afmconfocal.io.LoaderError
        Unreadable file, empty stack, missing pixel size.
    """
    if isinstance(reference, (str, Path)):
        reference = load_stack(reference)
    return analyse_record(load_stack(path), radius=radius, axial_scale=axial_scale,
                          mode=mode, track=track, reference=reference,
                          skin_thickness_m=skin_thickness_m).table
