"""Indentation or adhesion: does adhesion act while the probe is loaded?

A force curve with an approach is analysed as an **indentation** (Hertz / Sneddon fit of
the approach) unless the contact is adhesive while loading: the approach shows an
attraction (jump-in) below the baseline deeper than both ``sigma_jump`` (10) × the
baseline noise and ``ratio`` (0.1) × the largest approach load. Then JKR applies and the
curve is an **adhesion** curve (pull-off, W_ad, JKR moduli). Colloidal-probe JKR curves
jump in by about the load itself (−100σ); cell and tissue curves, whose adhesion (tethers,
dwell) shows only on the retract, stay indentations and carry the flag
``retract_adhesion`` when the retract pull-off (below the approach baseline, re-centred on
the detached far tail as in :func:`afmconfocal.adhesion.retract.find_pull_off`) exceeds
5σ and 10 % of the load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from afmconfocal.adhesion.retract import find_pull_off
from afmconfocal.indentation.curve import approach_arrays
from afmconfocal.indentation.fit import IndentationError, _baselines
from afmconfocal.io.errors import LoaderError
from afmconfocal.io.records import Curve

__all__ = ["AdhesionCheck", "adhesion_check", "JUMP_RATIO", "JUMP_SIGMA"]

#: Approach attraction / largest approach load above which a curve is adhesive.
JUMP_RATIO = 0.1
#: Approach attraction in baseline noise σ above which a curve is adhesive.
JUMP_SIGMA = 10.0


@dataclass(frozen=True)
class AdhesionCheck:
    """Pull-off against the approach load of one curve (SI units).

    Attributes
    ----------
    attraction_N : float
        Deepest approach force below the baseline before the largest load, N (≥ 0).
    pull_off_N : float
        Retract pull-off below the baseline, N (0 without a retract).
    max_load_N : float
        Largest baseline-corrected approach force, N.
    noise_N : float
        Baseline noise σ, N.
    adhesive : bool
        attraction > max(JUMP_SIGMA·σ, JUMP_RATIO × max load).
    retract_adhesion : bool
        pull-off > max(5σ, 0.1 × max load).
    """

    attraction_N: float
    pull_off_N: float
    max_load_N: float
    noise_N: float
    adhesive: bool
    retract_adhesion: bool


def adhesion_check(curve: Curve, *, ratio: float = JUMP_RATIO, sigma_jump: float = JUMP_SIGMA,
                   sigma: float = 5.0) -> AdhesionCheck:
    """Is the adhesion of ``curve`` large against its load (see the module docstring)?

    Raises
    ------
    IndentationError
        The approach cannot be read (no extend segment, spring constant or channel).
    """
    h, f, _, hname = approach_arrays(curve)
    ok = np.isfinite(h) & np.isfinite(f)
    h, f = h[ok], f[ok]
    valid = np.ones((1, h.size), bool)
    if h.size < 10:
        raise IndentationError(f"{curve!r}: fewer than 10 finite approach points")
    slope, off, ref, noise, _, i_max, _ = _baselines(h[None], f[None], valid, sigma)
    s, o, r, nz = float(slope[0]), float(off[0]), float(ref[0]), float(noise[0])
    fc = f - o - s * (h - r)
    fmax = float(fc.max())
    attraction = max(-float(fc[: int(i_max[0]) + 1].min()), 0.0)
    kinds = curve.kinds
    i = kinds.index("extend")
    ret = next((seg for seg in curve.segments[i + 1:] if seg.kind == "retract"), None)
    po = 0.0
    if ret is not None and "vDeflection" in ret.channel_names and hname in ret.channel_names:
        try:
            hr = np.asarray(ret.channels[hname], dtype=float)
            fr = np.asarray(ret.channel("vDeflection", "force"), dtype=float)
        except (LoaderError, ValueError):
            hr = fr = np.empty(0)
        good = np.isfinite(hr) & np.isfinite(fr)
        hr, fr = hr[good], fr[good]
        if fr.size >= 10:
            frc = fr - o - s * (hr - r)
            thr = sigma * max(nz, 1e-15)
            p = find_pull_off(hr, frc, threshold_N=thr)
            if p.detached and p.force_raw_N > thr and p.tail_offset_N != 0.0:
                p = find_pull_off(hr, frc - p.tail_offset_N, threshold_N=thr)
            po = max(p.force_raw_N, 0.0)
    adhesive = attraction > max(sigma_jump * nz, ratio * fmax)
    retract = po > max(sigma * nz, 0.1 * fmax)
    return AdhesionCheck(attraction, po, fmax, nz, bool(adhesive), bool(retract))
