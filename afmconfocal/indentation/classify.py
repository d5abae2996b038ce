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

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from afmconfocal.adhesion.retract import find_pull_off
from afmconfocal.indentation.curve import approach_arrays
from afmconfocal.indentation.fit import IndentationError, _baselines
from afmconfocal.io.errors import LoaderError
from afmconfocal.io.records import Curve

__all__ = ["AdhesionCheck", "adhesion_check", "adhesion_checks", "JUMP_RATIO", "JUMP_SIGMA"]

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
        The approach cannot be read (no extend segment, spring constant or channel, fewer
        than 10 finite points).
    """
    out = adhesion_checks([curve], ratio=ratio, sigma_jump=sigma_jump, sigma=sigma)[0]
    if isinstance(out, IndentationError):
        raise out
    return out


def adhesion_checks(curves: Sequence[Curve], *, ratio: float = JUMP_RATIO,
                    sigma_jump: float = JUMP_SIGMA, sigma: float = 5.0
                    ) -> list[AdhesionCheck | IndentationError]:
    """:func:`adhesion_check` for many curves, the baselines fitted all at once.

    Returns
    -------
    list
        Per curve its :class:`AdhesionCheck`, or the :class:`IndentationError` why not.
    """
    out: list[AdhesionCheck | IndentationError] = []
    good = []
    for c in curves:
        try:
            h, f, _, hname = approach_arrays(c)
        except IndentationError as exc:
            out.append(exc)
            continue
        ok = np.isfinite(h) & np.isfinite(f)
        if ok.sum() < 10:
            out.append(IndentationError(f"{c!r}: fewer than 10 finite approach points"))
            continue
        out.append(None)  # type: ignore[arg-type]  # filled below
        good.append((len(out) - 1, c, h[ok], f[ok], hname))
    if not good:
        return out
    m = max(g[2].size for g in good)
    H = np.zeros((len(good), m))
    F = np.zeros((len(good), m))
    valid = np.zeros((len(good), m), bool)
    for j, (_, _, h, f, _) in enumerate(good):
        H[j, : h.size], F[j, : f.size], valid[j, : h.size] = h, f, True
    slope, off, ref, noise, _, i_max, _ = _baselines(H, F, valid, sigma)
    for j, (k, c, h, f, hname) in enumerate(good):
        s, o, r, nz = float(slope[j]), float(off[j]), float(ref[j]), float(noise[j])
        fc = f - o - s * (h - r)
        fmax = float(fc.max())
        attraction = max(-float(fc[: int(i_max[j]) + 1].min()), 0.0)
        po = _pull_off(c, hname, o, s, r, sigma * max(nz, 1e-15))
        adhesive = attraction > max(sigma_jump * nz, ratio * fmax)
        retract = po > max(sigma * nz, 0.1 * fmax)
        out[k] = AdhesionCheck(attraction, po, fmax, nz, bool(adhesive), bool(retract))
    return out


def _pull_off(curve: Curve, hname: str, o: float, s: float, r: float, thr: float) -> float:
    """Retract pull-off below the approach baseline line o + s(h − r), N (0: no retract)."""
    kinds = curve.kinds
    i = kinds.index("extend")
    ret = next((seg for seg in curve.segments[i + 1:] if seg.kind == "retract"), None)
    if ret is None or "vDeflection" not in ret.channel_names or hname not in ret.channel_names:
        return 0.0
    try:
        hr = np.asarray(ret.channels[hname], dtype=float)
        fr = np.asarray(ret.channel("vDeflection", "force"), dtype=float)
    except (LoaderError, ValueError):
        return 0.0
    ok = np.isfinite(hr) & np.isfinite(fr)
    hr, fr = hr[ok], fr[ok]
    if fr.size < 10:
        return 0.0
    frc = fr - o - s * (hr - r)
    p = find_pull_off(hr, frc, threshold_N=thr)
    if p.detached and p.force_raw_N > thr and p.tail_offset_N != 0.0:
        p = find_pull_off(hr, frc - p.tail_offset_N, threshold_N=thr)
    return max(p.force_raw_N, 0.0)
