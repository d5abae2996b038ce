"""Instrument-file loaders: files in, typed records out (SI units).

``load(path, **calibration_overrides)`` recognises a force-curve file by its
content and returns a sequence of :class:`~afmconfocal.io.records.Curve`.
Errors are the documented :mod:`afmconfocal.io.errors` types.
"""

from __future__ import annotations

from pathlib import Path

from afmconfocal.io.errors import (
    CorruptFileError,
    EmptySegmentError,
    LoaderError,
    MissingCalibrationError,
    MissingChannelError,
    TruncatedDataError,
    TruncatedDataWarning,
    UnknownFormatError,
    UnknownSlotError,
)
from afmconfocal.io.records import Curve, CurveList, CurveMetadata, Segment, SegmentSettings
from afmconfocal.io.registry import FORMATS, detect_format
from afmconfocal.io.stack import load_stack

__all__ = [
    "load",
    "load_stack",
    "detect_format",
    "FORMATS",
    "Curve",
    "CurveList",
    "CurveMetadata",
    "Segment",
    "SegmentSettings",
    "LoaderError",
    "UnknownFormatError",
    "CorruptFileError",
    "MissingCalibrationError",
    "MissingChannelError",
    "TruncatedDataError",
    "EmptySegmentError",
    "UnknownSlotError",
    "TruncatedDataWarning",
]


def load(
    path: str | Path,
    *,
    spring_constant: float | None = None,
    sensitivity: float | None = None,
    allow_truncated: bool = False,
) -> CurveList:
    """Load a force-curve file, recognised by content.

    Parameters
    ----------
    path : str or Path
        A JPK ``.jpk-force``, ``.jpk-force-map``, ``.jpk-qi-data``,
        ``.jpk-qi-series`` file or a JPK Data Processing text export.
    spring_constant : float, optional
        Cantilever spring constant, N/m. Overrides the file's value, or supplies
        it when the file has none.
    sensitivity : float, optional
        Deflection sensitivity, m/V. Overrides or supplies the file's value.
    allow_truncated : bool, default False
        Read data blocks shorter than their header says (warning) instead of
        raising :class:`TruncatedDataError`.

    Returns
    -------
    CurveList
        A sequence of curves: one for a single curve, one per curve for a map or QI
        file. Map curves are built, and all data decoded, only when accessed.

    Raises
    ------
    LoaderError
        Or one of its documented subclasses, naming the file (and channel).

    Examples
    --------
    >>> curves = load("sample_data/adhesion_jkr.jpk-force")  # doctest: +SKIP
    >>> seg = curves[0].segments_of("extend")[0]             # doctest: +SKIP
    >>> force_N = seg.channels["vDeflection"]                 # doctest: +SKIP
    >>> volts = seg.channel("vDeflection", "volts")           # doctest: +SKIP
    """
    spec = detect_format(path)
    return spec.load(path, spring_constant=spring_constant, sensitivity=sensitivity,
                     allow_truncated=allow_truncated)
