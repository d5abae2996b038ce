"""The undeformed surface level from pre-contact reference frames.

The depth of the probe is the sphere's bottom below the *undeformed* surface. On a 3D
contact the far field of the frame gives it (:func:`.surface.far_field_level`, a
``z∞ + C/r`` fit). Where the free surface in the field of view is not undisturbed (a
plane-strain substrate lifts its whole free surface and piles it up ahead of a sliding
probe; a thin film; a crowded field), the lab images the surface before the probe
touches it, at the same focus: the level of those frames is the reference. Same
orientation, normalisation and column surface as the contact frames
(:func:`.surface.normalise_frame`, :func:`.surface.column_surface`), so whatever the
iso-level places between the dye boundary and the true surface (an unlabelled skin, the
PSF) is the same in both and cancels in the depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.confocal.surface import column_surface, normalise_frame, orient_air_top
from afmconfocal.util.robust import robust_std

__all__ = ["ReferenceLevel", "reference_level"]


@dataclass(frozen=True)
class ReferenceLevel:
    """Undeformed surface level from :func:`reference_level`.

    Attributes
    ----------
    z_m : float
        Surface level, actual z downward from the first row centre (air on top), m.
    spread_m : float
        Robust sd of the column surface about its frame medians, m (a tilted or
        rough reference shows here).
    n_frames, n_columns : int
        Frames and columns (over all frames) used.
    """

    z_m: float
    spread_m: float
    n_frames: int
    n_columns: int


def reference_level(frames: np.ndarray, *, dz_m: float, axial_scale: float,
                    flipped: bool | None = None) -> ReferenceLevel:
    """Median surface level of pre-contact frames.

    Parameters
    ----------
    frames : ndarray, shape (n, z, x) or (z, x)
        Raw reference frames (no probe in contact).
    dz_m : float
        Nominal z step, m.
    axial_scale : float
        Actual / nominal z (the one the contact frames are analysed with).
    flipped : bool, optional
        Whether the contact frames were flipped air-side up (:func:`.surface.orient_air_top`);
        default: each reference frame is oriented by itself.

    Returns
    -------
    ReferenceLevel

    Raises
    ------
    ValueError
        No frame, or no surface found in any frame.
    """
    arr = np.asarray(frames)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[0] == 0:
        raise ValueError(f"reference frames must be (n, z, x) or (z, x), got shape {arr.shape}")
    dz_act = dz_m * axial_scale
    levels, res, n_cols = [], [], 0
    for fr in arr:
        img, flip = orient_air_top(fr)
        if flipped is not None and flip != flipped:
            img = fr[::-1] if flipped else fr
        norm, _, _ = normalise_frame(img, dz_act)
        rows = column_surface(norm, min_run=max(2, int(round(1.0e-6 / dz_act))))
        z = rows[np.isfinite(rows)] * dz_act
        if z.size < 10:
            continue
        med = float(np.median(z))
        levels.append(med)
        res.append(z - med)
        n_cols += z.size
    if not levels:
        raise ValueError("reference frames: no substrate surface found in any frame")
    r = np.concatenate(res)
    return ReferenceLevel(float(np.median(levels)), float(robust_std(r, 0.0)), len(levels),
                          n_cols)
