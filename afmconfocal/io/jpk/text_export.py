"""JPK Data Processing text exports (``.txt``): read, and write in the same layout.

A file header of ``# key: value`` lines, then per segment a block of
``# key: value`` lines (``segmentIndex`` starts each one; ``index`` names the
curve in map exports; ``columns``, ``units`` and ``calibrationSlots`` describe
the columns; ``sensitivity``, ``springConstant``, ``heightMultiplier`` and
``heightOffset`` the calibration) followed by whitespace-separated rows.

Exports can hold processed data (a baseline offset, smoothed heights), so they
are read as what they are: each column in the slot the export names. Other
slots are derived where the export's calibration allows: vDeflection between
volts, distance and force through the sensitivity and spring constant; height
from nominal to calibrated through ``heightMultiplier`` and ``heightOffset``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from afmconfocal.io.errors import (
    CorruptFileError,
    EmptySegmentError,
    HeaderMismatchWarning,
    LoaderError,
    MissingCalibrationError,
    MissingChannelError,
    UnknownSlotError,
    malformed,
)
from afmconfocal.io.jpk.binary import calibration_hint, parse_timestamp
from afmconfocal.io.properties import to_number
from afmconfocal.io.records import Curve, CurveList, CurveMetadata, Segment, SegmentSettings
from afmconfocal.util.atomic import write_text

__all__ = ["read_jpk_text", "write_jpk_text"]

DEFLECTION = "vDeflection"
_DEFL_SLOTS = ("volts", "distance", "force")


class _Block:
    def __init__(self, header: dict[str, str], first_line: int) -> None:
        self.header = header
        self.first_line = first_line
        self.rows: list[str] = []
        self.row_lines: list[int] = []


def _parse(path: str) -> tuple[dict[str, str], list[_Block]]:
    try:
        with open(path, encoding="latin-1", newline=None) as fh:
            lines = fh.read().splitlines()
    except OSError as exc:
        raise LoaderError(f"cannot read ({exc.strerror})", path=path) from None
    file_header: dict[str, str] = {}
    blocks: list[_Block] = []
    current: _Block | None = None
    pending: dict[str, str] = {}
    index: str | None = None
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            key, sep, value = body.partition(":")
            if not sep:
                continue
            key, value = key.strip(), value.strip()
            if key == "index":
                index = value
                continue
            if key == "segmentIndex":
                current = _Block({"segmentIndex": value}, lineno)
                if index is not None:
                    current.header["index"] = index
                current.header.update(pending)
                pending = {}
                blocks.append(current)
            elif current is None:
                file_header[key] = value
            elif current.rows:  # a key after data without a new segmentIndex
                pending[key] = value
            else:
                current.header[key] = value
            continue
        if current is None:
            raise CorruptFileError(f"line {lineno}: data before the first '# segmentIndex:' "
                                   "header", path=path)
        current.rows.append(line)
        current.row_lines.append(lineno)
    return file_header, blocks


class _TextChannels:
    """ChannelSource over the columns of one exported segment."""

    def __init__(self, path: str, seg: int, block: _Block, values: np.ndarray,
                 k: float | None, s: float | None, k_file: float | None,
                 s_file: float | None) -> None:
        h = block.header
        self._path = path
        self._seg = seg
        self._cols = h.get("columns", "").split()
        self._units = dict(zip(self._cols, h.get("units", "").split(), strict=False))
        self._slots = dict(zip(self._cols, h.get("calibrationSlots", "").split(), strict=False))
        self._values = values
        self._k, self._s = k, s
        self._k_file, self._s_file = k_file, s_file
        self._hm = to_number(h.get("heightMultiplier"))
        self._ho = to_number(h.get("heightOffset")) or 0.0

    def names(self) -> tuple[str, ...]:
        return tuple(self._cols)

    def _col(self, name: str) -> np.ndarray:
        if name not in self._cols:
            raise MissingChannelError(f"no such column; present: {', '.join(self._cols)}",
                                      path=self._path, channel=name, segment=self._seg)
        if self._values.shape[0] == 0:
            raise EmptySegmentError("segment holds no data rows", path=self._path,
                                    channel=name, segment=self._seg)
        return self._values[:, self._cols.index(name)]

    def slots(self, name: str) -> tuple[str, ...]:
        self._col(name)
        own = self._slots.get(name, "")
        if name == DEFLECTION and own in _DEFL_SLOTS:
            out = [own]
            for slot in _DEFL_SLOTS:
                if slot != own and self._derivable(slot):
                    out.append(slot)
            return tuple(out)
        if name == "height" and own == "nominal" and self._hm is not None:
            return (own, "calibrated")
        return (own,) if own else ("default",)

    def _derivable(self, slot: str) -> bool:
        try:
            self._deflection_factors(slot)
        except MissingCalibrationError:
            return False
        return True

    def default_slot(self, name: str) -> str:
        if name == DEFLECTION:
            return "force"
        if name == "height" and self._hm is not None and self._slots.get(name) == "nominal":
            return "calibrated"
        return self._slots.get(name) or "default"

    def unit(self, name: str, slot: str) -> str:
        if name == DEFLECTION and slot in _DEFL_SLOTS:
            return {"volts": "V", "distance": "m", "force": "N"}[slot]
        return self._units.get(name, "")

    def _deflection_factors(self, slot: str) -> tuple[float, float]:
        """(factor from the exported slot to volts, factor from volts to ``slot``)."""
        own = self._slots.get(DEFLECTION, "")
        # exported slot -> volts uses the export's own calibration
        need: list[str] = []
        to_v = 1.0
        if own in ("distance", "force"):
            if self._s_file is None:
                need.append("sensitivity")
            else:
                to_v /= self._s_file
        if own == "force":
            if self._k_file is None:
                need.append("spring constant")
            else:
                to_v /= self._k_file
        up = 1.0
        if slot in ("distance", "force"):
            if self._s is None:
                need.append("sensitivity")
            else:
                up *= self._s
        if slot == "force":
            if self._k is None:
                need.append("spring constant")
            else:
                up *= self._k
        if need:
            missing = tuple(dict.fromkeys(need))
            raise MissingCalibrationError(
                f"{' and '.join(missing)} missing: cannot give vDeflection slot {slot!r} "
                f"from the exported {own!r} column" + calibration_hint(missing),
                missing=missing, path=self._path, channel=DEFLECTION, segment=self._seg)
        return to_v, up

    def values(self, name: str, slot: str) -> np.ndarray:
        with malformed(self._path, channel=name, segment=self._seg):
            return self._values_of(name, slot)

    def _values_of(self, name: str, slot: str) -> np.ndarray:
        col = self._col(name)
        own = self._slots.get(name, "")
        if slot in (own, "default"):
            if name == DEFLECTION and own in _DEFL_SLOTS and own != "volts" and (
                    self._k != self._k_file or self._s != self._s_file):
                to_v, up = self._deflection_factors(own)
                return col * to_v * up
            return col
        if name == DEFLECTION and slot in _DEFL_SLOTS and own in _DEFL_SLOTS:
            to_v, up = self._deflection_factors(slot)
            return col * to_v * up
        if name == "height" and own == "nominal" and slot == "calibrated" and self._hm is not None:
            return col * self._hm + self._ho
        raise UnknownSlotError(f"slot {slot!r} cannot be derived from the exported slot {own!r}",
                               path=self._path, channel=name, segment=self._seg)



def _calibration(text: str | None) -> float | None:
    """A calibration value of the export (``springConstant`` N/m, ``sensitivity`` m/V);
    None where it is absent, zero or not finite (a damaged header cannot calibrate)."""
    v = to_number(text)
    return v if v is not None and np.isfinite(v) and v != 0 else None

def _block_values(path: str, block: _Block, ncols: int) -> np.ndarray:
    if not block.rows:
        return np.zeros((0, ncols))
    try:
        flat = np.array(" ".join(block.rows).split(), dtype=float)
    except ValueError:
        flat = None
    if flat is None or flat.size != len(block.rows) * ncols:
        for row, lineno in zip(block.rows, block.row_lines, strict=True):
            parts = row.split()
            if len(parts) != ncols:
                raise CorruptFileError(f"line {lineno}: {len(parts)} values, the columns header "
                                       f"names {ncols}", path=path)
            try:
                [float(p) for p in parts]
            except ValueError:
                raise CorruptFileError(f"line {lineno}: not a number in {row[:60]!r}",
                                       path=path) from None
        raise CorruptFileError("malformed data rows", path=path)  # pragma: no cover
    return flat.reshape(len(block.rows), ncols)


def _duration(block: _Block, values: np.ndarray, file_header: dict[str, str], kind: str
              ) -> float | None:
    cols = block.header.get("columns", "").split()
    n = values.shape[0]
    d = to_number(block.header.get("duration"))
    if d is not None:
        return d
    if "time" in cols and n >= 2:
        t = values[:, cols.index("time")]
        return float((t[-1] - t[0]) * n / (n - 1))
    key = {"extend": "traceScanTime", "retract": "retraceScanTime"}.get(kind)
    return to_number(file_header.get(key)) if key else None


def read_jpk_text(path: str | Path, *, spring_constant: float | None = None,
                  sensitivity: float | None = None, allow_truncated: bool = False
                  ) -> CurveList:
    """Read a JPK Data Processing text export.

    Parameters
    ----------
    path : str or Path
        The ``.txt`` export.
    spring_constant, sensitivity : float, optional
        Override (or supply) the export's ``springConstant`` (N/m) and
        ``sensitivity`` (m/V).
    allow_truncated : bool
        Accepted for a uniform loader signature; a segment with fewer rows than
        ``recorded-num-points`` is always read as it is (with a HeaderMismatchWarning).

    Returns
    -------
    CurveList
        One curve per ``# index:`` (one for a single-curve export).
    """
    path = str(path)
    file_header, blocks = _parse(path)
    if not blocks:
        raise CorruptFileError("no '# segmentIndex:' block: not a JPK text export with data",
                               path=path)
    curves_blocks: dict[str, list[_Block]] = {}
    for b in blocks:
        curves_blocks.setdefault(b.header.get("index", "0"), []).append(b)
    keys = list(curves_blocks)

    def build(i: int) -> Curve:
        with malformed(path):
            return _build(i)

    def _build(i: int) -> Curve:
        segments = []
        k_first = s_first = None
        for j, b in enumerate(curves_blocks[keys[i]]):
            h = b.header
            cols = h.get("columns", "").split()
            if not cols:
                raise CorruptFileError(f"segment {j} (line {b.first_line}) has no '# columns:'",
                                       path=path, segment=j)
            values = _block_values(path, b, len(cols))
            k_file = _calibration(h.get("springConstant"))
            s_file = _calibration(h.get("sensitivity"))
            k = spring_constant if spring_constant is not None else k_file
            s = sensitivity if sensitivity is not None else s_file
            if j == 0:
                k_first, s_first = k, s
            style = h.get("segment", "")
            kind = style if style in ("extend", "retract", "pause") else "other"
            n_rec = to_number(h.get("recorded-num-points"))
            rows = values.shape[0]
            if n_rec is not None and n_rec != rows:  # the rows are the data; say so
                warnings.warn(f"{path}: segment {j} (line {b.first_line}): recorded-num-points "
                              f"{h.get('recorded-num-points')} but {rows} data rows; the time "
                              "axis follows the rows", HeaderMismatchWarning, stacklevel=4)
            settings = SegmentSettings(
                kind=kind, style=style or None, num_points=rows,
                duration=_duration(b, values, file_header, kind))
            src = _TextChannels(path, j, b, values, k, s, k_file, s_file)
            segments.append(Segment(j, settings, src, dict(h)))
        x = to_number(file_header.get("xPosition")) if _numeric(file_header.get("xPosition")) \
            else None
        y = to_number(file_header.get("yPosition")) if _numeric(file_header.get("yPosition")) \
            else None
        idx = keys[i]
        md = CurveMetadata(
            path=path, format="jpk-txt", curve_index=i,
            index_folder=int(idx) if idx.isdigit() else None,
            spring_constant=k_first, sensitivity=s_first,
            calibration_source={
                "spring_constant": "override" if spring_constant is not None else (
                    "file" if k_first is not None else None),
                "sensitivity": "override" if sensitivity is not None else (
                    "file" if s_first is not None else None)},
            position=None if x is None or y is None else (x, y),
            timestamp=parse_timestamp(file_header.get("date")),
            instrument=file_header.get("data-description.instrument") or None,
            software=file_header.get("data-description.source-software") or None)
        return Curve(segments, md, dict(file_header))

    return CurveList(len(keys), build, None, path)


def _numeric(text: str | None) -> bool:
    if not text:
        return False
    try:
        float(text)
    except ValueError:
        return False
    return True


def write_jpk_text(path: str | Path, curves: Sequence[Curve], *,
                   columns: Sequence[tuple[str, str]] | None = None) -> Path:
    """Write curves in the JPK Data Processing text-export layout (atomically).

    Parameters
    ----------
    path : str or Path
        Output ``.txt``.
    curves : sequence of Curve
        Curves (e.g. from :func:`afmconfocal.load`); a ``# index:`` line precedes
        each curve when there are several.
    columns : sequence of (channel, slot), optional
        Columns to write; default: every channel of each segment, vDeflection in
        ``force``, heights in ``nominal``, others in their default slot.

    Returns
    -------
    Path
        The written file.
    """
    path = Path(path)
    out: list[str] = ["# TEXT EXPORT"]
    first = curves[0].metadata
    out += [f"# data-description.instrument: {first.instrument or ''}",
            f"# data-description.source-software: {first.software or ''}",
            f"# xPosition: {first.position[0] if first.position else '----'}",
            f"# yPosition: {first.position[1] if first.position else '----'}", "#"]
    for ci, curve in enumerate(curves):
        for seg in curve.segments:
            cols = list(columns) if columns is not None else [
                (c, "force" if c == DEFLECTION else ("nominal" if "nominal" in seg.slots(c)
                                                     else seg.default_slot(c)))
                for c in seg.channel_names]
            arrays = [seg.channel(c, slot) for c, slot in cols]
            n = min(len(a) for a in arrays)
            hm = ho = None
            if "height" in seg.channel_names and seg.slots("height")[-1:] == ("calibrated",):
                nom = seg.channel("height", "nominal")
                cal = seg.channel("height", "calibrated")
                if len(nom) > 1 and np.ptp(nom) > 0:
                    hm = float(np.polyfit(nom, cal, 1)[0])
                    ho = float(np.mean(cal - hm * nom))
            if len(curves) > 1:
                out.append(f"# index: {curve.metadata.index_folder if curve.metadata.index_folder is not None else ci}")  # noqa: E501
            out += [f"# segmentIndex: {seg.index}", f"# recorded-num-points: {seg.num_points}",
                    f"# segment: {seg.settings.style or seg.kind}",
                    f"# duration: {seg.settings.duration!r}",
                    "# columns: " + " ".join(c for c, _ in cols)]
            if hm is not None:
                out += [f"# heightMultiplier: {hm!r}", f"# heightOffset: {ho!r}"]
            if curve.sensitivity is not None:
                out.append(f"# sensitivity: {curve.sensitivity!r}")
            if curve.spring_constant is not None:
                out.append(f"# springConstant: {curve.spring_constant!r}")
            out += ["# calibrationSlots: " + " ".join(s for _, s in cols),
                    "# units: " + " ".join(seg.unit(c, s) for c, s in cols)]
            table = np.column_stack([a[:n] for a in arrays])
            out += [" ".join(f"{v:.17g}" for v in row) for row in table]
            out.append("")
    text = "\r\n".join(out) + "\r\n"
    return write_text(path, text, encoding="latin-1", newline="")
