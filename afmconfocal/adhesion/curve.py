"""Normal adhesion of a loaded :class:`~afmconfocal.io.records.Curve`.

Segments: the approach is the first ``extend`` segment, the retract the first
``retract`` segment after it (pauses may sit between). Channels: force from
``vDeflection`` (N, default calibrated slot), height by the name priority of
:data:`~afmconfocal.adhesion.contact.HEIGHT_PRIORITY` (``measuredHeight``,
``capacitiveSensorHeight``, ``strainGaugeHeight``, then piezo ``height``).
"""

from __future__ import annotations

import numpy as np

from afmconfocal.adhesion.analysis import AdhesionError, AdhesionResult, analyse_adhesion_arrays
from afmconfocal.adhesion.contact import select_height_channel
from afmconfocal.io.errors import LoaderError
from afmconfocal.io.records import Curve, Segment

__all__ = ["analyse_adhesion", "approach_and_retract"]


def approach_and_retract(curve: Curve) -> tuple[Segment, Segment]:
    """The first ``extend`` segment and the first ``retract`` segment after it.

    Raises
    ------
    AdhesionError
        No extend or no retract segment.
    """
    kinds = curve.kinds
    if "extend" not in kinds:
        raise AdhesionError(f"{curve!r}: no extend (approach) segment; segments: {kinds}")
    i = kinds.index("extend")
    for seg in curve.segments[i + 1:]:
        if seg.kind == "retract":
            return curve.segments[i], seg
    raise AdhesionError(f"{curve!r}: no retract segment after the approach; segments: {kinds}")


def _force(seg: Segment, k_override: float | None, what: str) -> np.ndarray:
    if "vDeflection" not in seg.channel_names:
        raise AdhesionError(f"{what} segment {seg.index}: no vDeflection channel "
                            f"(channels: {list(seg.channel_names)})")
    try:
        if k_override is not None:
            return np.asarray(seg.channel("vDeflection", "distance")) * k_override
        return np.asarray(seg.channel("vDeflection", "force"))
    except LoaderError as exc:
        raise AdhesionError(f"{what} segment {seg.index}: cannot read vDeflection as force: "
                            f"{exc}") from exc


def analyse_adhesion(curve: Curve, *, radius: float, model: str = "jkr", z0: float = 0.3e-9,
                     poisson_ratio: float = 0.5, spring_constant: float | None = None
                     ) -> AdhesionResult:
    """Normal adhesion (pull-off, W_ad, JKR moduli, work of separation) of one curve.

    Parameters
    ----------
    curve : Curve
        A loaded force curve with an extend and a retract segment.
    radius : float
        Probe radius R, m.
    model : {"jkr", "jkr_displacement", "dmt"}
        Pull-off → W_ad: F_ad = 1.5πWR (load-controlled JKR, default), (5/6)πWR
        (displacement-controlled JKR) or 2πWR (DMT).
    z0 : float
        Equilibrium separation of the Tabor parameter, m (0.3 nm).
    poisson_ratio : float
        Sample Poisson ratio, for E = E*(1 − ν²).
    spring_constant : float, optional
        Override of the file's spring constant, N/m (the force is then
        ``vDeflection`` distance × k; needs the sensitivity in the file).

    Returns
    -------
    AdhesionResult
        See :class:`~afmconfocal.adhesion.analysis.AdhesionResult`; flags in
        :data:`~afmconfocal.adhesion.analysis.FLAGS`.

    Raises
    ------
    AdhesionError
        No approach or retract segment, no spring constant, no vDeflection or
        height channel, or a channel without finite values (a ``ValueError``).
    """
    app, ret = approach_and_retract(curve)
    k = spring_constant if spring_constant is not None else curve.spring_constant
    if k is None:
        raise AdhesionError(f"{curve!r}: spring constant missing; load with "
                            "afmconfocal.load(path, spring_constant=K) or pass spring_constant=K")
    try:
        hname = select_height_channel(app.channel_names, ret.channel_names)
    except ValueError as exc:
        raise AdhesionError(f"{curve!r}: {exc}") from exc
    try:
        ha, hr = app.channels[hname], ret.channels[hname]
    except LoaderError as exc:
        raise AdhesionError(f"{curve!r}: cannot read height channel {hname!r}: {exc}") from exc
    fa = _force(app, spring_constant, "approach")
    fr = _force(ret, spring_constant, "retract")
    return analyse_adhesion_arrays(ha, fa, hr, fr, spring_constant=float(k), radius=radius,
                                   model=model, z0=z0, poisson_ratio=poisson_ratio,
                                   height_channel=hname)
