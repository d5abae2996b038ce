"""Indentation fits of loaded :class:`~afmconfocal.io.records.Curve` objects.

The approach is the first ``extend`` segment; force from ``vDeflection`` (N, the
calibrated slot, or distance × k for a spring-constant override), height by the
project's name priority :data:`~afmconfocal.adhesion.contact.HEIGHT_PRIORITY`
(``measuredHeight``, ``capacitiveSensorHeight``, ``strainGaugeHeight``, piezo ``height``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from afmconfocal.adhesion.contact import select_height_channel
from afmconfocal.indentation.fit import (
    IndentationError,
    IndentationFit,
    IndentationOptions,
    fit_approaches,
    resolve_options,
)
from afmconfocal.io.errors import LoaderError
from afmconfocal.io.records import Curve

__all__ = ["approach_arrays", "fit_indentation", "fit_curves"]


def approach_arrays(curve: Curve, *, spring_constant: float | None = None
                    ) -> tuple[np.ndarray, np.ndarray, float, str]:
    """Measured height (m), force (N), spring constant (N/m) and height channel of the approach.

    Raises
    ------
    IndentationError
        No extend segment, no spring constant, or no usable vDeflection / height channel.
    """
    kinds = curve.kinds
    if "extend" not in kinds:
        raise IndentationError(f"{curve!r}: no extend (approach) segment; segments: {kinds}")
    seg = curve.segments[kinds.index("extend")]
    k = spring_constant if spring_constant is not None else curve.spring_constant
    if k is None:
        raise IndentationError(f"{curve!r}: spring constant missing; load with "
                               "afmconfocal.load(path, spring_constant=K)")
    if "vDeflection" not in seg.channel_names:
        raise IndentationError(f"{curve!r}: approach segment {seg.index} has no vDeflection "
                               f"channel (channels: {list(seg.channel_names)})")
    try:
        hname = select_height_channel(seg.channel_names)
        h = np.asarray(seg.channels[hname], dtype=float)
        if spring_constant is not None:
            f = np.asarray(seg.channel("vDeflection", "distance"), dtype=float) * k
        else:
            f = np.asarray(seg.channel("vDeflection", "force"), dtype=float)
    except (LoaderError, ValueError) as exc:
        raise IndentationError(f"{curve!r}: cannot read the approach: {exc}") from exc
    return h, f, float(k), hname


def fit_indentation(curve: Curve, options: IndentationOptions | None = None, *,
                    spring_constant: float | None = None, **option_values) -> IndentationFit:
    """Young's modulus and contact point of one curve's approach.

    Parameters
    ----------
    curve : Curve
        A loaded force curve with an extend segment.
    options : IndentationOptions, optional
        All settings; or give them as keywords (``radius_m=…, model=…``).
    spring_constant : float, optional
        Override of the file's spring constant, N/m.

    Returns
    -------
    IndentationFit
    """
    options = resolve_options(options, option_values)
    h, f, k, _ = approach_arrays(curve, spring_constant=spring_constant)
    return fit_approaches([h], [f], k, options)[0]


def fit_curves(curves: Sequence[Curve], options: IndentationOptions, *,
               spring_constant: float | None = None
               ) -> list[IndentationFit | IndentationError]:
    """Fit many curves (a force map, a QI series) in one vectorised fit.

    Returns
    -------
    list
        Per curve, in order: its :class:`IndentationFit`, or the
        :class:`IndentationError` that kept it from being fitted.
    """
    out: list[IndentationFit | IndentationError] = []
    hs, fs, ks, where = [], [], [], []
    for i, c in enumerate(curves):
        try:
            h, f, k, _ = approach_arrays(c, spring_constant=spring_constant)
        except IndentationError as exc:
            out.append(exc)
            continue
        out.append(None)  # type: ignore[arg-type]  # filled below
        hs.append(h)
        fs.append(f)
        ks.append(k)
        where.append(i)
    for i, r in zip(where, fit_approaches(hs, fs, ks, options) if hs else [], strict=True):
        out[i] = r
    return out
