"""Typed records every force-curve loader returns.

A file gives a sequence of :class:`Curve`; a curve holds ordered
:class:`Segment` objects and :class:`CurveMetadata`. Each segment exposes
``segment.channels`` — a read-only mapping from channel name to a numpy array
in SI units in the channel's default calibrated slot — and
``segment.channel(name, slot)`` for any other slot. Arrays are decoded on first
access and cached.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Protocol

import numpy as np

from afmconfocal.io.errors import LoaderError

__all__ = [
    "SegmentSettings",
    "CurveMetadata",
    "ChannelSource",
    "Segment",
    "Curve",
    "CurveList",
    "SEGMENT_KINDS",
]

#: The values of :attr:`Segment.kind`.
SEGMENT_KINDS = ("extend", "retract", "pause", "other")


@dataclass(frozen=True)
class SegmentSettings:
    """The planned settings and recorded extent of one segment.

    Attributes
    ----------
    kind : str
        ``extend``, ``retract``, ``pause`` or ``other``.
    style : str or None
        The style as written in the file.
    segment_type : str or None
        The instrument's segment type, e.g. ``z-extend-force``, ``constant-force-pause``.
    num_points : int
        Points recorded according to the header.
    planned_num_points : int or None
        Points planned in the settings.
    duration : float or None
        Recorded duration, s.
    planned_duration : float or None
        Planned duration, s.
    z_start, z_end : float or None
        Planned z range, m (relative to the approach start).
    speed : float or None
        Planned z speed ``|z_end - z_start| / planned_duration``, m/s (0 for pauses).
    setpoint_V : float or None
        Setpoint as written (volts of vDeflection for relative force settings).
    setpoint_N : float or None
        Setpoint in N (``setpoint_V · sensitivity · spring constant``) when calibrated.
    timestamp : datetime or None
        Start time of the segment.
    baseline_V : float or None
        vDeflection baseline measured before the segment, V.
    x_start, x_end : float or None
        Planned lateral stage move, m (afmconfocal's ``x-start``/``x-end`` keys).
    lateral_speed : float or None
        ``|x_end - x_start| / planned_duration``, m/s.
    """

    kind: str
    style: str | None = None
    segment_type: str | None = None
    num_points: int = 0
    planned_num_points: int | None = None
    duration: float | None = None
    planned_duration: float | None = None
    z_start: float | None = None
    z_end: float | None = None
    speed: float | None = None
    setpoint_V: float | None = None
    setpoint_N: float | None = None
    timestamp: datetime | None = None
    baseline_V: float | None = None
    x_start: float | None = None
    x_end: float | None = None
    lateral_speed: float | None = None


@dataclass(frozen=True)
class CurveMetadata:
    """Metadata of one curve, with explicit keys and SI units.

    Attributes
    ----------
    path : str
        Source file.
    format : str
        Format name in the loader registry (``jpk-force``, ``jpk-force-map``,
        ``jpk-qi-data``, ``jpk-qi-series``, ``jpk-txt``).
    curve_index : int
        Position of the curve in the sequence the loader returned.
    index_folder : int or None
        The curve's ``index/<i>`` folder in a map or QI file.
    spring_constant : float or None
        Cantilever spring constant, N/m (None when neither file nor user gives it).
    sensitivity : float or None
        Deflection sensitivity, m/V.
    calibration_source : dict
        ``{"spring_constant": "file"|"override"|None, "sensitivity": ...}``.
    position : tuple of float or None
        (x, y) position of the curve, m.
    position_index : int or None
        Position index as stored in the file (serpentine order when back-and-forth).
    grid_index : tuple of int or None
        (column, row) of the curve in the map grid.
    grid_shape : tuple of int or None
        (columns, rows) of the map grid.
    grid_size : tuple of float or None
        (width, height) of the map grid, m.
    timestamp : datetime or None
        Start time of the first segment.
    instrument, software, file_format_version : str or None
        As written in the file.
    """

    path: str
    format: str
    curve_index: int = 0
    index_folder: int | None = None
    spring_constant: float | None = None
    sensitivity: float | None = None
    calibration_source: dict[str, str | None] = field(default_factory=dict)
    position: tuple[float, float] | None = None
    position_index: int | None = None
    grid_index: tuple[int, int] | None = None
    grid_shape: tuple[int, int] | None = None
    grid_size: tuple[float, float] | None = None
    timestamp: datetime | None = None
    instrument: str | None = None
    software: str | None = None
    file_format_version: str | None = None


class ChannelSource(Protocol):
    """What a loader provides for one segment's channels (decoded lazily)."""

    def names(self) -> tuple[str, ...]:
        """Channels whose data is present."""
        ...

    def slots(self, name: str) -> tuple[str, ...]:
        """Defined slots of ``name``, the base slot first."""
        ...

    def default_slot(self, name: str) -> str:
        """The calibrated slot ``segment.channels`` returns."""
        ...

    def unit(self, name: str, slot: str) -> str:
        """Unit of ``name`` in ``slot``."""
        ...

    def values(self, name: str, slot: str) -> np.ndarray:
        """Decode ``name`` in ``slot`` (raises a :class:`~afmconfocal.io.errors.LoaderError`)."""
        ...


class _ChannelMapping(Mapping[str, np.ndarray]):
    """Read-only, lazily decoded mapping of channel name → default-slot array."""

    def __init__(self, segment: Segment) -> None:
        self._segment = segment

    def __getitem__(self, name: str) -> np.ndarray:
        return self._segment.channel(name)

    def __iter__(self) -> Iterator[str]:
        return iter(self._segment.channel_names)

    def __len__(self) -> int:
        return len(self._segment.channel_names)

    def __repr__(self) -> str:
        return f"<channels {list(self._segment.channel_names)}>"


class Segment:
    """One segment of a force curve (extend, retract, pause or other).

    Parameters
    ----------
    index : int
        Position of the segment in the curve.
    settings : SegmentSettings
        Planned settings and recorded extent.
    source : ChannelSource
        Decoder of the channel data.
    properties : dict, optional
        The raw header properties of the segment (after link resolution).
    """

    def __init__(
        self,
        index: int,
        settings: SegmentSettings,
        source: ChannelSource,
        properties: dict[str, str] | None = None,
    ) -> None:
        self.index = index
        self.settings = settings
        self._source = source
        self.properties = properties or {}
        self._cache: dict[tuple[str, str], np.ndarray] = {}

    @property
    def kind(self) -> str:
        """``extend``, ``retract``, ``pause`` or ``other``."""
        return self.settings.kind

    @property
    def num_points(self) -> int:
        """Points recorded according to the header."""
        return self.settings.num_points

    @property
    def channel_names(self) -> tuple[str, ...]:
        """Names of the channels whose data is present in this segment."""
        return self._source.names()

    @property
    def channels(self) -> Mapping[str, np.ndarray]:
        """Mapping channel name → array in SI units in the default calibrated slot."""
        return _ChannelMapping(self)

    def slots(self, name: str) -> tuple[str, ...]:
        """Defined calibration slots of channel ``name`` (base slot first)."""
        return self._source.slots(name)

    def default_slot(self, name: str) -> str:
        """The slot :attr:`channels` returns for ``name``."""
        return self._source.default_slot(name)

    def unit(self, name: str, slot: str | None = None) -> str:
        """Unit of channel ``name`` in ``slot`` (default slot when None)."""
        return self._source.unit(name, slot or self.default_slot(name))

    def channel(self, name: str, slot: str | None = None) -> np.ndarray:
        """Channel ``name`` in calibration ``slot`` (e.g. ``volts``, ``nominal``,
        ``calibrated``, ``distance``, ``force``); the default calibrated slot when None.

        The returned array is read-only and cached.

        Raises
        ------
        MissingChannelError
            The channel is not in the segment or its data file is absent.
        MissingCalibrationError
            The slot needs a spring constant or sensitivity the file lacks.
        TruncatedDataError, EmptySegmentError, CorruptFileError
            Damaged data.
        """
        slot = slot or self._source.default_slot(name)
        key = (name, slot)
        arr = self._cache.get(key)
        if arr is None:
            arr = np.asarray(self._source.values(name, slot), dtype=float)
            arr.flags.writeable = False
            self._cache[key] = arr
        return arr

    @property
    def time(self) -> np.ndarray:
        """Segment time at bin centres, ``t_i = (i + 0.5)·duration/num_points``, s.

        One value per point of the first readable channel (the header's count sets
        the spacing; a count of 0 beside channel data, a damaged header, gives the
        points of the channel over the duration). No readable channel: no time axis
        (a damaged header's count alone is never allocated).
        """
        n = self.settings.num_points
        d = self.settings.duration
        if d is None or not np.isfinite(d):
            return np.zeros(0)
        names = self.channel_names
        m = 0
        for name in names:
            try:
                m = len(self.channel(name))
                break
            except LoaderError:  # damaged or truncated: the next channel
                continue
        if not m:
            return np.zeros(0)
        return (np.arange(m) + 0.5) * (d / (n or m))

    def __repr__(self) -> str:
        return (f"<Segment {self.index} {self.kind}: {self.num_points} points, "
                f"channels {list(self.channel_names)}>")


class Curve:
    """One force curve: ordered segments and metadata."""

    def __init__(self, segments: Sequence[Segment], metadata: CurveMetadata,
                 properties: dict[str, str] | None = None) -> None:
        self.segments = tuple(segments)
        self.metadata = metadata
        self.properties = properties or {}

    def __len__(self) -> int:
        return len(self.segments)

    def __getitem__(self, i: int) -> Segment:
        return self.segments[i]

    def __iter__(self) -> Iterator[Segment]:
        return iter(self.segments)

    def segments_of(self, kind: str) -> tuple[Segment, ...]:
        """All segments of ``kind`` (``extend``, ``retract``, ``pause``, ``other``)."""
        return tuple(s for s in self.segments if s.kind == kind)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The segment kinds in order."""
        return tuple(s.kind for s in self.segments)

    @property
    def spring_constant(self) -> float | None:
        """Spring constant, N/m."""
        return self.metadata.spring_constant

    @property
    def sensitivity(self) -> float | None:
        """Deflection sensitivity, m/V."""
        return self.metadata.sensitivity

    def __repr__(self) -> str:
        return (f"<Curve {self.metadata.curve_index} of {self.metadata.path}: "
                f"{'/'.join(self.kinds)}>")


class CurveList(Sequence[Curve]):
    """The curves of one file, built on first access (maps are not decoded on open).

    Parameters
    ----------
    count : int
        Number of curves.
    build : callable
        ``build(i) -> Curve``.
    close : callable, optional
        Releases the underlying file.
    """

    def __init__(self, count: int, build, close=None, path: str = "") -> None:
        self._count = count
        self._build = build
        self._close = close
        self._curves: dict[int, Curve] = {}
        self.path = path

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._count))]
        if i < 0:
            i += self._count
        if not 0 <= i < self._count:
            raise IndexError(f"curve {i} out of range ({self._count} curves)")
        c = self._curves.get(i)
        if c is None:
            c = self._curves[i] = self._build(i)
        return c

    def close(self) -> None:
        """Close the underlying file (curves already built stay usable for cached data)."""
        if self._close is not None:
            self._close()
            self._close = None

    def __enter__(self) -> CurveList:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<CurveList of {self._count} curves from {self.path}>"
