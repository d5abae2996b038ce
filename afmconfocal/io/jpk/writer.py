"""Write JPK ``.jpk-force`` and ``.jpk-force-map`` files (format 2.0).

Channels are stored as big-endian ``integer-data`` with a ``signedinteger``
encoder (raw → V) and a conversion set on top, through shared-data
``lcd-info`` links, as the JPK software writes them:

* ``vDeflection``: volts → distance (× sensitivity) → force (× spring constant),
* ``hDeflection``: volts only (no lateral calibration is stored),
* ``height``: volts → nominal (``-nominal_gain``·V + ``nominal_offset``) →
  calibrated (× ``height_calibration``),
* ``measuredHeight``: volts → nominal,
* ``stageX``: lateral stage position, volts → nominal (× 10 µm/V),
* ``time``: ``raster-data`` at bin centres (no data file).

Values are given in the channels' default slots (N, V, m) and quantised to
32-bit integers over their range: the relative quantisation error is below
1e-9 of the range. The files read back in afmformats with identical arrays.
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from afmconfocal.io.properties import format_properties
from afmconfocal.util.atomic import write_with

__all__ = ["WriterSegment", "WriterCurve", "write_jpk_force", "write_jpk_force_map",
           "CHANNEL_UNITS"]

#: Unit of each writable channel, in the slot the writer takes it.
CHANNEL_UNITS = {"vDeflection": "N", "hDeflection": "V", "height": "m", "measuredHeight": "m",
                 "stageX": "m"}

#: Gain of the lateral stage position sensor written as ``stageX`` (m/V).
STAGE_GAIN = 1.0e-5

_INT_MAX = 2**31 - 2


@dataclass
class WriterSegment:
    """One segment to write.

    Attributes
    ----------
    kind : str
        ``extend``, ``retract``, ``pause`` or another style name.
    duration : float
        Recorded duration, s.
    channels : mapping
        Channel name → array: ``vDeflection`` in N, ``hDeflection`` in V,
        ``height`` (calibrated piezo height) and ``measuredHeight`` in m.
    z_start, z_end : float
        Planned z range, m (default: from the ``height`` channel).
    setpoint_V : float
        Planned setpoint, V of vDeflection.
    segment_type : str, optional
        ``z-extend-force``, ``constant-height-pause``…; derived from ``kind`` when None.
    baseline_V : float, optional
        vDeflection baseline measured before the segment, V.
    x_start, x_end : float, optional
        Planned lateral stage move of the segment, m (written as the afmconfocal keys
        ``settings.segment-settings.x-start`` / ``x-end``).
    """

    kind: str
    duration: float
    channels: Mapping[str, np.ndarray]
    z_start: float | None = None
    z_end: float | None = None
    setpoint_V: float = 0.0
    segment_type: str | None = None
    baseline_V: float | None = None
    x_start: float | None = None
    x_end: float | None = None


@dataclass
class WriterCurve:
    """One curve to write: its segments and calibration."""

    segments: Sequence[WriterSegment]
    spring_constant: float
    sensitivity: float
    position: tuple[float, float] = (0.0, 0.0)
    position_index: int = 0
    extra_header: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class _HeightCal:
    nominal_gain: float = -1.0e-6     # m/V (CellHesion-like piezo)
    nominal_offset: float = 1.0e-4    # m
    calibrated: float = 0.6


_SEG_TYPES = {"extend": "z-extend-force", "retract": "z-retract-height",
              "pause": "constant-height-pause"}


def _encoder(volts: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, float, float]:
    """Quantise ``volts`` to int32 over the channel's range [lo, hi] (one encoder per
    channel and file, as the instrument's ADC scaling)."""
    off = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    mult = half / _INT_MAX if half > 0 else 1e-9
    raw = np.rint((volts - off) / mult)
    return np.clip(raw, -_INT_MAX, _INT_MAX).astype(">i4"), mult, off


def _lcd(i: int, name: str, mult: float, off: float, slots: list[tuple]) -> dict[str, object]:
    """Shared ``lcd-info.i`` block: encoder and conversion slots
    ``(slot, base, multiplier, offset, unit)``; the default is the last slot."""
    p = f"lcd-info.{i}."
    d: dict[str, object] = {
        p + "type": "integer-data", p + "channel.type": "channel", p + "channel.name": name,
        p + "unit.type": "metric-unit", p + "unit.unit": "V",
        p + "encoder.type": "signedinteger", p + "encoder.scaling.type": "linear",
        p + "encoder.scaling.style": "offsetmultiplier", p + "encoder.scaling.offset": off,
        p + "encoder.scaling.multiplier": mult, p + "encoder.scaling.unit.type": "metric-unit",
        p + "encoder.scaling.unit.unit": "V",
    }
    c = p + "conversion-set."
    d[c + "conversions.list"] = " ".join(s[0] for s in slots)
    d[c + "conversions.default"] = slots[-1][0] if slots else "volts"
    d[c + "conversions.base"] = "volts"
    d[c + "conversion.volts.name"] = "Volts"
    d[c + "conversion.volts.defined"] = False
    for slot, base, m, o, unit in slots:
        q = f"{c}conversion.{slot}."
        d.update({q + "name": slot.capitalize(), q + "defined": True, q + "type": "simple",
                  q + "comment": "", q + "base-calibration-slot": base,
                  q + "calibration-slot": slot, q + "scaling.type": "linear",
                  q + "scaling.style": "offsetmultiplier", q + "scaling.offset": o,
                  q + "scaling.multiplier": m, q + "scaling.unit.type": "metric-unit",
                  q + "scaling.unit.unit": unit})
    return d


def _to_volts(name: str, values: np.ndarray, curve: WriterCurve, hc: _HeightCal) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if name == "vDeflection":
        return v / curve.spring_constant / curve.sensitivity
    if name == "height":
        return (v / hc.calibrated - hc.nominal_offset) / hc.nominal_gain
    if name == "measuredHeight":
        return (v - hc.nominal_offset) / hc.nominal_gain
    if name == "stageX":
        return v / STAGE_GAIN
    return v


def _slots(name: str, curve: WriterCurve, hc: _HeightCal) -> list[tuple]:
    if name == "vDeflection":
        return [("distance", "volts", curve.sensitivity, 0.0, "m"),
                ("force", "distance", curve.spring_constant, 0.0, "N")]
    if name == "height":
        return [("nominal", "volts", hc.nominal_gain, hc.nominal_offset, "m"),
                ("calibrated", "nominal", hc.calibrated, 0.0, "m")]
    if name == "measuredHeight":
        return [("nominal", "volts", hc.nominal_gain, hc.nominal_offset, "m")]
    if name == "stageX":
        return [("nominal", "volts", STAGE_GAIN, 0.0, "m")]
    if name == "hDeflection":
        return []
    raise ValueError(f"cannot write channel {name!r}; writable: {', '.join(CHANNEL_UNITS)}")


def _ranges(curves: Sequence[WriterCurve], hc: _HeightCal) -> dict[tuple, tuple[float, float]]:
    """Volt range of each (channel, k, s) over all curves: one encoder per channel."""
    out: dict[tuple, tuple[float, float]] = {}
    for curve in curves:
        for seg in curve.segments:
            for c, values in seg.channels.items():
                if len(values) == 0:
                    continue
                v = _to_volts(c, values, curve, hc)
                key = (c, curve.spring_constant, curve.sensitivity)
                lo, hi = out.get(key, (np.inf, -np.inf))
                out[key] = (min(lo, float(np.min(v))), max(hi, float(np.max(v))))
    return out


def _curve_entries(curve: WriterCurve, prefix: str, shared: dict[str, object],
                   lcd_index: dict[tuple, int], start: datetime, series_type: str,
                   hc: _HeightCal, ranges: dict[tuple, tuple[float, float]]
                   ) -> list[tuple[str, bytes]]:
    entries: list[tuple[str, bytes]] = []
    t0 = start
    for s, seg in enumerate(curve.segments):
        names = [c for c in ("height", "vDeflection", "hDeflection", "measuredHeight", "stageX")
                 if c in seg.channels] + [c for c in seg.channels if c not in CHANNEL_UNITS]
        n = len(next(iter(seg.channels.values()))) if seg.channels else 0
        for c in names:
            if len(seg.channels[c]) != n:
                raise ValueError(f"segment {s}: channel {c!r} has {len(seg.channels[c])} points, "
                                 f"expected {n}")
        fsh = "force-segment-header."
        z0, z1 = seg.z_start, seg.z_end
        if (z0 is None or z1 is None) and "height" in seg.channels and n:
            h = np.asarray(seg.channels["height"], dtype=float)
            z0, z1 = float(h[0] - h.min()), float(h[-1] - h.min())
        stamp = t0.strftime("%Y-%m-%d %H:%M:%S.") + f"{t0.microsecond // 1000:03d} +0000"
        props: dict[str, object] = {
            fsh + "type": "xy-position-segment-header",
            fsh + "approach-id": start.strftime("%Y.%m.%d-%H.%M.%S-00001"),
            fsh + "duration": float(seg.duration), fsh + "num-points": n,
            fsh + "expected-duration": float(seg.duration), fsh + "expected-num-points": n,
            fsh + "time-stamp": stamp,
            fsh + "settings.type": "combined", fsh + "settings.style": seg.kind,
            fsh + "settings.feedback-mode.name": "contact",
            fsh + "settings.segment-settings.type": seg.segment_type
            or _SEG_TYPES.get(seg.kind, seg.kind),
            fsh + "settings.segment-settings.style": seg.kind,
            fsh + "settings.segment-settings.duration": float(seg.duration),
            fsh + "settings.segment-settings.num-points": n,
            fsh + "settings.segment-settings.z-start": float(z0 or 0.0),
            fsh + "settings.segment-settings.z-end": float(z1 or 0.0),
            fsh + "settings.segment-settings.setpoint": float(seg.setpoint_V),
            fsh + "position.x": float(curve.position[0]),
            fsh + "position.y": float(curve.position[1]),
            fsh + "position-index": int(curve.position_index),
            "channels.list": " ".join(names + ["time"]),
        }
        if seg.baseline_V is not None:
            props[fsh + "baseline.baseline"] = float(seg.baseline_V)
            props[fsh + "baseline.measured"] = True
        if seg.x_start is not None and seg.x_end is not None:
            props[fsh + "settings.segment-settings.x-start"] = float(seg.x_start)
            props[fsh + "settings.segment-settings.x-end"] = float(seg.x_end)
        for c in names:
            key = (c, curve.spring_constant, curve.sensitivity)
            raw, mult, off = _encoder(_to_volts(c, seg.channels[c], curve, hc),
                                      *ranges.get(key, (0.0, 0.0)))
            i = lcd_index.get(key)
            if i is None:
                i = lcd_index[key] = len(lcd_index)
                shared.update(_lcd(i, c, mult, off, _slots(c, curve, hc)))
            props[f"channel.{c}.lcd-info.*"] = i
            props[f"channel.{c}.data.file.name"] = f"channels/{c}.dat"
            props[f"channel.{c}.data.file.format"] = "raw"
            props[f"channel.{c}.data.num-points"] = n
            entries.append((f"{prefix}segments/{s}/channels/{c}.dat", raw.tobytes()))
        dt = float(seg.duration) / n if n else 0.0
        props.update({"channel.time.data.type": "raster-data", "channel.time.data.num-points": n,
                      "channel.time.data.start": 0.5 * dt, "channel.time.data.step": dt,
                      "channel.time.unit.unit": "s",
                      "channel.time.conversion-set.conversions.base": "elapsed",
                      "channel.time.conversion-set.conversions.default": "elapsed",
                      "channel.time.conversion-set.conversions.list": ""})
        entries.insert(0, (f"{prefix}segments/{s}/segment-header.properties",
                           format_properties(props, t0.strftime("%a %b %d %H:%M:%S UTC %Y"))))
        t0 = t0 + timedelta(seconds=float(seg.duration))
    return entries


def _series_header(curve: WriterCurve, series_type: str, start: datetime, top: bool
                   ) -> dict[str, object]:
    h = f"{series_type}.header."
    props: dict[str, object] = {}
    if top:
        props.update({"jpk-data-file": "spm-forcefile", "file-format-version": "2.0"})
    props.update({
        "type": series_type, f"{series_type}.force-segments.count": len(curve.segments),
        h + "type": "xy-position-force-scan-series-header",
        h + "position.x": float(curve.position[0]), h + "position.y": float(curve.position[1]),
        h + "position-index": int(curve.position_index),
        h + "force-settings.type": "relative-force-settings",
    })
    props.update(curve.extra_header)
    return props


def _description(series_type: str, instrument: str, software: str) -> dict[str, object]:
    d = f"{series_type}.description."
    return {d + "instrument": instrument, d + "source-software": software,
            d + "modification-software": "", d + "user-name": "", d + "comment": ""}


def _write_zip(path: Path, entries: list[tuple[str, bytes]]) -> Path:
    """Write the archive atomically, with the folder entries JPK writes."""

    def write(tmp: Path) -> None:
        stamp = (2026, 1, 1, 0, 0, 0)
        folders: set[str] = set()
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as zf:
            for name, data in entries:
                parts = name.split("/")[:-1]
                for j in range(1, len(parts) + 1):
                    folder = "/".join(parts[:j]) + "/"
                    if folder not in folders:
                        folders.add(folder)
                        zf.writestr(zipfile.ZipInfo(folder, date_time=stamp), b"")
                zf.writestr(zipfile.ZipInfo(name, date_time=stamp), data)

    return write_with(path, write)


def write_jpk_force(path: str | Path, curve: WriterCurve, *,
                    instrument: str = "afmconfocal-synth", software: str = "afmconfocal",
                    start: datetime | None = None) -> Path:
    """Write one curve as a ``.jpk-force`` file (single layout).

    Parameters
    ----------
    path : str or Path
        Output file; written atomically.
    curve : WriterCurve
        Segments (values in N, V, m) and calibration (N/m, m/V).
    instrument, software : str
        Written to the header's description.
    start : datetime, optional
        Time stamp of the first segment (default 2026-01-01 UTC, for reproducible files).

    Returns
    -------
    Path
        The written file.
    """
    start = start or datetime(2026, 1, 1, tzinfo=UTC)
    series = "force-scan-series"
    shared: dict[str, object] = {}
    header = _series_header(curve, series, start, True)
    header.update(_description(series, instrument, software))
    hc = _HeightCal()
    entries = _curve_entries(curve, "", shared, {}, start, series, hc, _ranges([curve], hc))
    out = [("header.properties", format_properties(header)),
           ("shared-data/header.properties", format_properties(shared))] + entries
    return _write_zip(Path(path), out)


def write_jpk_force_map(path: str | Path, curves: Sequence[WriterCurve], *,
                        grid_shape: tuple[int, int], grid_size: tuple[float, float],
                        grid_center: tuple[float, float] = (0.0, 0.0),
                        back_and_forth: bool = True, instrument: str = "afmconfocal-synth",
                        software: str = "afmconfocal", start: datetime | None = None) -> Path:
    """Write curves as a ``.jpk-force-map`` (indexed layout, one ``index/<i>`` per curve).

    ``curves[i].position_index`` is the stored position index; positions in m.
    """
    start = start or datetime(2026, 1, 1, tzinfo=UTC)
    m = "force-scan-map"
    g = f"{m}.position-pattern."
    header: dict[str, object] = {
        "jpk-data-file": "spm-force-scan-map-file", "file-format-version": "2.0", "type": m,
        f"{m}.indexes.type": "range", f"{m}.indexes.min": 0,
        f"{m}.indexes.max": grid_shape[0] * grid_shape[1] - 1,
        f"{m}.start-time": start.strftime("%Y-%m-%d %H:%M:%S.000 +0000"),
        g + "type": "grid-position-pattern", g + "back-and-forth": back_and_forth,
        g + "grid.xcenter": float(grid_center[0]), g + "grid.ycenter": float(grid_center[1]),
        g + "grid.ulength": float(grid_size[0]), g + "grid.vlength": float(grid_size[1]),
        g + "grid.theta": 0.0, g + "grid.reflect": False, g + "grid.unit.type": "metric-unit",
        g + "grid.unit.unit": "m", g + "grid.ilength": int(grid_shape[0]),
        g + "grid.jlength": int(grid_shape[1]),
    }
    header.update(_description(m, instrument, software))
    shared: dict[str, object] = {}
    lcd_index: dict[tuple, int] = {}
    entries: list[tuple[str, bytes]] = []
    hc = _HeightCal()
    ranges = _ranges(curves, hc)
    for i, curve in enumerate(curves):
        prefix = f"index/{i}/"
        entries.append((prefix + "header.properties",
                        format_properties(_series_header(curve, "force-scan-series", start,
                                                         False))))
        entries.extend(_curve_entries(curve, prefix, shared, lcd_index, start,
                                      "force-scan-series", hc, ranges))
    out = [("header.properties", format_properties(header)),
           ("shared-data/header.properties", format_properties(shared))] + entries
    return _write_zip(Path(path), out)

