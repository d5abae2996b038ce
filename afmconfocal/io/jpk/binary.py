"""Curves and segments from JPK binary force files (all four zip types).

Curves are built on access; a segment's channels decode on first access.
Channel data follow the rules of ``reference/jpk-formats.md`` §§3–9: the
encoder gives volts (or the base unit), the conversion-set chain the
calibrated slots; raster channels are generated from ``start``/``step``.
"""

from __future__ import annotations

import warnings
from datetime import datetime
from pathlib import Path

import numpy as np

from afmconfocal.io import limits
from afmconfocal.io.errors import (
    CorruptFileError,
    EmptySegmentError,
    HeaderMismatchWarning,
    MissingCalibrationError,
    MissingChannelError,
    SizeLimitError,
    TruncatedDataError,
    TruncatedDataWarning,
    UnknownSlotError,
    malformed,
)
from afmconfocal.io.jpk.archive import JPKArchive
from afmconfocal.io.jpk.conversion import ConversionSet, Encoding, parse_channel
from afmconfocal.io.properties import to_bool, to_number
from afmconfocal.io.records import Curve, CurveList, CurveMetadata, Segment, SegmentSettings

__all__ = ["read_jpk_binary", "grid_index_from_position_index", "calibration_hint"]

_FSH = "force-segment-header."
DEFLECTION = "vDeflection"
#: Upper bound on the points of one segment (a larger count means a damaged header).
MAX_POINTS = 2**31


def calibration_hint(missing: tuple[str, ...]) -> str:
    """How to supply missing calibration values (API keyword and CLI flag)."""
    parts = []
    if "sensitivity" in missing:
        parts.append("sensitivity: afmconfocal.load(path, sensitivity=S_m_per_V) or "
                     "--sensitivity S (m/V)")
    if "spring constant" in missing:
        parts.append("spring constant: afmconfocal.load(path, spring_constant=K_N_per_m) or "
                     "--spring-constant K (N/m)")
    return "; supply " + " and ".join(parts)


def parse_timestamp(text: str | None) -> datetime | None:
    """Parse a JPK time stamp such as ``2016-03-31 17:51:14.543 +0200``."""
    if not text:
        return None
    for fmt in ("%Y-%m-%d %H:%M:%S.%f %z", "%Y-%m-%d %H:%M:%S %z", "%Y-%m-%d %H:%M:%S.%f"):
        try:
            return datetime.strptime(text.strip(), fmt)
        except ValueError:
            continue
    return None


def grid_index_from_position_index(index: int, columns: int, back_and_forth: bool
                                   ) -> tuple[int, int]:
    """(column, row) of a map curve from its stored position index.

    With ``back_and_forth`` the index is serpentine: odd rows run right to left.
    """
    row, k = divmod(int(index), int(columns))
    col = columns - 1 - k if (back_and_forth and row % 2 == 1) else k
    return col, row


class _Calibration:
    """Spring constant and sensitivity of one curve, with their source."""

    def __init__(self, conv: ConversionSet | None, spring_constant: float | None,
                 sensitivity: float | None) -> None:
        s_file = k_file = None
        if conv is not None:
            d = conv.slots.get("distance")
            f = conv.slots.get("force")
            if d is not None and d.defined and d.scaling is not None:
                s_file = d.scaling.multiplier
            if (f is not None and f.defined and f.scaling is not None
                    and s_file is not None and f.base == "distance"):
                k_file = f.scaling.multiplier
        self.sensitivity = sensitivity if sensitivity is not None else s_file
        self.spring_constant = spring_constant if spring_constant is not None else k_file
        self.source = {
            "sensitivity": "override" if sensitivity is not None else (
                "file" if s_file is not None else None),
            "spring_constant": "override" if spring_constant is not None else (
                "file" if k_file is not None else None),
        }
        self._override_s = sensitivity
        self._override_k = spring_constant

    def patch(self, conv: ConversionSet) -> ConversionSet:
        """Inject the overrides into a vDeflection conversion set."""
        if self._override_s is not None:
            conv = conv.with_multiplier("distance", self._override_s, conv.base, "m")
        if self._override_k is not None:
            conv = conv.with_multiplier("force", self._override_k, "distance", "N")
        return conv


class _JPKChannels:
    """Lazy channel decoder of one segment (implements ChannelSource)."""

    def __init__(self, archive: JPKArchive, seg_prefix: str, props: dict[str, str],
                 entries: list[str], seg_index: int, num_points: int,
                 calibration: _Calibration, allow_truncated: bool) -> None:
        self._archive = archive
        self._prefix = seg_prefix
        self._props = props
        self._seg = seg_index
        self._n = num_points
        self._cal = calibration
        self._allow_truncated = allow_truncated
        self._parsed: dict[str, tuple[Encoding, ConversionSet]] = {}
        self._base: dict[str, np.ndarray] = {}
        listed = props.get("channels.list", "").split()
        files = {e[len(seg_prefix):] for e in entries if e.endswith(".dat")}
        self.listed = tuple(listed)
        present = []
        for c in listed:
            if self._data_file(c) in files or self._is_raster(c):
                present.append(c)
        # channel files not named in channels.list (rare): take them too, by name, when
        # the header describes them; a stray member it does not describe is ignored
        for f in sorted(files):
            c = f.rsplit("/", 1)[-1][:-4]
            if c not in present and c not in listed:
                if any(k.startswith(f"channel.{c}.") for k in props):
                    present.append(c)
                else:
                    warnings.warn(f"{archive.path}: segment {seg_index}: {seg_prefix}{f} is "
                                  "not described by the segment header; ignored",
                                  HeaderMismatchWarning, stacklevel=5)
        self._names = tuple(present)

    def _data_file(self, c: str) -> str:
        return self._props.get(f"channel.{c}.data.file.name") or f"channels/{c}.dat"

    def _is_raster(self, c: str) -> bool:
        t = self._props.get(f"channel.{c}.data.type") or self._props.get(f"channel.{c}.type") or ""
        return t.startswith("raster")

    def names(self) -> tuple[str, ...]:
        return self._names

    def _check(self, name: str) -> None:
        if name not in self._names:
            if name in self.listed:
                raise MissingChannelError(
                    f"listed in channels.list but its data file {self._data_file(name)!r} is "
                    "absent from the archive", path=self._archive.path, channel=name,
                    segment=self._seg)
            raise MissingChannelError(
                f"no such channel; present: {', '.join(self._names) or 'none'}",
                path=self._archive.path, channel=name, segment=self._seg)

    def _parse(self, name: str) -> tuple[Encoding, ConversionSet]:
        got = self._parsed.get(name)
        if got is None:
            self._check(name)
            try:
                enc, conv = parse_channel(self._props, name)
            except ValueError as exc:
                raise CorruptFileError(str(exc), path=self._archive.path, channel=name,
                                       segment=self._seg) from None
            if name == DEFLECTION:
                conv = self._cal.patch(conv)
            got = self._parsed[name] = (enc, conv)
        return got

    def slots(self, name: str) -> tuple[str, ...]:
        with malformed(self._archive.path, channel=name, segment=self._seg):
            return self._parse(name)[1].names()

    def default_slot(self, name: str) -> str:
        with malformed(self._archive.path, channel=name, segment=self._seg):
            conv = self._parse(name)[1]
        if name == DEFLECTION:
            return "force"
        return conv.default if conv.is_defined(conv.default) else conv.base

    def unit(self, name: str, slot: str) -> str:
        conv = self._parse(name)[1]
        if name == DEFLECTION and slot in ("force", "distance"):
            return "N" if slot == "force" else "m"
        return conv.unit(slot)

    def _read_base(self, name: str) -> np.ndarray:
        base = self._base.get(name)
        if base is not None:
            return base
        enc, _ = self._parse(name)
        n = self._n
        n_ch = to_number(self._props.get(f"channel.{name}.data.num-points"))
        if n_ch is not None:
            n = int(n_ch)
        path = self._archive.path
        if n < 0 or n > MAX_POINTS:
            raise CorruptFileError(f"implausible point count {n}", path=path, channel=name,
                                   segment=self._seg)
        if enc.raster is not None:
            start, step = enc.raster
            real = self._real_length(name)
            if real is not None and n != real:  # the data's count, never the header's alone
                warnings.warn(f"{path}: segment {self._seg}: raster channel {name!r} declares "
                              f"{n} points, the data channels hold {real}; {real} used",
                              HeaderMismatchWarning, stacklevel=4)
                n = real
            if real is None and 8 * n > limits.cap("array_bytes"):
                raise SizeLimitError(f"raster channel declares {n:,} points and the segment "
                                     "has no data channel to check them against "
                                     + limits.hint("array_bytes"), path=path, channel=name,
                                     segment=self._seg)
            base = start + np.arange(n) * step
        else:
            entry = self._prefix + self._data_file(name)
            data = self._archive.read(entry, channel=name, segment=self._seg)
            item = enc.dtype.itemsize
            if len(data) % item:
                raise CorruptFileError(
                    f"{entry}: {len(data)} bytes is not a whole number of {enc.data_type} "
                    f"values ({item} bytes each)", path=path, channel=name, segment=self._seg)
            m = len(data) // item
            if n == 0 and m > 0:  # a count of 0 beside data: the header's mistake
                warnings.warn(f"{path}: segment {self._seg}: {entry} holds {m} values, the "
                              "header says 0; the values are read", HeaderMismatchWarning,
                              stacklevel=4)
                n = m
            if m != n:
                msg = (f"{entry} holds {m} values but the header promises {n} "
                       f"({'truncated' if m < n else 'extra data'})")
                if not self._allow_truncated:
                    raise TruncatedDataError(
                        msg + "; pass allow_truncated=True to read what is there",
                        path=path, channel=name, segment=self._seg)
                warnings.warn(f"{path}: segment {self._seg}: {msg}", TruncatedDataWarning,
                              stacklevel=4)
            raw = np.frombuffer(data, dtype=enc.dtype)
            if enc.encoder is not None:
                base = raw * enc.encoder.multiplier + enc.encoder.offset
            else:
                base = raw.astype(np.float64)
        if base.size == 0:
            raise EmptySegmentError("segment holds no data points", path=path, channel=name,
                                    segment=self._seg)
        self._base[name] = base
        return base

    def _real_length(self, raster: str) -> int | None:
        """Points of the segment's first data (non-raster) channel: what a raster
        channel's declared count must match (None when the segment has none)."""
        for c in self._names:
            if c != raster and not self._is_raster(c):
                return len(self._read_base(c))
        return None

    def values(self, name: str, slot: str) -> np.ndarray:
        with malformed(self._archive.path, channel=name, segment=self._seg):
            return self._values(name, slot)

    def _values(self, name: str, slot: str) -> np.ndarray:
        enc, conv = self._parse(name)
        if slot not in conv.names() and slot != conv.base:
            if name == DEFLECTION and slot in ("distance", "force"):
                missing = ("sensitivity",) if not conv.is_defined("distance") else ()
                if slot == "force" and not conv.is_defined("force"):
                    missing = missing + ("spring constant",)
                names = " and ".join(missing)
                raise MissingCalibrationError(
                    f"{names} missing: vDeflection slot {slot!r} is not defined in the file"
                    + calibration_hint(missing), missing=missing, path=self._archive.path,
                    channel=name, segment=self._seg)
            raise UnknownSlotError(
                f"slot {slot!r} is not defined; defined slots: {', '.join(conv.names())}",
                path=self._archive.path, channel=name, segment=self._seg)
        base = self._read_base(name)
        if slot == conv.base:
            return base
        try:
            return conv.apply(base, slot)
        except KeyError as exc:  # an intermediate slot is undefined
            raise UnknownSlotError(f"slot {slot!r} needs undefined slot {exc}",
                                   path=self._archive.path, channel=name,
                                   segment=self._seg) from None


def _settings(props: dict[str, str], cal: _Calibration) -> SegmentSettings:
    g = props.get
    style = g(_FSH + "settings.style") or g(_FSH + "settings.segment-settings.style")
    kind = style if style in ("extend", "retract", "pause") else "other"
    seg_type = g(_FSH + "settings.segment-settings.type")
    if kind == "other" and seg_type:
        for k in ("extend", "retract", "pause"):
            if k in seg_type:
                kind = k
                break
    n = to_number(g(_FSH + "num-points"))
    planned_n = to_number(g(_FSH + "settings.segment-settings.num-points")
                          or g(_FSH + "expected-num-points"))
    duration = to_number(g(_FSH + "duration"))
    planned = to_number(g(_FSH + "settings.segment-settings.duration")
                        or g(_FSH + "expected-duration"))
    z0 = to_number(g(_FSH + "settings.segment-settings.z-start"))
    z1 = to_number(g(_FSH + "settings.segment-settings.z-end"))
    if kind == "pause":
        speed = 0.0
    elif z0 is not None and z1 is not None and planned:
        speed = abs(z1 - z0) / planned
    else:
        speed = None
    sp = to_number(g(_FSH + "settings.segment-settings.setpoint"))
    sp_n = (sp * cal.sensitivity * cal.spring_constant
            if sp is not None and cal.sensitivity is not None and cal.spring_constant is not None
            else None)
    x0 = to_number(g(_FSH + "settings.segment-settings.x-start"))
    x1 = to_number(g(_FSH + "settings.segment-settings.x-end"))
    lateral = abs(x1 - x0) / planned if x0 is not None and x1 is not None and planned else None
    return SegmentSettings(
        baseline_V=to_number(g(_FSH + "baseline.baseline")), x_start=x0, x_end=x1,
        lateral_speed=lateral,
        kind=kind, style=style, segment_type=seg_type, num_points=int(n or 0),
        planned_num_points=None if planned_n is None else int(planned_n), duration=duration,
        planned_duration=planned, z_start=z0, z_end=z1, speed=speed, setpoint_V=sp,
        setpoint_N=sp_n, timestamp=parse_timestamp(g(_FSH + "time-stamp")))


def _grid_length(archive: JPKArchive, key: str) -> int | None:
    """A map's grid length from the top-level header: None when absent, a
    :class:`CorruptFileError` naming the file and key when not a count (NaN, inf,
    negative, fractional or beyond :data:`MAX_POINTS`)."""
    text = archive.header.get(key)
    if text is None or not text.strip():
        return None
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (np.isfinite(v) and v >= 0 and v == int(v) and v <= MAX_POINTS):
        raise CorruptFileError(f"header.properties: {key}={text.strip()!r} is not a point "
                               "count", path=archive.path)
    return int(v)


class _CurveBuilder:
    def __init__(self, archive: JPKArchive, spring_constant: float | None,
                 sensitivity: float | None, allow_truncated: bool) -> None:
        self.a = archive
        self.k = spring_constant
        self.s = sensitivity
        self.allow_truncated = allow_truncated
        h = archive.header
        t = archive.type
        self.instrument = h.get(f"{t}.description.instrument") or None
        self.software = h.get(f"{t}.description.source-software") or None
        self.version = h.get("file-format-version")
        self.grid_shape = self.grid_size = None
        self.back_and_forth = False
        if archive.layout == "indexed":
            gp = f"{t}.position-pattern."
            ni = _grid_length(archive, gp + "grid.ilength")
            nj = _grid_length(archive, gp + "grid.jlength")
            if ni and nj:
                self.grid_shape = (ni, nj)
                u = to_number(h.get(gp + "grid.ulength"))
                v = to_number(h.get(gp + "grid.vlength"))
                if u is not None and v is not None:
                    self.grid_size = (u, v)
            self.back_and_forth = to_bool(h.get(gp + "back-and-forth"))
        self.start_time = parse_timestamp(h.get(f"{t}.start-time"))

    def __call__(self, i: int) -> Curve:
        with malformed(self.a.path):
            return self._build(i)

    def _build(self, i: int) -> Curve:
        a = self.a
        folder = a.index_folders[i]
        prefix = a.prefix(folder)
        if folder is None:
            cprops = a.header
        else:
            name = prefix + "header.properties"
            cprops = a.properties(name) if a.has(name) else {}
        ctype = cprops.get("type", a.type)
        seg_folders = a.segment_folders(folder)
        seg_props: list[dict[str, str]] = []
        stray = [s for s in seg_folders
                 if not a.has(f"{prefix}segments/{s}/segment-header.properties")]
        if stray and len(stray) < len(seg_folders):  # stray members: the other segments stand
            warnings.warn(f"{a.path}: {prefix}segments/{stray[0]}/ has no "
                          f"segment-header.properties; ignored ({len(stray)} such folder(s))",
                          HeaderMismatchWarning, stacklevel=3)
            seg_folders = [s for s in seg_folders if s not in stray]
        for s in seg_folders:
            name = f"{prefix}segments/{s}/segment-header.properties"
            if not a.has(name):
                raise CorruptFileError(f"segment folder without {name!r}", path=a.path, segment=s)
            seg_props.append(a.resolve_links(a.properties(name, segment=s)))
        # curve-level calibration from the first segment that has vDeflection
        conv = None
        for props in seg_props:
            if f"channel.{DEFLECTION}.conversion-set.conversions.base" in props or \
                    f"channel.{DEFLECTION}.conversion-set.conversions.list" in props:
                try:
                    conv = parse_channel(props, DEFLECTION)[1]
                except ValueError:
                    conv = None
                break
        cal = _Calibration(conv, self.k, self.s)
        segments = []
        for j, (s, props) in enumerate(zip(seg_folders, seg_props, strict=True)):
            settings = _settings(props, cal)
            if not 0 <= settings.num_points <= MAX_POINTS:
                raise CorruptFileError(
                    f"{prefix}segments/{s}/segment-header.properties: implausible point count "
                    f"{settings.num_points} (num-points)", path=a.path, segment=s)
            src = _JPKChannels(a, f"{prefix}segments/{s}/", props, a.segment_entries(folder, s),
                               s, settings.num_points, cal, self.allow_truncated)
            segments.append(Segment(j, settings, src, props))
        hp = f"{ctype}.header."
        x = to_number(cprops.get(hp + "position.x"))
        y = to_number(cprops.get(hp + "position.y"))
        pidx = to_number(cprops.get(hp + "position-index"))
        if x is None and seg_props:
            x = to_number(seg_props[0].get(_FSH + "position.x"))
            y = to_number(seg_props[0].get(_FSH + "position.y"))
        grid_index = None
        if self.grid_shape is not None and pidx is not None:
            grid_index = grid_index_from_position_index(int(pidx), self.grid_shape[0],
                                                        self.back_and_forth)
        stamp = segments[0].settings.timestamp if segments else None
        md = CurveMetadata(
            path=a.path, format=a.format, curve_index=i, index_folder=folder,
            spring_constant=cal.spring_constant, sensitivity=cal.sensitivity,
            calibration_source=cal.source,
            position=None if x is None or y is None else (x, y),
            position_index=None if pidx is None else int(pidx), grid_index=grid_index,
            grid_shape=self.grid_shape, grid_size=self.grid_size,
            timestamp=stamp or self.start_time, instrument=self.instrument,
            software=self.software, file_format_version=self.version)
        return Curve(segments, md, cprops)


def read_jpk_binary(path: str | Path, *, spring_constant: float | None = None,
                    sensitivity: float | None = None, allow_truncated: bool = False
                    ) -> CurveList:
    """Open a JPK binary force file (``.jpk-force``, ``.jpk-force-map``,
    ``.jpk-qi-data``, ``.jpk-qi-series``).

    Parameters
    ----------
    path : str or Path
        The file.
    spring_constant : float, optional
        Cantilever spring constant, N/m; overrides (or supplies) the file's value.
    sensitivity : float, optional
        Deflection sensitivity, m/V; overrides (or supplies) the file's value.
    allow_truncated : bool
        Read data blocks shorter than their header promises, with a
        :class:`TruncatedDataWarning`, instead of raising :class:`TruncatedDataError`.

    Returns
    -------
    CurveList
        One curve per curve folder; each built, and its data decoded, on access.
    """
    archive = JPKArchive(path)
    builder = _CurveBuilder(archive, spring_constant, sensitivity, allow_truncated)
    return CurveList(len(archive.index_folders), builder, archive.close, archive.path)
