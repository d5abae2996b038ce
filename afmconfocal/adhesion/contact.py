"""Measured-height channel choice, tip–sample separation and the approach contact point.

Height channel: the closed-loop sensor height is preferred over the piezo
command, by explicit name priority :data:`HEIGHT_PRIORITY` —
``measuredHeight``, ``capacitiveSensorHeight``, ``strainGaugeHeight``, then
``height`` (piezo) as the fallback. The first name present in *both* the
approach and the retract segment is used.

Tip position (JPK convention, heights decrease towards the sample):
``z_tip = h_measured + F/k`` with the baseline-corrected force F.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from afmconfocal.adhesion.baseline import (
    Baseline,
    correct_force_slope,
    fit_baseline,
    robust_noise,
)

__all__ = ["HEIGHT_PRIORITY", "ApproachContact", "approach_contact", "select_height_channel",
           "tip_position", "find_contact"]

#: Height channels in order of preference.
HEIGHT_PRIORITY = ("measuredHeight", "capacitiveSensorHeight", "strainGaugeHeight", "height")


def select_height_channel(*channel_sets: Iterable[str]) -> str:
    """The first name of :data:`HEIGHT_PRIORITY` present in every one of ``channel_sets``.

    Raises
    ------
    ValueError
        None of the height channels is present in all segments.
    """
    sets = [set(c) for c in channel_sets]
    for name in HEIGHT_PRIORITY:
        if all(name in s for s in sets):
            return name
    raise ValueError(f"no height channel ({', '.join(HEIGHT_PRIORITY)}) present in "
                     f"every segment; channels: {[sorted(s) for s in sets]}")


def tip_position(height_m: np.ndarray, force_N: np.ndarray, spring_constant: float
                 ) -> np.ndarray:
    """Tip–sample separation axis z = h + F/k, m (F baseline-corrected, N; k in N/m)."""
    return np.asarray(height_m, dtype=float) + np.asarray(force_N, dtype=float) / spring_constant


def find_contact(force_N: np.ndarray, *, threshold_N: float, min_run: int = 5) -> int | None:
    """Index of the contact point on an approach ordered far → near.

    The contact is the start of the first run of at least ``min_run``
    consecutive points outside the baseline band ``|F| ≤ threshold_N`` (above
    it, or below it for a jump-in), provided the force later rises above the band.

    Parameters
    ----------
    force_N : array
        Baseline-corrected approach force, N, ordered in time (far → near).
    threshold_N : float
        Half-width of the baseline band, N (e.g. 5× the baseline noise).
    min_run : int
        Points an out-of-band run must hold (isolated noise spikes are ignored).

    Returns
    -------
    int or None
        The contact index, or None when the force never leaves the band
        upwards (no contact).
    """
    f = np.asarray(force_N, dtype=float)
    if f.size == 0:
        return None
    i_max = int(np.argmax(f))
    if f[i_max] <= threshold_N:
        return None
    outside = np.abs(f[: i_max + 1]) > threshold_N
    m = min(min_run, int(outside.sum()))
    # out-of-band run length ending at each index
    count = 0
    for i, out in enumerate(outside):
        count = count + 1 if out else 0
        if count >= m:
            return int(i - m + 1)
    return i_max  # pragma: no cover - the maximum itself is outside the band


@dataclass(frozen=True)
class ApproachContact:
    """The baseline and contact point of an approach (:func:`approach_contact`).

    Attributes
    ----------
    baseline : Baseline
        The line fitted to the free approach before the contact.
    noise_N : float
        Baseline noise, N.
    threshold_N : float
        Half-width of the baseline band, N.
    force_N : ndarray
        The approach force with the baseline subtracted, N.
    index : int or None
        Contact index (:func:`find_contact`), None when the force never leaves the band.
    short_baseline : bool
        Fewer than 20 free points before the contact: the baseline is a constant offset.
    """

    baseline: Baseline
    noise_N: float
    threshold_N: float
    force_N: np.ndarray
    index: int | None
    short_baseline: bool


def approach_contact(height_m: np.ndarray, force_N: np.ndarray, *,
                     threshold_sigma: float = 5.0) -> ApproachContact:
    """Baseline and contact point of an approach ordered far → near, in two passes.

    Pass 1 fits the baseline line to the far 30 % of the approach and finds a first contact;
    pass 2 refits it up to 80 % of that contact index (a constant offset when fewer than 20
    points lie there) and finds the contact again in the corrected force.

    Parameters
    ----------
    height_m, force_N : array
        Measured height (m) and force (N) of the approach, finite values only.
    threshold_sigma : float
        Baseline band half-width in units of the baseline noise.
    """
    ha = np.asarray(height_m, dtype=float)
    fa = np.asarray(force_N, dtype=float)
    n1 = max(int(0.3 * ha.size), 3)
    base = fit_baseline(ha[:n1], fa[:n1])
    noise = base.noise_N if base.noise_N > 0 else robust_noise(np.diff(fa)) / np.sqrt(2)
    thr = threshold_sigma * max(noise, 1e-15)
    ic = find_contact(correct_force_slope(ha, fa, base), threshold_N=thr)
    short = False
    if ic is not None:
        n2 = int(0.8 * ic)
        if n2 >= 20:
            base = fit_baseline(ha[:n2], fa[:n2])
        else:
            short = True
            base = fit_baseline(ha[: max(ic, 1)], fa[: max(ic, 1)], tilt=False)
        noise = base.noise_N if base.noise_N > 0 else noise
        thr = threshold_sigma * max(noise, 1e-15)
    fa_c = correct_force_slope(ha, fa, base)
    return ApproachContact(base, float(noise), float(thr), fa_c,
                           find_contact(fa_c, threshold_N=thr), short)
