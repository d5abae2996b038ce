"""JPK conversion sets: from encoded raw values to volts, metres and newtons.

A channel's properties (after shared-data links are resolved) hold an encoder
(raw integer → base unit, usually V) and a conversion set of named slots, each
a linear map on top of a lower slot (``base-calibration-slot``). Slot S is the
chain base → … → S applied upwards: ``y = m_S·(…(m_1·x + o_1)…) + o_S``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from afmconfocal.io.properties import to_bool, to_number

__all__ = ["Scaling", "ConversionSet", "Encoding", "channel_property", "parse_channel"]


@dataclass(frozen=True)
class Scaling:
    """A linear map ``y = multiplier·x + offset`` into ``unit``."""

    multiplier: float
    offset: float
    unit: str

    def apply(self, x: np.ndarray) -> np.ndarray:
        return x * self.multiplier + self.offset


@dataclass(frozen=True)
class Slot:
    """One conversion slot: its scaling on top of ``base`` (None for the base slot)."""

    name: str
    base: str | None
    scaling: Scaling | None
    defined: bool


@dataclass(frozen=True)
class ConversionSet:
    """The calibration slots of one channel.

    Attributes
    ----------
    base : str
        Name of the base slot (``volts`` for most channels; ``absolute`` or
        ``elapsed`` for some).
    base_unit : str
        Unit of the base slot (after the encoder).
    default : str
        The slot JPK shows by default.
    slots : dict of str to Slot
        Every slot named in the file, defined or not.
    """

    base: str
    base_unit: str
    default: str
    slots: dict[str, Slot] = field(default_factory=dict)

    def names(self, defined_only: bool = True) -> tuple[str, ...]:
        """Slot names, the base first, in file order."""
        out = [self.base]
        for name, slot in self.slots.items():
            if name != self.base and (slot.defined or not defined_only):
                out.append(name)
        return tuple(out)

    def is_defined(self, slot: str) -> bool:
        """True when ``slot`` and every slot below it are defined."""
        try:
            self.chain(slot)
        except KeyError:
            return False
        return True

    def chain(self, slot: str) -> list[Scaling]:
        """Scalings from the base up to ``slot``.

        Raises
        ------
        KeyError
            When ``slot`` or a slot below it is unknown or not defined; the
            message names the first slot that is missing.
        """
        out: list[Scaling] = []
        name = slot
        seen = set()
        while name != self.base:
            if name in seen:
                raise KeyError(f"conversion slot {slot!r}: cycle at {name!r}")
            seen.add(name)
            s = self.slots.get(name)
            if s is None or not s.defined or s.scaling is None or s.base is None:
                raise KeyError(name)
            out.append(s.scaling)
            name = s.base
        out.reverse()
        return out

    def unit(self, slot: str) -> str:
        """Unit of ``slot``."""
        if slot == self.base:
            return self.base_unit
        s = self.slots.get(slot)
        return s.scaling.unit if s is not None and s.scaling is not None else ""

    def apply(self, values: np.ndarray, slot: str) -> np.ndarray:
        """Convert base-slot ``values`` to ``slot``."""
        for scaling in self.chain(slot):
            values = scaling.apply(values)
        return values

    def with_multiplier(self, slot: str, multiplier: float, base: str, unit: str) -> ConversionSet:
        """A copy in which ``slot`` is defined as ``multiplier·(base slot)`` (offset kept)."""
        old = self.slots.get(slot)
        offset = old.scaling.offset if old is not None and old.scaling is not None else 0.0
        slots = dict(self.slots)
        slots[slot] = Slot(slot, base, Scaling(float(multiplier), offset, unit), True)
        return ConversionSet(self.base, self.base_unit, self.default, slots)


@dataclass(frozen=True)
class Encoding:
    """How one channel's samples are stored.

    Attributes
    ----------
    data_type : str
        The JPK data type (``short``, ``integer-data``, ``float-data``, ``raster-data``…).
    dtype : numpy.dtype or None
        Big-endian element type of the ``.dat`` payload; None for raster data.
    encoder : Scaling or None
        Raw → base-unit map; None for float and double data (already in the base unit).
    raster : tuple of (start, step) or None
        For raster data, the generated values ``start + i·step``.
    """

    data_type: str
    dtype: np.dtype | None
    encoder: Scaling | None
    raster: tuple[float, float] | None = None


_SIZES = {"short": 2, "integer": 4, "long": 8}
_FLOATS = {"float": ">f4", "double": ">f8"}


def channel_property(props: dict[str, str], channel: str, suffix: str) -> str | None:
    """Look up a channel key in both spellings: ``channel.<c>.data.<suffix>`` (inline,
    format 0.x) and ``channel.<c>.<suffix>`` (linked from shared ``lcd-info``)."""
    v = props.get(f"channel.{channel}.data.{suffix}")
    if v is None:
        v = props.get(f"channel.{channel}.{suffix}")
    return v


def _base_kind(data_type: str) -> str:
    t = data_type.lower()
    for prefix in ("memory-",):
        if t.startswith(prefix):
            t = t[len(prefix):]
    if t.endswith("-data"):
        t = t[: -len("-data")]
    return t


def parse_encoding(props: dict[str, str], channel: str) -> Encoding:
    """Read a channel's data type and encoder.

    Raises
    ------
    ValueError
        For an unknown data type or missing encoder scaling (the caller adds the file name).
    """
    data_type = channel_property(props, channel, "type")
    if data_type is None:
        raise ValueError("no data type ('channel.<c>.data.type' or lcd-info 'type')")
    kind = _base_kind(data_type)
    if kind == "raster":
        start = to_number(channel_property(props, channel, "start"))
        step = to_number(channel_property(props, channel, "step"))
        if start is None or step is None:
            raise ValueError("raster-data without 'start' and 'step'")
        return Encoding(data_type, None, None, (start, step))
    if kind in _FLOATS:
        return Encoding(data_type, np.dtype(_FLOATS[kind]), None)
    if kind not in _SIZES:
        raise ValueError(f"unsupported data type {data_type!r}")
    enc_type = (channel_property(props, channel, "encoder.type") or "").lower()
    signed = not enc_type.startswith("unsigned")
    dtype = np.dtype((">i" if signed else ">u") + str(_SIZES[kind]))
    mult = to_number(channel_property(props, channel, "encoder.scaling.multiplier"))
    off = to_number(channel_property(props, channel, "encoder.scaling.offset"))
    if mult is None:
        raise ValueError(f"{data_type} data without an encoder multiplier")
    unit = channel_property(props, channel, "encoder.scaling.unit.unit") or "V"
    return Encoding(data_type, dtype, Scaling(mult, off or 0.0, unit))


def parse_conversion_set(props: dict[str, str], channel: str, base_unit: str) -> ConversionSet:
    """Read a channel's conversion set (slots, default, base)."""
    prefix = None
    for p in (f"channel.{channel}.conversion-set.", f"channel.{channel}.data.conversion-set."):
        if p + "conversions.base" in props or p + "conversions.list" in props:
            prefix = p
            break
    if prefix is None:
        return ConversionSet("volts" if base_unit == "V" else "base", base_unit,
                             "volts" if base_unit == "V" else "base", {})
    base = props.get(prefix + "conversions.base") or "volts"
    default = props.get(prefix + "conversions.default") or base
    names = (props.get(prefix + "conversions.list") or "").split()
    slots: dict[str, Slot] = {}
    for name in names:
        p = f"{prefix}conversion.{name}."
        defined = to_bool(props.get(p + "defined"), False)
        scaling = None
        mult = to_number(props.get(p + "scaling.multiplier"))
        if mult is not None:
            off = to_number(props.get(p + "scaling.offset")) or 0.0
            scaling = Scaling(mult, off, props.get(p + "scaling.unit.unit", ""))
        slots[name] = Slot(name, props.get(p + "base-calibration-slot"), scaling, defined)
    return ConversionSet(base, base_unit, default, slots)


def parse_channel(props: dict[str, str], channel: str) -> tuple[Encoding, ConversionSet]:
    """Encoding and conversion set of ``channel`` from merged segment properties."""
    enc = parse_encoding(props, channel)
    if enc.encoder is not None:
        base_unit = enc.encoder.unit
    else:
        base_unit = (channel_property(props, channel, "unit.unit")
                     or props.get(f"channel.{channel}.unit.unit") or "")
        if not base_unit:
            base_unit = "s" if enc.raster is not None else "V"
    return enc, parse_conversion_set(props, channel, base_unit)
